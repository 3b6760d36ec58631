"""TensorBoard logging of a training run: scalars, parameter histograms, controller figures, rules, hparams.

:class:`TensorBoardCallback` is a run callback (:class:`neurofuzzy.learn.callbacks.TrainingCallback`) that
writes one event file in ``log_dir`` (``tensorboard --logdir runs`` to look at it); every tag carries a
description (TensorBoard shows it beside the chart), from :data:`DESCRIPTIONS`:

===================  ==========================================================  ==========================
moment               what is logged                                              tags (step)
===================  ==========================================================  ==========================
``on_train_start``   the configuration as text; the figures of the start          ``config``,
                     controller                                                   ``figures/*`` (0)
``on_epoch_end``     every scalar given (``loss/train``, ``rmse_deg/val``,        the key itself,
                     ``lr/*``, ``grad_norm/*``); histograms of the parameters;    ``params/*``,
                     the figures every ``figure_every`` epochs                    ``figures/*`` (epoch)
``on_round_end``     the round's closed-loop metrics, the epoch it ended at, a    ``round/*`` (round)
                     text marker and (``round_trajectories``) the trajectories
                     of the round's controller
``on_train_end``     the **kept** controller (the one exported): its figures,     ``kept/*``, ``final/*``,
                     trajectories and rule table; the before/after metrics;       hparams (last epoch)
                     the hparams summary; then the file is closed
===================  ==========================================================  ==========================

The figures (:mod:`neurofuzzy.views.controller_plots`) are rendered to PNG by matplotlib itself (tight bounding
box, so no label is cut) at :data:`FIGURE_DPI`. Only public torch APIs are used: the summaries of
``torch.utils.tensorboard.summary`` written by ``torch.utils.tensorboard.writer.FileWriter``.
"""

from __future__ import annotations

import io
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.image import imread
from tensorboard.compat.proto.event_pb2 import Event, SessionLog
from torch.utils.tensorboard import summary
from torch.utils.tensorboard.writer import FileWriter

from neurofuzzy.fuzzy.extraction import extract_rules
from neurofuzzy.fuzzy.interpretability import interpretability_report, report_markdown
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.learn.callbacks import TrainingCallback
from neurofuzzy.views.controller_plots import controller_figures
from neurofuzzy.views.workspace_plots import plot_workspace
from neurofuzzy.world.evaluation import run_controller
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.simulator import Outcome

log = logging.getLogger(__name__)

#: Resolution of the figures sent to TensorBoard, dots per inch; with the sizes in :meth:`figures` a figure is
#: 600-800 pixels wide, legible at TensorBoard's default zoom.
FIGURE_DPI = 100

#: What each closed-loop metric is (suffix of ``round/closed_loop/*`` and ``final/{before,after}/*``).
METRICS = {
    "n": "number of scenarios",
    "success_rate": "share of scenarios that reached the goal (1 = all)",
    "collision_rate": "share of scenarios that collided",
    "timeout_rate": "share of scenarios that timed out",
    "mean_path_ratio": "path length / shortest collision-free path, mean over successes (1 = optimal)",
    "spl": "SPL: mean of success x L_opt / max(L_opt, L) (1 = every run optimal)",
    "min_clearance": "smallest clearance to the obstacle surface over the suite, units (< 0: a collision)",
    "mean_clearance": "mean over scenarios of each run's smallest clearance, units",
    "steering_effort": "mean over scenarios of each run's mean abs(phi), deg",
    "imitation_rmse_deg": "RMSE of theta_rep against the expert on the validation drives, deg",
    "samples": "training samples of the fit (demonstrations + aggregated expert labels)",
    "best_epoch": "global epoch whose parameters the round kept",
}

_FIGURES = {
    "memberships": "each input's tuned terms (solid; per rule: every rule's Gaussians) over the preset terms "
    "(dashed), paper Figs. 10-11",
    "singletons": "each rule's singleton theta_rep (deg) against the 15 output labels, paper Fig. 12",
    "control_surface": "theta_rep (deg) over theta_obs (deg) x d_obs (units)",
    "trajectories": "closed-loop drives of the first validation scenarios (outcome in the legend)",
}

