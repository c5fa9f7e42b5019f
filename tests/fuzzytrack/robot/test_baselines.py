"""The baselines ``linear`` and ``crisp-tuned``: registry, parameter files, decide == decide_array."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy.decision import CommandRates
from fuzzy.linear import LinearController, LinearGains
from fuzzytrack.cli import main
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.robot.params import dumps_params

GAINS = st.builds(
    LinearGains,
    k_turn=st.floats(0, 4),
    turn_max=st.floats(0, 1),
    k_speed=st.floats(0, 4),
    forward_max=st.floats(0, 1),
    back_max=st.floats(0, 1),
    target_box_px=st.floats(20, 300),
)


@settings(max_examples=60, deadline=None)
@given(
    gains=GAINS,
    frames=st.lists(
        st.tuples(st.floats(-320, 320), st.floats(0, 480), st.booleans()), min_size=1, max_size=20
    ),
)
def test_linear_decide_and_decide_array_agree(
    gains: LinearGains, frames: list[tuple[float, float, bool]]
) -> None:
    ctl = LinearController(gains)
    x, box, found = (np.array(c) for c in zip(*frames, strict=True))
    arr = ctl.decide_array(x, box, found)
    for i, (xi, bi, fi) in enumerate(frames):
        assert ctl.decide(xi, bi, fi) == arr[i]


def test_linear_law_by_hand() -> None:
    """Default gains: a ball at the right edge, 68 px box: turn 0.4 (saturated), speed 0.5."""
    d = LinearController().decide(320.0, 68.0, True)
    assert (d.command, d.left_rate, d.right_rate) == (None, pytest.approx(0.9), pytest.approx(0.1))
    d = LinearController().decide(0.0, 272.0, True)  # twice the target: full back-off, saturated at 0.5
    assert (d.left_rate, d.right_rate) == (pytest.approx(-0.5), pytest.approx(-0.5))
    assert LinearController().decide(0.0, 0.0, False).command == "P"
    assert LinearController.kind == "rates"


@settings(max_examples=40, deadline=None)
@given(
    frames=st.lists(
        st.tuples(st.floats(-320, 320), st.floats(0, 480), st.booleans()), min_size=1, max_size=20
    )
)
def test_crisp_tuned_decide_and_decide_array_agree(frames: list[tuple[float, float, bool]]) -> None:
    ctl = make_controller("crisp-tuned")
    x, box, found = (np.array(c) for c in zip(*frames, strict=True))
    arr = ctl.decide_array(x, box, found)
    for i, (xi, bi, fi) in enumerate(frames):
        assert ctl.decide(xi, bi, fi) == arr[i]


def test_parameter_files_reach_the_controllers(tmp_path: Path) -> None:
    lin = tmp_path / "lin.json"
    lin.write_text(dumps_params("linear", {"k_turn": 2.0, "target_box_px": 150.0}, {}), encoding="utf-8")
    ctl = make_controller("linear", rules=lin)
    assert ctl.gains == LinearGains(k_turn=2.0, target_box_px=150.0)  # type: ignore[attr-defined]
    crisp = tmp_path / "crisp.json"
    crisp.write_text(dumps_params("crisp-tuned", {"L": (-0.1, 0.3), "R": (0.3, -0.1)}, {}), encoding="utf-8")
    c = make_controller("crisp-tuned", rules=crisp)
    assert c.rates.L == (-0.1, 0.3) and c.rates.F == CommandRates().F  # type: ignore[attr-defined]
    assert c.decide(-200.0, 50.0, True).left_rate == -0.1 and c.name == "crisp-tuned"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "lin.json:1: not a JSON parameter file"),
        ('{"controller": "crisp-tuned"}', "parameters are for controller 'crisp-tuned', not 'linear'"),
        ('{"controller": "linear", "gains": {"k_tun": 1}}', "unknown linear gain 'k_tun'"),
        ('{"controller": "linear", "gains": {"turn_max": 2}}', "turn_max must be in [0, 1]"),
    ],
)
def test_bad_parameter_file_is_one_line(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "lin.json"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError) as exc:
        make_controller("linear", rules=p)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_decide_cli_runs_linear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "lin.json"
    p.write_text(json.dumps({"controller": "linear", "gains": {"k_turn": 0.5}}), encoding="utf-8")
    argv = ["decide", "--controller", "linear", "--rules", str(p), "--x-offset", "320", "--box-size", "136"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["left_rate"] == pytest.approx(0.4) and out["right_rate"] == pytest.approx(-0.4)


def test_experiment_controllers_carry_their_own_files() -> None:
    """``[LABEL=]NAME[@FILE]``: one experiment compares controllers built from different files."""
    from fuzzytrack.analysis.experiments import ControllerFactory, controllers_from_names

    got = controllers_from_names(
        ["crisp", "fuzzy", "fuzzy-tuned=fuzzy@t/tuned.fis", "linear@l/tuned.json", "crisp-tuned"],
        rules="r.fis",
    )
    assert got == {
        "crisp": ControllerFactory("crisp"),
        "fuzzy": ControllerFactory("fuzzy", "r.fis"),
        "fuzzy-tuned": ControllerFactory("fuzzy", "t/tuned.fis"),
        "linear": ControllerFactory("linear", "l/tuned.json"),
        "crisp-tuned": ControllerFactory("crisp-tuned"),
    }
    with pytest.raises(ValueError, match="given twice"):
        controllers_from_names(["linear", "linear@x.json"])


def test_tuned_letter_rates_go_on_the_wire_as_rates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A crisp-tuned letter would make the chip drive its shipped rates: track sends rate frames."""
    import cv2

    from fuzzytrack.robot.track import default_mode
    from fuzzytrack.runlog import read_runlog
    from tests.fuzzytrack.helpers import synthetic_frames

    p = tmp_path / "crisp.json"
    p.write_text(dumps_params("crisp-tuned", {"L": (-0.1, 0.3), "R": (0.3, -0.1)}, {}), encoding="utf-8")
    assert default_mode("letters", on_chip=False, chip_letter_rates=False) == "rates"
    with pytest.raises(ValueError, match="not the chip's"):
        default_mode("letters", on_chip=False, legacy=True, chip_letter_rates=False)
    frames = tmp_path / "frames"
    frames.mkdir()
    for i, f in enumerate(synthetic_frames(3)):
        cv2.imwrite(str(frames / f"{i:03d}.png"), f.image)
    log = tmp_path / "run.jsonl"
    args = ["track", "--source", str(frames), "--port", "none", "--controller", "crisp-tuned"]
    assert main([*args, "--rules", str(p), "--log", str(log)]) == 0
    assert read_runlog(log).header.mode == "rates"
    # The packaged tuned rates (no --rules) are not the chip's either: rate frames.
    assert main([*args, "--log", str(tmp_path / "packaged.jsonl")]) == 0
    assert read_runlog(tmp_path / "packaged.jsonl").header.mode == "rates"
    # A file with the shipped rates (no letter overridden) is the chip's own: command frames as for crisp.
    shipped = tmp_path / "shipped.json"
    shipped.write_text(dumps_params("crisp-tuned", {}, {}), encoding="utf-8")
    assert main([*args, "--rules", str(shipped), "--log", str(tmp_path / "shipped.jsonl")]) == 0
    assert read_runlog(tmp_path / "shipped.jsonl").header.mode == "command"
    chip = ["track", "--source", str(frames), "--port", "loop://", "--controller", "crisp-tuned", "--on-chip"]
    assert main([*chip, "--rules", str(p), "--log", str(tmp_path / "chip.jsonl")]) == 1
    assert "has other rates" in capsys.readouterr().err


