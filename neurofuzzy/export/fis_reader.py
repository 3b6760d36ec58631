"""Reading MATLAB / Octave ``.fis`` files: ours, Octave ``writefis``'s, MATLAB's — whatever a TS layer can hold.

Accepted: a Sugeno system with product AND and weighted-average defuzzification; inputs whose MFs are all
``gaussmf [sigma c]`` or all ``gbellmf [a b c]``; any number of outputs, each MF ``constant [r]`` or
``linear [p_1 ... p_M r]`` (a file with a linear MF gives a first-order layer, its constants having p = 0);
AND rules of weight 1 naming one MF of every input and one MF of every output. A file is parsed into the one
fuzzy-system description of the exports (:class:`~neurofuzzy.export.system.FuzzySystem`), and the layer built
from it (:func:`~neurofuzzy.export.system.to_layer`):

- a file laid out like Table 1 (two Gaussian inputs, one constant output, the grid of rules in order:
  :func:`neurofuzzy.export.system.rulebase_of`) gives a :class:`SharedTermLayer` with that rule base, as before;
- a *per-rule* file (input m has N MFs and rule n uses MF n of every input) gives a :class:`TSFuzzyLayer`;
- any other file gives a :class:`SharedTermLayer` whose rules use the named terms.

The variables' names, ranges (as universes) and term names go with it (``layer.variables``). Everything else
(Mamdani, other MF types, OR, NOT, "any" (0), weights other than 1, wrong counts, non-numeric parameters ...) is
refused with *every* problem of the file in one :class:`FisFormatError`, each naming its line and what was
expected.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import torch

from neurofuzzy.export.system import FuzzySystem, OutputTerm, SystemOutput, system_input, to_layer
from neurofuzzy.fuzzy.rule_base import Term
from neurofuzzy.fuzzy.shared_layer import FuzzyLayer
from neurofuzzy.fuzzy.validity import check_layer


class FisFormatError(ValueError):
    """A ``.fis`` file that cannot be read. The message names the file and lists every problem with its line;
    ``line`` and ``problem`` are the first one's, ``problems`` all ``(line, problem)`` pairs."""

    def __init__(self, path: str | os.PathLike, line: int | None, problem: str,
                 problems: list[tuple[int | None, str]] | None = None) -> None:  # fmt: skip
        self.problems = problems or [(line, problem)]
        self.path, self.line, self.problem = str(path), self.problems[0][0], self.problems[0][1]
        parts = [f"{'line ' + str(n) if n is not None else '(file)'}: {p}" for n, p in self.problems]
        count = f"{len(parts)} problems: " if len(parts) > 1 else ""
        super().__init__(f"{path}: {count}{'; '.join(parts)}")


@dataclass(frozen=True)
class _ParsedMF:
    """An MF line as parsed, kept with its line number for the messages."""

    name: str
    kind: str  # gaussmf, gbellmf, constant, linear
    params: tuple[float, ...]
    line: int


@dataclass(frozen=True)
class _Variable:
    name: str
    range: tuple[float, float]
    mfs: tuple[_ParsedMF, ...]


def _input_term(mf: _ParsedMF) -> Term:
    if mf.kind == "gaussmf":  # [sigma centre]
        return Term(mf.name, mf.params[1], mf.params[0])
    return Term(mf.name, mf.params[2], mf.params[0], mf.params[1])  # gbellmf [a b c]


def _output_term(mf: _ParsedMF) -> OutputTerm:
    if mf.kind == "constant":
        return OutputTerm(mf.name, mf.params[0])
    return OutputTerm(mf.name, mf.params[-1], tuple(mf.params[:-1]))  # linear [p_1 ... p_M r]


