"""Rule files: round trips for every format, the one error class, and a mutation test.

The reference systems (fuzzylite's examples in ../shared) are read, written and read
back in their own format and must give an equal model; malformed text must raise
:class:`fuzzy.RuleFileError` naming the file, the line and what was expected, and
nothing else (hypothesis mutates valid files).
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzzy
from fuzzy import FuzzySystem, RuleFileError, default_rules_path, dumps, load, loads
from fuzzy.io import convert
from tests.tolerances import FUZZY_ROUNDTRIP_TOL

DEFAULT_TEXT = default_rules_path().read_text(encoding="utf-8")


IEC_FCL = """(* IEC 61131-7 style: point lists, singletons, COGS, rule weights *)
FUNCTION_BLOCK tip
VAR_INPUT
  service : REAL;  // quality of service, 0..10
END_VAR
VAR_OUTPUT
  tip : REAL;
END_VAR
FUZZIFY service
  TERM poor := (0, 1) (4, 0);
  TERM good := (1, 0) (4, 1) (6, 1) (9, 0);
  TERM excellent := (6, 0) (9, 1);
  RANGE := (0 .. 10);
END_FUZZIFY
DEFUZZIFY tip
  TERM cheap := 5;
  TERM average := 15;
  TERM generous := 25;
  METHOD : COGS;
  DEFAULT := 0;
  RANGE := (0 .. 30);
END_DEFUZZIFY
RULEBLOCK No1
  AND : MIN;
  ACCU : MAX;
  RULE 1 : IF service IS poor THEN tip IS cheap;
  RULE 2 : IF service IS good THEN tip IS average;
  RULE 3 : IF service IS excellent THEN tip IS generous WITH 0.5;
END_RULEBLOCK
END_FUNCTION_BLOCK
"""


def _line_of(needle: str) -> int:
    """1-based line of the default rule file that contains ``needle``."""
    return next(i for i, line in enumerate(DEFAULT_TEXT.splitlines(), start=1) if needle in line)


def _outputs_close(a: FuzzySystem, b: FuzzySystem) -> None:
    grids = np.meshgrid(*[np.linspace(v.range[0], v.range[1], 7) for v in a.inputs], indexing="ij")
    kw = {v.name: g for v, g in zip(a.inputs, grids, strict=True)}
    oa, ob = a.evaluate(**kw), b.evaluate(**kw)
    for k in oa:
        np.testing.assert_allclose(oa[k], ob[k], atol=FUZZY_ROUNDTRIP_TOL, equal_nan=True)


def test_default_rule_base_is_packaged_and_complete() -> None:
    s = load(default_rules_path())
    assert default_rules_path().suffix == ".fis" and default_rules_path().is_file()
    assert [v.name for v in s.inputs] == ["x_offset_px", "box_size_px"]
    assert [v.range for v in s.inputs] == [(-320.0, 320.0), (0.0, 480.0)]
    assert [v.name for v in s.outputs] == ["left_rate", "right_rate"]
    assert all(v.range == (-1.0, 1.0) for v in s.outputs)
    used = {(c.variable, c.term) for r in s.rules for c in r.consequents}
    assert all((o.name, t.name) in used for o in s.outputs for t in o.terms), "every output set is used"


@pytest.mark.parametrize("fmt", ["fis", "fcl", "fll"])
def test_round_trip_default_rules(fmt: str, tmp_path: Path) -> None:
    system = convert(load(default_rules_path()), fmt).system
    path = fuzzy.save(system, tmp_path / f"ball.{fmt}")
    back = load(path)
    assert back == system
    assert loads(dumps(back, fmt), fmt) == system
    _outputs_close(back, system)


def _reference_files(shared: Path, suffix: str) -> list[Path]:
    root = shared / "reference" / "fuzzylite"
    return [
        Path(p)
        for p in sorted(glob.glob(str(root / "**" / f"*{suffix}"), recursive=True))
        if "/original/" not in p
    ]


@pytest.mark.parametrize("suffix", [".fll", ".fis", ".fcl"])
def test_round_trip_reference_systems(shared: Path, suffix: str, tmp_path: Path) -> None:
    done = 0
    for path in _reference_files(shared, suffix):
        try:
            system = load(path)
        except RuleFileError as exc:  # the named gaps, checked in test_reference.py
            assert "input index" in str(exc), exc
            continue
        try:
            text = dumps(system, suffix)
        except ValueError as exc:
            # .fis cannot hold fuzzylite's hybrid outputs' own defuzzifiers, for one
            pytest.fail(f"{path.name}: cannot write back: {exc}")
        back = loads(text, suffix, file=tmp_path / path.name)
        assert back == system, path.name
        done += 1
    assert done >= 35


@pytest.mark.parametrize(
    ("fmt", "text", "line", "expected"),
    [
        (
            "fis",
            DEFAULT_TEXT.replace("Range=[-320 320]", "Range=[-320 x]"),
            _line_of("Range=[-320 320]"),
            "Range",
        ),
        (
            "fis",
            DEFAULT_TEXT.replace("'trimf',[-320 -160 0]", "'trimff',[-320 -160 0]"),
            _line_of("'trimf',[-320 -160 0]"),
            "membership function type",
        ),
        (
            "fis",
            DEFAULT_TEXT.replace("1 1, 4 7 (1) : 1", "1 1, 4 7 (1) : 3"),
            _line_of("1 1, 4 7 (1) : 1"),
            "connection",
        ),
        ("fis", DEFAULT_TEXT.replace("NumMFs=5", "NumMFs=five", 1), _line_of("NumMFs=5"), "NumMFs"),
        ("fis", DEFAULT_TEXT.replace("[System]", "[Sys]"), None, "[System]"),
        ("fll", "Engine: e\nInputVariable: x\n  range: 0 1\n  term: a Triangle 0 1\n", 4, "3 parameters"),
        ("fll", "Engine: e\nInputVariable: x\n  range: 1 0\n", 3, "range"),
        (
            "fll",
            "Engine: e\nInputVariable: x\n  range: 0 1\n  term: a Triangle 0 0.5 1\nOutputVariable: y\n"
            "  range: 0 1\n  aggregation: Maximum\n  defuzzifier: Centroid 100\n  term: b Triangle 0 0.5 1\n"
            "RuleBlock: r\n  rule: if x is a then y\n",
            11,
            "'is'",
        ),
        (
            "fcl",
            "FUNCTION_BLOCK f\nVAR_INPUT\n x : REAL;\nEND_VAR\nFUZZIFY x\n RANGE := (0 .. 1);\n",
            None,
            "END_FUZZIFY",
        ),
        (
            "fcl",
            "FUNCTION_BLOCK f\nVAR_INPUT\n x : REAL;\nEND_VAR\nFUZZIFY x\n TERM a := Tri 0 1;\n",
            6,
            "term type",
        ),
    ],
)
def test_errors_name_file_line_and_expectation(fmt: str, text: str, line: int | None, expected: str) -> None:
    with pytest.raises(RuleFileError) as info:
        loads(text, fmt, file=f"bad.{fmt}")
    err = info.value
    assert err.file == f"bad.{fmt}"
    assert str(err).startswith(f"bad.{fmt}")
    assert expected in str(err)
    assert err.expected
    if line is not None:
        assert err.line == line and f"bad.{fmt}:{line}:" in str(err)


def test_unknown_extension_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RuleFileError, match="a file ending in"):
        load(tmp_path / "rules.txt")
    with pytest.raises(RuleFileError, match="cannot read"):
        load(tmp_path / "missing.fis")


#: Every construct of the FLL reader in one small system: hedges, parentheses, 'any',
#: weights, a Function formula, an output in an antecedent, Tsukamoto and lock flags.
RICH_FLL = """Engine: rich
InputVariable: a
  enabled: true
  range: 0 1
  lock-range: true
  term: lo Ramp 1 0
  term: hi Sigmoid 0.5 12 0.9
InputVariable: b
  enabled: true
  range: -1 1
  lock-range: false
  term: mid Bell 0 0.5 2
  term: edge Discrete -1 1 0 0 1 1
OutputVariable: m
  enabled: true
  range: 0 10
  lock-range: false
  aggregation: AlgebraicSum
  defuzzifier: Bisector 50
  default: nan
  lock-previous: true
  term: small Triangle 0 2 5
  term: big Trapezoid 4 6 8 10
OutputVariable: t
  enabled: true
  range: 0 1
  lock-range: true
  aggregation: none
  defuzzifier: WeightedAverage Automatic
  default: 0.5
  lock-previous: false
  term: up SShape 0 1
  term: f Function sin(a)^2 + b*x
RuleBlock: r
  enabled: true
  conjunction: AlgebraicProduct
  disjunction: Maximum
  implication: Minimum
  activation: General
  rule: if a is very lo and (b is not mid or b is somewhat edge) then m is small with 0.8
  rule: if a is hi or b is any then m is big and t is f
  rule: if m is big and a is extremely hi then t is up
