"""More named terms (neurofuzzy/fuzzy/refine.py, train.py --add-terms): the table grows as a table."""

import dataclasses
import json

import pytest
import torch

from neurofuzzy.fuzzy.controller_file import load_controller, paper_controller, shared_layer
from neurofuzzy.fuzzy.refine import insert_term, parse_added_terms
from neurofuzzy.fuzzy.shared_layer import crossing_memberships
from neurofuzzy.learn.config import ControllerConfig
from neurofuzzy.learn.pipeline import TrainingRun
from neurofuzzy.settings import ConfigError
from tests.support import small_config


@pytest.fixture(scope="module")
def table1():
    return paper_controller(dtype=torch.float64).rulebase


def test_a_fourth_d_obs_term_sits_midway_and_its_row_starts_from_its_neighbours(table1):
    base = insert_term(table1, "d_obs", "S", "MS")
    d_obs = base.inputs[1]
    assert [t.name for t in d_obs.terms] == ["S", "MS", "M", "L"]
    assert d_obs.term("MS").centre == pytest.approx(7.5)
    assert [r for r in base.table] == [table1.table[0], base.table[1], table1.table[1], table1.table[2]]
    # by hand, from Table 1's S and M rows (labels 19.29 deg apart): LL: APP 57.9 and TPP 19.3 -> 38.6 = PP;
    # ML: MP 77.1 and APP 57.9 -> 67.5, a tie, to S's MP; LR: APN -57.9 and TPN -19.3 -> PN
    assert base.table[1] == ("PP", "MP", "AGP", "TGN", "AGN", "MN", "PN")
    assert base.n_rules == 28
    assert [v.terms for v in base.inputs][0] == table1.inputs[0].terms  # the other input is untouched


def test_the_refined_layer_is_a_strong_partition_whose_new_term_leads_at_its_centre(table1):
    layer = shared_layer(insert_term(table1, "d_obs", "S", "MS"), dtype=torch.float64)
    assert layer.constraint_violations() == []
    s = layer.term_slice(1)
    centres, widths = layer.term_centres.detach()[s], layer.term_widths.detach()[s]
    x = torch.tensor(7.5, dtype=torch.float64)
    mu = torch.exp(-((x - centres) ** 2) / (2 * widths**2))
    assert int(mu.argmax()) == 1 and mu[1] == pytest.approx(1.0)
    assert float(crossing_memberships(centres, widths).min()) > 0.25  # no hole opened by the insertion


def test_a_new_theta_obs_column_is_inserted_in_every_row(table1):
    base = insert_term(table1, "theta_obs", "EZ", "ER")
    assert [t.name for t in base.inputs[0].terms][3:6] == ["EZ", "ER", "SR"]
    assert all(len(row) == 8 for row in base.table)
    # row M: EZ is GN (-115.7), SR is MN (-77.1): mean -96.4 = AGN
    assert base.table[1][4] == "AGN"


@pytest.mark.parametrize(
    "entry, problem",
    [
        ("v:S:MS", "no input 'v'"),
        ("d_obs:X:MS", "no term 'X'"),
        ("d_obs:L:XL", "last"),
        ("d_obs:S:M", "already has a term 'M'"),
    ],
)
def test_a_bad_insertion_names_what_is_wrong(table1, entry, problem):
    with pytest.raises(ValueError, match=problem):
        insert_term(table1, *parse_added_terms(entry)[0])


def test_the_option_refuses_text_that_is_not_input_after_name():
    assert parse_added_terms(" d_obs:S:MS , theta_obs:EZ:ER ") == [("d_obs", "S", "MS"), ("theta_obs", "EZ", "ER")]
    assert parse_added_terms("") == []
    with pytest.raises(ConfigError, match="INPUT:AFTER:NAME"):
        ControllerConfig(add_terms="d_obs:S")


def test_a_run_with_an_added_term_writes_a_28_rule_table_that_reads_back(small_world, tmp_path):
    cfg = small_config(small_world, tmp_path / "run")
    cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, add_terms="d_obs:S:MS"))
    TrainingRun.from_config(cfg).run()
    out = tmp_path / "run"
    layer = load_controller(out / "controller.json", dtype=torch.float64)
    assert layer.n_rules == 28 and layer.term_counts == (7, 4)
    assert [t.name for t in layer.rulebase.inputs[1].terms] == ["S", "MS", "M", "L"]
    assert "NumRules=28" in (out / "controller.fis").read_text()
    assert "| MS |" in (out / "rules.md").read_text()
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["interpretability"]["inputs"]) == {"theta_obs", "d_obs"}


def test_train_py_names_the_option_and_writes_nothing_for_a_term_table1_lacks(small_world, tmp_path, capsys):
    from neurofuzzy.train import main
    from tests.support import quick_args

    code = main(quick_args(small_world, tmp_path / "run", "--add-terms", "d_obs:Q:MS"))
    err = capsys.readouterr().err
    assert code == 2 and "--add-terms d_obs:Q:MS: input 'd_obs' has no term 'Q'" in err
    assert not (tmp_path / "run").exists()
