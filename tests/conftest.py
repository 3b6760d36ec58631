import shutil
from pathlib import Path

import matplotlib
import pytest
import torch
from hypothesis import settings

matplotlib.use("Agg")
# One torch thread: the suite's tensors are small, where a second thread only adds synchronisation (measured 5-10x
# slower per test on a loaded 2-core machine); a test about threads sets its own.
torch.set_num_threads(1)
# No per-example deadline: on a loaded or slow machine a deadline fails tests that are only slow. The number of
# examples stays each test's own (100 where it sets none).
settings.register_profile("neurofuzzy", deadline=None)
settings.load_profile("neurofuzzy")

DEMOS = Path(__file__).resolve().parents[1] / "data" / "demos"


@pytest.fixture(scope="module")
def six_drives_root(tmp_path_factory):
    """A fresh temporary folder (one per test module) with ``demos/``: the first six shipped drives by name."""
    root = tmp_path_factory.mktemp("world")
    demos = root / "demos"
    demos.mkdir()
    for path in sorted(DEMOS.glob("*.csv"))[:6]:
        shutil.copy(path, demos / path.name)
    return root


@pytest.fixture(scope="module")
def small_world(six_drives_root):
    """Six shipped drives and 12-scenario aggregation (``agg.csv``) and validation (``val.csv``) suites: a run of
    seconds (tests.support.small_config, quick_args)."""
    from neurofuzzy.world.scenarios import TRAIN_PATH, VALIDATION_PATH, load_scenarios, save_scenarios

    root = six_drives_root
    save_scenarios(load_scenarios(TRAIN_PATH).select(range(12)), root / "agg.csv")
    save_scenarios(load_scenarios(VALIDATION_PATH).select(range(12)), root / "val.csv")
    return root
