"""ONNX export of a fitted fuzzy layer: a controller on a robot then needs no Python, only an ONNX runtime.

The graph is the layer's own ``forward`` traced by ``torch.onnx.export`` (the TorchScript exporter: the
newer ``dynamo`` exporter needs ``onnxscript``, which this project does not depend on). Input ``x`` is
``(B, M)`` with a dynamic batch size, output ``y`` is ``(B, K)``, both in the dtype asked for (float32 by
default, what embedded runtimes expect). The layer itself is not changed: a copy is converted.
"""

from __future__ import annotations

import copy
import os
import warnings
from pathlib import Path

import torch
from torch import nn

from neurofuzzy.atomic import atomic_path
from neurofuzzy.extras import require
from neurofuzzy.fuzzy.validity import require_valid

#: Opset of the graph; 17 is read by every onnxruntime since 1.12.
OPSET = 17


def check_exportable(layer: nn.Module, path: str | os.PathLike) -> None:
    """Raise a ValueError (one line naming ``path``) for non-finite parameters, or for a fuzzy layer's degenerate
    numbers (:func:`neurofuzzy.fuzzy.validity.check_layer`)."""
    bad = [name for name, p in layer.named_parameters() if not torch.isfinite(p).all()]
    if bad:
        raise ValueError(f"{path}: not exported, parameters {', '.join(bad)} hold non-finite values")
    if hasattr(layer, "singletons") and hasattr(layer, "n_rules"):
        require_valid(layer, f"{path}: not exported")


def to_onnx(
    layer: nn.Module, path: str | os.PathLike, dtype: torch.dtype = torch.float32, n_inputs: int | None = None
) -> Path:
    """Write ``layer`` (any module mapping ``(B, M)`` to ``(B, K)``) as an ONNX model at ``path`` (atomically).

    Args:
        layer: the fitted layer; ``n_inputs`` is read from its ``n_inputs`` attribute unless given.
        path: the ``.onnx`` file to write.
        dtype: of the graph's input, parameters and output.

    Raises:
        ValueError: when the layer's parameters are not all finite, or (a fuzzy layer) degenerate
            (:func:`check_exportable`); nothing is written.
    """
    require("onnx", "onnx", "ONNX export")  # torch.onnx.export writes through the onnx package
    m = n_inputs if n_inputs is not None else getattr(layer, "n_inputs", None)
    if m is None:
        raise ValueError("to_onnx: pass n_inputs for a layer without an n_inputs attribute")
    check_exportable(layer, path)
    model = copy.deepcopy(layer).to(device="cpu", dtype=dtype).eval()
    example = torch.zeros(2, m, dtype=dtype)
    path = Path(path)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the exporter's deprecation and tracer notes; the graph is checked in tests
        torch.onnx.export(
            model,
            (example,),
            str(tmp),
            dynamo=False,
            input_names=["x"],
            output_names=["y"],
            dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
            opset_version=OPSET,
        )
    return path
