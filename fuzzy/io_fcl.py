"""IEC 61131-7 Fuzzy Control Language (``.fcl``): read and write.

The reader takes the standard's blocks (``FUNCTION_BLOCK``, ``VAR_INPUT``/``VAR_OUTPUT``,
``FUZZIFY``, ``DEFUZZIFY``, ``RULEBLOCK``) with terms as point lists ``(x1, y1) (x2, y2)
...`` (piecewise linear, i.e. ``discrete``) or singletons ``value`` (``constant``), and
fuzzylite's dialect with named shapes (``TERM cold := Triangle 0 5 10;``), ``LOCK :
PREVIOUS, RANGE;`` and ``DEFAULT := nan | NC;`` (``NC``, no change, is the ``"hold"``
policy).  Comments ``// ...`` and ``(* ... *)`` are skipped; ``;`` ends a statement, a
line end does too.

Semantics follow fuzzylite, which also wrote the reference files: integral
defuzzifiers sample ``resolution`` midpoints (100, or fuzzytrack's extension
``RESOLUTION := n;`` inside ``DEFUZZIFY``), rules trigger above ``macheps`` and carry
conclusion hedges (:class:`fuzzy.RuleBlock`).  Methods: ``COG`` centroid, ``COA``
bisector, ``MM`` mean of maximum, ``LM``/``RM`` smallest/largest of maximum, ``COGS``
weighted average (singletons), ``COGSS`` weighted sum.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Final

from fuzzy.defuzz import Defuzzifier
from fuzzy.io_base import LineErrors, build_system, read_rule_text, write_rule_text
from fuzzy.io_text import (
    FL_TERMS,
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

__all__ = ["FCL_DEFAULT_RESOLUTION", "dumps_fcl", "loads_fcl", "read_fcl", "write_fcl"]

#: Samples of the integral defuzzifiers when a file gives no ``RESOLUTION``.
FCL_DEFAULT_RESOLUTION: Final[int] = 100

_T: Final[dict[str, str]] = {
    "MIN": "min",
    "PROD": "prod",
    "BDIF": "bounded_difference",
    "DPROD": "drastic_product",
    "EPROD": "einstein_product",
    "HPROD": "hamacher_product",
    "NMIN": "nilpotent_minimum",
}
_S: Final[dict[str, str]] = {
    "MAX": "max",
    "ASUM": "probor",
    "PROBOR": "probor",
    "BSUM": "bounded_sum",
    "DSUM": "drastic_sum",
    "ESUM": "einstein_sum",
    "HSUM": "hamacher_sum",
    "NMAX": "nilpotent_maximum",
    "NSUM": "normalized_sum",
    "SUM": "sum",
}
_METHODS: Final[dict[str, str]] = {
    "COG": "centroid",
    "COA": "bisector",
    "MM": "mom",
    "LM": "som",
    "RM": "lom",
    "COGS": "wtaver",
    "COGSS": "wtsum",
}
_T_WRITE: Final[dict[str, str]] = {v: k for k, v in _T.items()}
_S_WRITE: Final[dict[str, str]] = {v: k for k, v in _S.items() if k != "PROBOR"}
_M_WRITE: Final[dict[str, str]] = {v: k for k, v in _METHODS.items()}


def _statements(text: str) -> list[tuple[str, int]]:
    """Statements with their line numbers, comments removed."""
    # Blank out (* ... *) comments but keep their newlines, so line numbers stay right.
    text = re.sub(r"\(\*.*?\*\)", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
    out: list[tuple[str, int]] = []
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("//", 1)[0]
        for part in line.split(";"):
            part = part.strip()
            if part:
                out.append((part, no))
    return out


class _Var:
    def __init__(self, name: str, line: int) -> None:
        self.name = name
        self.line = line
        self.range: tuple[float, float] | None = None
        self.terms: list[Term] = []
        self.props: dict[str, tuple[str, int]] = {}


def loads_fcl(text: str, *, file: str | Path = "<string>") -> FuzzySystem:
    """Parse the text of an ``.fcl`` file.

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    fname = str(file)
    error = LineErrors(fname)
    at = error.at
    name = ""
    declared_in: list[str] = []
    declared_out: list[str] = []
    fuzzify: dict[str, _Var] = {}
    defuzzify: dict[str, _Var] = {}
    blocks: list[tuple[str, dict[str, tuple[str, int]], list[Rule], int]] = []
    mode = "top"
    current: _Var | None = None
    block_props: dict[str, tuple[str, int]] = {}
    block_rules: list[Rule] = []
    block_name = ""
    block_line = 0
    seen_block = False
    for stmt, no in _statements(text):
        upper = stmt.upper()
        word = upper.split()[0]
        if mode == "top":
            if word == "FUNCTION_BLOCK":
                name = stmt[len("FUNCTION_BLOCK") :].strip()
                seen_block = True
            elif word == "END_FUNCTION_BLOCK":
                mode = "done"
            elif not seen_block:
                raise error(no, "FUNCTION_BLOCK name", stmt)
            elif word in ("VAR_INPUT", "VAR_OUTPUT"):
                mode = word
            elif word in ("FUZZIFY", "DEFUZZIFY"):
                parts = stmt.split()
                if len(parts) != 2:
                    raise error(no, f"{word} variable_name", stmt)
                current = _Var(parts[1], no)
                (fuzzify if word == "FUZZIFY" else defuzzify)[parts[1]] = current
                mode = word
            elif word == "RULEBLOCK":
                block_name = stmt[len("RULEBLOCK") :].strip()
                block_props, block_rules, block_line = {}, [], no
                mode = "RULEBLOCK"
            else:
                raise error(
                    no, "VAR_INPUT, VAR_OUTPUT, FUZZIFY, DEFUZZIFY, RULEBLOCK or END_FUNCTION_BLOCK", stmt
                )
        elif mode in ("VAR_INPUT", "VAR_OUTPUT"):
            if word == "END_VAR":
                mode = "top"
                continue
            m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_.]*)\s*:\s*REAL(\s*RANGE.*)?", stmt, flags=re.I)
            if not m:
                raise error(no, "'name : REAL;'", stmt)
            (declared_in if mode == "VAR_INPUT" else declared_out).append(m.group(1))
        elif mode in ("FUZZIFY", "DEFUZZIFY"):
            assert current is not None
            if word == f"END_{mode}":
                mode = "top"
                continue
            if word == "RANGE":
                m = re.fullmatch(r"RANGE\s*:=\s*\(\s*(\S+)\s*\.\.\s*(\S+)\s*\)", stmt, flags=re.I)
                try:
                    current.range = (num(m.group(1)), num(m.group(2))) if m else None
                except ValueError:
                    current.range = None
                if current.range is None:
                    raise error(no, "'RANGE := (min .. max);'", stmt)
            elif word == "TERM":
                current.terms.append(_term(stmt, no, error))
            elif mode == "DEFUZZIFY" and word in ("METHOD", "ACCU", "DEFAULT", "LOCK", "RESOLUTION"):
                m = re.fullmatch(r"\w+\s*:?=?\s*(.*)", stmt)
                current.props[word] = ((m.group(1) if m else "").strip(), no)
            else:
                raise error(
                    no,
                    f"RANGE, TERM or END_{mode}"
                    + (", METHOD, ACCU, DEFAULT, LOCK" if mode == "DEFUZZIFY" else ""),
                    stmt,
                )
        elif mode == "RULEBLOCK":
            if word == "END_RULEBLOCK":
                blocks.append((block_name, block_props, block_rules, block_line))
                mode = "top"
                continue
            if word == "RULE":
                m = re.fullmatch(r"RULE\s+\S+\s*:\s*(.*)", stmt, flags=re.I | re.S)
                if not m:
                    raise error(no, "'RULE n : IF ... THEN ...;'", stmt)
                block_rules.append(parse_rule(m.group(1), at(no)))
            elif word in ("AND", "OR", "ACT", "ACCU"):
                m = re.fullmatch(r"\w+\s*:\s*(\w+)", stmt)
                if not m:
                    raise error(no, f"'{word} : METHOD;'", stmt)
                block_props[word] = (m.group(1).upper(), no)
            else:
                raise error(no, "AND, OR, ACT, ACCU, RULE or END_RULEBLOCK", stmt)
        else:
            raise error(no, "nothing after END_FUNCTION_BLOCK", stmt)
    if mode != "done":
        raise error(None, f"END_{mode if mode != 'top' else 'FUNCTION_BLOCK'} before the end of the file")

    block_accu = next((p["ACCU"] for _, p, _, _ in blocks if "ACCU" in p), None)
    inputs: list[InputVariable] = []
    for vname in declared_in:
        var = fuzzify.get(vname)
        if var is None:
            raise error(None, f"a FUZZIFY {vname} block for the declared input")
        if var.range is None:
            raise error(var.line, f"a RANGE for input {vname}")
        try:
            inputs.append(InputVariable(vname, var.range, tuple(var.terms)))
        except ValueError as exc:
            raise error(var.line, "a valid input variable", str(exc)) from None
    outputs: list[OutputVariable] = []
    for vname in declared_out:
        var = defuzzify.get(vname)
        if var is None:
            raise error(None, f"a DEFUZZIFY {vname} block for the declared output")
        method_text, mno = var.props.get("METHOD", ("COG", var.line))
        if method_text.upper() not in _METHODS:
            raise error(mno, f"METHOD : {' | '.join(_METHODS)}", method_text)
        method = _METHODS[method_text.upper()]
        accu_text, ano = var.props.get("ACCU", block_accu or ("MAX", var.line))
        if accu_text.upper() not in _S:
            raise error(ano, f"ACCU : {' | '.join(_S)}", accu_text)
        default_text, dno = var.props.get("DEFAULT", ("nan", var.line))
        parts = [p.strip() for p in default_text.split("|")]
        try:
            default = num(parts[0])
        except ValueError:
            raise error(dno, "'DEFAULT := number [| NC];'", default_text) from None
        hold = len(parts) > 1 and parts[1].upper() == "NC"
        lock_text, _ = var.props.get("LOCK", ("", var.line))
        locks = {p.strip().upper() for p in lock_text.split(",") if p.strip()}
        hold = hold or "PREVIOUS" in locks
        res_text, rno = var.props.get("RESOLUTION", (str(FCL_DEFAULT_RESOLUTION), var.line))
        try:
            resolution = int(res_text)
        except ValueError:
            raise error(rno, "'RESOLUTION := integer;'", res_text) from None
        weighted = method in ("wtaver", "wtsum")
        if var.range is None:
            if not weighted:
                raise error(var.line, f"a RANGE for output {vname}")
            var.range = (0.0, 0.0)
        try:
            outputs.append(
                OutputVariable(
                    vname,
                    var.range,
                    tuple(var.terms),
                    Defuzzifier(method, resolution, "midpoints"),
                    _S[accu_text.upper()],
                    default=default,
                    no_rule="hold" if hold else "default",
                    lock_range="RANGE" in locks,
                )
            )
        except ValueError as exc:
            raise error(var.line, "a valid output variable", str(exc)) from None
    rule_blocks: list[RuleBlock] = []
    for bname, props, rules, bline in blocks:
        ops: list[str] = []
        for key, table, default_op in (("AND", _T, "MIN"), ("OR", _S, "MAX"), ("ACT", _T, "MIN")):
            value, no = props.get(key, (default_op, bline))
            if value not in table:
                raise error(no, f"{key} : {' | '.join(table)}", value)
            ops.append(table[value])
        rule_blocks.append(fl_block(rules, ops, bname))
    return build_system(name, inputs, outputs, rule_blocks, source=fname)


