"""Settings as frozen dataclasses: each field has one default, a unit and a help text, and everything else is
made from them — the command line (:func:`add_arguments`), the option tables (:func:`markdown_tables`), the
JSON form (:func:`to_dict` / :func:`from_dict`) and the checks (:func:`check_fields`).

A section is a frozen dataclass whose fields are :func:`setting` s or nested sections (:func:`section`)::

    @dataclass(frozen=True)
    class TrainConfig:
        lr: float = setting(0.1, "learning rate of the autograd optimiser", "1", exclusive_minimum=0)

        def __post_init__(self) -> None:
            check_fields(self)

The command-line flag of a setting is ``--`` + its name with ``-`` for ``_`` (``lr`` -> ``--lr``), after the
``flag_prefix`` of its section (``robot.speed`` -> ``--robot-speed``), unless ``flag=`` names it. Flags are
unique over the whole tree (checked when a parser is made), so the command line stays flat.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import numbers
import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

#: What ``--resume`` does with a setting given again on the command line with a different value.
ResumePolicy = Literal["refuse", "extend", "apply"]


class ConfigError(ValueError):
    """A setting with a value it cannot take; ``name`` is the field, ``owner`` its section class."""

    def __init__(self, owner: type | None, name: str, problem: str) -> None:
        super().__init__(f"{name}: {problem}")
        self.owner, self.name, self.problem = owner, name, problem


def setting(
    default: Any,
    help: str,
    unit: str = "",
    *,
    flag: str | None = None,
    metavar: str | None = None,
    minimum: float | None = None,
    exclusive_minimum: float | None = None,
    maximum: float | None = None,
    exclusive_maximum: float | None = None,
    check: Callable[[Any], str | None] | None = None,
    applies: Callable[[Any], bool] | None = None,
    applies_text: str = "",
    on_resume: ResumePolicy = "refuse",
    legacy: Any = MISSING,
) -> Any:
    """A dataclass field with its metadata.

    Args:
        default: the one default (immutable: numbers, strings, bools, tuples).
        help: what it does, one line, for ``--help`` and the README.
        unit: its unit (``deg``, ``units``, ``s``, ``1`` for a plain number, ``""`` for text and switches).
        flag: the command-line flag, when not derived from the name.
        minimum, exclusive_minimum, maximum, exclusive_maximum: bounds, checked by :func:`check_fields`.
        check: ``value -> problem or None``, for what bounds cannot say.
        applies: ``section -> bool``: whether the setting is used with the section's other values; the command
            line refuses a setting given explicitly where it is not used (``applies_text`` says when it is).
        on_resume: ``refuse`` (a different value would change the result), ``extend`` (may grow on resume:
            more epochs), ``apply`` (the given value is taken: where to log, and threads, which may change the
            last bits of what follows).
        legacy: the value a saved configuration that predates the setting is read with (default: ``default``);
            give it when a new setting's default is not what older runs did.
    """
    meta = {
        "help": help, "unit": unit, "flag": flag, "metavar": metavar, "minimum": minimum,
        "exclusive_minimum": exclusive_minimum, "maximum": maximum, "exclusive_maximum": exclusive_maximum,
        "check": check, "applies": applies, "applies_text": applies_text, "on_resume": on_resume, "legacy": legacy,
    }  # fmt: skip
    return field(default=default, metadata=meta)


def section(cls: type, help: str, *, flag_prefix: str = "") -> Any:
    """A nested section (a frozen dataclass of settings), defaulting to ``cls()``."""
    return field(default_factory=cls, metadata={"section": True, "help": help, "flag_prefix": flag_prefix})


@dataclass(frozen=True)
class Setting:
    """One leaf of a configuration tree, as the command line and the tables see it."""

    path: str  # dotted, e.g. "train.lr"
    owner: type  # the section class that holds the field
    name: str  # the field name
    type: Any  # the resolved annotation
    default: Any
    flag: str  # e.g. "--lr"
    meta: Mapping[str, Any]

    @property
    def dest(self) -> str:
        """The argparse destination (the flag without dashes, ``_`` for ``-``)."""
        return self.flag.lstrip("-").replace("-", "_")

    @property
    def choices(self) -> tuple[Any, ...] | None:
        return typing.get_args(self.type) if typing.get_origin(self.type) is Literal else None

    @property
    def base_type(self) -> type:
        """bool, int, float or str."""
        choices = self.choices
        return type(choices[0]) if choices else self.type


def _is_section(f: dataclasses.Field) -> bool:
    return bool(f.metadata.get("section"))


def settings(cls: type, prefix: str = "", flag_prefix: str = "") -> Iterator[Setting]:
    """Every setting of the configuration class ``cls``, depth first in field order."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if _is_section(f):
            yield from settings(hints[f.name], f"{prefix}{f.name}.", flag_prefix + f.metadata["flag_prefix"])
            continue
        if "help" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} is not a setting(...): it needs a default, unit and help")
        flag = f.metadata["flag"] or "--" + flag_prefix + f.name.replace("_", "-")
        yield Setting(f"{prefix}{f.name}", cls, f.name, hints[f.name], f.default, flag, f.metadata)