#: Tag -> description; a tag not listed takes the description of its prefix (see :func:`describe`).
DESCRIPTIONS = {
    "config": "the run's configuration (config.json)",
    "loss/train": "V = mean over the training samples of w * 1/2 (y - y_d)^2, deg^2 (sample weights w, mean 1)",
    "loss/val": "V on the validation drives' samples, deg^2; the epoch with the lowest is kept",
    "rmse_deg/train": "RMSE of theta_rep against the expert's on the training samples, deg (unweighted)",
    "rmse_deg/val": "RMSE of theta_rep against the expert's on the validation drives, deg (unweighted)",
    "round/epoch": "global epoch at which the round's fit ended",
    "round/marker": "one line per aggregation round: when it ended and its validation-suite figures",
    "round/trajectories": "the round's controller driving the first validation scenarios",
    "kept/rules": "the kept (exported) controller's rule table, laid out like the paper's Table 1",
    "kept/interpretability": "the kept controller's interpretability report: per input order, coverage, "
    "neighbour similarity, crossings",
    "kept/round": "the aggregation round whose controller was kept and exported",
    "kept/epoch": "the global epoch whose parameters were kept and exported",
    **{f"figures/{k}": f"{v}, at this epoch" for k, v in _FIGURES.items()},
    **{f"kept/{k}": f"{v}: the kept (exported) controller" for k, v in _FIGURES.items()},
    **{f"params/{k}": f"the {k} of every rule ({u}), each epoch"
       for k, u in (("centres", "deg for theta_obs, units for d_obs"), ("widths", "deg / units"),
                    ("singletons", "theta_rep, deg"))},
}  # fmt: skip

_PREFIXES = {
    "lr/": "learning rate of the {} group this epoch (the optimiser's, after Jang's rule where on)",
    "grad_norm/": "RMS over the epoch's mini-batches of the norm of dV/d({})",
    "round/closed_loop/": "the round's controller on the validation suite: {}",
    "final/before/": "the untrained table (before training): {}",
    "final/after/": "the kept controller (after training): {}",
    "round/": "logged after each aggregation round: {}",
    "final/": "at the end of the run: {}",
}


def describe(tag: str) -> str:
    """The description of a tag: its own in :data:`DESCRIPTIONS`, else built from its prefix."""
    if tag in DESCRIPTIONS:
        return DESCRIPTIONS[tag]
    for prefix, text in _PREFIXES.items():
        if tag.startswith(prefix):
            rest = tag[len(prefix) :]
            return text.format(METRICS.get(rest, rest))
    return ""


def flatten_config(config: Mapping[str, Any], prefix: str = "") -> dict[str, bool | int | float | str]:
    """Nested configuration -> flat ``{"a.b": value}`` with values TensorBoard hparams accept.

    bool, int, float and str are kept; None, paths, lists and anything else become their ``str``.
    """
    flat: dict[str, bool | int | float | str] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_config(value, f"{name}."))
        elif isinstance(value, bool | int | float | str):
            flat[name] = value
        else:
            flat[name] = str(value)
    return flat


def _similarity(s: float) -> str:
    return "< 0.01" if s < 0.005 else f"{s:.2f}"


def rule_table_markdown(layer: FuzzyLayer) -> str:
    """The tuned rules as a Markdown table laid out like the paper's Table 1, then the rules that moved.

    Each cell is the output label of the rule in that cell, named by :func:`neurofuzzy.fuzzy.extraction.extract_rules`
    (the label nearest the tuned singleton), with the singleton in the output's unit; a rule whose label changed
    shows ``old→new``. Below the table, the rules whose Gaussians now resemble another preset term.
    """
    extraction = extract_rules(layer)  # raises for a layer without a rulebase
    base = extraction.rulebase
    rows, cols = base.inputs[base.row_input], base.inputs[base.column_input]
    c = layer.singletons.detach().to("cpu", torch.float64)[:, 0].tolist()
    labels = [r.label for r in extraction.rules]
    moved: list[str] = []
    for r in extraction.moved_rules:
        now = ", ".join(
            f"{a.input} {a.preset_term}→{a.term} (similarity {_similarity(a.similarity)})"
            for a in r.antecedents
            if a.term != a.preset_term
        )
        moved.append(f"- {r.rule} ({r.row_term}, {r.column_term}): {now}")
    lines = [
        f"| {rows.name} \\ {cols.name} | " + " | ".join(t.name for t in cols.terms) + " |",
        "|---" * (len(cols.terms) + 1) + "|",
    ]
    for i, term in enumerate(rows.terms):
        cells = []
        for j in range(len(cols.terms)):
            n = i * len(cols.terms) + j
            old, new = base.rule_label(n), labels[n]
            label = new if new == old else f"{old}→{new}"
            cells.append(f"{label} ({c[n]:+.1f})")
        lines.append(f"| {term.name} | " + " | ".join(cells) + " |")
    lines += ["", f"Cells: tuned label ({base.output_name} in {base.output_unit}); old→new where it changed."]
    if moved:
        lines += ["", "Rules whose Gaussians now resemble another preset term:", *moved]
    return "\n".join(lines)


