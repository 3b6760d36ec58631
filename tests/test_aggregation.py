"""Closed-loop aggregation among several obstacles (neurofuzzy.learn.aggregation)."""

import torch

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.learn.aggregation import aggregate
from neurofuzzy.world.expert import ScriptedExpert
from neurofuzzy.world.navigation import RobotConfig
from neurofuzzy.world.scenarios import CLUTTERED_TRAIN_PATH, TRAIN_PATH, Scenarios, load_scenarios


def test_mixed_suite_is_labelled_by_the_expert_of_each_scene():
    one = load_scenarios(TRAIN_PATH).select(list(range(4)))
    many = load_scenarios(CLUTTERED_TRAIN_PATH).select(list(range(4)))
    expert, cfg, ctrl = ScriptedExpert(), RobotConfig(), paper_controller(dtype=torch.float64)
    mixed, stats = aggregate(ctrl, Scenarios.concat([one, many]), expert, cfg, stride=10)
    alone, _ = aggregate(ctrl, one, expert, cfg, stride=10)
    # the one-obstacle scenarios' samples are the same as when they are aggregated alone
    n = alone.inputs.shape[0]
    assert 0 < n < mixed.inputs.shape[0] and stats["samples"] == mixed.inputs.shape[0]
    # Padded with cluttered scenes the law runs another code path, whose rounding differs between CPUs (Intel,
    # AMD) and grows along a closed-loop run (1.3e-6 here after hundreds of steps): every sample aggregated alone has
    # its twin in the mixed batch, inputs and label within 1e-4 (deg, units).
    gap = torch.cdist(alone.inputs, mixed.inputs)  # (n, n_mixed)
    nearest = gap.min(dim=1)
    assert bool((nearest.values < 1e-4).all())
    torch.testing.assert_close(mixed.targets[nearest.indices], alone.targets, atol=1e-4, rtol=0)
    assert bool((mixed.targets.abs() <= 135).all()) and bool(torch.isfinite(mixed.targets).all())
