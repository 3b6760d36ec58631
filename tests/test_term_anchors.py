"""Anchored terms (``PartitionConstraints.anchors``, ``train.py --term-anchors``): a term keeps its name and side."""

import dataclasses

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import build_controller
from neurofuzzy.fuzzy.shared_layer import PartitionConstraints, project_partition_
from neurofuzzy.learn.run_inputs import load_inputs
from neurofuzzy.learn.training import TrainConfig, Trainer
from tests.support import small_config
from tests.test_shared_layer import demos

TABLE1_THETA = [-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0]


def anchored_layer():
    layer = build_controller("shared", True, dtype=torch.float64)
    layer.anchor_terms_()
    layer.constrain_()
    return layer


def inside_boxes(centres: torch.Tensor, anchors: list[float]) -> bool:
    """Every interior centre of ``(P, T)`` candidates between the anchors of its two neighbours (by hand)."""
    ok = True
    for i in range(1, len(anchors) - 1):
        ok &= bool(((centres[:, i] >= anchors[i - 1] - 1e-9) & (centres[:, i] <= anchors[i + 1] + 1e-9)).all())
    return ok


@pytest.mark.parametrize("anchors", [TABLE1_THETA, [0.0, 7.5, 15.0, 30.0]])
def test_the_projection_keeps_every_term_between_its_neighbours_anchors(anchors):
    lo, hi, n = anchors[0], anchors[-1], len(anchors)
    c = PartitionConstraints.for_universe(lo, hi, n, anchors=anchors)
    g = torch.Generator().manual_seed(0)
    centres = torch.rand(300, n, generator=g, dtype=torch.float64) * 3 * (hi - lo) + lo - (hi - lo)  # wild ones
    widths = torch.rand(300, n, generator=g, dtype=torch.float64) * (hi - lo)
    unanchored = centres.clone()
    project_partition_(unanchored, widths.clone(), PartitionConstraints.for_universe(lo, hi, n))
    assert not inside_boxes(unanchored, anchors), "without anchors these must leave the boxes, or this shows nothing"
    project_partition_(centres, widths, c)
    assert inside_boxes(centres, anchors)
    assert ((centres[:, 1:] - centres[:, :-1]) >= c.min_gap - 1e-9).all()  # the gaps still hold after the box
    again_c, again_w = centres.clone(), widths.clone()
    project_partition_(again_c, again_w, c)
    assert torch.equal(again_c, centres) and torch.equal(again_w, widths)


def test_a_term_inside_its_box_is_left_alone_and_one_past_it_comes_back_to_the_edge():
    layer = anchored_layer()
    with torch.no_grad():
        layer.term_centres[2] = -4.19  # SL, as the default run tunes it: left of 0, inside its box
    layer.constrain_()
    assert layer.term_centres[2].item() == pytest.approx(-4.19)
    with torch.no_grad():
        layer.term_centres[2:5] = torch.tensor([19.5, 27.0, 41.5], dtype=torch.float64)  # SL drifted right of 0
    assert any("anchors" in p for p in layer.constraint_violations())
    layer.constrain_()
    assert layer.term_centres[2].item() == 0.0  # where EZ started: SL is left (or at 0), as its name says
    assert layer.term_centres[3].item() == pytest.approx(27.0) and layer.constraint_violations() == []


def test_training_cannot_move_small_left_onto_the_right():
    free = build_controller("shared", True, dtype=torch.float64)
    anchored = anchored_layer()
    for layer in (free, anchored):
        cfg = TrainConfig(method="autograd", epochs=5, batch_size=256, lr=5.0, patience=5)
        Trainer(layer, cfg).fit(demos(), demos(500))
    assert free.term_centres[2].item() > 5.0, "these data must pull SL right, or this shows nothing"
    centres = anchored.term_centres.detach()
    assert inside_boxes(centres[:7].unsqueeze(0), TABLE1_THETA) and centres[2].item() <= 0.0
    assert anchored.constraint_violations() == []


def test_the_crossing_floor_keeps_the_anchors():
    layer = anchored_layer()
    layer.set_min_crossing(0.25)
    assert [c.anchors for c in layer.constraints] == [tuple(TABLE1_THETA), (0.0, 15.0, 30.0)]
    assert layer.constraints[0].pair_sum > 0
    layer.anchor_terms_([])
    assert [c.anchors for c in layer.constraints] == [None, None] and layer.constraints[0].pair_sum > 0


@pytest.mark.parametrize(
    "anchors, problem",
    [([-90.0, 0.0, 90.0], "must be 7 centres"), ([-90, -60, -30, -28, 30, 60, 90], "at least 7.5 apart"),
     ([-80, -60, -30, 0, 30, 60, 90], "from -90 to 90")],
)  # fmt: skip
def test_anchors_that_cannot_hold_a_partition_are_refused(anchors, problem):
    with pytest.raises(ValueError, match=problem):
        PartitionConstraints.for_universe(-90.0, 90.0, 7, anchors=anchors)
    layer = build_controller("shared", True, dtype=torch.float64)
    with pytest.raises(ValueError, match="one sequence per input"):
        layer.anchor_terms_([TABLE1_THETA])


def test_a_run_anchors_its_start_controller_unless_told_not_to(small_world, tmp_path):
    cfg = small_config(small_world, tmp_path / "run")
    assert [c.anchors for c in load_inputs(cfg).start.constraints] == [tuple(TABLE1_THETA), (0.0, 15.0, 30.0)]
    grown = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, add_terms="d_obs:S:MS"))
    assert load_inputs(grown).start.constraints[1].anchors == (0.0, 7.5, 15.0, 30.0)  # where MS was inserted
    off = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, term_anchors=False))
    assert [c.anchors for c in load_inputs(off).start.constraints] == [None, None]