class TensorBoardCallback(TrainingCallback):
    """Writes a training run to TensorBoard (see the module docstring for every tag).

    Args:
        log_dir: folder of the event file (created).
        scenarios: validation scenarios (a :class:`neurofuzzy.world.scenarios.Scenarios`) whose first
            ``n_trajectories`` are driven closed-loop for the trajectories figure; None: no such figure.
        robot_config: the robot for those drives (default ``RobotConfig()``).
        figure_every: figures every this many epochs (and at the start); 0 turns epoch figures off.
        n_trajectories: how many validation scenarios to draw.
        epoch_trajectories: also draw the trajectories with the figures every ``figure_every`` epochs (they are
            drawn at the start and for the kept controller in any case, and at every round's end with
            ``round_trajectories``).
        round_trajectories: draw the trajectories of every round's controller (``round/trajectories``).
            ``train.py`` makes the callback with ``figure_every=0, round_trajectories=False``: the figures of the
            start and of the kept controller only, scalars for the rest (the figures were a quarter of the
            default run's time).
        purge_step: for a resumed run, its first step (:attr:`neurofuzzy.learn.pipeline.TrainingRun.resumed_step`):
            the new event file in the same ``log_dir`` starts with a session restart at this step, so TensorBoard
            drops what the earlier files logged from this step on (the epochs replayed after the checkpoint) and
            each step appears once, as ``SummaryWriter(purge_step=...)`` does.
    """

    def __init__(
        self,
        log_dir: str | os.PathLike,
        scenarios: Any | None = None,
        robot_config: RobotConfig | None = None,
        figure_every: int = 5,
        n_trajectories: int = 4,
        epoch_trajectories: bool = True,
        purge_step: int | None = None,
        round_trajectories: bool = True,
    ) -> None:
        if figure_every < 0:
            raise ValueError(f"figure_every must be >= 0, got {figure_every}")
        self.log_dir = Path(log_dir)
        self.scenarios = scenarios
        self.robot_config = robot_config if robot_config is not None else RobotConfig()
        self.figure_every = figure_every
        self.n_trajectories = n_trajectories
        self.epoch_trajectories = epoch_trajectories
        self.round_trajectories = round_trajectories
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.writer = FileWriter(str(self.log_dir))
        self.described: set[str] = set()
        self.last_epoch = 0
        self.closed = False
        if purge_step is not None:
            self.writer.add_event(Event(step=purge_step, file_version="brain.Event:2"))
            self.writer.add_event(Event(step=purge_step, session_log=SessionLog(status=SessionLog.START)))

    # --- the protocol ------------------------------------------------------------------------------------

    def on_train_start(self, layer: FuzzyLayer, config: dict) -> None:
        self.add("config", summary.text("config", "```\n" + json.dumps(config, indent=2, default=str) + "\n```"), 0)
        self.log_figures(layer, 0)
        self.writer.flush()

    def on_epoch_end(self, epoch: int, layer: FuzzyLayer, scalars: dict[str, float]) -> None:
        self.last_epoch = epoch
        self._scalars("", scalars, epoch)
        for name in ("centres", "widths", "singletons"):
            values = getattr(layer, name).detach().to("cpu", torch.float64).numpy()
            self.add(f"params/{name}", summary.histogram(f"params/{name}", values, "auto"), epoch)
        if self.figure_every and epoch % self.figure_every == 0:
            self.log_figures(layer, epoch, trajectories=self.epoch_trajectories)

    def on_round_end(self, round_index: int, layer: FuzzyLayer, scalars: dict[str, float]) -> None:
        self._scalars("round/", scalars, round_index)
        self.add_scalar("round/epoch", self.last_epoch, round_index)
        line = ", ".join(f"{k} = {float(v):.4g}" for k, v in scalars.items() if _is_number(v))
        marker = f"**aggregation round {round_index}** ended at epoch {self.last_epoch}: {line}"
        self.add("round/marker", summary.text("round/marker", marker), round_index)
        figures = self.trajectory_figure(layer) if self.round_trajectories else None
        if figures is not None:
            self.add_image("round/trajectories", tile_figures(figures), round_index)
        self.writer.flush()

    def on_train_end(self, layer: FuzzyLayer, config: dict, final_metrics: dict[str, float]) -> None:
        step = self.last_epoch
        self.add("kept/rules", summary.text("kept/rules", self.rule_table(layer)), step)
        report = report_markdown(interpretability_report(layer))
        self.add("kept/interpretability", summary.text("kept/interpretability", report), step)
        self.log_figures(layer, step, prefix="kept/")
        metrics = {f"final/{k}" if not k.startswith("kept/") else k: float(v)
                   for k, v in final_metrics.items() if _is_number(v)}  # fmt: skip
        for tag, value in metrics.items():
            self.add_scalar(tag, value, step)
        # The hparams summaries go into this run's own event file; their metrics are the final/ scalars.
        hp_metrics = {k: v for k, v in metrics.items() if k.startswith("final/")}
        for s in summary.hparams(flatten_config(config), hp_metrics):
            self.writer.add_summary(s, step)
        self.close()

    # --- pieces --------------------------------------------------------------------------------------------

    def add(self, tag: str, s: Any, step: int) -> None:
        """Write summary ``s`` of ``tag``; the first one of a tag carries its description."""
        if tag not in self.described:
            text = describe(tag)
            if text:
                for value in s.value:
                    value.metadata.summary_description = text
            self.described.add(tag)
        self.writer.add_summary(s, step)

    def add_scalar(self, tag: str, value: float, step: int) -> None:
        self.add(tag, summary.scalar(tag, float(value)), step)

    def flush(self) -> None:
        self.writer.flush()

    def add_image(self, tag: str, image: np.ndarray, step: int) -> None:
        """``image``: ``(3, H, W)`` uint8 RGB."""
        self.add(tag, summary.image(tag, image, dataformats="CHW"), step)

    def close(self) -> None:
        """Flush and close the event file; closing again does nothing (train.py closes after a stopped run)."""
        if self.closed:
            return
        self.writer.flush()
        self.writer.close()
        self.closed = True

    def rule_table(self, layer: FuzzyLayer) -> str:
        """The tuned rule table (Markdown, see :func:`rule_table_markdown`)."""
        return rule_table_markdown(layer)

    def figures(self, layer: FuzzyLayer) -> dict[str, Figure]:
        """The controller figures, sized for TensorBoard (name -> figure)."""
        with torch.no_grad():
            return {tag.removeprefix("figures/"): fig for tag, fig in controller_figures(layer).items()}

    def log_figures(self, layer: FuzzyLayer, step: int, prefix: str = "figures/", trajectories: bool = True) -> None:
        """The controller figures (and the trajectories, when scenarios are given and ``trajectories``) at ``step``."""
        for name, fig in self.figures(layer).items():
            self.add_image(prefix + name, render_figure(fig), step)
        if not trajectories:
            return
        drives = self.trajectory_figure(layer)
        if drives is not None:
            self.add_image(prefix + "trajectories", tile_figures(drives), step)

    def trajectory_figure(self, layer: FuzzyLayer) -> list[Figure] | None:
        """Closed-loop drives of the first ``n_trajectories`` scenarios, a figure each (tiled into one image
        for TensorBoard); None when no scenarios were given."""
        if self.scenarios is None or self.n_trajectories == 0:
            return None
        suite = self.scenarios.select(slice(0, self.n_trajectories))
        with torch.no_grad():  # simulate() runs single-threaded on CPU
            result = run_controller(layer, suite, self.robot_config, record=True)  # in the layer's dtype, device
        figures = []
        for i in range(len(suite)):
            outcome = Outcome(int(result.outcome[i])).name.lower()
            fig = plot_workspace(suite, {f"controller: {outcome}": result.trajectory}, index=i)
            fig.set_size_inches(4.8, 3.8)
            figures.append(fig)
        return figures

    def _scalars(self, prefix: str, scalars: Mapping[str, Any], step: int) -> None:
        for key, value in scalars.items():
            if _is_number(value):
                self.add_scalar(prefix + key, float(value), step)
            else:
                log.warning("TensorBoard: skipping scalar %r = %r (not a number)", key, value)

    def __enter__(self) -> TensorBoardCallback:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_figure(fig: Figure, dpi: float = FIGURE_DPI, tight: bool = True) -> np.ndarray:
    """Render a figure with matplotlib (on its own background colour; ``tight``: the bounding box of everything
    drawn plus 0.08 inch, so no label or marker is cut off).

    The figure is drawn once on an Agg canvas and the tight box cut out of it (where the margin reaches beyond the
    figure's edge it is the figure's background colour, as savefig gives it); only when something drawn reaches
    beyond the edge (which a cut cannot take in) is it saved as ``savefig(bbox_inches="tight")`` does, which draws
    it twice. Both give the same picture (the cut may sit up to a pixel off the saved one).

    Returns:
        ``(3, H, W)`` uint8 RGB image (CHW).
    """
    rgb = _render_once(fig, dpi, tight)
    if rgb is None:
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, facecolor="auto", bbox_inches="tight" if tight else None,
                    pad_inches=_PAD_INCHES)  # fmt: skip
        buffer.seek(0)
        rgba = imread(buffer, format="png")  # (H, W, 4) float in [0, 1]
        rgb = (rgba[..., :3] * 255).round().astype(np.uint8)
    return np.ascontiguousarray(rgb.transpose(2, 0, 1))


#: Margin around the tight bounding box, inches (as ``savefig(pad_inches=...)``).
_PAD_INCHES = 0.08


def _render_once(fig: Figure, dpi: float, tight: bool) -> np.ndarray | None:
    """``(H, W, 3)`` uint8 of one Agg draw of ``fig`` at ``dpi``, cut to its padded tight box; None when what is
    drawn reaches beyond the figure or the figure is not opaque (then :func:`render_figure` saves it instead)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgba

    background = to_rgba(fig.get_facecolor())
    if background[3] < 1:  # a transparent background: leave it to savefig
        return None
    old_canvas, old_dpi = fig.canvas, fig.dpi
    try:
        fig.set_dpi(dpi)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())  # (H, W, 4), row 0 at the top
        if not tight:
            return rgba[..., :3].copy()
        drawn = fig.get_tightbbox(canvas.get_renderer())  # inches, origin bottom left
        height, width = rgba.shape[:2]
        x0, y0, x1, y1 = (v * dpi for v in drawn.extents)
        if x0 < -0.5 or y0 < -0.5 or x1 > width + 0.5 or y1 > height + 0.5:
            return None
        box = drawn.padded(_PAD_INCHES)
        w, h = int(box.width * dpi), int(box.height * dpi)  # the size savefig gives the tight box
        # savefig puts the box's bottom-left corner at the image's; the cut may lie partly outside the canvas
        left, top = int(round(box.x0 * dpi)), int(round(height - box.y0 * dpi - h))
        fill = np.round(np.asarray(background[:3]) * 255).astype(np.uint8)
        out = np.empty((h, w, 3), dtype=np.uint8)
        out[:] = fill
        r0, r1, c0, c1 = max(top, 0), min(top + h, height), max(left, 0), min(left + w, width)
        out[r0 - top : r1 - top, c0 - left : c1 - left] = rgba[r0:r1, c0:c1, :3]
        return out
    finally:
        fig.set_dpi(old_dpi)
        fig.set_canvas(old_canvas)


def tile_figures(figures: list[Figure], ncols: int = 2, dpi: float = FIGURE_DPI, tight: bool = True) -> np.ndarray:
    """Render figures (:func:`render_figure`) and tile them row by row, ``ncols`` per row, each in the top-left
    corner of a cell as large as the largest, on white.

    Returns:
        ``(3, rows * H, ncols * W)`` uint8 RGB image (CHW).
    """
    images = [render_figure(f, dpi, tight) for f in figures]
    h = max(im.shape[1] for im in images)
    w = max(im.shape[2] for im in images)
    ncols = max(1, min(ncols, len(images)))
    nrows = -(-len(images) // ncols)
    canvas = np.full((3, nrows * h, ncols * w), 255, dtype=np.uint8)
    for k, im in enumerate(images):
        r, q = divmod(k, ncols)
        canvas[:, r * h : r * h + im.shape[1], q * w : q * w + im.shape[2]] = im
    return canvas


def _is_number(value: Any) -> bool:
    """A scalar TensorBoard can plot: int, float, numpy or one-element tensor (not bool or str)."""
    if isinstance(value, bool | str | bytes):
        return False
    if isinstance(value, torch.Tensor):
        return value.numel() == 1
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True