def sections(cls: type, prefix: str = "", text: str | None = None) -> Iterator[tuple[str, type, str]]:
    """``(dotted path, class, help)`` of ``cls`` and every nested section; the root's path is ``""`` and its help
    the first line of its docstring."""
    yield prefix.rstrip("."), cls, text if text is not None else (cls.__doc__ or " ").strip().split("\n")[0]
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if _is_section(f):
            yield from sections(hints[f.name], f"{prefix}{f.name}.", f.metadata["help"])


def find_setting(cls: type, *, path: str | None = None, owner: type | None = None, name: str | None = None) -> Setting:
    """The setting at a dotted ``path``, or the one named ``name`` in section class ``owner``."""
    for s in settings(cls):
        if s.path == path or (owner is not None and s.owner is owner and s.name == name):
            return s
    raise KeyError(path or f"{owner}.{name}")


# --- checks --------------------------------------------------------------------------------------------------


def _shown(value: Any) -> str:
    """A value as a message shows it: numbers plainly (``0.9``, not ``np.float64(0.9)``), text quoted."""
    if isinstance(value, bool) or not isinstance(value, numbers.Number):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    return str(value)


def _problem(s: dataclasses.Field, kind: type, choices: tuple | None, value: Any) -> str | None:
    m = s.metadata
    if choices is not None:
        return None if value in choices else f"must be one of {', '.join(map(repr, choices))}, got {_shown(value)}"
    if kind is bool:
        return None if isinstance(value, bool) else f"must be true or false, got {_shown(value)}"
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        return f"must be a whole number, got {_shown(value)}"
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be a number, got {_shown(value)}"
        if not math.isfinite(value):
            return f"must be a finite number, got {_shown(value)}"
    if kind is str and not isinstance(value, str):
        return f"must be text, got {_shown(value)}"
    if kind in (int, float):
        if m["minimum"] is not None and value < m["minimum"]:
            return f"must be >= {m['minimum']:g}, got {_shown(value)}"
        if m["exclusive_minimum"] is not None and value <= m["exclusive_minimum"]:
            return f"must be > {m['exclusive_minimum']:g}, got {_shown(value)}"
        if m["maximum"] is not None and value > m["maximum"]:
            return f"must be <= {m['maximum']:g}, got {_shown(value)}"
        if m["exclusive_maximum"] is not None and value >= m["exclusive_maximum"]:
            return f"must be < {m['exclusive_maximum']:g}, got {_shown(value)}"
    return m["check"](value) if m["check"] is not None else None


def check_fields(obj: Any) -> None:
    """Check every setting of the section ``obj`` (not its nested sections, which check themselves).

    Raises:
        ConfigError: for the first value of the wrong kind, out of bounds, non-finite or refused by its ``check``.
    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        if _is_section(f) or "help" not in f.metadata:
            continue
        kind = hints[f.name]
        choices = typing.get_args(kind) if typing.get_origin(kind) is Literal else None
        problem = _problem(f, type(choices[0]) if choices else kind, choices, getattr(obj, f.name))
        if problem:
            raise ConfigError(type(obj), f.name, problem)


def unused_settings(cfg: Any, paths: set[str]) -> list[tuple[Setting, str]]:
    """Of the settings at ``paths``, those whose ``applies`` says they are not used with ``cfg``'s values,
    each with the text that says when it is used."""
    out = []
    for s in settings(type(cfg)):
        if s.path in paths and s.meta["applies"] is not None:
            owner = cfg
            for part in s.path.split(".")[:-1]:
                owner = getattr(owner, part)
            if not s.meta["applies"](owner):
                out.append((s, s.meta["applies_text"]))
    return out


# --- JSON form -------------------------------------------------------------------------------------------------


def to_dict(cfg: Any) -> dict[str, Any]:
    """The nested ``{section: {name: value}}`` form (plain JSON values; config.json)."""
    return dataclasses.asdict(cfg)


def from_dict(cls: type, doc: Mapping[str, Any], where: str = "config") -> Any:
    """Build ``cls`` from its nested dict form; settings it lacks take their ``legacy`` value (else the default).

    Raises:
        ConfigError: naming ``where`` and the dotted key of an unknown setting or a bad value.
    """
    if not isinstance(doc, Mapping):
        raise ConfigError(cls, where, f"expected an object of settings, got {type(doc).__name__}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(doc) - set(known))
    if unknown:
        raise ConfigError(cls, f"{where}.{unknown[0]}", "unknown setting")
    values = {}
    for name, f in known.items():
        if name in doc:
            value = doc[name]
            if _is_section(f):
                value = from_dict(hints[name], value, f"{where}.{name}")
            elif hints[name] is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            values[name] = value
        elif not _is_section(f) and f.metadata.get("legacy", MISSING) is not MISSING:
            values[name] = f.metadata["legacy"]
    try:
        return cls(**values)
    except ConfigError as e:
        raise ConfigError(e.owner, f"{where}.{e.name}", e.problem) from None


def replace_settings(cfg: Any, values: Mapping[str, Any]) -> Any:
    """A copy of ``cfg`` with the settings at the dotted paths of ``values`` replaced (checked again)."""
    nested: dict[str, dict[str, Any]] = {}
    own = {}
    for path, value in values.items():
        head, _, rest = path.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            own[head] = value
    for head, sub in nested.items():
        own[head] = replace_settings(getattr(cfg, head), sub)
    return dataclasses.replace(cfg, **own)


def from_flat(cls: type, flat: Mapping[str, Any], saved: bool = False) -> Any:
    """Build ``cls`` from ``{dest: value}`` keyed by the flags' argparse destinations (``lr``, ``robot_speed``);
    reads an argparse namespace's ``vars()`` and, with ``saved``, the flat configurations of older checkpoints,
    where a setting they lack takes its ``legacy`` value (what those runs did), as in :func:`from_dict`."""
    by_dest = {s.dest: s for s in settings(cls)}
    unknown = sorted(set(flat) - set(by_dest))
    if unknown:
        raise ConfigError(cls, unknown[0], "unknown setting")
    values = {by_dest[d].path: v for d, v in flat.items()}
    if saved:
        for s in by_dest.values():
            if s.dest not in flat and s.meta.get("legacy", MISSING) is not MISSING:
                values[s.path] = s.meta["legacy"]
    return replace_settings(cls(), values)


# --- command line and tables -------------------------------------------------------------------------------------


def format_value(value: Any) -> str:
    """A default as the command line spells it."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if value == "":
        return '""'
    return _shown(value) if isinstance(value, numbers.Number) else str(value)


