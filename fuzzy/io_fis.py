"""MATLAB Fuzzy Logic Toolbox ``.fis`` files: read and write.

Semantics of a ``.fis`` file are MATLAB's: the integral defuzzifiers sample the output
range at 101 points including both ends (``Defuzzifier(sampling="endpoints",
resolution=101)``), and where no rule fires the output is the middle of its range
(MATLAB's ``evalfis`` warns and returns the mean of the range).

Rules are MATLAB's numeric lines ``in1 in2 ..., out1 out2 ... (weight) : connection``
(``connection`` 1 for AND, 2 for OR; index 0 for "not used", negative for NOT).  The
fractional hedge codes fuzzylite writes into the same numbers are read too: ``.01``
seldom, ``.05`` somewhat, ``.2`` very, ``.3`` extremely, ``.4`` very very, ``.99`` any;
so are fuzzylite's extra membership functions (``rampmf``, ``concavemf``, ``cosinemf``,
``spikemf``, ``rectmf``, ``discretemf``, ``binarymf``), its ``Type='hybrid'``/
``'tsukamoto'`` and its ``# RuleBlock`` separators.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from fuzzy.defuzz import INTEGRAL_METHODS, Defuzzifier
from fuzzy.io_base import LineErrors, build_system, check_unique_names, read_rule_text, write_rule_text
from fuzzy.io_text import num
from fuzzy.model import (
    Conclusion,
    Connective,
    Expression,
    InputVariable,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
)
from fuzzy.system import FuzzySystem
from fuzzy.terms import MF_KINDS, Term

__all__ = ["MATLAB_RESOLUTION", "dumps_fis", "loads_fis", "parse_fis", "read_fis", "write_fis"]

#: MATLAB evaluates integral defuzzifiers on this many points, both ends included.
MATLAB_RESOLUTION: Final[int] = 101

_MF_NAMES: Final[dict[str, str]] = {
    "trimf": "trimf",
    "trapmf": "trapmf",
    "gaussmf": "gaussmf",
    "gauss2mf": "gauss2mf",
    "gbellmf": "gbellmf",
    "sigmf": "sigmf",
    "dsigmf": "dsigmf",
    "psigmf": "psigmf",
    "pimf": "pimf",
    "smf": "smf",
    "zmf": "zmf",
    "constant": "constant",
    "linear": "linear",
    "rampmf": "ramp",
    "concavemf": "concave",
    "cosinemf": "cosine",
    "spikemf": "spike",
    "rectmf": "rectangle",
    "discretemf": "discrete",
    "binarymf": "binary",
}
_MF_WRITE: Final[dict[str, str]] = {v: k for k, v in _MF_NAMES.items()}
_T_READ: Final[dict[str, str]] = {
    "min": "min",
    "prod": "prod",
    "bounded_difference": "bounded_difference",
    "drastic_product": "drastic_product",
    "einstein_product": "einstein_product",
    "hamacher_product": "hamacher_product",
    "nilpotent_minimum": "nilpotent_minimum",
}
_S_READ: Final[dict[str, str]] = {
    "max": "max",
    "probor": "probor",
    "sum": "sum",
    "bounded_sum": "bounded_sum",
    "drastic_sum": "drastic_sum",
    "einstein_sum": "einstein_sum",
    "hamacher_sum": "hamacher_sum",
    "nilpotent_maximum": "nilpotent_maximum",
    "normalized_sum": "normalized_sum",
    "unbounded_sum": "sum",
}
_HEDGE_CODES: Final[dict[int, tuple[str, ...]]] = {
    1: ("seldom",),
    5: ("somewhat",),
    20: ("very",),
    30: ("extremely",),
    40: ("very", "very"),
    99: ("any",),
}
_HEDGE_WRITE: Final[dict[tuple[str, ...], float]] = {v: k / 100.0 for k, v in _HEDGE_CODES.items()}


def _fmt(v: float) -> str:
    if math.isinf(v):
        return "Inf" if v > 0 else "-Inf"
    if math.isnan(v):
        return "NaN"
    return repr(float(v)) if v != int(v) or abs(v) >= 1e16 else str(int(v))


@dataclass
class _Section:
    name: str
    line: int
    keys: dict[str, tuple[str, int]] = field(default_factory=dict)
    rows: list[tuple[str, int]] = field(default_factory=list)


class _Reader:
    def __init__(self, text: str, file: str) -> None:
        self.file = file
        self.error = LineErrors(file)
        self.sections: list[_Section] = []
        #: Conventions the reader applied to make sense of the file, one line each.
        self.conventions: list[str] = []
        current: _Section | None = None
        for no, raw in enumerate(text.splitlines(), start=1):
            line = raw.strip()
            if not line:
                continue
            if line.startswith(("#", "%")):
                m = re.match(r"#\s*RuleBlock\b\s*(.*)$", line)
                if m and current is not None and current.name == "Rules":
                    current.rows.append((f"#BLOCK {m.group(1).strip()}", no))
                continue
            m = re.fullmatch(r"\[([A-Za-z]+[0-9]*)\]", line)
            if m:
                if any(sec.name == m.group(1) for sec in self.sections):
                    raise self.error(no, f"one [{m.group(1)}] section", line)
                current = _Section(m.group(1), no)
                self.sections.append(current)
                continue
            if current is None:
                raise self.error(no, "a section header such as [System]", line)
            if current.name == "Rules":
                current.rows.append((line, no))
                continue
            if "=" not in line:
                raise self.error(no, "Key=Value", line)
            key, value = line.split("=", 1)
            if key.strip() in current.keys:
                raise self.error(no, f"one {key.strip()}=... in [{current.name}]", line)
            current.keys[key.strip()] = (value.strip(), no)

    def section(self, name: str, asked_at: int | None = None) -> _Section:
        """The section ``[name]``; ``asked_at`` is the line whose count implies it."""
        for s in self.sections:
            if s.name == name:
                return s
        last = max((no for s in self.sections for _, no in (*s.keys.values(), *s.rows)), default=1)
        raise self.error(asked_at or last, f"a [{name}] section")

    def get(self, sec: _Section, key: str, default: str | None = None) -> tuple[str, int]:
        if key in sec.keys:
            return sec.keys[key]
        if default is not None:
            return default, sec.line
        raise self.error(sec.line, f"{key}=... in [{sec.name}]")

    def string(self, sec: _Section, key: str, default: str | None = None) -> str:
        value, no = self.get(sec, key, default)
        m = re.fullmatch(r"'(.*)'", value)
        if m:
            return m.group(1)
        if default is not None and value == default:
            return value
        raise self.error(no, f"{key}='text'", value)

    def integer(self, sec: _Section, key: str, limit: int = 10_000) -> int:
        value, no = self.get(sec, key)
        try:
            n = int(value)
        except ValueError:
            raise self.error(no, f"{key}=<integer>", value) from None
        if not 0 <= n <= limit:
            raise self.error(no, f"{key} from 0 to {limit:,}", value)
        return n

    def vector(self, value: str, no: int, what: str) -> list[float]:
        m = re.fullmatch(r"\[(.*)\]", value.strip())
        if not m:
            raise self.error(no, f"{what} as [numbers]", value)
        values: list[float] = []
        for t in m.group(1).replace(",", " ").split():
            try:
                values.append(num(t))
                continue
            except ValueError:
                pass
            v = _matlab_constant(t)
            if v is None:
                raise self.error(no, f"{what} as [numbers]", value)
            self.conventions.append(f"line {no}: {t} read as MATLAB's expression = {v!r}")
            values.append(v)
        return values


def _matlab_constant(text: str) -> float | None:
    """A constant expression MATLAB's readfis evaluates (``-pi/4``, ``2*pi``); None otherwise."""
    if len(text) > 64:
        return None
    try:
        value = float(Term("expr", "function", (), formula=text).evaluate_formula({}))
    except (ValueError, TypeError, SyntaxError, RecursionError, ZeroDivisionError):
        return None
    return value if math.isfinite(value) else None


