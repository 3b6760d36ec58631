"""A drive's scan side file ``<stem>.scan.npz``: the whole range scan of every row (docs/formats.md).

========================================  ========  ==========  ===============================================
key                                       shape     unit        meaning (ROS ``sensor_msgs/LaserScan``)
========================================  ========  ==========  ===============================================
``ranges``                                ``(T,B)`` units       row i is the scan of the drive's row i; ``inf``
                                                                = no return, ``nan`` = no measurement
``angle_min``, ``angle_increment``        ``()``    rad         beam 0's angle, the spacing (counter-clockwise)
``range_min``, ``range_max``              ``()``    units       returns outside are discarded
``mount_x``, ``mount_y``, ``mount_yaw``   ``()``    units, rad  optional (0): the sensor's pose in the
                                                                reference point's frame
``t``                                     ``(T,)``  s           optional: the scans' times, = the drive's ``t``
========================================  ========  ==========  ===============================================
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path

import numpy as np
import torch

from neurofuzzy.atomic import atomic_path
from neurofuzzy.world.laser_scan import LaserScan
from neurofuzzy.world.table_files import not_a_regular_file, plain

SCAN_SUFFIX = ".scan.npz"
GEOMETRY_KEYS = ("angle_min", "angle_increment", "range_min", "range_max")
MOUNT_KEYS = ("mount_x", "mount_y", "mount_yaw")
#: The side file's ``t`` must equal the drive's to this many seconds.
TIME_TOLERANCE = 1e-6


def scan_path(drive: str | os.PathLike) -> Path:
    """The scan side file of a drive file: ``a/run-3.csv`` -> ``a/run-3.scan.npz``."""
    drive = Path(drive)
    return drive.with_name(drive.stem + SCAN_SUFFIX)


def read_scan_file(path: str | os.PathLike, t: np.ndarray) -> tuple[LaserScan, tuple[float, float, float]]:
    """The scan ``(T, B)`` (float32 or float64, as stored) and the mount ``(x, y, yaw)`` of a side file, checked
    against the drive's ``t`` ``(T,)``. Raises ValueError naming the file and the key."""
    path = Path(path)
    if (why := not_a_regular_file(path)) is not None:
        raise ValueError(f"{path}: {why}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise ValueError(f"{path}: cannot be read as a .npz scan file: {error}") from None
    for key in ("ranges", *GEOMETRY_KEYS):
        if key not in arrays:
            raise ValueError(f"{path}: missing key {key!r}; a scan file needs ranges, {', '.join(GEOMETRY_KEYS)}")
    ranges = arrays["ranges"]
    if ranges.ndim != 2 or not np.issubdtype(ranges.dtype, np.floating):
        raise ValueError(f"{path}: key 'ranges': expected a (T, B) float array, got shape {ranges.shape}, "
                         f"dtype {ranges.dtype}")  # fmt: skip
    if ranges.shape[0] != len(t):
        raise ValueError(f"{path}: key 'ranges': {ranges.shape[0]} scans for the drive's {len(t)} rows (one scan "
                         "per row expected)")  # fmt: skip
    if (bad := np.flatnonzero(ranges < 0)).size:  # nan compares False: a missing measurement is allowed
        row, beam = divmod(int(bad[0]), ranges.shape[1])
        raise ValueError(f"{path}: key 'ranges': row {row + 1}, beam {beam}: a range >= 0 expected, got "
                         f"{plain(ranges[row, beam])}")  # fmt: skip
    scalars = {k: _scalar(arrays, k, path) for k in (*GEOMETRY_KEYS, *MOUNT_KEYS) if k in arrays}
    if "t" in arrays:
        stamps = np.asarray(arrays["t"], dtype=np.float64).reshape(-1)
        if stamps.shape != t.shape:
            raise ValueError(f"{path}: key 't': {stamps.size} times for the drive's {len(t)} rows")
        if (off := np.flatnonzero(~(np.abs(stamps - t) <= TIME_TOLERANCE))).size:
            row = int(off[0])
            raise ValueError(f"{path}: key 't': row {row + 1}: scan time {plain(stamps[row])} s, but the drive's t is "
                             f"{plain(t[row])} s (equal to {TIME_TOLERANCE:g} s expected)")  # fmt: skip
    try:
        # float32 stays float32 (a long bag's scans are large); the perception's outputs become float64
        ranges = ranges if ranges.dtype in (np.float32, np.float64) else ranges.astype(np.float64)
        scan = LaserScan(torch.from_numpy(ranges), *(scalars[k] for k in GEOMETRY_KEYS))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    return scan, tuple(scalars.get(k, 0.0) for k in MOUNT_KEYS)  # type: ignore[return-value]


def _scalar(arrays: dict[str, np.ndarray], key: str, path: Path) -> float:
    a = arrays[key]
    if a.size != 1 or not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"{path}: key {key!r}: expected one number, got shape {a.shape}, dtype {a.dtype}")
    value = float(a.reshape(()))
    if not math.isfinite(value) and key != "range_max":
        raise ValueError(f"{path}: key {key!r}: expected a finite number, got {plain(value)}")
    return value


def write_scan_file(
    path: str | os.PathLike,
    scan: LaserScan,
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
    t: np.ndarray | None = None,
) -> Path:
    """Write ``scan`` (``ranges`` ``(T, B)``, dtype kept) with its mount and times ``(T,)`` atomically."""
    path = Path(path)
    ranges = scan.ranges.detach().cpu().numpy()
    if ranges.ndim != 2:
        raise ValueError(f"a drive's scan has ranges (T, B), got shape {tuple(ranges.shape)}")
    if t is not None and len(t) != ranges.shape[0]:
        raise ValueError(f"{ranges.shape[0]} scans for {len(t)} rows (one scan per row expected)")
    arrays = {"ranges": ranges, **{k: np.float64(getattr(scan, k)) for k in GEOMETRY_KEYS}}
    arrays.update({k: np.float64(v) for k, v in zip(MOUNT_KEYS, mount, strict=True)})
    if t is not None:
        arrays["t"] = np.asarray(t, dtype=np.float64)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return path
