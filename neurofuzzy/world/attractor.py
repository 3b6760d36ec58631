"""The planned attractor (``--attractor plan``): the target the navigation law steers to is a lookahead point on
the shortest path, not the goal itself.

The paper's law attracts the robot straight to the goal (theta_att is the goal's bearing) and leaves every
obstacle to the repulsive controller. Among rooms the goal lies behind a wall, and which way the door is the
controller's inputs (the nearest return in view) cannot say (docs/planning.md). With ``config.attractor ==
"plan"`` a global planner finds the way and the fuzzy controller keeps the robot off the surfaces it meets: the
standard global-planner + local reactive-controller split.

* **The plan**: the visibility graph (:class:`~neurofuzzy.world.visibility_graph.VisibilityGraph`; on disc-only
  worlds the tangent graph of the inflated discs) round every obstacle inflated by ``delta = body radius +
  config.plan_margin`` (the covering disc of :func:`~neurofuzzy.world.shape_adapter.body_radius`), traced from
  the robot's start to the goal as points :data:`SPACING` apart (:meth:`VisibilityGraph.paths`). Where the
  margin closes every way (a door narrower than 2 delta), the world is planned round the body alone, then round
  the point robot; where even that finds none, the path is the straight line to the goal (the paper's law).
* **Following it**: each step the robot's progress is the nearest path point within a window ahead of the last
  one (progress never goes back), and the target is the point ``config.plan_lookahead`` units of path further
  (the goal at the end): pure pursuit's carrot. theta_att is the carrot's bearing and the goal distance the law
  uses (``--beyond-goal ignore``) is the carrot's distance.
* **Replanning**: a robot farther than ``config.plan_replan_distance`` from its path (the repulsion pushed it
  off) gets a new path from where it is; with ``config.plan_every`` > 0 every running robot is also replanned
  every that many steps. A robot inside the inflated band (nearer a surface than delta) is planned from the
  nearest point of the band's edge, reached by a straight line first.

Graphs are built once per distinct world and goal (a tuning population repeats each scenario), on the CPU in
float64; the per-step work is tensors of the scenarios' device and dtype, ``(R, W)`` with W the window. There
is no drawing here and no training.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import torch

from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.shape_geometry import ShapeWorld, nearest_surface, world_from_obstacles
from neurofuzzy.world.visibility_graph import MIN_INFLATION, VisibilityGraph

#: Units between neighbouring points of a traced path.
SPACING = 0.25


def _body_radius(config: RobotConfig) -> float:
    from neurofuzzy.world.shape_adapter import body_radius  # the expert's covering disc, one definition

    return body_radius(config)


def _world_keys(scenarios: Scenarios, world: ShapeWorld, goal: torch.Tensor) -> list[tuple]:
    """One hashable key per scenario: its goal and obstacles (rows with equal keys share one plan)."""
    cells = scenarios.shapes or [""] * len(scenarios)
    discs = torch.where(world.disc_mask[..., None], world.discs, 0.0).to("cpu", torch.float64).numpy()
    g = goal.to("cpu", torch.float64).numpy()
    return [(cells[r], discs[r].tobytes(), g[r].tobytes()) for r in range(len(scenarios))]


class _Plans:
    """The planning state of a suite's distinct worlds, shared by every :class:`PlanAttractor` of that suite:
    their obstacles and goals (float64 CPU), the graph of each inflation level (built lazily), each world's level
    (raised where the margin closes every way) and the paths from the starts planned so far."""

    def __init__(self, world: ShapeWorld, goal: torch.Tensor, levels: int) -> None:
        self.world, self.goal = world, goal
        self.graphs: list[tuple[VisibilityGraph, dict[int, int]] | None] = [None] * levels
        self.level = np.zeros(goal.shape[0], dtype=np.int64)
        self.start_paths: dict[tuple, np.ndarray] = {}


#: Suites whose plans are kept (aggregation, tuning, validation and test suites alternate within a run).
_KEEP = 6
_SUITES: OrderedDict[tuple, _Plans] = OrderedDict()


def forget_plans() -> None:
    """Drop the kept plans, so that the next :class:`PlanAttractor` builds its graphs afresh (as the first one of
    a process does; for timing that)."""
    _SUITES.clear()


class PlanAttractor:
    """The lookahead targets of R robots of one suite (module docstring); :meth:`target` once per step.

    Args:
        scenarios: the R scenarios (their device and dtype are the targets').
        config: ``plan_margin``, ``plan_lookahead``, ``plan_replan_distance``, ``plan_every`` and the body.

    Attributes: ``path`` ``(R, M, 2)`` each robot's path points (padded with its last point), ``n_points``
    ``(R,)``, ``progress`` ``(R,)`` the index of the path point the robot has reached, ``replans`` ``(R,)`` how
    many times each robot was planned again.
    """

    def __init__(self, scenarios: Scenarios, config: RobotConfig) -> None:
        self.config = config
        self.dtype, self.device = scenarios.start_x.dtype, scenarios.start_x.device
        world = world_from_obstacles(scenarios.obstacles())
        goal = torch.stack([scenarios.goal_x, scenarios.goal_y], dim=-1)
        keys = _world_keys(scenarios, world, goal)
        first: dict[tuple, int] = {}
        unique, first_rows = [], []
        for r, key in enumerate(keys):
            if key not in first:
                first[key] = len(first)
                first_rows.append(r)
            unique.append(first[key])
        self._unique = torch.tensor(unique, dtype=torch.long)  # robot -> its distinct world
        body = _body_radius(config)
        self._inflations = [body + config.plan_margin, body, MIN_INFLATION]
        # The graphs of the same distinct worlds (a tuning population drives one suite again and again) are reused.
        cache_key = (tuple(first), tuple(self._inflations))
        hit = _SUITES.get(cache_key)
        if hit is None:
            rows = torch.tensor(first_rows, dtype=torch.long)
            cpu = ShapeWorld(*(t.detach().to("cpu", torch.float64) if t.is_floating_point() else t.cpu()
                               for t in world))  # fmt: skip
            hit = _Plans(cpu.select(rows), goal.detach().to("cpu", torch.float64)[rows], len(self._inflations))
            _SUITES[cache_key] = hit
            while len(_SUITES) > _KEEP:
                _SUITES.popitem(last=False)
        _SUITES.move_to_end(cache_key)
        self._plans = hit
        self._steps = 0
        R = len(scenarios)
        start = torch.stack([scenarios.start_x, scenarios.start_y], dim=-1).detach().to("cpu", torch.float64)
        starts = [(unique[r], start[r].numpy().tobytes()) for r in range(R)]
        todo, asked = [], set()  # one robot per distinct world and start not planned before
        for r, k in enumerate(starts):
            if k not in hit.start_paths and k not in asked:
                asked.add(k)
                todo.append(r)
        for level in range(len(self._inflations)):
            if not todo:
                break
            found = self._plan_rows(todo, start[todo], level_floor=level)
            for r, p in zip(todo, found, strict=True):
                if p is not None:
                    hit.start_paths[starts[r]] = p
            todo = [r for r in todo if starts[r] not in hit.start_paths]
        g = hit.goal.numpy()
        for r in todo:  # no way at all: the straight line, the paper's attraction
            hit.start_paths[starts[r]] = np.stack([start[r].numpy(), g[unique[r]]])
        self._set_paths(torch.arange(R), [hit.start_paths[k] for k in starts])
        self.replans = torch.zeros(R, dtype=torch.long)

    # --- planning (CPU, float64) -----------------------------------------------------------------------------

    def _graph(self, level: int, worlds: list[int]) -> tuple[VisibilityGraph, dict[int, int]]:
        """The graph of ``level`` holding at least the distinct ``worlds`` (built, or extended, lazily)."""
        plans = self._plans
        have = plans.graphs[level]
        if have is not None and all(u in have[1] for u in worlds):
            return have
        wanted = sorted(set(worlds) | (set(have[1]) if have is not None else set()))
        idx = torch.tensor(wanted)
        graph = VisibilityGraph(plans.goal[idx], plans.world.select(idx), self._inflations[level])
        plans.graphs[level] = (graph, {u: i for i, u in enumerate(wanted)})
        return plans.graphs[level]

    def _plan_rows(self, rows: list[int], points: torch.Tensor, level_floor: int = 0) -> list[np.ndarray | None]:
        """Paths from ``points`` ``(S, 2)`` (float64 CPU) for robots ``rows``, each world at its level (raised to
        ``level_floor`` at least); None where that graph has none."""
        out: list[np.ndarray | None] = [None] * len(rows)
        unique = [int(self._unique[r]) for r in rows]
        level_of = self._plans.level
        for u in set(unique):
            level_of[u] = max(level_of[u], level_floor)
        for level in sorted({int(level_of[u]) for u in unique}):
            pick = [i for i, u in enumerate(unique) if level_of[u] == level]
            graph, pos = self._graph(level, [unique[i] for i in pick])
            g_rows = torch.tensor([pos[unique[i]] for i in pick])
            p = points[pick]
            near = nearest_surface(p, graph.world.select(g_rows))
            delta = graph.delta[g_rows]
            band = near.clearance < delta * (1 + 1e-6) + 1e-6
            # Inside the band: start from the band's edge beyond the nearest surface point.
            away = p - near.point
            dist = torch.linalg.vector_norm(away, dim=-1, keepdim=True).clamp_min(1e-12)
            normal = torch.where(near.inside[:, None], -away, away) / dist
            lifted = near.point + normal * (delta[:, None] * (1 + 1e-5) + 1e-5)
            query = torch.where(band[:, None], lifted, p)
            traced = graph.paths(query, g_rows, SPACING)
            for k, i in enumerate(pick):
                t = traced[k]
                if t is not None and bool(band[k]):
                    lead = np.linspace(p[k].numpy(), query[k].numpy(), max(2, math.ceil(float(dist[k]) / SPACING)))
                    t = np.concatenate([lead[:-1], t])
                out[i] = t
        return out

    def _set_paths(self, rows: torch.Tensor, paths: list[np.ndarray]) -> None:
        """Store ``paths`` for robots ``rows`` (progress back to their first point), growing the padding."""
        longest = max((len(p) for p in paths), default=1)
        if not hasattr(self, "path"):
            R = len(paths)
            self.path = torch.zeros(R, longest, 2, dtype=self.dtype, device=self.device)
            self.n_points = torch.zeros(R, dtype=torch.long, device=self.device)
            self.progress = torch.zeros(R, dtype=torch.long, device=self.device)
        if longest > self.path.shape[1]:
            grow = self.path[:, -1:].expand(-1, longest - self.path.shape[1], -1)
            self.path = torch.cat([self.path, grow], dim=1)
        M = self.path.shape[1]
        if not paths:  # an empty suite
            return
        block = np.stack([np.concatenate([p, np.repeat(p[-1:], M - len(p), axis=0)]) for p in paths])
        rows_d = rows.to(self.device)
        self.path[rows_d] = torch.as_tensor(block, dtype=self.dtype, device=self.device)
        self.n_points[rows_d] = torch.tensor([len(p) for p in paths], device=self.device)
        self.progress[rows_d] = 0

    def _replan(self, rows: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> None:
        pts = torch.stack([x[rows], y[rows]], dim=-1).detach().to("cpu", torch.float64)
        rows_l = rows.tolist()
        found = self._plan_rows(rows_l, pts)
        keep = [i for i, p in enumerate(found) if p is not None]  # no way from here: the old path stays
        if keep:
            self._set_paths(rows[keep], [found[i] for i in keep])
            self.replans[rows[keep].cpu()] += 1

    # --- following (tensors) ---------------------------------------------------------------------------------

    @property
    def window(self) -> int:
        """Path points searched ahead of the progress each step."""
        c = self.config
        return max(8, math.ceil(2 * (c.plan_lookahead + c.plan_replan_distance) / SPACING))

    def _nearest(self, x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The nearest path point within the window ahead: its index ``(R,)`` and distance ``(R,)`` (units)."""
        last = (self.n_points - 1).unsqueeze(-1)
        idx = torch.minimum(self.progress.unsqueeze(-1) + torch.arange(self.window, device=self.device), last)
        pts = self.path.gather(1, idx.unsqueeze(-1).expand(-1, -1, 2))  # (R, W, 2)
        d = torch.hypot(pts[..., 0] - x.unsqueeze(-1), pts[..., 1] - y.unsqueeze(-1))
        dmin, j = d.min(dim=-1)
        return idx.gather(1, j.unsqueeze(-1)).squeeze(-1), dmin

    def target(
        self, x: torch.Tensor, y: torch.Tensor, active: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The carrot ``(tx, ty)`` ``(R,)`` each, units, for the robots at ``(x, y)`` ``(R,)``; advances their
        progress and replans the ``active`` ones (bool ``(R,)``, default all) that strayed or are due."""
        c = self.config
        progress, dmin = self._nearest(x, y)
        self.progress = progress
        due = dmin > c.plan_replan_distance
        if c.plan_every and self._steps % c.plan_every == 0 and self._steps:
            due = torch.ones_like(due)
        if active is not None:
            due = due & active
        self._steps += 1
        if bool(due.any()):
            self._replan(due.nonzero().flatten(), x, y)
            self.progress, _ = self._nearest(x, y)
        ahead = round(c.plan_lookahead / SPACING)
        k = torch.minimum(self.progress + ahead, self.n_points - 1)
        carrot = self.path.gather(1, k.view(-1, 1, 1).expand(-1, 1, 2)).squeeze(1)
        return carrot[:, 0], carrot[:, 1]