_MF_LINE = re.compile(r"'([^']*)'\s*:\s*'([^']*)'\s*,\s*(\[.*\])")


def _read_variable(
    rd: _Reader, sec: _Section, is_output: bool
) -> tuple[str, tuple[float, float], list[Term]]:
    name = rd.string(sec, "Name")
    value, no = rd.get(sec, "Range")
    rng = rd.vector(value, no, "Range")
    range_line = no
    if len(rng) != 2 or not (math.isfinite(rng[1] - rng[0]) and rng[0] <= rng[1]):
        raise rd.error(no, "Range=[min max] with min < max and a finite width", value)
    count = rd.integer(sec, "NumMFs")
    terms: list[Term] = []
    for k in range(1, count + 1):
        value, no = rd.get(sec, f"MF{k}")
        m = _MF_LINE.fullmatch(value)
        if not m:
            raise rd.error(no, f"MF{k}='name':'type',[params]", value)
        tname, mf, params_text = m.groups()
        if mf == "function":  # fuzzylite's formula term: MF1='fx':'function',[sin(x)/x]
            try:
                terms.append(Term(tname, "function", (), formula=params_text.strip()[1:-1].strip()))
            except ValueError as exc:
                raise rd.error(
                    no, "a formula of numbers, variables, + - * / ^ and functions", str(exc)
                ) from None
            continue
        if mf not in _MF_NAMES:
            raise rd.error(no, f"a membership function type ({', '.join(_MF_NAMES)})", mf)
        if not tname.strip():
            raise rd.error(no, f"a term name in MF{k}='name':'type',[params]", value)
        params = rd.vector(params_text, no, f"MF{k} parameters")
        kind_ = _MF_NAMES[mf]
        height = 1.0
        expected = MF_KINDS[kind_][1] if kind_ in MF_KINDS else None
        if kind_ == "constant":
            expected = 1
        if expected is not None and len(params) > expected and not any(params[expected:]):
            # Old MATLAB files store every variable's parameters as rows of one matrix, padded
            # with zeros to the longest row; MATLAB's readfis keeps only the shape's own count.
            rd.conventions.append(
                f"line {no}: MF{k} {mf} has {len(params) - expected} trailing zero parameters: "
                "MATLAB's padding, dropped"
            )
            params = params[:expected]
        if kind_ == "discrete" and len(params) % 2 == 1:
            height = params.pop()
        elif expected is not None and len(params) == expected + 1:
            height = params.pop()
        try:
            terms.append(Term(tname, kind_, tuple(params), height))
        except ValueError as exc:
            raise rd.error(no, f"valid parameters for {mf}", f"{params_text} ({exc})") from None
    # A Sugeno output never samples its range, so fuzzylite's exports may give min == max.
    if rng[0] == rng[1] and not (is_output and terms and all(t.is_function for t in terms)):
        raise rd.error(range_line, "Range=[min max] with min < max", value)
    return name, (rng[0], rng[1]), terms


