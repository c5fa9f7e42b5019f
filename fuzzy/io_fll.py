"""fuzzylite's FuzzyLite Language (``.fll``): read and write.

Semantics of an ``.fll`` file are fuzzylite's: integral defuzzifiers sample ``resolution``
midpoints of the output range (``Centroid 200`` -> ``Defuzzifier("centroid", 200,
"midpoints")``; 100 when the file gives none), ``default:`` is the no-rule value and
``lock-previous: true`` the ``"hold"`` policy, ``lock-range`` clips.  ``WeightedAverage``
and ``WeightedSum`` use the conclusions' constant/linear values, or the Tsukamoto inverse
of monotonic terms (``Automatic``/``Tsukamoto``).  Rule blocks get fuzzylite's rule
triggering (strengths below ``macheps`` = 1e-6 do not fire) and its carrying of
conclusion hedges (:class:`fuzzy.RuleBlock`); neither is written, both are implied.
``none`` operators read as the defaults (they are unused where fuzzylite allows
``none``).  ``Function`` terms take fuzzylite's formulas (:func:`fuzzy.terms.parse_formula`).
Not supported, each with a :class:`fuzzy.RuleFileError` naming the line: ``enabled:
false``, activation methods other than ``General``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Final

from fuzzy.defuzz import MAX_RESOLUTION, Defuzzifier
from fuzzy.io_base import LineErrors, build_system, check_unique_names, cut, read_rule_text, write_rule_text
from fuzzy.io_text import (
    FL_SNORMS,
    FL_TNORMS,
    fl_block,
    fl_function,
    fl_term,
    fmt,
    format_rule,
    num,
    parse_rule,
    term_params,
)
from fuzzy.model import InputVariable, OutputVariable, Rule, RuleBlock
from fuzzy.system import FuzzySystem
from fuzzy.terms import Term

__all__ = ["FLL_DEFAULT_RESOLUTION", "dumps_fll", "loads_fll", "read_fll", "write_fll"]

#: Resolution of fuzzylite's integral defuzzifiers when the file names none.
FLL_DEFAULT_RESOLUTION: Final[int] = 100

_DEFUZZ: Final[dict[str, str]] = {
    "Centroid": "centroid",
    "Bisector": "bisector",
    "MeanOfMaximum": "mom",
    "SmallestOfMaximum": "som",
    "LargestOfMaximum": "lom",
    "WeightedAverage": "wtaver",
    "WeightedSum": "wtsum",
}
_DEFUZZ_WRITE: Final[dict[str, str]] = {v: k for k, v in _DEFUZZ.items()}
_T_WRITE: Final[dict[str, str]] = {v: k for k, v in FL_TNORMS.items()}
_S_WRITE: Final[dict[str, str]] = {v: k for k, v in FL_SNORMS.items()}


class _Var:
    def __init__(self, kind: str, name: str, line: int) -> None:
        self.kind = kind
        self.name = name
        self.line = line
        self.props: dict[str, tuple[str, int]] = {}
        self.terms: list[Term] = []
        self.rules: list[Rule] = []
        self.rule_lines: list[int] = []


def loads_fll(text: str, *, file: str | Path = "<string>") -> FuzzySystem:
    """Parse the text of an ``.fll`` file.

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    fname = str(file)
    error = LineErrors(fname)
    at = error.at
    engine_name = ""
    sections: list[_Var] = []
    current: _Var | None = None
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.match(r"^(Engine|InputVariable|OutputVariable|RuleBlock)\s*:\s*(.*)$", line)
        if m:
            kind, name = m.group(1), m.group(2).strip()
            if kind == "Engine":
                engine_name = name
                current = None
                continue
            if kind != "RuleBlock" and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", name):
                raise error(no, f"a variable name after '{kind}:'", name)
            current = _Var(kind, name, no)
            sections.append(current)
            continue
        m = re.match(r"^([A-Za-z-]+)\s*:\s*(.*)$", line)
        if not m:
            raise error(no, "'key: value'", line)
        key, value = m.group(1), m.group(2).strip()
        if current is None:
            if key == "description":
                continue
            raise error(no, "an InputVariable, OutputVariable or RuleBlock section first", line)
        if key == "term":
            if current.kind == "RuleBlock":
                raise error(no, "'rule:' in a RuleBlock", line)
            parts = value.split()
            if len(parts) < 2:
                raise error(no, "'term: name Type parameters...'", value)
            tname, ttype = parts[0], parts[1]
            if ttype == "Function":
                current.terms.append(
                    fl_function(tname, value.split(None, 2)[2] if len(parts) > 2 else "", at(no))
                )
                continue
            try:
                values = [num(v) for v in parts[2:]]
            except ValueError:
                raise error(no, f"numeric parameters for {cut(ttype)}", " ".join(parts[2:])) from None
            current.terms.append(fl_term(tname, ttype, values, at(no)))
        elif key == "rule":
            if current.kind != "RuleBlock":
                raise error(no, "'rule:' only inside a RuleBlock", line)
            current.rules.append(parse_rule(value, at(no)))
            current.rule_lines.append(no)
        else:
            current.props[key] = (value, no)

    def prop(sec: _Var, key: str, default: str) -> tuple[str, int]:
        return sec.props.get(key, (default, sec.line))

    def check_enabled(sec: _Var) -> None:
        value, no = prop(sec, "enabled", "true")
        if value != "true":
            raise error(no, "'enabled: true' (disabled parts are not supported)", value)

    def flag(sec: _Var, key: str) -> bool:
        value, no = prop(sec, key, "false")
        if value not in ("true", "false"):
            raise error(no, f"'{key}: true' or 'false'", value)
        return value == "true"

    def rng(sec: _Var, *, allow_empty: bool = False) -> tuple[float, float]:
        value, no = prop(sec, "range", "")
        parts = value.split()
        try:
            lo, hi = (num(parts[0]), num(parts[1])) if len(parts) == 2 else (math.nan, math.nan)
        except ValueError:
            lo, hi = math.nan, math.nan
        if not (math.isfinite(hi - lo) and (lo < hi or (allow_empty and lo == hi))):
            raise error(no, "'range: min max' with min < max and a finite width", value)
        return lo, hi

    inputs: list[InputVariable] = []
    outputs: list[OutputVariable] = []
    blocks: list[RuleBlock] = []
    for sec in sections:
        if sec.kind == "InputVariable":
            check_enabled(sec)
            in_range, in_lock = rng(sec), flag(sec, "lock-range")
            try:
                inputs.append(InputVariable(sec.name, in_range, tuple(sec.terms), lock_range=in_lock))
            except ValueError as exc:
                raise error(sec.line, "a valid input variable", str(exc)) from None
        elif sec.kind == "OutputVariable":
            check_enabled(sec)
            value, no = prop(sec, "defuzzifier", "none")
            parts = value.split()
            if not parts or parts[0] not in _DEFUZZ:
                raise error(no, f"'defuzzifier: {' | '.join(_DEFUZZ)} [resolution|type]'", value)
            method = _DEFUZZ[parts[0]]
            resolution = FLL_DEFAULT_RESOLUTION
            if method in ("wtaver", "wtsum"):
                if len(parts) > 1 and parts[1] not in ("TakagiSugeno", "Tsukamoto", "Automatic"):
                    raise error(no, "a weighted type TakagiSugeno, Tsukamoto or Automatic", parts[1])
            elif len(parts) > 1:
                try:
                    resolution = int(parts[1])
                except ValueError:
                    raise error(no, "an integer resolution after the defuzzifier", parts[1]) from None
                if not 2 <= resolution <= MAX_RESOLUTION:
                    raise error(no, f"a resolution from 2 to {MAX_RESOLUTION:,}", parts[1])
            agg_text, agg_no = prop(sec, "aggregation", "none")
            if agg_text != "none" and agg_text not in FL_SNORMS:
                raise error(agg_no, f"'aggregation: none | {' | '.join(FL_SNORMS)}'", agg_text)
            if agg_text == "none" and method not in ("wtaver", "wtsum"):
                raise error(agg_no, f"an aggregation for the {parts[0]} defuzzifier", agg_text)
            default_text, dno = prop(sec, "default", "nan")
            try:
                default = num(default_text)
            except ValueError:
                raise error(dno, "'default: number' (or nan)", default_text) from None
            out_range = rng(sec, allow_empty=method in ("wtaver", "wtsum"))
            hold, out_lock = flag(sec, "lock-previous"), flag(sec, "lock-range")
            try:
                outputs.append(
                    OutputVariable(
                        sec.name,
                        out_range,
                        tuple(sec.terms),
                        Defuzzifier(method, resolution, "midpoints"),
                        FL_SNORMS.get(agg_text, "max"),
                        default=default,
                        no_rule="hold" if hold else "default",
                        lock_range=out_lock,
                    )
                )
            except ValueError as exc:
                raise error(sec.line, "a valid output variable", str(exc)) from None
        else:
            check_enabled(sec)
            act, ano = prop(sec, "activation", "General")
            if act.split()[0] not in ("General", "none"):
                raise error(ano, "'activation: General' (other activation methods are not supported)", act)
            ops: list[str] = []
            for key, table in (
                ("conjunction", FL_TNORMS),
                ("disjunction", FL_SNORMS),
                ("implication", FL_TNORMS),
            ):
                value, no = prop(sec, key, "none")
                if value != "none" and value not in table:
                    raise error(no, f"'{key}: none | {' | '.join(table)}'", value)
                ops.append(table.get(value, "min" if table is FL_TNORMS else "max"))
            if not sec.rules:
                raise error(sec.line, "at least one 'rule:' in the RuleBlock")
            blocks.append(fl_block(sec.rules, ops, sec.name))
    if not blocks:
        raise error(max(1, len(text.splitlines())), "a RuleBlock with at least one rule")
    check_unique_names(error, [(v.name, v.line) for v in sections if v.kind != "RuleBlock"])
    return build_system(
        engine_name,
        inputs,
        outputs,
        blocks,
        source=fname,
        rule_lines=[v.rule_lines for v in sections if v.kind == "RuleBlock"],
        variable_lines={v.name: v.line for v in sections if v.kind != "RuleBlock"},
        fallback_line=sections[0].line if sections else 1,
    )


