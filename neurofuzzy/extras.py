"""The optional parts and the one-line error a user sees when one is used without its extra installed.

``import neurofuzzy`` and every command need only the core dependencies (pyproject.toml ``dependencies``). A part
that needs more imports it through :func:`require` where it is used, never at package import time:

=========  ============================  ============================================
extra      libraries                     part
=========  ============================  ============================================
``envs``   gymnasium                     the Gymnasium environment (``neurofuzzy.envs``)
``onnx``   onnx, onnxruntime             ONNX export (``neurofuzzy.export.to_onnx``, ``--onnx``)
``sklearn``  scikit-learn                the estimators' scikit-learn integration and ``rules="kmeans"``
``irsim``  ir-sim, PyYAML                the IR-SIM bridge (``neurofuzzy.irsim``)
``ros``    mcap, mcap-ros2-support       reading ROS 2 bags into drive files
=========  ============================  ============================================
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: extra -> the modules it provides (import names); tests/test_install.py installs each extra and imports these.
EXTRAS: dict[str, tuple[str, ...]] = {
    "envs": ("gymnasium",),
    "onnx": ("onnx", "onnxruntime"),
    "sklearn": ("sklearn",),
    "irsim": ("irsim", "yaml"),
    "ros": ("mcap", "mcap_ros2"),
}


class MissingExtraError(ImportError):
    """An optional part was used without its extra; the message is one line naming the extra to install."""

    def __init__(self, feature: str, extra: str, module: str) -> None:
        super().__init__(
            f"{feature} needs the optional extra '{extra}' ({module} is not installed): "
            f"pip install 'neurofuzzy[{extra}]'",
            name=module,
        )
        self.extra = extra


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module`` for ``feature``, or raise :class:`MissingExtraError` naming ``extra`` when it (or the
    package it belongs to) is not installed. Any other import error is raised as it is."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; known: {', '.join(EXTRAS)}")
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = module.split(".")[0]
        if exc.name is not None and exc.name.split(".")[0] == top:
            raise MissingExtraError(feature, extra, top) from exc
        raise