_SECTION = re.compile(r"^\[\s*([A-Za-z]+)\s*(\d*)\s*\]$")
_KEY = re.compile(r"^([A-Za-z]+)(\d*)\s*=\s*(.*)$")
_QUOTED = re.compile(r"^'([^']*)'$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*(.*)$")
_RULE = re.compile(r"^([^,]*),([^(]*)\(([^)]*)\)\s*:\s*(\S+)\s*$")
_AND_METHODS = ("prod", "algebraic_product")
_INPUT_MFS = {"gaussmf": ("[sigma centre]", 2), "gbellmf": ("[a b c]", 3)}


class _Parser:
    """Helpers that record a problem and return ``None`` instead of raising, so that every problem is listed."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path, self.problems = path, []

    def add(self, line: int | None, problem: str) -> None:
        self.problems.append((line, problem))

    def number(self, text: str, line: int, what: str) -> float | None:
        try:
            value = float(text)
        except ValueError:
            return self.add(line, f"{what}: expected a number, got {text!r}")
        if value != value or value in (float("inf"), float("-inf")):
            return self.add(line, f"{what}: expected a finite number, got {text!r}")
        return value

    def integer(self, text: str, line: int, what: str) -> int | None:
        value = self.number(text, line, what)
        if value is not None and value != int(value):
            return self.add(line, f"{what}: expected an integer, got {text!r}")
        return None if value is None else int(value)

    def numbers(self, text: str, line: int, what: str) -> list[float] | None:
        text = text.strip()
        if text.startswith("[") and text.endswith("]"):
            text = text[1:-1]
        values = [self.number(p, line, what) for p in re.split(r"[\s,]+", text.strip()) if p]
        return None if any(v is None for v in values) else values

    def text(self, value: str, line: int, what: str) -> str | None:
        match = _QUOTED.match(value.strip())
        if not match:
            return self.add(line, f"{what}: expected a quoted string like 'name', got {value!r}")
        return match.group(1)


def _sections(p: _Parser, text: str) -> dict[str, tuple[int, dict[str, tuple[int, str]] | list[tuple[int, str]]]]:
    """``{section: (header line, {key: (line, value)})}``, ``[Rules]`` as a list of ``(line, text)``."""
    sections: dict = {}
    current = None
    for number, raw in enumerate(text.removeprefix("\ufeff").splitlines(), start=1):  # CRLF too
        line = raw.strip()
        if not line or line[0] in "%#":
            continue
        match = _SECTION.match(line)
        if match:
            name = match.group(1) + match.group(2)
            if name in sections:
                p.add(number, f"section [{name}] given twice (first on line {sections[name][0]})")
                current = None
                continue
            sections[name] = (number, [] if name == "Rules" else {})
            current = name
        elif current is None:
            if not sections and not p.problems:
                p.add(number, f"expected a section header like [System], got {line!r}")
        elif current == "Rules":
            sections[current][1].append((number, line))
        else:
            keys = sections[current][1]
            key = _KEY.match(line)
            if not key:
                p.add(number, f"[{current}]: expected 'Key=value', got {line!r} (the lines up to the next section "
                              "are skipped)")  # fmt: skip
                current = None
            elif key.group(1) + key.group(2) in keys:
                name = key.group(1) + key.group(2)
                p.add(number, f"[{current}]: {name} given twice (first on line {keys[name][0]})")
            else:
                keys[key.group(1) + key.group(2)] = (number, key.group(3).strip())
    return sections


def _need(p: _Parser, sections: dict, section: str, key: str) -> tuple[int, str] | tuple[None, None]:
    header, keys = sections[section]
    if key not in keys:
        p.add(header, f"[{section}]: missing {key}")
        return None, None
    return keys[key]


def _count(p: _Parser, sections: dict, section: str, key: str) -> int | None:
    line, value = _need(p, sections, section, key)
    if line is None:
        return None
    n = p.integer(value, line, key)
    if n is not None and n < 1:
        return p.add(line, f"{key}: expected at least 1, got {n}")
    return n


def _mf_problem(kind: str, params: list[float], output: bool, m_in: int) -> str | None:
    if output:
        if kind == "constant":
            return None if len(params) == 1 else "'constant' takes one value [r]"
        if kind == "linear":
            return None if len(params) == m_in + 1 else f"'linear' takes {m_in + 1} values [p_1 ... p_{m_in} r]"
        return f"expected a 'constant' [r] or 'linear' [p_1 ... p_{m_in} r] output MF, got {kind!r}"
    if kind not in _INPUT_MFS:
        return f"expected 'gaussmf' with [sigma centre] or 'gbellmf' with [a b c], got {kind!r}"
    layout, count = _INPUT_MFS[kind]
    if len(params) != count:
        return f"'{kind}' takes {layout}, got {len(params)} values"
    if not params[0] > 0:
        return f"{kind} {'sigma' if kind == 'gaussmf' else 'width a'} must be > 0, got {params[0]}"
    if kind == "gbellmf" and not params[1] > 0:
        return f"gbellmf slope b must be > 0, got {params[1]}"
    return None


def _variable(p: _Parser, sections: dict, section: str, output: bool, m_in: int) -> _Variable | None:
    header, keys = sections[section]
    line, value = _need(p, sections, section, "Name")
    name = p.text(value, line, "Name") if line is not None else None
    line, value = _need(p, sections, section, "Range")
    bounds = p.numbers(value, line, "Range") if line is not None else None
    if bounds is not None and (len(bounds) != 2 or not bounds[0] <= bounds[1]):
        p.add(line, f"Range: expected [lo hi] with lo <= hi, got {value!r}")
        bounds = None
    n_mfs = _count(p, sections, section, "NumMFs")
    mfs = []
    for j in range(1, (n_mfs or 0) + 1):
        line, value = _need(p, sections, section, f"MF{j}")
        if line is None:
            continue
        match = _MF.match(value)
        if not match:
            p.add(line, f"MF{j}: expected 'name':'type',[params], got {value!r}")
            continue
        mf_name, kind, raw = match.groups()
        params = p.numbers(raw, line, f"MF{j} parameters")
        if params is None:
            continue
        problem = _mf_problem(kind, params, output, m_in)
        if problem:
            p.add(line, f"MF{j}: {problem}")
            continue
        mfs.append(_ParsedMF(mf_name, kind, tuple(params), line))
    if n_mfs is not None:
        extra = sorted(set(keys) - {"Name", "Range", "NumMFs"} - {f"MF{j}" for j in range(1, n_mfs + 1)})
        for key in extra:
            p.add(keys[key][0], f"[{section}]: unexpected {key} (NumMFs={n_mfs})")
    names = [mf.name for mf in mfs]
    for dup in sorted({n for n in names if names.count(n) > 1}):
        p.add(header, f"[{section}]: MF name {dup!r} given twice")
    if None in (name, bounds, n_mfs) or len(mfs) != n_mfs:
        return None
    return _Variable(name, (bounds[0], bounds[1]), tuple(mfs))


def _rule(p: _Parser, line: int, raw: str, inputs: list, outputs: list, complete: bool) -> tuple | None:
    match = _RULE.match(raw)
    if not match:
        return p.add(line, f"expected a rule like '1 1, 2 (1) : 1' (MF per input, MF per output, (weight) : 1 = "
                           f"AND), got {raw!r}")  # fmt: skip
    ante_text, cons_text, weight_text, conn_text = match.groups()
    ok = True
    indices = []
    for text, variables, side in ((ante_text, inputs, "input"), (cons_text, outputs, "output")):
        got = [p.integer(t, line, f"rule {side} MF index") for t in text.split()]
        if any(i is None for i in got):
            ok = False
            continue
        if not complete:  # the counts are unknown: nothing to check the indices against
            ok = False
            continue
        if len(got) != len(variables):
            p.add(line, f"rule: expected {len(variables)} {side} MF indices, got {len(got)}")
            ok = False
            continue
        for m, (i, v) in enumerate(zip(got, variables, strict=True)):
            if i < 1 or (v is not None and i > len(v.mfs)):
                extra = " (0 = any and negative = NOT are not supported)" if side == "input" else ""
                mfs = f"an MF of {v.name!r} (1..{len(v.mfs)})" if v is not None else f"an MF of {side} {m + 1}"
                p.add(line, f"rule: {side} {m + 1} index {i} is not {mfs}{extra}")
                ok = False
        indices.append(tuple(i - 1 for i in got))
    weight = p.number(weight_text.strip(), line, "rule weight")
    if weight is not None and weight != 1.0:
        p.add(line, f"rule: weight must be 1, got {weight_text.strip()}")
        ok = False
    connection = p.integer(conn_text, line, "rule connection")
    if connection is not None and connection != 1:
        p.add(line, f"rule: connection must be 1 (AND), got {conn_text}")
        ok = False
    return tuple(indices) if ok and len(indices) == 2 and weight is not None and connection is not None else None


def parse_fis_file(text: str, path: str | os.PathLike = "<text>") -> FuzzySystem:
    """Parse ``.fis`` text of any variant into a :class:`~neurofuzzy.export.system.FuzzySystem`; raises
    :class:`FisFormatError` listing every problem (see the module docstring)."""
    p = _Parser(path)
    sections = _sections(p, text)
    if "System" not in sections:
        p.add(None, "no [System] section")
        raise FisFormatError(path, None, "", _grouped(p.problems))
    line, value = _need(p, sections, "System", "Name")
    system_name = p.text(value, line, "Name") if line is not None else None
    expected = {"Type": ("sugeno",), "AndMethod": _AND_METHODS, "DefuzzMethod": ("wtaver",)}
    for key, allowed in expected.items():
        line, value = _need(p, sections, "System", key)
        got = p.text(value, line, key) if line is not None else None
        if got is not None and got not in allowed:
            p.add(line, f"{key}: expected {' or '.join(map(repr, allowed))} (a Takagi-Sugeno layer), got {got!r}")
    counts = {key: _count(p, sections, "System", key) for key in ("NumInputs", "NumOutputs", "NumRules")}
    header = sections["System"][0]

    inputs, outputs = [], []
    for key, kind, store in (("NumInputs", "Input", inputs), ("NumOutputs", "Output", outputs)):
        if counts[key] is None:  # unknown: the sections are neither checked against it nor called unexpected
            store += [None] * sum(1 for name in sections if re.fullmatch(f"{kind}\\d+", name))
        for m in range(1, (counts[key] or 0) + 1):
            if f"{kind}{m}" not in sections:
                p.add(sections["System"][1][key][0], f"{key}={counts[key]} but there is no [{kind}{m}] section")
                store.append(None)
            else:
                store.append(_variable(p, sections, f"{kind}{m}", kind == "Output", counts["NumInputs"] or 0))
    known = {"System", "Rules"} | {f"Input{m + 1}" for m in range(len(inputs))}
    known |= {f"Output{k + 1}" for k in range(len(outputs))}
    complete = counts["NumInputs"] is not None and counts["NumOutputs"] is not None
    for name, (line, _) in sections.items():
        if name not in known:
            p.add(line, f"unexpected section [{name}]")
    input_mfs = [mf for v in inputs if v is not None for mf in v.mfs]
    kinds = sorted({mf.kind for mf in input_mfs}, key=lambda k: sum(mf.kind == k for mf in input_mfs))
    if len(kinds) > 1:  # named on the lines of the rarer family
        rare = [mf.line for mf in input_mfs if mf.kind == kinds[0]]
        p.add(rare[0], f"input MFs mix {' and '.join(sorted(kinds))} ({kinds[0]} on line(s) "
                       f"{', '.join(map(str, rare))}): a layer has one membership family")  # fmt: skip

    rules = []
    if "Rules" not in sections:
        p.add(None, "no [Rules] section")
    else:
        rules_line, rule_lines = sections["Rules"]
        if counts["NumRules"] is not None and len(rule_lines) != counts["NumRules"]:
            declared = f"NumRules={counts['NumRules']} (line {sections['System'][1]['NumRules'][0]})"
            p.add(rules_line, f"[Rules]: {declared} but {len(rule_lines)} rules")
        rules = [_rule(p, line, raw, inputs, outputs, complete) for line, raw in rule_lines]

    line, value = sections["System"][1].get("AggMethod", (header, "'sum'"))
    agg = p.text(value, line, "AggMethod")
    if agg not in (None, "sum") and None not in rules and None not in outputs:
        for k, v in enumerate(outputs):
            used = [v.mfs[cons[k]].params for _, cons in rules]
            if len(set(used)) != len(used):
                p.add(line, f"AggMethod: {agg!r} merges rules with equal consequents of output {v.name!r} (not a "
                            "weighted average); use 'sum'")  # fmt: skip
    if p.problems:
        raise FisFormatError(path, None, "", _grouped(p.problems))
    return FuzzySystem(
        system_name,
        tuple(system_input(v.name, v.range, tuple(_input_term(mf) for mf in v.mfs)) for v in inputs),
        tuple(SystemOutput(v.name, v.range, tuple(_output_term(mf) for mf in v.mfs)) for v in outputs),
        tuple(rules),
        "gbell" if inputs[0].mfs[0].kind == "gbellmf" else "gaussian",
    )


def _grouped(problems: list[tuple[int | None, str]]) -> list[tuple[int | None, str]]:
    """The problems in the order found, the same problem on several lines (a rule repeated) given once, with
    ``"(also lines ...)"``."""
    lines: dict[str, list[int | None]] = {}
    for line, problem in problems:
        lines.setdefault(problem, []).append(line)
    out = []
    for problem, where in lines.items():
        also = [str(n) for n in where[1:] if n is not None]
        note = f" (also line{'s' if len(also) > 1 else ''} {', '.join(also)})" if also else ""
        out.append((where[0], problem + note))
    return out


def read_fis(
    path: str | os.PathLike, dtype: torch.dtype | None = None, device: torch.device | str | None = None
) -> FuzzyLayer:
    """Read a ``.fis`` file into a layer (``dtype`` default: torch's default dtype); see the module docstring.

    Raises:
        FisFormatError: naming the file and listing every problem with its line; also for a file whose numbers
            make a degenerate layer (:func:`neurofuzzy.fuzzy.validity.check_layer`).
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # -sig: a byte-order mark (Windows Notepad) is dropped
    except OSError as exc:
        raise FisFormatError(path, None, f"cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise FisFormatError(path, None, f"not a .fis text file: byte {exc.start} is not UTF-8 text") from exc
    # checked as written (float64), then in the dtype asked for
    layer = to_layer(parse_fis_file(text, path), dtype=torch.float64, device=device)
    for check_dtype in (torch.float64, dtype or torch.get_default_dtype()):
        problems = check_layer(layer.to(check_dtype))  # Module.to casts in place
        if problems:
            raise FisFormatError(path, None, f"a degenerate controller: {'; '.join(problems)}")
    return layer


def parse_fis(text: str, path: str | os.PathLike = "<text>") -> FuzzySystem:
    """Parse ``.fis`` text of a zero-order Gaussian system with one output into a :class:`FuzzySystem` (the form
    :func:`neurofuzzy.export.fis.fis_text` writes); :func:`parse_fis_file` reads every variant.

    Raises:
        FisFormatError: as :func:`parse_fis_file`, and for a gbell, linear or several-output file.
    """
    system = parse_fis_file(text, path)
    if not system.paper_form:
        raise FisFormatError(path, None, "gbellmf, linear or several outputs: a FuzzySystem holds gaussmf inputs "
                                         "and one constant output (read_fis reads this file)")  # fmt: skip
    return system
