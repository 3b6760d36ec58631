"""The tangent graph against the one-disc formula and a brute-force visibility graph on polygons."""

import math

import numpy as np
import pytest
import torch

from neurofuzzy.world.geometry import shortest_path_length
from neurofuzzy.world.scenarios import generate_cluttered, generate_scenarios
from neurofuzzy.world.tangent_graph import TangentGraph, shortest_path_lengths

F64 = torch.float64


def brute_force(start, goal, discs, n=256):
    """Shortest path over the vertices of polygons circumscribed about the discs (so every polygon edge
    touches its disc from outside), by Dijkstra on their visibility graph (numpy). It is a collision-free
    path, so no shorter than the optimum, and it converges to it from above as n grows."""
    pts = [np.asarray(start, float), np.asarray(goal, float)]
    for x, y, r in discs:
        a = np.arange(n) * 2 * math.pi / n
        rr = r / math.cos(math.pi / n)
        pts += list(np.stack([x + rr * np.cos(a), y + rr * np.sin(a)], -1))
    p = np.array(pts)  # (V, 2)
    c = np.array([[x, y] for x, y, _ in discs])
    r = np.array([d[2] for d in discs])
    a, b = p[:, None, None, :], p[None, :, None, :]
    ab = b - a
    t = np.clip(((c - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    dist = np.linalg.norm(c - (a + t[..., None] * ab), axis=-1)  # (V, V, K)
    free = (dist >= r - 1e-9).all(-1)
    w = np.where(free, np.linalg.norm(p[:, None] - p[None], axis=-1), np.inf)
    best = np.full(len(p), np.inf)
    best[0] = 0.0
    done = np.zeros(len(p), bool)
    for _ in range(len(p)):
        i = int(np.argmin(np.where(done, np.inf, best)))
        if not np.isfinite(best[i]) or i == 1:
            break
        done[i] = True
        best = np.minimum(best, best[i] + w[i])
    return best[1]


CASES = [
    ((0, 0), (100, 0), [(50, 2, 10)]),  # one disc, the canonical scenario
    ((0, 0), (100, 0), [(30, 1, 8), (65, -3, 9)]),  # two in a row
    ((0, 0), (60, 5), [(20, 8, 6), (20, -8, 6), (40, 0, 5)]),  # a gap between two, a third behind it
    ((0, 0), (80, 0), [(40, 0, 12), (46, 12, 8)]),  # overlapping discs: arcs into the other are not used
    ((-10, 3), (30, -4), [(10, 0, 4), (10, 9, 4), (10, -9, 4)]),  # a wall of three with gaps
]


@pytest.mark.parametrize(("start", "goal", "discs"), CASES)
def test_matches_brute_force(start, goal, discs):
    exact = float(
        shortest_path_lengths(
            torch.tensor([start], dtype=F64), torch.tensor([goal], dtype=F64), torch.tensor([discs], dtype=F64)
        )[0]
    )
    approx = brute_force(start, goal, discs)
    assert exact <= approx + 1e-9  # the polygon path is a valid path, so never shorter than the optimum
    assert approx - exact < 2e-4 * exact  # ... and 256-gons are close to the discs


def test_one_disc_equals_the_formula():
    s = generate_scenarios(300, seed=9)
    start, goal = torch.stack([s.start_x, s.start_y], -1), torch.stack([s.goal_x, s.goal_y], -1)
    centre = torch.stack([s.obstacle_x, s.obstacle_y], -1)
    discs = torch.cat([centre, s.obstacle_r[:, None]], -1)[:, None]  # (R, 1, 3)
    got = shortest_path_lengths(start, goal, discs)
    torch.testing.assert_close(got, shortest_path_length(start, goal, centre, s.obstacle_r), rtol=0, atol=1e-10)


def test_padding_is_ignored_and_batches_agree():
    c = generate_cluttered(40, seed=3)
    obs, mask = c.obstacles()[:2]
    start, goal = torch.stack([c.start_x, c.start_y], -1), torch.stack([c.goal_x, c.goal_y], -1)
    batched = shortest_path_lengths(start, goal, obs, mask)
    for i in range(0, 40, 7):
        k = int(mask[i].sum())
        alone = shortest_path_lengths(start[i : i + 1], goal[i : i + 1], obs[i : i + 1, :k])
        torch.testing.assert_close(batched[i : i + 1], alone, rtol=1e-12, atol=1e-12)
    straight = torch.linalg.vector_norm(goal - start, dim=-1)
    assert bool((batched > straight).all())  # the generator puts a disc across every straight line


def test_plan_from_a_point_inside_a_disc_has_no_path():
    g = TangentGraph(torch.tensor([[100.0, 0.0]], dtype=F64), torch.tensor([[[50.0, 0.0, 10.0]]], dtype=F64))
    plan = g.plan(torch.tensor([[52.0, 1.0]], dtype=F64))
    assert math.isinf(float(plan.length[0]))


def test_first_leg_goes_round_the_short_side():
    g = TangentGraph(torch.tensor([[100.0, 0.0]], dtype=F64), torch.tensor([[[50.0, 2.0, 10.0]]], dtype=F64))
    plan = g.plan(torch.tensor([[0.0, 0.0]], dtype=F64))
    # the disc is a little left of the line, so the short way passes below it: counter-clockwise around it
    assert int(plan.disc[0]) == 0 and float(plan.lane[0]) == 1.0 and float(plan.direction[0]) < 0