def _proposition_code(code: float, var: str, terms: list[Term], rd: _Reader, no: int) -> Proposition | None:
    if code == 0:
        return None
    mag = abs(code)
    index = math.floor(mag + 1e-9)
    frac = round((mag - index) * 100)
    hedges: tuple[str, ...] = ()
    if frac:
        if frac not in _HEDGE_CODES:
            raise rd.error(no, "a term index (a fraction .01/.05/.2/.3/.4/.99 codes a hedge)", str(code))
        hedges = _HEDGE_CODES[frac]
    if index == 0 and hedges == ("any",) and code > 0:
        return Proposition(var, "", ("any",))  # fuzzylite writes 'x is any' as 0.99
    if not 1 <= index <= len(terms):
        raise rd.error(no, f"a term index of {var!r} between 1 and {len(terms)} (or 0)", str(code))
    if code < 0:
        hedges = ("not", *hedges)
    return Proposition(var, terms[index - 1].name, hedges)


def parse_fis(text: str, *, file: str | Path = "<string>") -> tuple[FuzzySystem, tuple[str, ...]]:
    """Parse the text of a ``.fis`` file; also the conventions applied (one line each).

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    fname = str(file)
    rd = _Reader(text, fname)
    system = rd.section("System")
    name = rd.string(system, "Name", "fis")
    kind_text = rd.string(system, "Type", "mamdani").lower()
    if kind_text not in ("mamdani", "sugeno", "hybrid", "tsukamoto"):
        raise rd.error(system.keys.get("Type", ("", system.line))[1], "Type='mamdani' or 'sugeno'", kind_text)
    kind = "sugeno" if kind_text in ("sugeno", "tsukamoto") else "mamdani"
    n_in = rd.integer(system, "NumInputs")
    n_out = rd.integer(system, "NumOutputs")

    def norm(key: str, table: dict[str, str], default: str) -> str:
        value = rd.string(system, key, f"'{default}'")
        value = value.strip("'") or default
        if value not in table:
            raise rd.error(system.keys[key][1], f"{key} one of {', '.join(table)}", value)
        return table[value]

    and_m = norm("AndMethod", _T_READ, "min")
    or_m = norm("OrMethod", _S_READ, "max")
    imp = (
        norm("ImpMethod", _T_READ, "min")
        if rd.string(system, "ImpMethod", "'min'").strip("'") != "none"
        else "min"
    )
    agg_text = rd.string(system, "AggMethod", "'max'").strip("'")
    agg = _S_READ.get(agg_text, "max") if agg_text not in ("", "none") else "max"
    if agg_text not in ("", "none") and agg_text not in _S_READ:
        raise rd.error(system.keys["AggMethod"][1], f"AggMethod one of {', '.join(_S_READ)}", agg_text)
    defuzz = rd.string(system, "DefuzzMethod", "'centroid'").strip("'")
    if defuzz not in (*INTEGRAL_METHODS, "wtaver", "wtsum"):
        raise rd.error(
            system.keys["DefuzzMethod"][1],
            "DefuzzMethod one of centroid, bisector, mom, som, lom, wtaver, wtsum",
            defuzz,
        )
    inputs: list[InputVariable] = []
    in_lines: list[int] = []
    out_lines: list[int] = []
    for i in range(1, n_in + 1):
        sec = rd.section(f"Input{i}", system.keys["NumInputs"][1])
        vname, rng, terms = _read_variable(rd, sec, False)
        in_lines.append(sec.line)
        try:
            inputs.append(InputVariable(vname, rng, tuple(terms)))
        except ValueError as exc:
            raise rd.error(sec.line, "a valid input variable", str(exc)) from None
    outputs: list[OutputVariable] = []
    for i in range(1, n_out + 1):
        sec = rd.section(f"Output{i}", system.keys["NumOutputs"][1])
        vname, rng, terms = _read_variable(rd, sec, True)
        out_lines.append(sec.line)
        method = defuzz
        if method in INTEGRAL_METHODS and terms and all(t.is_function for t in terms):
            method = "wtaver"  # hybrid files: this output is Takagi-Sugeno
        if method in ("wtaver", "wtsum") and terms and not all(t.is_function for t in terms):
            if kind_text == "hybrid":
                method = "centroid"
        dz = Defuzzifier(method, MATLAB_RESOLUTION, "endpoints")
        try:
            outputs.append(OutputVariable(vname, rng, tuple(terms), dz, agg, default=(rng[0] + rng[1]) / 2.0))
        except ValueError as exc:
            raise rd.error(sec.line, "a valid output variable", str(exc)) from None
    rules_sec = rd.section("Rules", system.line)
    blocks: list[list[Rule]] = [[]]
    lines: list[list[int]] = [[]]
    block_names: list[str] = [""]
    rule_re = re.compile(r"^([^,]*),([^(]*)\(([^)]*)\)\s*:\s*(\S+)$")
    for line, no in rules_sec.rows:
        if line.startswith("#BLOCK"):
            if blocks[-1]:
                blocks.append([])
                lines.append([])
                block_names.append(line[6:].strip())
            else:
                block_names[-1] = line[6:].strip()
            continue
        m = rule_re.match(line)
        if not m:
            raise rd.error(no, "a rule 'in1 in2 ..., out1 ... (weight) : 1|2'", line)
        try:
            ins = [num(t) for t in m.group(1).split()]
            outs = [num(t) for t in m.group(2).split()]
            weight = num(m.group(3))
            conn = round(num(m.group(4)))
        except (ValueError, OverflowError):
            raise rd.error(no, "numbers in the rule", line) from None
        if not all(math.isfinite(v) for v in (*ins, *outs, weight)):
            raise rd.error(no, "finite numbers in the rule", line)
        if not 0 <= weight <= 1:
            raise rd.error(no, "a rule weight from 0 to 1 (MATLAB's range)", m.group(3).strip())
        if len(ins) != n_in or len(outs) != n_out:
            raise rd.error(no, f"{n_in} input and {n_out} output indices", line)
        if conn not in (1, 2):
            raise rd.error(no, "connection 1 (AND) or 2 (OR) after ':'", m.group(4))
        props = [
            p
            for p in (
                _proposition_code(c, inputs[k].name, list(inputs[k].terms), rd, no) for k, c in enumerate(ins)
            )
            if p is not None
        ]
        if not props:
            raise rd.error(no, "at least one input index that is not 0", line)
        concl: list[Conclusion] = []
        for k, c in enumerate(outs):
            if c == 0:
                continue
            p = _proposition_code(abs(c), outputs[k].name, list(outputs[k].terms), rd, no)
            assert p is not None
            concl.append(Conclusion(p.variable, p.term, p.hedges, c < 0))
        if not concl:
            raise rd.error(no, "at least one output index that is not 0", line)
        ante: Expression = (
            props[0] if len(props) == 1 else Connective("and" if conn == 1 else "or", tuple(props))
        )
        try:
            blocks[-1].append(Rule(ante, tuple(concl), weight))
            lines[-1].append(no)
        except ValueError as exc:
            raise rd.error(no, "a valid rule", f"{line} ({exc})") from None
    if not any(blocks):
        raise rd.error(rules_sec.line, "at least one rule in [Rules]")
    rule_blocks = tuple(
        RuleBlock(tuple(rs), and_m, or_m, imp, name=bn)
        for rs, bn in zip(blocks, block_names, strict=True)
        if rs
    )
    named = [
        *zip((v.name for v in inputs), in_lines, strict=True),
        *zip((o.name for o in outputs), out_lines, strict=True),
    ]
    check_unique_names(rd.error, named)
    built = build_system(
        name,
        inputs,
        outputs,
        rule_blocks,
        "sugeno" if kind == "sugeno" else "mamdani",
        source=fname,
        rule_lines=[ls for ls in lines if ls],
        variable_lines=dict(named),
        fallback_line=system.line,
    )
    return built, tuple(rd.conventions)


def loads_fis(text: str, *, file: str | Path = "<string>") -> FuzzySystem:
    """Parse the text of a ``.fis`` file (see :func:`parse_fis`).

    Raises
    ------
    fuzzy.errors.RuleFileError
        Naming ``file``, the line and what was expected.
    """
    return parse_fis(text, file=file)[0]


def read_fis(path: str | Path) -> FuzzySystem:
    """Read a ``.fis`` file (see :func:`loads_fis`)."""
    text, p = read_rule_text(path)
    return loads_fis(text, file=p)


_T_WRITE: Final[dict[str, str]] = {v: k for k, v in _T_READ.items()}
_S_WRITE: Final[dict[str, str]] = {v: k for k, v in _S_READ.items() if k != "unbounded_sum"}


def _term_line(k: int, t: Term) -> str:
    if t.kind == "function":
        return f"MF{k}='{t.name}':'function',[{t.formula}]"
    params = list(t.params)
    if t.height != 1.0:
        params.append(t.height)
    return f"MF{k}='{t.name}':'{_MF_WRITE[t.kind]}',[{' '.join(_fmt(v) for v in params)}]"


def dumps_fis(system: FuzzySystem) -> str:
    """The ``.fis`` text of ``system``.

    Raises
    ------
    ValueError
        For what a ``.fis`` file cannot hold: nested rule antecedents, blocks with
        different operators, outputs with different defuzzifiers or aggregations,
        consequent hedges, no-rule policies other than MATLAB's (mid-range default),
        or sampling other than MATLAB's 101 end points.
    """
    blocks = system.blocks
    first = blocks[0] if blocks else RuleBlock(())
    for b in blocks:
        if (b.conjunction, b.disjunction) != (first.conjunction, first.disjunction):
            raise ValueError(".fis holds one AND/OR method; the rule blocks differ")
    mam = [o for o in system.outputs if o.defuzzifier.is_integral]
    methods = {o.defuzzifier.method for o in mam} or {o.defuzzifier.method for o in system.outputs}
    if len(methods) != 1:
        raise ValueError(f".fis holds one DefuzzMethod; the outputs use {sorted(methods)}")
    aggs = {o.aggregation for o in mam} or {"max"}
    if len(aggs) != 1:
        raise ValueError(f".fis holds one AggMethod; the outputs use {sorted(aggs)}")
    imps = {b.implication for b in blocks} or {"min"}
    if len(imps) != 1:
        imps = {
            b.implication
            for b in blocks
            if any(c.variable in {o.name for o in mam} for r in b.rules for c in r.consequents)
        } or {"min"}
    for o in system.outputs:
        d = o.defuzzifier
        if d.is_integral and (d.sampling, d.resolution) != ("endpoints", MATLAB_RESOLUTION):
            raise ValueError(
                f".fis outputs are sampled at MATLAB's {MATLAB_RESOLUTION} end points; output {o.name!r} "
                f"uses {d.resolution} {d.sampling}"
            )
        if o.no_rule != "default" or o.default != (o.range[0] + o.range[1]) / 2.0 or o.lock_range:
            raise ValueError(
                f".fis outputs use MATLAB's no-rule value (mid-range); output {o.name!r} has "
                f"policy {o.no_rule!r}, default {o.default!r}"
            )
    if any(v.lock_range for v in system.inputs):
        raise ValueError(".fis cannot hold lock_range on inputs")
    kinds = {"sugeno" if not o.defuzzifier.is_integral else "mamdani" for o in system.outputs}
    type_ = kinds.pop() if len(kinds) == 1 else "hybrid"
    lines = [
        "[System]",
        f"Name='{system.name}'",
        f"Type='{type_}'",
        "Version=2.0",
        f"NumInputs={len(system.inputs)}",
        f"NumOutputs={len(system.outputs)}",
        f"NumRules={len(system.rules)}",
        f"AndMethod='{_T_WRITE[first.conjunction]}'",
        f"OrMethod='{_S_WRITE[first.disjunction]}'",
        f"ImpMethod='{_T_WRITE[imps.pop()]}'",
        f"AggMethod='{_S_WRITE[aggs.pop()]}'",
        f"DefuzzMethod='{methods.pop()}'",
        "",
    ]
    sections: list[tuple[str, int, InputVariable | OutputVariable]] = [
        *(("Input", i, v) for i, v in enumerate(system.inputs, start=1)),
        *(("Output", i, o) for i, o in enumerate(system.outputs, start=1)),
    ]
    for label, i, v in sections:
        lines += [
            f"[{label}{i}]",
            f"Name='{v.name}'",
            f"Range=[{_fmt(v.range[0])} {_fmt(v.range[1])}]",
            f"NumMFs={len(v.terms)}",
        ]
        lines += [_term_line(k, t) for k, t in enumerate(v.terms, start=1)]
        lines.append("")
    lines.append("[Rules]")
    for b in blocks:
        if len(blocks) > 1:
            lines.append(f"# RuleBlock {b.name}".rstrip())
        for rule in b.rules:
            lines.append(_rule_line(system, rule))
    return "\n".join(lines) + "\n"


def _rule_line(system: FuzzySystem, rule: Rule) -> str:
    e = rule.antecedent
    props = [e] if isinstance(e, Proposition) else list(e.operands)
    if not all(isinstance(p, Proposition) for p in props):
        raise ValueError(".fis rules are flat AND or OR lists; a rule has a nested antecedent")
    conn = 2 if isinstance(e, Connective) and e.op == "or" else 1
    codes = ["0"] * len(system.inputs)
    for p in props:
        assert isinstance(p, Proposition)
        k = system.input_names.index(p.variable)
        if codes[k] != "0":
            raise ValueError(f".fis rules name each input once; {p.variable!r} appears twice")
        hedges = list(p.hedges)
        negate = bool(hedges) and hedges[0] == "not"
        if negate:
            hedges = hedges[1:]
        if tuple(hedges) and tuple(hedges) not in _HEDGE_WRITE:
            raise ValueError(f".fis cannot hold the hedges {p.hedges!r}")
        index = [t.name for t in system.input(p.variable).terms].index(p.term) + 1 if p.term else 0
        value = index + (_HEDGE_WRITE[tuple(hedges)] if hedges else 0.0)
        codes[k] = _fmt(-value if negate else value)
    outs = ["0"] * len(system.outputs)
    for c in rule.consequents:
        if c.hedges and c.hedges not in _HEDGE_WRITE:
            raise ValueError(f".fis cannot hold the conclusion hedges {c.hedges!r}")
        k = system.output_names.index(c.variable)
        index = [t.name for t in system.output(c.variable).terms].index(c.term) + 1
        value = index + (_HEDGE_WRITE[c.hedges] if c.hedges else 0.0)
        outs[k] = _fmt(-value if c.complement else value)
    return f"{' '.join(codes)}, {' '.join(outs)} ({_fmt(rule.weight)}) : {conn}"


def write_fis(system: FuzzySystem, path: str | Path) -> Path:
    """Write ``system`` as a ``.fis`` file (see :func:`dumps_fis`)."""
    return write_rule_text(path, dumps_fis(system))