def read_fll(path: str | Path) -> FuzzySystem:
    """Read an ``.fll`` file (see :func:`loads_fll`)."""
    text, p = read_rule_text(path)
    return loads_fll(text, file=p)


def dumps_fll(system: FuzzySystem) -> str:
    """The ``.fll`` text of ``system``.

    Raises
    ------
    ValueError
        For what fuzzylite cannot hold: MATLAB's end-point sampling, the ``"raise"``
        no-rule policy, or complemented conclusions (MATLAB's negative output index).
    """
    lines = [f"Engine: {system.name}"]
    for v in system.inputs:
        lines += [
            f"InputVariable: {v.name}",
            "  enabled: true",
            f"  range: {fmt(v.range[0])} {fmt(v.range[1])}",
            f"  lock-range: {'true' if v.lock_range else 'false'}",
        ]
        lines += [f"  term: {t.name} {' '.join(term_params(t))}".rstrip() for t in v.terms]
    for o in system.outputs:
        d = o.defuzzifier
        if d.is_integral and d.sampling != "midpoints":
            raise ValueError(
                f".fll outputs are sampled at fuzzylite's midpoints; output {o.name!r} uses {d.sampling}"
            )
        if o.no_rule == "raise":
            raise ValueError(f".fll has no 'raise' no-rule policy (output {o.name!r})")
        if d.is_integral:
            defuzz = f"{_DEFUZZ_WRITE[d.method]} {d.resolution}"
            agg = _S_WRITE[o.aggregation]
        else:
            kinds = {t.is_function for t in o.terms}
            defuzz = f"{_DEFUZZ_WRITE[d.method]} {'TakagiSugeno' if kinds == {True} else 'Automatic'}"
            agg = "none"
        lines += [
            f"OutputVariable: {o.name}",
            "  enabled: true",
            f"  range: {fmt(o.range[0])} {fmt(o.range[1])}",
            f"  lock-range: {'true' if o.lock_range else 'false'}",
            f"  aggregation: {agg}",
            f"  defuzzifier: {defuzz}",
            f"  default: {fmt(o.default)}",
            f"  lock-previous: {'true' if o.no_rule == 'hold' else 'false'}",
        ]
        lines += [f"  term: {t.name} {' '.join(term_params(t))}".rstrip() for t in o.terms]
    for b in system.blocks:
        lines += [
            f"RuleBlock: {b.name}".rstrip(),
            "  enabled: true",
            f"  conjunction: {_T_WRITE[b.conjunction]}",
            f"  disjunction: {_S_WRITE[b.disjunction]}",
            f"  implication: {_T_WRITE[b.implication]}",
            "  activation: General",
        ]
        for r in b.rules:
            if any(c.complement for c in r.consequents):
                raise ValueError(".fll cannot hold complemented conclusions (MATLAB's negative output index)")
            lines.append(f"  rule: {format_rule(r)}")
    return "\n".join(lines) + "\n"


def write_fll(system: FuzzySystem, path: str | Path) -> Path:
    """Write ``system`` as an ``.fll`` file (see :func:`dumps_fll`)."""
    return write_rule_text(path, dumps_fll(system))