def test_track_log_names_the_packaged_rule_base_and_its_hash(tmp_path: Path) -> None:
    """Without --rules a fuzzy run still says which rule file it ran (the packaged one) and its sha256."""
    import hashlib

    import cv2

    from fuzzy import default_rules_path
    from fuzzytrack.runlog import read_runlog
    from tests.fuzzytrack.helpers import synthetic_frames

    frames = tmp_path / "frames"
    frames.mkdir()
    for i, f in enumerate(synthetic_frames(2)):
        cv2.imwrite(str(frames / f"{i:03d}.png"), f.image)
    log = tmp_path / "run.jsonl"
    base = ["track", "--source", str(frames), "--port", "none"]
    assert main([*base, "--controller", "fuzzy-fixed", "--log", str(log)]) == 0
    header = read_runlog(log).header
    assert header.rule_file == str(default_rules_path())
    assert header.rule_sha256 == hashlib.sha256(default_rules_path().read_bytes()).hexdigest()
    # crisp has no rule file, and says none.
    assert main([*base, "--controller", "crisp", "--log", str(tmp_path / "c.jsonl")]) == 0
    assert read_runlog(tmp_path / "c.jsonl").header.rule_file is None


def test_without_a_file_the_baselines_are_the_packaged_tuned_ones() -> None:
    """``crisp-tuned`` and ``linear`` default to fuzzy/data/{crisp_tuned,linear_tuned}.json."""
    from fuzzytrack.robot.params import packaged_params_path

    lin_file = packaged_params_path("linear")
    crisp_file = packaged_params_path("crisp-tuned")
    assert lin_file.name == "linear_tuned.json" and crisp_file.name == "crisp_tuned.json"
    lin = json.loads(lin_file.read_text(encoding="utf-8"))
    assert lin["provenance"]["command"].startswith("fuzzytrack tune linear --spec default --budget 200")
    assert make_controller("linear").gains == LinearGains(**lin["gains"])  # type: ignore[attr-defined]
    assert make_controller("linear").gains != LinearGains()  # type: ignore[attr-defined]
    crisp = json.loads(crisp_file.read_text(encoding="utf-8"))
    assert crisp["provenance"]["command"].startswith("fuzzytrack tune crisp --spec default --budget 200")
    rates = make_controller("crisp-tuned").rates  # type: ignore[attr-defined]
    assert rates.L == tuple(crisp["rates"]["L"]) and rates.F == tuple(crisp["rates"]["F"])
    assert rates != CommandRates()
    assert make_controller("crisp").rates == CommandRates()  # type: ignore[attr-defined]


def test_experiment_chunks_follow_the_packaged_parameters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A chunk of ``linear`` without a file is keyed by the packaged file's bytes (no stale resume)."""
    from fuzzytrack.analysis.experiments import ControllerFactory
    from fuzzytrack.robot import params

    before = ControllerFactory("linear").fingerprint()
    other = tmp_path / "linear_tuned.json"
    other.write_text(dumps_params("linear", {"k_turn": 2.0}, {}), encoding="utf-8")
    monkeypatch.setattr(params, "packaged_params_path", lambda controller: other)
    assert ControllerFactory("linear").fingerprint() != before
    assert ControllerFactory("crisp").fingerprint() == "crisp"
