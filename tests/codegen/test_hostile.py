"""Hostile rule files against the C emitter and the writers (issue 16 items 14 and 16)."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from codegen.emit_c import comment_text, emit_c
from codegen.grid import Grid
from codegen.tables import RuleSource, build_tables
from fuzzy import load
from tests.codegen.cbuild import run_c

#: A variable name that closes the comment it is copied into and declares a C object.
INJECT_IN = "x */ int injected_in = 1; /*"
INJECT_OUT = "y */ int injected_out = 2; /* \u00e9\n#error"
INJECT_OUT2 = "z*//*"

HOSTILE_FIS = f"""[System]
Name='n */ int injected_name = 3; /*'
Type='mamdani'
NumInputs=2
NumOutputs=2
NumRules=2
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='{INJECT_IN}'
Range=[-10 10]
NumMFs=2
MF1='lo':'trimf',[-20 -10 10]
MF2='hi':'trimf',[-10 10 20]

[Input2]
Name='b'
Range=[0 10]
NumMFs=2
MF1='lo':'trimf',[-10 0 10]
MF2='hi':'trimf',[0 10 20]

[Output1]
Name='{INJECT_OUT.replace(chr(10), " ")}'
Range=[-1 1]
NumMFs=2
MF1='neg':'trimf',[-2 -1 0]
MF2='pos':'trimf',[0 1 2]

[Output2]
Name='{INJECT_OUT2}'
Range=[-1 1]
NumMFs=2
MF1='neg':'trimf',[-2 -1 0]
MF2='pos':'trimf',[0 1 2]

[Rules]
1 1, 1 2 (1) : 1
2 2, 2 1 (1) : 1
"""


def _code_only(c: str) -> str:
    return re.sub(r"/\*.*?\*/", "", c, flags=re.S)


def test_comment_text_cannot_close_or_open_a_comment() -> None:
    for text in ["*/", "/*", "*//*", "**/", "/*/", "a*/b/*c", "\n", "\x00", "\u00e9", "*\u2215"]:
        safe = comment_text(text)
        assert "*/" not in safe and "/*" not in safe, (text, safe)
        assert all(" " <= ch <= "~" for ch in safe), (text, safe)


def test_hostile_names_stay_in_comments_and_compile(tmp_path: Path) -> None:
    rules = tmp_path / "evil */ int injected_path = 4; /*.fis"  # folders "evil *" and " int ... ; "
    rules.parent.mkdir(parents=True)
    rules.write_text(HOSTILE_FIS, encoding="utf-8")
    system = load(rules)
    tables = build_tables(system, Grid.uniform(9, 9), method="sample", source=RuleSource.of_file(rules))
    src = emit_c(tables, command=f"fuzzytrack codegen '{rules}' --grid 9x9")
    for text in (src.header, src.source):
        code = _code_only(text)
        # outside comments the names exist only as sanitised identifiers (x____int_injected_in_...)
        hits = re.findall(r"\bint injected\w*|\binjected_\w+\s*=", code)
        assert not hits, [ln for ln in code.splitlines() if "injected" in ln]
        assert "#error" not in code
        assert all(ord(ch) < 128 for ch in text)
    # gcc -Werror -pedantic with the sanitizers: the files compile, and the C equals the model.
    c = run_c(tables, tmp_path)
    py = tables.all_codes()
    for k, o in enumerate(tables.quant.outputs):
        assert np.array_equal(c[:, :, k], py[o.name])


_FSIZE_SCRIPT = textwrap.dedent(
    """
    import resource, sys
    from codegen.generate import generate
    limit = int(sys.argv[3])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    generate(sys.argv[1], sys.argv[2], plot=False)
    """
)


def test_codegen_under_a_file_size_limit_keeps_the_old_pair(tmp_path: Path, repo_root: Path) -> None:
    out = tmp_path / "gen"
    cmd = [
        sys.executable,
        "-c",
        _FSIZE_SCRIPT,
        str(repo_root / "fuzzy" / "data" / "ball_follow.fis"),
        str(out),
    ]
    ok = subprocess.run([*cmd, str(1 << 30)], capture_output=True, text=True, cwd=repo_root, timeout=300)
    assert ok.returncode == 0, ok.stderr
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    header = out / "fuzzy_tables.h"
    source = out / "fuzzy_tables.c"
    assert header.name in old and source.name in old
    # Mark the old files so that a rewrite (even with identical content) would show.
    for p in (header, source):
        p.write_bytes(p.read_bytes() + b"/* old */\n")
        old[p.name] = p.read_bytes()
    # The limit lets the header through and cuts the source (the larger file).
    limit = (len(old[header.name]) + len(old[source.name])) // 2
    assert len(old[header.name]) < limit < len(old[source.name])
    bad = subprocess.run([*cmd, str(limit)], capture_output=True, text=True, cwd=repo_root, timeout=300)
    assert bad.returncode != 0
    last = bad.stderr.strip().splitlines()[-1]
    assert "fuzzy_tables.c" in last and "File too large" in last, last
    assert header.read_bytes() == old[header.name] and source.read_bytes() == old[source.name]
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("dest_suffix", [".fll", ".fcl", ".fis"])
def test_rules_convert_under_a_file_size_limit_keeps_the_old_file(
    tmp_path: Path, repo_root: Path, dest_suffix: str
) -> None:
    dest = tmp_path / f"converted{dest_suffix}"
    dest.write_text("old content\n", encoding="utf-8")
    script = textwrap.dedent(
        """
        import resource, sys
        from fuzzytrack.cli import main
        resource.setrlimit(resource.RLIMIT_FSIZE, (200, 200))
        sys.exit(main(["rules", "convert", sys.argv[1], sys.argv[2]]))
        """
    )
    src = repo_root / "fuzzy" / "data" / "ball_follow.fis"
    r = subprocess.run(
        [sys.executable, "-c", script, str(src), str(dest)],
        capture_output=True,
        text=True,
        cwd=repo_root,
        timeout=120,
    )
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(dest) in lines[0] and "File too large" in lines[0], r.stderr
    assert "Errno" not in lines[0]
    assert dest.read_text(encoding="utf-8") == "old content\n"
    assert [p.name for p in tmp_path.iterdir()] == [dest.name]
