"""IEC 61131-7 Fuzzy Control Language (``.fcl``): read and write.

The reader takes the standard's blocks (``FUNCTION_BLOCK``, ``VAR_INPUT``/``VAR_OUTPUT``,
``FUZZIFY``, ``DEFUZZIFY``, ``RULEBLOCK``) with terms as point lists ``(x1, y1) (x2, y2)
...`` (piecewise linear, i.e. ``discrete``) or singletons ``value`` (``constant``), and
fuzzylite's dialect with named shapes (``TERM cold := Triangle 0 5 10;``), ``LOCK :
PREVIOUS, RANGE;`` and ``DEFAULT := nan | NC;`` (``NC``, no change, is the ``"hold"``
policy).  Comments ``// ...``, ``(* ... *)`` and ``/* ... */`` are skipped (an unclosed
one is an error naming its line); ``;`` ends a statement, a line end does too.

Two dialects, two sets of semantics (:func:`parse_fcl` returns which conventions it
applied, one line each):

* fuzzylite (the default; it wrote the reference files): integral defuzzifiers sample
  ``resolution`` midpoints (100, or fuzzytrack's extension ``RESOLUTION := n;`` inside
  ``DEFUZZIFY``), rules trigger above ``macheps`` and carry conclusion hedges
  (:class:`fuzzy.RuleBlock`), ``OR`` is ``MAX`` unless given, ``ACCU`` is ``MAX`` unless given.
* jFuzzyLogic (chosen when a file uses ``/* */`` comments, its shape names ``TRIAN``,
  ``TRAPE``, ``GAUSS``, ``GBELL``, ``SIGM``, or leaves out a ``RANGE``): a missing
  ``RANGE`` is the union of the terms' supports (jFuzzyLogic's ``estimateUniverse``:
  points ``x1 .. xn``, ``TRIAN a b c`` ``a .. c``, ``TRAPE`` ``a .. d``, a singleton its value,
  ``GBELL a b m`` ``m -+ a 999^(1/2b)``, ``SIGM g c`` ``c -+ 9/|g|``); ``AND`` and ``OR`` come
  in jFuzzyLogic's De Morgan pairs, the last one given setting both (``MIN``/``MAX``,
  ``PROD``/``ASUM``, ``BDIF``/``BSUM``); ``ACCU`` is ``SUM`` unless given (jFuzzyLogic's
  ``RuleBlock`` default); integral defuzzifiers sample 1,000 points ``min + i (max -
  min) / 1000``, ``i = 0 .. 999`` (``Defuzzifier(sampling="left")``,
  jFuzzyLogic's ``DefuzzifierContinuous``); any strength above 0 fires.

Methods: ``COG`` centroid, ``COA`` bisector, ``MM`` mean of maximum, ``LM``/``RM``
smallest/largest of maximum, ``COGS`` weighted average (singletons), ``COGSS`` weighted sum.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Final, Literal

from fuzzy.defuzz import MAX_RESOLUTION, Defuzzifier
from fuzzy.io_base import LineErrors, build_system, cut, read_rule_text, write_rule_text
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

__all__ = [
    "FCL_DEFAULT_RESOLUTION",
    "JFUZZYLOGIC_RESOLUTION",
    "Dialect",
    "dumps_fcl",
    "loads_fcl",
    "parse_fcl",
    "read_fcl",
    "write_fcl",
]

#: Samples of the integral defuzzifiers when a file gives no ``RESOLUTION``.
FCL_DEFAULT_RESOLUTION: Final[int] = 100

#: jFuzzyLogic's ``DefuzzifierContinuous.DEFAULT_NUMBER_OF_POINTS``.
JFUZZYLOGIC_RESOLUTION: Final[int] = 1000

Dialect = Literal["auto", "fuzzylite", "jfuzzylogic"]

#: jFuzzyLogic shape name -> (kind, parameter count, permutation into fuzzytrack order).
_JFL_SHAPES: Final[dict[str, tuple[str, int, tuple[int, ...]]]] = {
    "TRIAN": ("trimf", 3, (0, 1, 2)),
    "TRAPE": ("trapmf", 4, (0, 1, 2, 3)),
    "GAUSS": ("gaussmf", 2, (1, 0)),  # GAUSS mean stdev -> gaussmf [sigma c]
    "GBELL": ("gbellmf", 3, (0, 1, 2)),  # GBELL a b mean -> gbellmf [a b c]
    "SIGM": ("sigmf", 2, (0, 1)),  # SIGM gain center -> sigmf [a c]
}
# jFuzzyLogic's RuleBlock: either connective sets the De Morgan pair.
_JFL_AND_PAIRS: Final[dict[str, tuple[str, str]]] = {
    "MIN": ("MIN", "MAX"),
    "PROD": ("PROD", "ASUM"),
    "BDIF": ("BDIF", "BSUM"),
}
_JFL_OR_PAIRS: Final[dict[str, tuple[str, str]]] = {o: (a, o) for a, o in _JFL_AND_PAIRS.values()}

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


_COMMENT_START = re.compile(r"\(\*|/\*|//")


def _strip_comments(text: str, error: LineErrors) -> tuple[str, bool]:
    """The text with comments blanked (newlines kept); True when a ``/* */`` comment was seen.

    One left-to-right pass (linear time, however many comments are left open).
    """
    parts: list[str] = []
    pos = 0
    c_style = False
    while True:
        m = _COMMENT_START.search(text, pos)
        if m is None:
            parts.append(text[pos:])
            break
        parts.append(text[pos : m.start()])
        opener = m.group(0)
        if opener == "//":
            end = text.find("\n", m.end())
            end = len(text) if end < 0 else end
            pos = end
            continue
        closer = "*)" if opener == "(*" else "*/"
        end = text.find(closer, m.end())
        if end < 0:
            line = text.count("\n", 0, m.start()) + 1
            raise error(line, f"'{closer}' closing the comment opened here", opener)
        c_style = c_style or opener == "/*"
        parts.append("\n" * text.count("\n", m.start(), end))
        pos = end + 2
    return "".join(parts), c_style


def _statements(text: str) -> list[tuple[str, int]]:
    """Statements with their line numbers (comments already removed)."""
    out: list[tuple[str, int]] = []
    for no, line in enumerate(text.splitlines(), start=1):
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
        self.supports: list[tuple[float, float] | None] = []
        self.props: dict[str, tuple[str, int]] = {}


def loads_fcl(text: str, *, file: str | Path = "<string>", dialect: Dialect = "auto") -> FuzzySystem:
    """Parse the text of an ``.fcl`` file (see :func:`parse_fcl`).

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    return parse_fcl(text, file=file, dialect=dialect)[0]


