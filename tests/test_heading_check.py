"""Headings in degrees that stay small (|theta| < 2 pi, so the unit check cannot see them) are refused by the
direction of travel; drives in radians, and files that fit neither reading, are left alone."""

import math

import numpy as np
import pytest

from neurofuzzy.world import drives as drives_cli
from neurofuzzy.world.drives import DriveFileError, read_drive
from neurofuzzy.world.heading_check import TOLERANCE, heading_mismatch
from tests.support import assert_one_line, demo_frame, run_cli


def gentle_drive(n=300, amplitude=0.05):
    """A drive whose heading swings by +-amplitude rad (+-2.9 deg), positions integrated from it (rad)."""
    theta = amplitude * np.sin(np.arange(n) / 30.0)
    x = np.concatenate([[0.0], np.cumsum(0.1 * np.cos(theta[:-1]))])
    y = np.concatenate([[0.0], np.cumsum(0.1 * np.sin(theta[:-1]))])
    frame = demo_frame().iloc[:n].copy().drop(columns=["theta_des"])
    frame["t"], frame["x"], frame["y"], frame["theta"], frame["phi"] = np.arange(n) * 0.1, x, y, theta, 0.0
    return frame


def test_small_headings_in_degrees_are_refused_naming_file_row_and_column(tmp_path, capsys):
    frame = gentle_drive()
    frame["theta"] = np.degrees(frame["theta"])
    assert frame["theta"].abs().max() < 2 * math.pi  # the unit check alone lets it pass
    frame.to_csv(tmp_path / "deg.csv", index=False)
    with pytest.raises(
        DriveFileError,
        match=r"deg\.csv: row \d+ \(line \d+\), column 'theta': the heading .* "
        r"disagrees with the direction of travel .* read as degrees",
    ):
        read_drive(tmp_path / "deg.csv")
    code, out, err = run_cli(drives_cli.main, [tmp_path / "deg.csv"], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, "deg.csv", "'theta'", "was it written in degrees?")


def test_the_same_drive_in_radians_reads(tmp_path):
    gentle_drive().to_csv(tmp_path / "rad.csv", index=False)
    assert len(read_drive(tmp_path / "rad.csv").t) == 300


def test_a_few_rows_against_the_heading_or_positions_that_fit_no_reading_pass():
    frame = gentle_drive()
    x, y, theta = frame["x"].to_numpy(), frame["y"].to_numpy(), np.degrees(frame["theta"].to_numpy())
    assert heading_mismatch(x, y, theta) is not None
    assert heading_mismatch(x, y, np.radians(theta)) is None
    rng = np.random.default_rng(0)
    assert heading_mismatch(rng.normal(size=50), rng.normal(size=50), rng.normal(size=50)) is None  # neither
    noisy = np.radians(theta).copy()
    noisy[::4] += 2 * TOLERANCE  # a quarter of the rows far off: the median still agrees
    assert heading_mismatch(x, y, noisy) is None