def describe(s: Setting) -> str:
    """The help text, with when the setting is used where that depends on other settings."""
    return s.meta["help"] + (f" (used with {s.meta['applies_text']})" if s.meta["applies_text"] else "")


def add_arguments(parser: argparse.ArgumentParser, cls: type) -> dict[str, Setting]:
    """Add one option per setting of ``cls`` to ``parser``, one argument group per section; return them by dest.

    Options default to ``argparse.SUPPRESS``, so the parsed namespace holds only the options given; the help of
    each shows its unit and default. A bool is a ``--x / --no-x`` pair.
    """
    by_dest: dict[str, Setting] = {}
    groups = {path: parser.add_argument_group(f"{path or 'run'} settings", text) for path, _, text in sections(cls)}
    for s in settings(cls):
        if s.dest in by_dest:
            raise TypeError(f"flag {s.flag} is used by both {by_dest[s.dest].path} and {s.path}")
        by_dest[s.dest] = s
        unit = f" [{s.meta['unit']}]" if s.meta["unit"] not in ("", "1") else ""
        help_text = f"{describe(s)}{unit} (default: {format_value(s.default)})".replace("%", "%%")
        kw: dict[str, Any] = {"dest": s.dest, "default": argparse.SUPPRESS, "help": help_text}
        if s.base_type is bool:
            kw["action"] = argparse.BooleanOptionalAction
        else:
            kw["type"] = s.base_type
            kw["metavar"] = s.meta["metavar"] or {int: "N", float: "X", str: "TEXT"}[s.base_type]
            if s.choices:
                kw["choices"] = s.choices
        groups[s.path.rpartition(".")[0]].add_argument(s.flag, **kw)
    return by_dest


def add_setting_argument(parser: argparse.ArgumentParser, cls: type, name: str, **overrides: Any) -> None:
    """Offer one setting of the class ``cls`` (its field ``name``) on a command line of its own: its flag, choices
    (or type), default and help, as :func:`add_arguments` states them; ``overrides`` replace argparse keywords
    (``nargs`` and a list default, say)."""
    s = find_setting(cls, owner=cls, name=name)
    kw: dict[str, Any] = {"default": s.default,
                          "help": f"{describe(s)} (default: {format_value(s.default)})".replace("%", "%%")}  # fmt: skip
    if s.choices:
        kw["choices"] = s.choices
    else:
        kw["type"] = s.base_type
    parser.add_argument(s.flag, **{**kw, **overrides})


def given_settings(namespace: argparse.Namespace, by_dest: Mapping[str, Setting]) -> dict[str, Any]:
    """``{dotted path: value}`` of the settings given on the command line (see :func:`add_arguments`)."""
    return {s.path: getattr(namespace, dest) for dest, s in by_dest.items() if hasattr(namespace, dest)}


def markdown_tables(cls: type) -> str:
    """One Markdown table per section: option, default, unit, meaning (the README's option table)."""
    out = []
    for path, section_cls, text in sections(cls):
        rows = [s for s in settings(cls) if s.owner is section_cls and s.path.rpartition(".")[0] == path]
        if not rows:
            continue
        out += [f"**{path or 'run'}** — {text}", "", "| option | default | unit | meaning |", "|---|---|---|---|"]
        for s in rows:
            flag = f"`{s.flag}`" if s.base_type is not bool else f"`{s.flag}`, `--no-{s.flag[2:]}`"
            choices = f" (`{'`, `'.join(map(str, s.choices))}`)" if s.choices else ""
            default = f"`{format_value(s.default)}`"
            out.append(f"| {flag} | {default} | {s.meta['unit']} | {describe(s)}{choices} |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"