def _jfl_dialect(text: str, c_comments: bool) -> bool:
    """True when the text reads as jFuzzyLogic's FCL (see the module docstring)."""
    if c_comments or re.search(r":=\s*(TRIAN|TRAPE|GAUSS|GBELL|SIGM)\b", text, flags=re.I):
        return True
    blocks = re.findall(r"\b(?:DE)?FUZZIFY\b(.*?)\bEND_(?:DE)?FUZZIFY\b", text, flags=re.I | re.S)
    return any(not re.search(r"\bRANGE\b", b, flags=re.I) for b in blocks)


def parse_fcl(
    text: str, *, file: str | Path = "<string>", dialect: Dialect = "auto"
) -> tuple[FuzzySystem, tuple[str, ...]]:
    """Parse the text of an ``.fcl`` file; also the conventions applied, one line each.

    Parameters
    ----------
    text : str
        The file's text.
    file : str or Path
        Named in errors.
    dialect : {'auto', 'fuzzylite', 'jfuzzylogic'}
        Whose semantics to apply; ``auto`` picks jFuzzyLogic's when the file uses one of
        its features (module docstring), fuzzylite's otherwise.

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    fname = str(file)
    error = LineErrors(fname)
    at = error.at
    text, c_comments = _strip_comments(text, error)
    jfl = dialect == "jfuzzylogic" or (dialect == "auto" and _jfl_dialect(text, c_comments))
    conventions: list[str] = []
    if jfl:
        conventions.append(
            "jFuzzyLogic dialect: " + ("requested" if dialect == "jfuzzylogic" else "detected")
        )
    name = ""
    declared_in: list[str] = []
    declared_out: list[str] = []
    declared_line: dict[str, int] = {}
    last_line = 1
    fuzzify: dict[str, _Var] = {}
    defuzzify: dict[str, _Var] = {}
    blocks: list[tuple[str, dict[str, tuple[str, int]], list[Rule], int]] = []
    rule_lines: list[list[int]] = []
    block_lines: list[int] = []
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
        last_line = no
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
                blocks_of = fuzzify if word == "FUZZIFY" else defuzzify
                if parts[1] in blocks_of:
                    raise error(no, f"one {word} block per variable (line {blocks_of[parts[1]].line})", stmt)
                blocks_of[parts[1]] = current
                mode = word
            elif word == "RULEBLOCK":
                block_name = stmt[len("RULEBLOCK") :].strip()
                block_props, block_rules, block_line, block_lines = {}, [], no, []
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
            if m.group(1) in declared_line:
                raise error(no, f"a variable not declared before (line {declared_line[m.group(1)]})", stmt)
            declared_line[m.group(1)] = no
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
                term, support = _term(stmt, no, error, jfl)
                current.terms.append(term)
                current.supports.append(support)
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
                if not block_rules:
                    raise error(block_line, "at least one RULE in the RULEBLOCK")
                blocks.append((block_name, block_props, block_rules, block_line))
                rule_lines.append(block_lines)
                mode = "top"
                continue
            if word == "RULE":
                m = re.fullmatch(r"RULE\s+\S+\s*:\s*(.*)", stmt, flags=re.I | re.S)
                if not m:
                    raise error(no, "'RULE n : IF ... THEN ...;'", stmt)
                block_rules.append(parse_rule(m.group(1), at(no)))
                block_lines.append(no)
            elif word in ("AND", "OR", "ACT", "ACCU"):
                m = re.fullmatch(r"\w+\s*:\s*(\w+)", stmt)
                if not m:
                    raise error(no, f"'{word} : METHOD;'", stmt)
                block_props[word] = (m.group(1).upper(), no)
                if jfl and word in ("AND", "OR"):
                    pairs = _JFL_AND_PAIRS if word == "AND" else _JFL_OR_PAIRS
                    if m.group(1).upper() not in pairs:
                        raise error(no, f"{word} : {' | '.join(pairs)} (jFuzzyLogic's pairs)", m.group(1))
                    and_op, or_op = pairs[m.group(1).upper()]
                    block_props["AND"], block_props["OR"] = (and_op, no), (or_op, no)
                    conventions.append(
                        f"line {no}: {word} : {m.group(1).upper()} sets AND : {and_op} and OR : {or_op} "
                        "(jFuzzyLogic's De Morgan pair)"
                    )
            else:
                raise error(no, "AND, OR, ACT, ACCU, RULE or END_RULEBLOCK", stmt)
        else:
            raise error(no, "nothing after END_FUNCTION_BLOCK", stmt)
    if mode != "done":
        raise error(
            last_line, f"END_{mode if mode != 'top' else 'FUNCTION_BLOCK'} before the end of the file"
        )
    if not blocks:
        raise error(last_line, "a RULEBLOCK with at least one RULE")

    block_accu = next((p["ACCU"] for _, p, _, _ in blocks if "ACCU" in p), None)
    if block_accu is None and jfl:
        block_accu = ("SUM", blocks[0][3])
        if any("ACCU" not in v.props for v in defuzzify.values()):
            conventions.append("no ACCU given: SUM (jFuzzyLogic's default)")
    for vname, defined, what in (
        *((n, fuzzify, "FUZZIFY") for n in declared_in),
        *((n, defuzzify, "DEFUZZIFY") for n in declared_out),
    ):
        if vname not in defined:
            raise error(declared_line[vname], f"a {what} {vname} block for the variable declared here")
        var = defined[vname]
        if var.range is None and jfl:
            var.range = _derived_range(var, error)
            if var.range is not None:
                conventions.append(
                    f"line {var.line}: {vname} has no RANGE: {fmt(var.range[0])} .. {fmt(var.range[1])} "
                    "from its terms (jFuzzyLogic)"
                )
        if var.range is not None and not math.isfinite(var.range[1] - var.range[0]):
            raise error(var.line, f"a RANGE of {vname} with a finite width", f"{var.range}")
    inputs: list[InputVariable] = []
    for vname in declared_in:
        var = fuzzify[vname]
        if var.range is None:
            raise error(var.line, f"a RANGE for input {vname}")
        try:
            inputs.append(InputVariable(vname, var.range, tuple(var.terms)))
        except ValueError as exc:
            raise error(var.line, "a valid input variable", str(exc)) from None
    outputs: list[OutputVariable] = []
    for vname in declared_out:
        var = defuzzify[vname]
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
        default_resolution = JFUZZYLOGIC_RESOLUTION if jfl else FCL_DEFAULT_RESOLUTION
        res_text, rno = var.props.get("RESOLUTION", (str(default_resolution), var.line))
        try:
            resolution = int(res_text)
        except ValueError:
            raise error(rno, "'RESOLUTION := integer;'", res_text) from None
        if not 2 <= resolution <= MAX_RESOLUTION:
            raise error(rno, f"a RESOLUTION from 2 to {MAX_RESOLUTION:,}", res_text)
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
                    Defuzzifier(method, resolution, "left" if jfl else "midpoints"),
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
        block = fl_block(rules, ops, bname)
        if jfl:  # jFuzzyLogic fires any strength above 0 and has no conclusion hedges to carry
            block = dataclasses.replace(block, activation_threshold=0.0, carry_hedges=False)
        rule_blocks.append(block)
    if jfl and any(o.defuzzifier.is_integral for o in outputs):
        conventions.append(
            f"integral defuzzifiers sample {JFUZZYLOGIC_RESOLUTION:,} points from min, max excluded "
            "(jFuzzyLogic); any strength above 0 fires"
        )
    system = build_system(
        name,
        inputs,
        outputs,
        rule_blocks,
        source=fname,
        rule_lines=rule_lines,
        variable_lines={
            **{v: f.line for v, f in fuzzify.items()},
            **{v: d.line for v, d in defuzzify.items()},
        },
        fallback_line=last_line,
    )
    return system, tuple(conventions)


def _derived_range(var: _Var, error: LineErrors) -> tuple[float, float] | None:
    """jFuzzyLogic's universe of a variable without RANGE: the union of its terms' supports."""
    lows, highs = [], []
    for term, support in zip(var.terms, var.supports, strict=True):
        if support is None:
            raise error(var.line, f"a RANGE for {var.name} (the support of term {term.name!r} is unbounded)")
        lows.append(support[0])
        highs.append(support[1])
    if not lows:
        return None
    lo, hi = min(lows), max(highs)
    if not lo < hi:
        raise error(var.line, f"a RANGE for {var.name} (its terms span {fmt(lo)} .. {fmt(hi)})")
    return lo, hi


_POINT = re.compile(r"\(([^()]*)\)")


def _term(stmt: str, no: int, error: LineErrors, jfl: bool) -> tuple[Term, tuple[float, float] | None]:
    """The term of a ``TERM`` statement and its support (None: unbounded or unknown)."""
    m = re.fullmatch(r"TERM\s+([A-Za-z_][A-Za-z0-9_.]*)\s*:=\s*(.+)", stmt, flags=re.I | re.S)
    if not m:
        raise error(no, "'TERM name := definition;'", stmt)
    tname, body = m.group(1), m.group(2).strip()
    if body.startswith("("):
        # Points "(x, y)": one regex pass for the pairs, one for what is left (linear time).
        pairs = [p.split(",") for p in _POINT.findall(body)]
        rest = _POINT.sub("", body).strip()
        if not pairs or rest or any(len(p) != 2 for p in pairs):
            raise error(no, "points '(x1, y1) (x2, y2) ...'", body)
        try:
            values = [num(v) for pair in pairs for v in pair]
        except ValueError:
            raise error(no, "numeric points", body) from None
        try:
            term = Term(tname, "discrete", tuple(values))
        except ValueError as exc:
            raise error(no, "points in ascending x", f"{body} ({exc})") from None
        return term, (values[0], values[-2])
    parts = body.split()
    if parts[0] == "Function":
        return fl_function(tname, body[len("Function") :], error.at(no)), None
    if len(parts) == 1:
        try:
            value = num(parts[0])
            return Term(tname, "constant", (value,)), (value, value)
        except ValueError:
            raise error(no, "a singleton value, points or 'Type parameters'", body) from None
    shape = parts[0].upper()
    if jfl and shape in _JFL_SHAPES:
        kind, count, order = _JFL_SHAPES[shape]
        try:
            values = [num(v) for v in parts[1:]]
        except ValueError:
            raise error(no, f"numeric parameters for {cut(shape)}", body) from None
        if len(values) != count:
            raise error(no, f"{count} parameters for {shape}", body)
        try:
            term = Term(tname, kind, tuple(values[i] for i in order))
        except ValueError as exc:
            raise error(no, f"valid parameters for {shape}", f"{body} ({exc})") from None
        return term, _jfl_support(shape, values)
    if parts[0] not in FL_TERMS:
        names = [*FL_TERMS, *(_JFL_SHAPES if jfl else ())]
        raise error(no, f"a term type ({', '.join(names)})", parts[0])
    try:
        values = [num(v) for v in parts[1:]]
    except ValueError:
        raise error(no, f"numeric parameters for {cut(parts[0])}", body) from None
    term = fl_term(tname, parts[0], values, error.at(no))
    support = (values[0], values[-1]) if parts[0] in ("Triangle", "Trapezoid") else None
    return term, support


def _jfl_support(shape: str, v: list[float]) -> tuple[float, float] | None:
    """jFuzzyLogic's ``estimateUniverse`` of one shape (None where fuzzytrack does not derive it)."""
    if shape == "TRIAN":
        return v[0], v[2]
    if shape == "TRAPE":
        return v[0], v[3]
    if shape == "GBELL":  # membership 1/1000 at m -+ a 999^(1/2b)
        delta = 999.0 ** (1.0 / (2.0 * v[1])) * v[0]
        return v[2] - delta, v[2] + delta
    if shape == "SIGM":
        return v[1] - 9.0 / abs(v[0]), v[1] + 9.0 / abs(v[0])
    return None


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
