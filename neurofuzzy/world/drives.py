"""Drive files and the demonstration data set, one import away; ``python -m neurofuzzy.world.drives`` checks drives.

The CSV format, its reader and writer live in :mod:`neurofuzzy.world.drive_files` (the scan side file in
:mod:`neurofuzzy.world.drive_scans`); the labels, the data set and the split by drive in
:mod:`neurofuzzy.world.demonstrations`. Every name is importable from here, as it was before the split.
"""

from __future__ import annotations

from collections.abc import Sequence

from neurofuzzy.world.demonstrations import (
    BEYOND_LIMIT_WARN_SHARE,
    DemonstrationSet,
    DriveLabels,
    LoadSummary,
    SaturatedPolicy,
    Split,
    build_demonstrations,
    drive_config,
    label_drive,
    load_demonstrations,
    perceive_drive,
    split_by_drive,
    write_samples,
)
from neurofuzzy.world.drive_files import (
    ANGLE_LIMITS,
    BASE_COLUMNS,
    CONSTANT_COLUMNS,
    DRIVE_COLUMNS,
    HEADING_LIMIT,
    INTENT_COLUMN,
    INTENT_TOLERANCE,
    LIMIT_COLUMN,
    MAGNITUDE_COLUMNS,
    OBSTACLE_COLUMNS,
    SATURATION_ATOL,
    SENSOR_COLUMNS,
    STEERING_LIMIT,
    Drive,
    DriveFileError,
    drive_paths,
    read_drive,
    read_drives,
    write_drive,
)
from neurofuzzy.world.drive_scans import read_scan_file, scan_path, write_scan_file

__all__ = [
    "ANGLE_LIMITS", "BASE_COLUMNS", "BEYOND_LIMIT_WARN_SHARE", "CONSTANT_COLUMNS", "DRIVE_COLUMNS",
    "HEADING_LIMIT", "INTENT_COLUMN", "INTENT_TOLERANCE", "LIMIT_COLUMN", "MAGNITUDE_COLUMNS", "OBSTACLE_COLUMNS",
    "SATURATION_ATOL", "SENSOR_COLUMNS", "STEERING_LIMIT", "DemonstrationSet", "Drive", "DriveFileError",
    "DriveLabels", "LoadSummary", "SaturatedPolicy", "Split", "build_demonstrations", "drive_config", "drive_paths",
    "label_drive", "load_demonstrations", "main", "perceive_drive", "read_drive", "read_drives", "read_scan_file",
    "scan_path", "split_by_drive", "write_drive", "write_samples", "write_scan_file",
]  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m neurofuzzy.world.drives DATA [--samples OUT.csv]``: check drives, print what the loader keeps."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m neurofuzzy.world.drives", description=main.__doc__)
    parser.add_argument("data", help="a drive file or a folder of drive files")
    parser.add_argument("--samples", help="write the derived samples to this CSV")
    parser.add_argument("--saturated", choices=("intent", "drop"), default="intent")
    args = parser.parse_args(argv)
    try:
        data = load_demonstrations(args.data, saturated=args.saturated)
    except DriveFileError as error:
        parser.exit(2, f"error: {error}\n")
    print(data.summary)
    for _, line in data.summary.notes():
        print(line)
    if args.samples:
        print(f"wrote {write_samples(data, args.samples)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
