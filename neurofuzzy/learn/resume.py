"""Resuming a training run: its checkpoint, the settings it was started with, and which may be given again."""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.learn.config import RunConfig
from neurofuzzy.learn.run_state import CHECKPOINT, CheckpointError, OptionError, RunState
from neurofuzzy.settings import (
    ConfigError,
    find_setting,
    format_value,
    from_dict,
    from_flat,
    replace_settings,
    unused_settings,
)


def read_checkpoint(out: str | Path) -> dict[str, Any]:
    """The checkpoint of the run in ``out`` (``torch.load(weights_only=True)``).

    Raises:
        FileNotFoundError: there is none.
        CheckpointError: it is empty, truncated, not a torch file or not the checkpoint of a run.
    """
    path = Path(out) / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint to resume from")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: the checkpoint is empty; it cannot be resumed (start a new run)")
    try:
        doc = torch.load(path, weights_only=True)
    except Exception:  # torch raises RuntimeError, EOFError, pickle and zip errors for a damaged file
        raise CheckpointError(f"{path}: cannot be read as a checkpoint (truncated, or not a torch file); it cannot "
                              "be resumed (start a new run)") from None  # fmt: skip
    missing = [k for k in ("run_config", "trainer", "run") if not isinstance(doc, dict) or k not in doc]
    if missing:
        raise CheckpointError(f"{path}: not the checkpoint of a training run (no {', '.join(missing)})")
    return doc


def saved_config(checkpoint: Mapping[str, Any]) -> RunConfig:
    """The configuration a checkpoint was written with (nested; flat in checkpoints of older versions)."""
    doc = checkpoint["run_config"]
    if any(isinstance(v, Mapping) for v in doc.values()):
        return from_dict(RunConfig, doc, "checkpoint run_config")
    return from_flat(RunConfig, doc, saved=True)


def repaired_config(checkpoint: Mapping[str, Any], given: Mapping[str, Any]) -> tuple[RunConfig, list[str]]:
    """:func:`saved_config`, where each saved value that is no longer valid (``lr: inf``, saved by a version that
    took it) is replaced by the value given again (``given``: dotted path -> value); returns it and one line per
    replacement. Raises :class:`ConfigError` for an invalid saved value not given again."""
    doc = copy.deepcopy(dict(checkpoint["run_config"]))
    replaced: list[str] = []
    while True:
        try:
            return saved_config({"run_config": doc}), replaced
        except ConfigError as e:
            path = e.name.removeprefix("checkpoint run_config.")
            *sections, name = path.split(".")
            owner = doc
            for part in sections:
                owner = owner.get(part) if isinstance(owner, dict) else None
            if path not in given or not isinstance(owner, dict) or owner.get(name) == given[path]:
                raise
            flag = find_setting(RunConfig, path=path).flag
            replaced.append(f"{flag} {format_value(given[path])} (the saved {format_value(owner[name])} is no longer "
                            f"valid: {e.problem})")  # fmt: skip
            owner[name] = given[path]


def refuse_unused(cfg: RunConfig, given: Iterable[str]) -> None:
    """Refuse a setting given explicitly (dotted paths) that ``cfg``'s other values leave unused (``--lr`` with
    ``--method manual``): silently ignoring it would mislead."""
    for s, when in unused_settings(cfg, set(given)):
        raise OptionError(f"{s.flag} is used only with {when}; it would be ignored here")


def resume_config(saved: RunConfig, given: Mapping[str, Any], state: RunState) -> tuple[RunConfig, list[str]]:
    """The configuration a resumed run continues with: the saved one, with the options given again applied
    where that is sound; returns it and one line per change (for the log).

    ``given`` maps dotted paths to values (the options given on the command line). A setting whose
    ``on_resume`` is ``apply`` (output folder, threads, TensorBoard) takes the given value; ``extend``
    (``--epochs``, ``--aggregate``) may grow, while the run is not finished; any other given value that differs
    from the saved one raises :class:`OptionError` naming its option.
    """
    values: dict[str, Any] = {}
    changes: list[str] = []
    where = f"round {state.round}, phase {state.phase}"
    for path, value in given.items():
        s = find_setting(RunConfig, path=path)
        old = _get(saved, path)
        if value == old:
            continue
        policy = s.meta["on_resume"]
        if state.numerical_stop and path.startswith("train.") and policy == "refuse":
            policy = "apply"  # the run cannot go on as it was: its train settings may change
        was = f"{s.flag} {format_value(value)}: the run was started with {format_value(old)}"
        if policy == "refuse":
            raise OptionError(f"{was}; --resume continues a run with its own settings (start a new run to change "
                              "it; the train settings may change after a numerical stop)")
        if policy == "extend":
            if state.phase == "done":
                raise OptionError(f"{was} and has finished; start a new run to train longer")
            if value < old:
                raise OptionError(f"{was}; --resume can extend it, not shorten it")
        values[path] = value
        if path != "out":
            changes.append(f"{s.flag} {format_value(value)} (was {format_value(old)}) from {where} on")
    cfg = replace_settings(saved, values)
    refuse_unused(cfg, given)
    return cfg, changes


def _flag_of(path: str) -> str:
    try:
        return find_setting(RunConfig, path=path).flag
    except KeyError:
        return "the option"


def _get(cfg: Any, path: str) -> Any:
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg
