"""The linear baseline as fixed-point tables (issue 15 item 2): ``linear-fixed``.

The linear law (``fuzzy.linear``) fitted into codegen tables of the fuzzy tables' grid
and Q formats; the reference is the law itself, evaluated in floating point on every
input code pair, and the fixed-point model (``TableSet.evaluate_codes``) it must equal.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from codegen.report import error_report
from codegen.source import default_rules_file, load_rules
from codegen.tables import quantisation_of, sample_rule_base
from fuzzy.linear import LinearController, LinearGains, LinearSurface
from fuzzytrack.cli import main
from fuzzytrack.robot.controllers import make_controller
from tests.tolerances import CODEGEN_REPORT_ROUNDING

#: Gains of a parameter file, as `fuzzytrack tune linear` writes it (README's tuned gains).
TUNED = {"k_turn": 1.04, "turn_max": 0.64, "k_speed": 1.28, "forward_max": 0.73, "back_max": 0.63,
         "target_box_px": 164.0}  # fmt: skip


def _params(tmp_path: Path) -> Path:
    p = tmp_path / "linear.json"
    p.write_text(json.dumps({"controller": "linear", "gains": TUNED, "provenance": {}}), encoding="utf-8")
    return p


def test_linear_tables_share_the_fuzzy_tables_q_formats() -> None:
    """Same quantisation as the default rule base: the firmware's protocol codes and rate codes."""
    assert quantisation_of(LinearSurface()) == quantisation_of(load_rules(default_rules_file()))


def test_surface_is_the_controllers_law() -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(-320, 320, 500)
    box = rng.uniform(0, 480, 500)
    gains = LinearGains(**TUNED)
    out = LinearSurface(gains).evaluate(x_offset_px=x, box_size_px=box)
    d = LinearController(gains).decide_array(x, box, True)
    np.testing.assert_array_equal(out["left_rate"], d.left_rate)
    np.testing.assert_array_equal(out["right_rate"], d.right_rate)


def test_linear_fixed_runs_the_tables_and_decide_agrees_with_decide_array(tmp_path: Path) -> None:
    params = _params(tmp_path)
    ctl = make_controller("linear-fixed", rules=params)
    assert ctl.name == "linear-fixed" and ctl.kind == "rates"
    tables = ctl.tables  # type: ignore[attr-defined]
    assert tables.grid.label == "17x17" and tables.source.path.endswith("linear.json")
    # On every code pair the controller's rates are the fixed-point model's codes / 127.
    xq, bq = np.meshgrid(np.arange(-128, 128), np.arange(256), indexing="ij")
    model = tables.evaluate_codes(xq, bq)
    d = ctl.decide_array(xq * 2.5, bq.astype(float), True)
    np.testing.assert_array_equal(np.rint(d.left_rate * 127), model["left_rate"])
    np.testing.assert_array_equal(np.rint(d.right_rate * 127), model["right_rate"])
    rng = np.random.default_rng(5)
    for x, box, found in zip(
        rng.uniform(-330, 330, 60), rng.uniform(-5, 500, 60), rng.random(60) < 0.8, strict=True
    ):
        one = ctl.decide(float(x), float(box), bool(found))
        arr = ctl.decide_array(np.array([x]), np.array([box]), np.array([found]))
        assert (one.left_rate, one.right_rate) == (arr.left_rate[0], arr.right_rate[0])
        assert (one.command == "P") == (not found)
    # The tables follow the law within their reported max error (and the gains matter).
    rep = error_report(tables, sample_rule_base(LinearSurface(LinearGains(**TUNED))))
    law = LinearController(LinearGains(**TUNED)).decide_array(xq * 2.5, bq.astype(float), True)
    worst = max(np.abs(d.left_rate - law.left_rate).max(), np.abs(d.right_rate - law.right_rate).max())
    assert worst == pytest.approx(max(o.max_error for o in rep.outputs), abs=CODEGEN_REPORT_ROUNDING)
    default = make_controller("linear-fixed")
    assert not np.array_equal(default.decide_array(xq * 2.5, bq, True).left_rate, d.left_rate)


def test_codegen_cli_writes_linear_tables_with_the_parameter_files_provenance(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = _params(tmp_path)
    out = tmp_path / "tables"
    assert main(["codegen", str(params), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rules"]["path"].endswith("linear.json") and summary["grid"] == "17x17"
    c_text = (out / "fuzzy_tables.c").read_text(encoding="utf-8")
    import hashlib

    assert hashlib.sha256(params.read_bytes()).hexdigest() in c_text
    # The report is that of the registry's linear-fixed controller's tables.
    ctl = make_controller("linear-fixed", rules=params)
    rep = error_report(ctl.tables, sample_rule_base(LinearSurface(LinearGains(**TUNED))))  # type: ignore[attr-defined]
    for o in rep.outputs:
        assert summary["outputs"][o.name]["max_error_pct"] == o.max_error_pct
    # A parameter file for another controller is a one-line error naming it.
    bad = tmp_path / "crisp.json"
    bad.write_text(json.dumps({"controller": "crisp-tuned", "rates": {}}), encoding="utf-8")
    assert main(["codegen", str(bad), "--out", str(tmp_path / "b")]) == 1
    err = capsys.readouterr().err
    assert "crisp.json" in err and "not 'linear'" in err and err.count("\n") == 1


def test_codegen_linear_means_the_registrys_linear_gains(tmp_path: Path) -> None:
    """``codegen linear`` fits the gains the ``linear``/``linear-fixed`` controllers use (the packaged
    tuned ones), not the untuned starting point: one meaning of ``linear`` everywhere."""
    from fuzzytrack.robot.params import packaged_params_path

    assert main(["codegen", "linear", "--out", str(tmp_path / "word")]) == 0
    assert main(["codegen", str(packaged_params_path("linear")), "--out", str(tmp_path / "file")]) == 0
    word = (tmp_path / "word" / "fuzzy_tables.c").read_text(encoding="utf-8")
    assert word == (tmp_path / "file" / "fuzzy_tables.c").read_text(encoding="utf-8")
    # ... and not the untuned starting gains (what the word meant before).
    untuned = tmp_path / "untuned.json"
    gains = LinearGains().as_dict()
    doc = {"controller": "linear", "gains": gains, "provenance": {}}
    untuned.write_text(json.dumps(doc), encoding="utf-8")
    assert main(["codegen", str(untuned), "--out", str(tmp_path / "untuned")]) == 0
    tables = word.split("*/", 1)[1]  # past the banner, which names the source file
    assert tables != (tmp_path / "untuned" / "fuzzy_tables.c").read_text(encoding="utf-8").split("*/", 1)[1]
