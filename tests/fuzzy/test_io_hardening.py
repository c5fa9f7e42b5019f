"""Rule files that crashed, hung or were silently accepted (issue 16 item 19, issue 17 items 7, 7b, 8).

Each case names the defect it pins down; every error must be a RuleFileError naming the
file and the line.
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest

from fuzzy import RuleFileError, load, loads, read
from fuzzy.defuzz import MAX_RESOLUTION
from fuzzy.io import leading_comments
from fuzzytrack.cli import main
from tests.tolerances import FUZZY_EXACT_TOL

TIPPER_FIS = """[System]
Name='tipper'
Type='mamdani'
NumInputs=2
NumOutputs=1
NumRules=3
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=3
MF1='poor':'gaussmf',[1.5 0]
MF2='good':'gaussmf',[1.5 5]
MF3='excellent':'gaussmf',[1.5 10]

[Input2]
Name='food'
Range=[0 10]
NumMFs=2
MF1='rancid':'trapmf',[0 0 1 3]
MF2='delicious':'trapmf',[7 9 10 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=3
MF1='cheap':'trimf',[0 5 10]
MF2='average':'trimf',[10 15 20]
MF3='generous':'trimf',[20 25 30]

[Rules]
1 1, 1 (1) : 2
2 0, 2 (1) : 1
3 2, 3 (1) : 2
"""

FLL = """Engine: e
InputVariable: a
  enabled: true
  range: 0 1
  term: lo Triangle 0 0 1
  term: hi Triangle 0 1 1
OutputVariable: y
  enabled: true
  range: 0 1
  aggregation: Maximum
  defuzzifier: Centroid 100
  default: nan
  term: lo Triangle 0 0 1
RuleBlock: r
  enabled: true
  rule: if a is lo then y is lo
"""

FCL = """FUNCTION_BLOCK f
VAR_INPUT
  a : REAL;
END_VAR
VAR_OUTPUT
  y : REAL;
END_VAR
FUZZIFY a
  RANGE := (0 .. 1);
  TERM lo := Triangle 0 0 1;
END_FUZZIFY
DEFUZZIFY y
  RANGE := (0 .. 1);
  TERM lo := Triangle 0 0 1;
  METHOD : COG;
END_DEFUZZIFY
RULEBLOCK r
  RULE 1 : IF a IS lo THEN y IS lo;
END_RULEBLOCK
END_FUNCTION_BLOCK
"""


def _error(text: str, fmt: str) -> RuleFileError:
    with pytest.raises(RuleFileError) as err:
        loads(text, fmt, file=f"case.{fmt}")
    assert err.value.file == f"case.{fmt}"
    assert err.value.line is not None, str(err.value)
    return err.value


def _line_of(text: str, needle: str) -> int:
    return next(k for k, ln in enumerate(text.splitlines(), start=1) if needle in ln)


# ----------------------------------------------------------------- item 19: crashes
@pytest.mark.parametrize("fmt", ["fll", "fcl"])
def test_deep_nesting_is_an_error_at_its_line(fmt: str) -> None:
    deep = "(" * 330 + "a is lo" + ")" * 330
    if fmt == "fll":
        text = FLL.replace("rule: if a is lo then", f"rule: if {deep} then")
        needle = "rule:"
    else:
        text = FCL.replace("IF a IS lo THEN", f"IF {deep} THEN")
        needle = "RULE 1"
    err = _error(text, fmt)  # RecursionError with a traceback before
    assert err.line == _line_of(text, needle) and "nested parentheses" in str(err)


def test_empty_term_name_names_the_line() -> None:
    text = TIPPER_FIS.replace("MF1='poor'", "MF1=''")
    err = _error(text, "fis")  # a plain ValueError "proposition on 'service' needs a term" before
    assert err.line == _line_of(text, "MF1=''")


@pytest.mark.parametrize(
    ("fmt", "text", "needle"),
    [
        ("fis", TIPPER_FIS.replace("Name='food'", "Name='service'"), "[Input2]"),
        ("fll", FLL.replace("OutputVariable: y", "OutputVariable: a"), "OutputVariable: a"),
        ("fcl", FCL.replace("  y : REAL;", "  a : REAL;"), "  a : REAL;\nEND_VAR\nFUZZ"),
    ],
    ids=["fis", "fll", "fcl"],
)
def test_duplicate_variable_names_name_the_second_line(fmt: str, text: str, needle: str) -> None:
    err = _error(text, fmt)
    if fmt == "fcl":
        assert err.line == 6, str(err)
    else:
        assert err.line == _line_of(text, needle), str(err)


def test_missing_sections_name_the_line_that_asks_for_them() -> None:
    text = TIPPER_FIS.replace("NumInputs=2", "NumInputs=3")
    err = _error(text, "fis")
    assert err.line == _line_of(text, "NumInputs=3") and "[Input3]" in str(err)
    fcl = FCL.replace("FUZZIFY a\n  RANGE := (0 .. 1);\n  TERM lo := Triangle 0 0 1;\nEND_FUZZIFY\n", "")
    err = _error(fcl, "fcl")
    assert err.line == _line_of(fcl, "a : REAL") and "FUZZIFY a" in str(err)


@pytest.mark.parametrize(
    ("fmt", "text", "needle"),
    [
        ("fll", FLL.replace("Centroid 100", "Centroid 1000000000"), "Centroid"),
        ("fll", FLL.replace("Centroid 100", "Centroid 99999999999999999999"), "Centroid"),
        ("fcl", FCL.replace("METHOD : COG;", "METHOD : COG;\n  RESOLUTION := 100000000;"), "RESOLUTION"),
    ],
    ids=["fll-1e9", "fll-20-digits", "fcl-1e8"],
)
def test_resolution_is_bounded_and_the_error_says_the_bound(fmt: str, text: str, needle: str) -> None:
    err = _error(text, fmt)  # MemoryError or numpy's "Maximum allowed size exceeded" before
    assert err.line == _line_of(text, needle) and f"{MAX_RESOLUTION:,}" in str(err)


@pytest.mark.parametrize(
    ("fmt", "text", "needle"),
    [
        ("fis", TIPPER_FIS.split("[Rules]")[0] + "[Rules]\n", "[Rules]"),
        ("fll", FLL.split("RuleBlock: r")[0], "term: lo Triangle 0 0 1\n"),
        ("fll", FLL.replace("  rule: if a is lo then y is lo\n", ""), "RuleBlock: r"),
        ("fcl", FCL.replace("  RULE 1 : IF a IS lo THEN y IS lo;\n", ""), "RULEBLOCK r"),
        (
            "fcl",
            FCL.replace("RULEBLOCK r\n  RULE 1 : IF a IS lo THEN y IS lo;\nEND_RULEBLOCK\n", ""),
            "END_FUNCTION_BLOCK",
        ),
    ],
    ids=["fis-empty", "fll-none", "fll-empty", "fcl-empty", "fcl-none"],
)
def test_no_rules_is_an_error_when_read(fmt: str, text: str, needle: str) -> None:
    err = _error(text, fmt)  # accepted before, failing later ("need at least one array", "zero-size array")
    if fmt == "fll" and needle.startswith("term"):
        assert err.line == len(text.splitlines())
    else:
        assert err.line == _line_of(text, needle), str(err)


@pytest.mark.parametrize(
    ("old", "new", "what"),
    [
        ("MF1='poor':'gaussmf',[1.5 0]", "MF1='poor':'gaussmf',[0 0]", "sigma != 0"),
        ("MF1='cheap':'trimf',[0 5 10]", "MF1='cheap':'trimf',[10 5 0]", "a <= b <= c"),
        ("MF1='rancid':'trapmf',[0 0 1 3]", "MF1='rancid':'trapmf',[0 2 1 3]", "a <= b <= c <= d"),
        ("1 1, 1 (1) : 2", "1 1, 1 (2) : 2", "weight from 0 to 1"),
        ("Range=[0 30]", "Range=[-1e308 1e308]", "finite width"),
    ],
    ids=["gauss-sigma-0", "trimf-a>b>c", "trapmf-b>c", "weight>1", "range-1e308"],
)
def test_degenerate_parameters_are_refused_at_their_line(old: str, new: str, what: str) -> None:
    text = TIPPER_FIS.replace(old, new)
    err = _error(text, "fis")  # IndexError, or silently accepted (0.0 for the 1e308 range), before
    assert err.line == _line_of(text, new) and what in str(err), str(err)


def test_fll_rule_weight_above_one_is_refused() -> None:
    text = FLL.replace("then y is lo", "then y is lo with 1.5")
    assert "weight from 0 to 1" in str(_error(text, "fll"))


def test_binary_file_is_one_line_without_its_bytes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "photo.fis"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)) * 40)
    assert main(["rules", "check", str(f)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "binary" in err and "IHDR" not in err


def test_long_offending_lines_are_quoted_short() -> None:
    text = TIPPER_FIS.replace("Range=[0 10]", "Range=[0 " + "x" * 100_000 + "]", 1)
    assert len(str(_error(text, "fis"))) < 300


def test_rules_check_of_eight_inputs_samples_instead_of_an_11_to_the_8_grid(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    n = 8
    parts = ["[System]", "Name='wide'", "Type='mamdani'", f"NumInputs={n}", "NumOutputs=1", "NumRules=1", ""]
    for i in range(1, n + 1):
        parts += [f"[Input{i}]", f"Name='in{i}'", "Range=[0 1]", "NumMFs=1", "MF1='lo':'trimf',[0 0 0.5]", ""]
    parts += ["[Output1]", "Name='y'", "Range=[0 1]", "NumMFs=1", "MF1='lo':'trimf',[0 0 1]", ""]
    parts += ["[Rules]", " ".join(["1"] * n) + ", 1 (1) : 1", ""]
    f = tmp_path / "wide.fis"
    f.write_text("\n".join(parts), encoding="utf-8")
    assert main(["rules", "check", str(f)]) == 0  # MemoryError on 11^8 points before
    out = capsys.readouterr().out
    assert "8 inputs" in out and "random points" in out


# ------------------------------------------------------- issue 17 item 7: MATLAB's files
def test_matlab_zero_padded_parameters_and_expressions_are_read() -> None:
    text = TIPPER_FIS.replace("[1.5 5]", "[1.5 5 0 0]").replace("Range=[0 10]", "Range=[0 pi*10/pi]", 1)
    reading_system = loads(text, "fis")
    assert reading_system.input("service").term("good").params == (1.5, 5.0)
    assert reading_system.input("service").range == pytest.approx((0.0, 10.0), abs=FUZZY_EXACT_TOL)


#: Files of ../shared/reference/fuzzylite that are still refused, and why (README lists them).
STILL_REFUSED = {
    "mamdani/Laundry.fis": "input index",
    "mamdani/SimpleDimmerChained.fis": "input index",
    "mamdani/SimpleDimmerInverse.fis": "input index",
    "original/mamdani/AllTerms.fis": "between 1 and 16",
    "original/takagi-sugeno/matlab/slcp1.fis": "one MF2",
}


def test_every_reference_file_reads_but_the_listed_ones(shared: Path) -> None:
    root = shared / "reference" / "fuzzylite"
    files = sorted(
        str(Path(p).relative_to(root))
        for ext in ("fis", "fcl", "fll")
        for p in glob.glob(str(root / "**" / f"*.{ext}"), recursive=True)
    )
    assert len(files) == 184
    refused = {}
    for name in files:
        try:
            load(root / name)
        except RuleFileError as exc:
            assert exc.line is not None, str(exc)
            refused[name] = str(exc)
    assert sorted(refused) == sorted(STILL_REFUSED)
    for name, why in STILL_REFUSED.items():
        assert why in refused[name], refused[name]


def test_matlab_originals_with_padding_report_the_convention(shared: Path) -> None:
    reading = read(shared / "reference" / "fuzzylite" / "original" / "takagi-sugeno" / "matlab" / "sltbu.fis")
    assert any("MATLAB's padding" in c for c in reading.conventions)
    assert any("pi/4" in c for c in reading.conventions)


# ------------------------------------------------ issue 17 item 7b: jFuzzyLogic's FCL
#: Written here in jFuzzyLogic's style: C comments, TRIAN/TRAPE, no RANGE anywhere, AND : PROD.
JFL = """/* A jFuzzyLogic-style block:
   no RANGE, its shape names, C comments. */
FUNCTION_BLOCK jfl
VAR_INPUT
    a : REAL;   // two inputs
    b : REAL;
END_VAR
VAR_OUTPUT
    y : REAL;
END_VAR
FUZZIFY a
    TERM lo := TRIAN 0 0 10;
    TERM hi := TRAPE 0 10 10 10;
END_FUZZIFY
FUZZIFY b
    TERM lo := (0, 1) (10, 0);
END_FUZZIFY
DEFUZZIFY y
    TERM down := TRIAN 0 0 10;   /* universe 0 .. 10, derived */
    METHOD : COG;
    DEFAULT := 0;
END_DEFUZZIFY
RULEBLOCK No1
    AND : PROD;
    ACT : MIN;
    ACCU : MAX;
    RULE 1 : IF a IS lo OR b IS lo THEN y IS down;
END_RULEBLOCK
END_FUNCTION_BLOCK
"""


def test_jfuzzylogic_dialect_conventions_are_applied_and_reported(tmp_path: Path) -> None:
    f = tmp_path / "jfl.fcl"
    f.write_text(JFL, encoding="utf-8")
    reading = read(f)
    system = reading.system
    text = "\n".join(reading.conventions)
    assert "jFuzzyLogic dialect" in text and "OR : ASUM" in text and "from its terms" in text
    assert system.input("a").range == (0.0, 10.0) and system.output("y").range == (0.0, 10.0)
    block = system.blocks[0]
    # AND : PROD implies OR : ASUM (probabilistic sum), jFuzzyLogic's RuleBlock.fclTree
    assert (block.conjunction, block.disjunction) == ("prod", "probor")
    assert block.activation_threshold == 0.0
    # a = 5: lo = 0.5; b = 5: lo = 0.5; OR as probor: 0.5 + 0.5 - 0.25 = 0.75 (max would give 0.5)
    strengths = system.activations(a=np.array([5.0]), b=np.array([5.0]))
    assert strengths[0, 0] == pytest.approx(0.75, abs=FUZZY_EXACT_TOL)


def test_jfuzzylogic_centroid_samples_1000_points_from_min() -> None:
    system = loads(JFL, "fcl")
    # a = 0: 'a is lo' = 1, the rule fires fully, the output set is TRIAN 0 0 10: mu(x) = 1 - x/10.
    # jFuzzyLogic (DefuzzifierContinuous, DefuzzifierCenterOfGravity) samples x_i = i/100,
    # i = 0..999, so mu_i = 1 - i/1000 and, by hand,
    #   sum mu_i     = 1000 - 499500/1000                = 500.5
    #   sum x_i mu_i = (499500 - 332833500/1000) / 100    = 1666.665
    # centroid = 1666.665 / 500.5 = 3.330009990...  (midpoints of 100 cells would give 3.3333,
    # MATLAB's 101 end points 3.3333 as well: the convention is visible at 1e-4).
    expected = 1666.665 / 500.5
    got = float(system.evaluate(a=np.array([0.0]), b=np.array([10.0]))["y"][0])
    assert got == pytest.approx(expected, abs=FUZZY_EXACT_TOL)


def test_fuzzylite_fcl_keeps_fuzzylite_conventions(shared: Path) -> None:
    reading = read(shared / "reference" / "fuzzylite" / "mamdani" / "SimpleDimmer.fcl")
    assert reading.conventions == ()
    d = reading.system.outputs[0].defuzzifier
    assert (d.sampling, d.resolution) == ("midpoints", 100)


def test_jfuzzylogic_style_comments_do_not_hang_or_hide_errors() -> None:
    err = _error(FCL.replace("FUZZIFY a", "/* never closed\nFUZZIFY a"), "fcl")
    assert err.line == _line_of(FCL, "FUZZIFY a") and "'*/'" in str(err)


# ------------------------------------------------------- issue 17 item 8: comments kept
def test_rules_convert_keeps_the_leading_comment_block(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "tuned.fis"
    src.write_text(
        "% tuned by run 42, seed 7\n% from ball_follow.fis @ abc123\n\n" + TIPPER_FIS, encoding="utf-8"
    )
    expected = ("tuned by run 42, seed 7", "from ball_follow.fis @ abc123")
    for ext in ("fll", "fcl", "fis"):
        dest = tmp_path / f"out.{ext}"
        assert main(["rules", "convert", str(src), str(dest)]) == 0
        text = dest.read_text(encoding="utf-8")
        assert leading_comments(text, ext) == expected, text[:200]
        src = dest  # chain the conversions: fis -> fll -> fcl -> fis
    assert "kept the leading comment block" in capsys.readouterr().err
    assert load(src).input("service").range == (0.0, 10.0)


def test_the_largest_resolution_evaluates_without_a_quadratic_table() -> None:
    # Two gaussian output terms at the bound: the exact-centroid table would hold
    # subsets x knots x samples = 3 x ~20,000 x 10,000 floats (GiBs; one gaussian at 20,001
    # asked for 43.6 GiB before); it now samples instead.
    text = (
        FLL.replace("Centroid 100", f"Centroid {MAX_RESOLUTION}")
        .replace(
            "  term: lo Triangle 0 0 1\nRuleBlock",
            "  term: lo Gaussian 0.3 0.2\n  term: hi Gaussian 0.6 0.2\nRuleBlock",
        )
        .replace(
            "  rule: if a is lo then y is lo\n",
            "  rule: if a is lo then y is lo\n  rule: if a is hi then y is hi\n",
        )
    )
    system = loads(text, "fll")
    y = float(system.evaluate(a=0.5)["y"])
    assert 0.3 < y < 0.6
