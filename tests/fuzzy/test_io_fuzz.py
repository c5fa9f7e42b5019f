"""Property-based fuzzing of the three rule-file readers (issue 16 item 19).

Mutants of real rule files (the project's own and, when ``../shared`` is there, the
fuzzylite reference systems) are fed to :func:`fuzzy.loads`.  Whatever the mutation, a
reader either returns a system or raises :class:`fuzzy.RuleFileError` naming the file and
a line; never another exception class, never a hang (hypothesis' per-example deadline,
generous because the suite runs on a loaded machine; the mutations that used to hang took
minutes, see the notes on each strategy).
"""

from __future__ import annotations

import glob
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzzy import RuleFileError, default_rules_path, loads
from tests.conftest import shared_root

#: Each mutation must finish within this (the quadratic comment scan took 4.4 s at 40 KB
#: and > 120 s at 200 KB; the mutants here reach about 100 KB).
DEADLINE = timedelta(seconds=10)

#: Pieces that broke a reader before: comment openers, brackets, huge or odd numbers,
#: resolutions, weights, deep nesting, long blank runs, NUL-free binary-looking text.
HOSTILE = [
    "(",
    ")",
    "(*",
    "*)",
    "/*",
    "*/",
    "//",
    "[",
    "]",
    "'",
    "''",
    "=",
    ";",
    ":",
    ",",
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e9",
    "nan",
    "inf",
    "-inf",
    "1000000000",
    "99999999999999999999",
    " with 2",
    " with -1",
    "Centroid 1000000000",
    "RESOLUTION := 1000000000;",
    "NumMFs=1000000000",
    "NumInputs=0",
    "gaussmf',[0 0]",
    "Triangle 3 2 1",
    "TERM a := (1, 0) (0, 1);",
    "(" * 400,
    ")" * 400,
    " " * 4000,
    "(*" * 2000,
    "\n" * 50,
    "\ufffd\ufffd",
    "END_RULEBLOCK",
    "END_FUNCTION_BLOCK",
    "RuleBlock: x",
    "[Rules]",
    "[System]",
    "is",
    "any",
    "very not",
]


def _sources() -> list[tuple[str, str]]:
    """(suffix, text) of the seed files: the project's, then the shared references."""
    seeds = [default_rules_path()]
    seeds += sorted(
        Path(p) for p in glob.glob(str(Path(__file__).parents[2] / "**" / "*.f[ic][sl]"), recursive=True)
    )
    root = shared_root()
    if root is not None:
        ref = root / "reference" / "fuzzylite"
        seeds += sorted(Path(p) for p in glob.glob(str(ref / "**" / "*.f[ic][sl]"), recursive=True))
        seeds += sorted(Path(p) for p in glob.glob(str(ref / "**" / "*.fll"), recursive=True))
    out: list[tuple[str, str]] = []
    seen: set[str] = set()
    for p in seeds:
        if p.suffix in (".fis", ".fcl", ".fll") and str(p) not in seen and ".venv" not in p.parts:
            seen.add(str(p))
            out.append((p.suffix, p.read_text(encoding="utf-8", errors="replace")))
    return out


SOURCES = _sources()


def _warm_up() -> None:
    """Parse one seed per format before timing: the first call imports the readers and
    compiles their regular expressions, which must not count against the deadline."""
    done: set[str] = set()
    for suffix, text in SOURCES:
        if suffix not in done:
            done.add(suffix)
            try:
                loads(text, suffix, file=f"seed{suffix}")
            except RuleFileError:
                pass


@st.composite
def mutants(draw: st.DrawFn) -> tuple[str, str]:
    suffix, text = draw(st.sampled_from(SOURCES))
    for _ in range(draw(st.integers(1, 4))):
        n = len(text)
        i = draw(st.integers(0, n))
        j = draw(st.integers(i, min(n, i + 200)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "duplicate", "repeat"]))
        piece = draw(st.one_of(st.sampled_from(HOSTILE), st.text(max_size=12)))
        if op == "insert":
            text = text[:i] + piece + text[i:]
        elif op == "delete":
            text = text[:i] + text[j:]
        elif op == "replace":
            text = text[:i] + piece + text[j:]
        elif op == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        else:  # one piece many times: the inputs that were quadratic
            text = text[:i] + piece * draw(st.integers(2, 25)) + text[i:]
    return suffix, text


_warm_up()


@settings(
    max_examples=300,
    deadline=DEADLINE,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutants())
def test_readers_raise_only_rule_file_errors_with_a_line(mutant: tuple[str, str]) -> None:
    suffix, text = mutant
    name = f"mutant{suffix}"
    try:
        loads(text, suffix, file=name)
    except RuleFileError as exc:
        assert exc.file == name, exc
        assert exc.line is not None and exc.line >= 1, exc
        assert len(str(exc)) < 400, str(exc)


@pytest.mark.parametrize(
    ("suffix", "text"),
    [
        (".fcl", "(*" * 100_000),
        (".fcl", "FUNCTION_BLOCK x\nFUZZIFY a\nTERM t := (0," + " " * 100_000 + "1)\n"),
        (".fll", "Engine: x\nRuleBlock: r\nrule: if " + "(" * 5000 + "a is b"),
    ],
    ids=["unclosed-comments", "point-spaces", "deep-nesting"],
)
def test_former_hangs_end_in_one_rule_file_error(suffix: str, text: str) -> None:
    # Before the fix: > 120 s for the comments, 5.7 s at 40 KB for the spaces (quadratic),
    # RecursionError for the nesting.  Now one linear pass and a line-numbered error.
    with pytest.raises(RuleFileError) as err:
        loads(text, suffix, file=f"hang{suffix}")
    assert err.value.line is not None