def _term(stmt: str, no: int, error: LineErrors) -> Term:
    m = re.fullmatch(r"TERM\s+([A-Za-z_][A-Za-z0-9_.]*)\s*:=\s*(.+)", stmt, flags=re.I | re.S)
    if not m:
        raise error(no, "'TERM name := definition;'", stmt)
    tname, body = m.group(1), m.group(2).strip()
    if body.startswith("("):
        pairs = re.findall(r"\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)", body)
        rest = re.sub(r"\(\s*[^,()]+?\s*,\s*[^,()]+?\s*\)", "", body).strip()
        if not pairs or rest:
            raise error(no, "points '(x1, y1) (x2, y2) ...'", body)
        try:
            values = [num(v) for pair in pairs for v in pair]
        except ValueError:
            raise error(no, "numeric points", body) from None
        try:
            return Term(tname, "discrete", tuple(values))
        except ValueError as exc:
            raise error(no, "points in ascending x", f"{body} ({exc})") from None
    parts = body.split()
    if parts[0] == "Function":
        return fl_function(tname, body[len("Function") :], error.at(no))
    if len(parts) == 1:
        try:
            return Term(tname, "constant", (num(parts[0]),))
        except ValueError:
            raise error(no, "a singleton value, points or 'Type parameters'", body) from None
    if parts[0] not in FL_TERMS:
        raise error(no, f"a term type ({', '.join(FL_TERMS)})", parts[0])
    try:
        values = [num(v) for v in parts[1:]]
    except ValueError:
        raise error(no, f"numeric parameters for {parts[0]}", body) from None
    return fl_term(tname, parts[0], values, error.at(no))


