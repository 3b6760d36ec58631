"""The run's configuration: one default per setting, the command line and the README made from it, JSON form."""

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from neurofuzzy.learn.config import AggregationConfig, RunConfig
from neurofuzzy.learn.training import TrainConfig
from neurofuzzy.settings import (
    ConfigError,
    check_fields,
    from_dict,
    from_flat,
    markdown_tables,
    replace_settings,
    setting,
    settings,
    to_dict,
)
from neurofuzzy.train import build_parser, main
from neurofuzzy.world.navigation import RobotConfig
from tests.support import run_cli

ROOT = Path(__file__).resolve().parents[1]


def test_one_default_per_setting():
    # The trainer's own defaults are the run's: TrainConfig and RobotConfig are sections, not copies.
    cfg = RunConfig()
    assert cfg.train == TrainConfig() and cfg.robot == RobotConfig()
    assert (cfg.train.epochs, cfg.train.batch_size, cfg.train.lr, cfg.train.patience) == (15, 1024, 0.1, 4)
    assert cfg.train.rates == type(cfg.train.rates)(0.05, 0.02, 0.5)


def test_every_setting_has_a_help_text_and_a_unique_flag():
    all_settings = list(settings(RunConfig))
    assert len(all_settings) >= 35
    assert all(s.meta["help"] for s in all_settings)
    flags = [s.flag for s in all_settings]
    assert len(flags) == len(set(flags))
    build_parser()  # raises on a flag used twice


def test_help_shows_every_default():
    text = build_parser(prog="train.py")[0].format_help()
    for s in settings(RunConfig):
        entry = re.search(rf"^  {re.escape(s.flag)}[ ,].*?(?=^  -|^\S|\Z)", text, re.M | re.S)
        assert entry is not None and "(default:" in " ".join(entry.group(0).split()), s.flag
    assert "(default: 15)" in text and "(default: 0.1)" in text and "(default: shipped:demos)" in text


def test_config_json_round_trips():
    cfg = replace_settings(RunConfig(), {"train.lr": 0.25, "train.method": "hybrid", "robot.speed": 1.5,
                                         "aggregation.rounds": 3, "out": "runs/x", "tensorboard": False})  # fmt: skip
    text = json.dumps(to_dict(cfg), allow_nan=False)  # plain JSON: no Infinity or NaN
    assert from_dict(RunConfig, json.loads(text)) == cfg
    assert json.loads(text)["train"]["lr"] == 0.25 and json.loads(text)["robot"]["speed"] == 1.5


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_non_finite_numbers_are_refused(bad):
    with pytest.raises(ConfigError, match="finite") as e:
        TrainConfig(lr=bad)
    assert e.value.name == "lr"
    with pytest.raises(ConfigError, match="finite"):
        from_dict(RunConfig, {"robot": {"dt": bad}})


def test_bad_json_names_the_key():
    with pytest.raises(ConfigError, match=r"config\.train\.lrr: unknown setting"):
        from_dict(RunConfig, {"train": {"lrr": 1.0}})
    with pytest.raises(ConfigError, match=r"config\.train\.epochs: must be a whole number"):
        from_dict(RunConfig, {"train": {"epochs": 1.5}})
    with pytest.raises(ConfigError, match="must be one of"):
        from_dict(RunConfig, {"train": {"method": "newton"}})


def test_flat_configuration_of_older_checkpoints_loads():
    flat = {"data": "d", "out": "o", "method": "manual", "epochs": 7, "lr": 0.2, "aggregate": 2,
            "aggregation_stride": 4, "validation_scenarios": "v.csv", "near_weight": 1.0, "seed": 3}  # fmt: skip
    cfg = from_flat(RunConfig, flat)
    assert cfg.data.demos == "d" and cfg.train.method == "manual" and cfg.train.epochs == 7
    assert cfg.aggregation == AggregationConfig(rounds=2, stride=4) and cfg.validation.scenarios == "v.csv"
    assert cfg.seed == 3 and cfg.train.batch_size == 1024


def test_older_flat_checkpoints_resume_as_the_runs_they_were():
    flat = {"data": "d", "out": "o", "method": "autograd", "epochs": 15, "lr": 0.1, "aggregate": 10}
    saved = from_flat(RunConfig, flat, saved=True)
    assert saved.controller.terms == "per-rule" and saved.tune.method == "none"
    assert from_flat(RunConfig, flat).controller.terms == "shared"  # a command line takes today's defaults


def test_a_new_setting_reads_old_configurations_with_its_legacy_value():
    @dataclass(frozen=True)
    class Section:
        old: int = setting(1, "an old setting")
        terms: str = setting("shared", "a new setting whose default changes what runs do", legacy="per-rule")

        def __post_init__(self) -> None:
            check_fields(self)

    assert from_dict(Section, {"old": 2}) == Section(old=2, terms="per-rule")
    assert from_dict(Section, {}).terms == "per-rule" and Section().terms == "shared"


def test_readme_option_table_is_the_configs():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- options:[^\n]*-->\n(.*?)<!-- end of options -->", readme, re.S)
    assert block is not None, "README: the option table's markers are missing"
    assert block.group(1) == markdown_tables(RunConfig), "regenerate with: python -m neurofuzzy.learn.config"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--lr", "inf"], "--lr: must be a finite number, got inf"),
        (["--robot-dt", "nan"], "--robot-dt: must be a finite number, got nan"),
        (["--lr", "0.3", "--method", "manual"], "--lr is used only with --method autograd"),
        (["--gamma-c", "1", "--method", "hybrid"], "--gamma-c is used only with --method manual"),
        (["--aggregation-stride", "2", "--aggregate", "0"], "--aggregation-stride is used only with --aggregate > 0"),
        (["--batch-size", "0"], "--batch-size: must be >= 1, got 0"),
        (["--optimizer", "Nope"], "--optimizer: unknown torch.optim optimiser 'Nope'"),
        (["--device", "nonsense"], "--device: not a torch device"),
    ],
)
def test_bad_options_exit_2_naming_the_option_and_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    code, _, err = run_cli(main, ["--out", out, *args], capsys)
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_rooms_adds_the_rooms_suites_to_aggregation_tuning_and_validation():
    from neurofuzzy.learn.config import RunConfig

    plain, rooms = RunConfig(), RunConfig(rooms=True)
    for name in ("aggregation", "validation", "tune"):
        assert plain.suites(name) == getattr(plain, name).scenarios
        assert "rooms" not in plain.suites(name)
    assert rooms.suites("aggregation").endswith(",shipped:scenarios/rooms-train.csv")
    assert rooms.suites("tune").endswith(",shipped:scenarios/rooms-train.csv")
    assert rooms.suites("validation").endswith(",shipped:scenarios/rooms-validation.csv")
    assert "rooms-test" not in ",".join(rooms.suites(n) for n in ("aggregation", "validation", "tune"))