"""


def test_rich_fll_round_trips_and_evaluates() -> None:
    s = loads(RICH_FLL, "fll")
    assert loads(dumps(s, "fll"), "fll") == s
    out = s.evaluate(a=np.array([0.1, 0.5, 2.0]), b=np.array([-0.5, 0.0, 0.9]))
    assert set(out) == {"m", "t"} and all(np.isfinite(v).all() for v in out.values())


def _mutants() -> st.SearchStrategy[tuple[str, str]]:
    fll = dumps(convert(load(default_rules_path()), "fll").system, "fll")
    fcl = dumps(convert(load(default_rules_path()), "fcl").system, "fcl")
    sources = st.sampled_from(
        [("fis", DEFAULT_TEXT), ("fll", fll), ("fcl", fcl), ("fll", RICH_FLL), ("fcl", IEC_FCL)]
    )
    tokens = st.sampled_from(
        [
            "",
            " ",
            "0",
            "-1",
            "nan",
            "inf",
            "1e400",
            "(",
            ")",
            "[",
            "]",
            "'",
            ",",
            ":",
            ";",
            "=",
            ":=",
            "is",
            "and",
            "or",
            "not",
            "very",
            "with",
            "then",
            "if",
            "any",
            "\n",
            "Triangle",
            "trimf",
            "RuleBlock:",
            "[Rules]",
            "x",
        ]
    )

    @st.composite
    def mutate(draw: st.DrawFn) -> tuple[str, str]:
        fmt, text = draw(sources)
        lines = text.split("\n")
        for _ in range(draw(st.integers(1, 4))):
            op = draw(
                st.sampled_from(["delete_line", "dup_line", "swap", "insert", "replace_word", "truncate"])
            )
            i = draw(st.integers(0, len(lines) - 1))
            if op == "delete_line" and len(lines) > 1:
                del lines[i]
            elif op == "dup_line":
                lines.insert(i, lines[i])
            elif op == "swap":
                j = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[j] = lines[j], lines[i]
            elif op == "insert":
                pos = draw(st.integers(0, len(lines[i])))
                lines[i] = lines[i][:pos] + draw(tokens) + lines[i][pos:]
            elif op == "replace_word":
                words = lines[i].split(" ")
                k = draw(st.integers(0, len(words) - 1))
                words[k] = draw(tokens)
                lines[i] = " ".join(words)
            else:
                lines = lines[: i + 1]
        return fmt, "\n".join(lines)

    return mutate()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutants())
def test_mutated_files_give_a_system_or_the_one_error(case: tuple[str, str]) -> None:
    fmt, text = case
    try:
        system = loads(text, fmt, file=f"mutant.{fmt}")
    except RuleFileError as exc:
        assert exc.file == f"mutant.{fmt}"
        return
    assert isinstance(system, fuzzy.FuzzySystem)
    # a system that loads also evaluates (values or the no-rule policy, never a crash)
    point = {v.name: (v.range[0] + v.range[1]) / 2 for v in system.inputs}
    try:
        system.evaluate(**point)
    except fuzzy.NoRuleFiredError:
        pass


def test_iec_fcl_points_singletons_and_weights() -> None:
    s = loads(IEC_FCL, "fcl", file="tip.fcl")
    assert s.input("service").term("good").kind == "discrete"
    assert s.output("tip").term("average").kind == "constant"
    assert s.output("tip").defuzzifier.method == "wtaver"
    # hand values: service 5 -> only 'good' (1) -> 15; service 7 -> good 2/3, excellent 1/3 * 0.5
    assert float(s.evaluate(service=5.0)["tip"]) == pytest.approx(15.0)
    assert float(s.evaluate(service=7.0)["tip"]) == pytest.approx((2 / 3 * 15 + 1 / 6 * 25) / (2 / 3 + 1 / 6))
    assert float(s.evaluate(service=0.0)["tip"]) == pytest.approx(5.0)
    assert loads(dumps(s, "fcl"), "fcl") == s


def test_reference_fcl_equals_its_fll(shared: Path) -> None:
    """fuzzylite wrote each system as .fll and .fcl; FCL carries no centroid resolution and
    no input lock-range, so those two are taken from the .fll before comparing."""
    import dataclasses

    same = 0
    for path in _reference_files(shared, ".fcl"):
        fcl = load(path)
        fll = load(path.with_suffix(".fll"))
        fcl = dataclasses.replace(
            fcl,
            inputs=tuple(
                dataclasses.replace(a, lock_range=b.lock_range)
                for a, b in zip(fcl.inputs, fll.inputs, strict=True)
            ),
            outputs=tuple(
                dataclasses.replace(a, defuzzifier=b.defuzzifier)
                for a, b in zip(fcl.outputs, fll.outputs, strict=True)
            ),
        )
        assert fcl == fll, path.name
        same += 1
    assert same == 39