def read_fcl(path: str | Path) -> FuzzySystem:
    """Read an ``.fcl`` file (see :func:`loads_fcl`)."""
    text, p = read_rule_text(path)
    return loads_fcl(text, file=p)


def dumps_fcl(system: FuzzySystem) -> str:
    """The ``.fcl`` text of ``system`` (fuzzylite's dialect for the named shapes).

    Raises
    ------
    ValueError
        For what the format cannot hold: MATLAB's end-point sampling, the ``"raise"``
        no-rule policy, complemented conclusions, input ``lock_range``.
    """
    lines = [f"FUNCTION_BLOCK {system.name}".rstrip(), "", "VAR_INPUT"]
    lines += [f"  {v.name}: REAL;" for v in system.inputs]
    lines += ["END_VAR", "", "VAR_OUTPUT"]
    lines += [f"  {o.name}: REAL;" for o in system.outputs]
    lines += ["END_VAR", ""]
    for v in system.inputs:
        if v.lock_range:
            raise ValueError(f".fcl cannot hold lock_range on input {v.name!r}")
        lines += [f"FUZZIFY {v.name}", f"  RANGE := ({fmt(v.range[0])} .. {fmt(v.range[1])});"]
        lines += [f"  TERM {t.name} := {' '.join(term_params(t))};" for t in v.terms]
        lines += ["END_FUZZIFY", ""]
    for o in system.outputs:
        d = o.defuzzifier
        if d.is_integral and d.sampling != "midpoints":
            raise ValueError(f".fcl outputs are sampled at midpoints; output {o.name!r} uses {d.sampling}")
        if o.no_rule == "raise":
            raise ValueError(f".fcl has no 'raise' no-rule policy (output {o.name!r})")
        lines += [f"DEFUZZIFY {o.name}", f"  RANGE := ({fmt(o.range[0])} .. {fmt(o.range[1])});"]
        lines += [f"  TERM {t.name} := {' '.join(term_params(t))};" for t in o.terms]
        lines += [f"  METHOD : {_M_WRITE[d.method]};", f"  ACCU : {_S_WRITE[o.aggregation]};"]
        if d.is_integral:
            lines.append(f"  RESOLUTION := {d.resolution};")
        lines.append(f"  DEFAULT := {fmt(o.default)}{' | NC' if o.no_rule == 'hold' else ''};")
        if o.lock_range:
            lines.append("  LOCK : RANGE;")
        lines += ["END_DEFUZZIFY", ""]
    for b in system.blocks:
        lines += [
            f"RULEBLOCK {b.name}".rstrip(),
            f"  AND : {_T_WRITE[b.conjunction]};",
            f"  OR : {_S_WRITE[b.disjunction]};",
            f"  ACT : {_T_WRITE[b.implication]};",
        ]
        for k, r in enumerate(b.rules, start=1):
            if any(c.complement for c in r.consequents):
                raise ValueError(".fcl cannot hold complemented conclusions (MATLAB's negative output index)")
            lines.append(f"  RULE {k} : {format_rule(r, upper=True)};")
        lines += ["END_RULEBLOCK", ""]
    lines.append("END_FUNCTION_BLOCK")
    return "\n".join(lines) + "\n"


def write_fcl(system: FuzzySystem, path: str | Path) -> Path:
    """Write ``system`` as an ``.fcl`` file (see :func:`dumps_fcl`)."""
    return write_rule_text(path, dumps_fcl(system))
