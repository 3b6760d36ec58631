import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.fuzzy.controller_file import paper_controller
from neurofuzzy.fuzzy.extraction import (
    closest_term,
    extract_rules,
    jaccard_similarity,
    nearest_label,
)
from neurofuzzy.fuzzy.layer import TSFuzzyLayer

# Table 1 as printed in docs/design.md §1 (written out here, independently of data/paper_controller.json).
TABLE_1 = (
    ("APP", "MP", "AGP", "TGN", "AGN", "MN", "APN"),
    ("TPP", "APP", "MP", "GN", "MN", "APN", "TPN"),
    ("EZ", "TPP", "APP", "PN", "APN", "TPN", "EZ"),
)
WIDE = (-1000.0, 1000.0)  # a universe wide enough to stand for the whole real line


def test_jaccard_equal_widths_closed_form():
    """Equal widths s, centres d apart: min = the two tails beyond the midpoint, so with Phi the normal CDF
    and h = d / (2 s), J = 2 Phi(-h) / (2 - 2 Phi(-h))."""
    for d, s in ((5.0, 3.0), (30.0, 12.74), (1.0, 10.0)):
        tail = 0.5 * math.erfc((d / (2 * s)) / math.sqrt(2))
        assert jaccard_similarity(0.0, s, d, s, WIDE) == pytest.approx(tail / (1 - tail), abs=1e-5)


def test_jaccard_nested_closed_form():
    """Same centre, widths s1 < s2: min is the narrow one and max the wide one, so J = s1 / s2."""
    assert jaccard_similarity(3.0, 2.0, 3.0, 5.0, WIDE) == pytest.approx(0.4, abs=1e-6)


def test_jaccard_only_counts_the_universe():
    """On [0, 30] only the right half of a Gaussian centred at 0 counts: centred at 0 with widths 2 and 4 the
    ratio is still 2/4, but one centred at -30 shares almost nothing with one at 0 on [0, inf)."""
    assert jaccard_similarity(0.0, 2.0, 0.0, 4.0, (0.0, 300.0)) == pytest.approx(0.5, abs=1e-6)
    assert jaccard_similarity(0.0, 6.37, 0.0, 6.37, (0.0, 30.0)) == 1.0
    assert jaccard_similarity(-30.0, 6.37, 0.0, 6.37, (0.0, 30.0)) < 0.02


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-100, 100), st.floats(0.1, 50), st.floats(-100, 100), st.floats(0.1, 50),
)
def test_jaccard_symmetric_and_bounded(c1, w1, c2, w2):
    s = jaccard_similarity(c1, w1, c2, w2, (-90.0, 90.0))
    assert 0.0 <= s <= 1.0
    assert s == pytest.approx(jaccard_similarity(c2, w2, c1, w1, (-90.0, 90.0)), abs=1e-12)


def test_jaccard_rejects_bad_arguments():
    with pytest.raises(ValueError, match="lo < hi"):
        jaccard_similarity(0, 1, 0, 1, (1.0, 1.0))
    with pytest.raises(ValueError, match="widths"):
        jaccard_similarity(0, 0.0, 0, 1, (0.0, 1.0))


def test_closest_term_and_label():
    base = paper_controller().rulebase
    theta = base.inputs[0]
    assert closest_term(theta, -44.0, 12.74)[0] == "SL"  # nearer -30 than -60
    assert closest_term(theta, -46.0, 12.74)[0] == "ML"
    name, s = closest_term(theta, 60.0, 12.74)
    assert (name, s) == ("MR", 1.0)
    assert nearest_label(base.labels, 500.0) == "TGP"
    assert nearest_label(base.labels, 10.0) == "TPP"  # 19.29 is nearer than 0
    assert nearest_label(base.labels, 9.0) == "EZ"


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_untrained_paper_table_gives_back_table_1(dtype):
    ex = extract_rules(paper_controller(dtype=dtype))
    assert ex.table == TABLE_1
    assert [t.name for t in ex.row_input.terms] == ["S", "M", "L"]
    assert [t.name for t in ex.column_input.terms] == ["LL", "ML", "SL", "EZ", "SR", "MR", "LR"]
    for rule in ex.rules:
        assert not rule.moved and rule.label == rule.preset_label
        assert rule.singleton_shift == 0.0
        for a in rule.antecedents:
            assert a.term == a.preset_term and a.similarity == 1.0
            assert a.centre_shift == 0.0 and a.width_ratio == 1.0
    assert ex.moved_rules == () and ex.duplicate_cells() == {} and ex.empty_cells() == []


def test_moving_one_singleton_changes_exactly_that_cell():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.singletons[9, 0] = 100.0  # r10 (M, SL) started as MP = 77.14; 100 is nearest AGP = 96.43
    ex = extract_rules(layer)
    changed = [(i, j) for i in range(3) for j in range(7) if ex.table[i][j] != TABLE_1[i][j]]
    assert changed == [(1, 2)]
    assert ex.table[1][2] == "AGP"
    r10 = ex.rules[9]
    assert (r10.rule, r10.row_term, r10.column_term, r10.preset_label) == ("r10", "M", "SL", "MP")
    assert r10.singleton_shift == pytest.approx(100.0 - 540.0 / 7)
    assert r10.label_offset == pytest.approx(100.0 - 675.0 / 7)


def test_moved_antecedent_is_reported_but_the_table_keeps_the_cell():
    layer = paper_controller(dtype=torch.float64)
    with torch.no_grad():
        layer.centres[8, 0] = -31.0  # r09 (M, ML): theta_obs Gaussian moved from -60 to near SL (-30)
        layer.widths[8, 0] = 12.74 * 1.5
    ex = extract_rules(layer)
    assert ex.table == TABLE_1  # no singleton moved
    r09 = ex.rules[8]
    theta = r09.antecedent("theta_obs")
    assert (theta.preset_term, theta.term) == ("ML", "SL")
    assert theta.centre_shift == pytest.approx(29.0) and theta.width_ratio == pytest.approx(1.5)
    assert theta.similarity == pytest.approx(jaccard_similarity(-31.0, 12.74 * 1.5, -30.0, 12.74, (-90, 90)))
    assert r09.antecedent("d_obs").term == "M"
    assert [r.rule for r in ex.moved_rules] == ["r09"]
    assert ex.duplicate_cells() == {("M", "SL"): ["r09", "r10"]}
    assert ex.empty_cells() == [("M", "ML")]


def test_extraction_needs_a_rulebase():
    with pytest.raises(ValueError, match="no rulebase"):
        extract_rules(TSFuzzyLayer(2, 21, 1))
    base = paper_controller().rulebase
    with pytest.raises(ValueError, match="N=5"):
        extract_rules(TSFuzzyLayer(2, 5, 1), base)


def test_gaussian_pushed_off_the_universe_is_named_by_the_nearest_centre():
    from neurofuzzy.fuzzy.extraction import closest_term

    d_obs = paper_controller().rulebase.inputs[1]
    name, similarity = closest_term(d_obs, centre=-6.25, width=1.13)
    assert similarity < 1e-3
    assert name == "S"
    assert closest_term(d_obs, centre=41.0, width=0.2)[0] == "L"
