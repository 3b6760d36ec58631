"""The scene type (neurofuzzy.world.scene) and its one obstacle form: padding, mask and clearance by hand."""

import math

import torch

from neurofuzzy.world.obstacles import Obstacles, disc_distances, pad_discs
from neurofuzzy.world.scenarios import Scenarios
from neurofuzzy.world.scene import Scene

F64 = torch.float64


def t(*v):
    return torch.tensor(v, dtype=F64)


def test_pad_discs_masks_nan_rows():
    first = torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], dtype=F64)
    extra = torch.tensor([[[7.0, 8.0, 1.0], [math.nan] * 3], [[math.nan] * 3, [math.nan] * 3]], dtype=F64)
    obs, mask = pad_discs(first, extra)
    assert obs.shape == (2, 3, 3) and mask.tolist() == [[True, True, False], [True, False, False]]
    assert not bool(torch.isnan(obs).any()) and obs[0, 1].tolist() == [7.0, 8.0, 1.0]
    world = Obstacles.from_columns(first, extra)
    assert torch.equal(world.discs, obs) and torch.equal(world.disc_mask, mask) and not world.single


def test_clearance_is_to_the_nearest_surface_by_hand():
    obs = torch.tensor([[[10.0, 0.0, 2.0], [0.0, 5.0, 1.0], [0.0, 0.5, 50.0]]], dtype=F64)
    s = Scene(t(0.0), t(0.0), t(0.0), t(9.0), t(9.0), Obstacles.from_discs(obs, torch.tensor([[True, True, False]])))
    assert disc_distances(s.obstacles, s.x, s.y).tolist() == [[8.0, 4.0, math.inf]]  # the masked giant: no count
    assert float(s.clearance()[0]) == 4.0
    one = Scene(t(0.0), t(0.0), t(0.0), t(9.0), t(9.0), Obstacles.disc(t(10.0), t(0.0), t(2.0)))
    assert one.obstacles.single and float(one.clearance()[0]) == 8.0 and one.obstacles.discs.shape == (1, 1, 3)


def test_one_disc_fast_path_is_decided_by_shape_and_respects_the_mask():
    one = Obstacles.from_discs(torch.tensor([[[3.0, 4.0, 1.0]], [[0.0, 0.0, 0.0]]], dtype=F64),
                               torch.tensor([[True], [False]]))  # fmt: skip
    assert not one.single and one.discs.shape == (2, 2, 3)  # an absent disc: the masked code, not the fast path
    assert Scene(t(0.0, 0.0), t(0.0, 0.0), t(0.0, 0.0), t(9.0, 9.0), t(9.0, 9.0), one).clearance().tolist() == [
        4.0, math.inf]  # fmt: skip
    full = Obstacles.from_discs(torch.tensor([[[3.0, 4.0, 1.0]], [[6.0, 8.0, 2.0]]], dtype=F64))
    assert full.single and Scene(t(0.0, 0.0), t(0.0, 0.0), t(0.0, 0.0), t(9.0, 9.0), t(9.0, 9.0),
                                 full).clearance().tolist() == [4.0, 8.0]  # fmt: skip
    walls = full.with_segments(torch.tensor([[[0.0, 2.0, 1.0, 2.0]]] * 2, dtype=F64),
                               torch.ones(2, 1, dtype=torch.bool), torch.full((2, 1), -1))  # fmt: skip
    assert not walls.single  # a segment makes the world general, whatever the number of discs


def test_columnar_keeps_the_values_and_makes_each_column_contiguous():
    obs = torch.arange(24, dtype=F64).reshape(2, 4, 3)
    c = Obstacles.from_discs(obs).columnar()
    assert torch.equal(c.discs, obs) and all(c.discs[..., j].is_contiguous() for j in range(3))
    x, y, r = Obstacles.disc(t(1.0, 2.0), t(3.0, 4.0), t(5.0)).first_disc()
    assert x.tolist() == [1.0, 2.0] and y.tolist() == [3.0, 4.0] and r.tolist() == [5.0, 5.0]


def test_scenarios_convert_their_columns_once():
    nan = math.nan
    s = Scenarios(
        t(0.0, 0.0),
        t(0.0, 0.0),
        t(0.0, 0.0),
        t(50.0, 50.0),
        t(0.0, 0.0),
        t(20.0, 30.0),
        t(1.0, 2.0),
        t(3.0, 4.0),
        ids=["a", "b"],
        extra_obstacles=torch.tensor([[[5.0, 6.0, 1.0]], [[nan] * 3]], dtype=F64),
    )
    w = s.obstacles()
    assert w.discs.tolist() == [[[20.0, 1.0, 3.0], [5.0, 6.0, 1.0]], [[30.0, 2.0, 4.0], [0.0, 0.0, 0.0]]]
    assert w.disc_mask.tolist() == [[True, True], [True, False]] and not w.has_segments
    assert s.n_obstacles.tolist() == [2, 1]
