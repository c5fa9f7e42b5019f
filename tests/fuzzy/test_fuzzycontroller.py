"""The fuzzy controller on the default rule base, at the paper's crisp boundaries.

Crisp rule (Abdullah et al., section III; fuzzy.crisp): no ball or box < 10 -> P;
box > 230 -> B; 130 <= box <= 230 -> S; |x| <= 70 -> F; else L / R.  The fuzzy
controller keeps the intent (turn toward the ball, forward when far, stop near 136,
back off when close) but is continuous across every threshold.  Where it differs on
purpose (fuzzy/fuzzycontroller.py docstring): a box below 10 px with a ball found drives
toward it; the stop is the 144..160 px plateau, not the 130..230 band, so the robot still
creeps forward at 130..144 px and already backs off slowly at 170..230 px, at the crisp
rate from 240 px; an off-centre ball turns the robot even at the stop size.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fuzzy import CommandRates, Controller, CrispController, Decision, FuzzyController, dumps, load
from fuzzy.io import convert, default_rules_path, hand_rules_path
from tests.tolerances import DEFAULT_RULES_TABLE_MAX_ERROR, FUZZY_CONTINUITY_PER_PX, FUZZY_EXACT_TOL

FUZZY = FuzzyController()
CRISP = CrispController()
#: The hand-written rule base, whose design the docstring of fuzzy.fuzzycontroller states
#: (the default is it with tuned output sets, so its rates differ by a few hundredths).
HAND = FuzzyController(load(hand_rules_path()))


def test_protocol_and_construction(tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert isinstance(FUZZY, Controller) and FUZZY.name == "fuzzy"
    assert FUZZY.system.source is not None and FUZZY.system.source.endswith("ball_follow.fis")
    fll = tmp_path / "ball.fll"
    fll.write_text(dumps(convert(load(default_rules_path()), "fll").system, "fll"))
    other = FuzzyController.from_file(fll)
    d1, d2 = other.decide(40.0, 90.0, True), FUZZY.decide(40.0, 90.0, True)
    assert abs(d1.left_rate - d2.left_rate) < 0.02  # same rules, fuzzylite's midpoint sampling
    with pytest.raises(ValueError, match="needs exactly the inputs"):
        FuzzyController(
            load(default_rules_path()).__class__(
                **{**_fields(), "name": "x", "inputs": load(default_rules_path()).inputs[:1], "blocks": ()}
            )
        )


def _fields() -> dict[str, object]:
    s = load(default_rules_path())
    return {"name": s.name, "inputs": s.inputs, "outputs": s.outputs, "blocks": s.blocks, "kind": s.kind}


def test_no_ball_is_the_papers_search() -> None:
    d = FUZZY.decide(0.0, 0.0, False)
    assert d == Decision("P", *CommandRates().P)
    assert d == CRISP.decide(0.0, 0.0, False)


@pytest.mark.parametrize("box", [10.0, 30.0, 60.0, 100.0])
def test_centred_far_ball_drives_forward(box: float) -> None:
    d = FUZZY.decide(0.0, box, True)
    assert CRISP.command(0.0, box, True) == "F"
    assert d.command is None
    assert d.left_rate == pytest.approx(d.right_rate, abs=FUZZY_EXACT_TOL) and d.left_rate > 0.2


@pytest.mark.parametrize("x", [-300.0, -150.0, -71.0, 71.0, 150.0, 300.0])
@pytest.mark.parametrize("box", [20.0, 90.0, 136.0])
def test_turns_toward_the_ball(x: float, box: float) -> None:
    d = FUZZY.decide(x, box, True)
    turn = d.right_rate - d.left_rate  # > 0 turns left, toward a ball on the left
    assert turn * np.sign(x) <= FUZZY_EXACT_TOL  # never away from the ball
    # it turns at every distance, also at the stop size where crisp's S ignores the offset
    # (deliberate: the 'near' row turns in place toward an off-centre ball)
    assert turn * np.sign(x) < -0.05
    if abs(x) >= 150:
        assert turn * np.sign(x) < -0.2


def test_stop_target_and_back_off() -> None:
    # the drive reaches 0 inside crisp's stop band (130..230 px), so a robot closing in on a
    # still ball comes to rest where the paper's acquisition window counts it as stopped
    for box in (144.0, 150.0, 160.0):
        d = HAND.decide(0.0, box, True)
        assert CRISP.command(0.0, box, True) == "S"
        assert abs(d.left_rate) < FUZZY_EXACT_TOL and abs(d.right_rate) < FUZZY_EXACT_TOL
    drive = [HAND.decide(0.0, box, True).left_rate for box in (100.0, 130.0, 136.0, 143.0)]
    assert all(a > b > 0 for a, b in itertools.pairwise(drive))  # slowing down, still closing in
    for box in (231.0, 240.0, 255.0, 300.0, 480.0):
        d = HAND.decide(0.0, box, True)
        assert CRISP.command(0.0, box, True) == "B"
        assert d.left_rate < -0.25 and d.right_rate < -0.25
    # full back-off from 240 px: the uint8 box code on the wire saturates at 255 (firmware/PROTOCOL.md)
    for box in (240.0, 255.0, 300.0):
        assert HAND.decide(0.0, box, True).left_rate == pytest.approx(CommandRates().B[0])
    # deliberate difference: crisp stops anywhere in 130..230, fuzzy already backs off slowly
    assert CRISP.command(0.0, 200.0, True) == "S" and HAND.decide(0.0, 200.0, True).left_rate < -0.1
    # the tuned default creeps there at most 0.012 ('stop' tuned to +0.012)
    assert all(abs(FUZZY.decide(0.0, box, True).left_rate) < 0.013 for box in (144.0, 150.0, 160.0))


def test_tiny_box_is_a_far_ball_not_search() -> None:
    assert CRISP.command(0.0, 5.0, True) == "P"
    d = FUZZY.decide(0.0, 5.0, True)
    assert d.command is None and d.left_rate > 0.5 and d.right_rate > 0.5


@pytest.mark.parametrize(
    ("x0", "b0", "x1", "b1"),
    [
        (70, 60, 71, 60),
        (-70, 60, -71, 60),
        (0, 129.9, 0, 130),
        (100, 129, 100, 130),
        (0, 230, 0, 231),
        (0, 9, 0, 10),
    ],
)
def test_continuous_across_crisp_thresholds(x0: float, b0: float, x1: float, b1: float) -> None:
    a, b = HAND.decide(x0, b0, True), HAND.decide(x1, b1, True)
    assert abs(a.left_rate - b.left_rate) <= FUZZY_CONTINUITY_PER_PX
    assert abs(a.right_rate - b.right_rate) <= FUZZY_CONTINUITY_PER_PX
    assert CRISP.command(x0, b0, True) != CRISP.command(x1, b1, True)


def test_mirror_symmetry_and_array_agreement() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(-320, 320, 400)
    box = rng.uniform(0, 480, 400)
    found = rng.uniform(size=400) > 0.2
    arr = FUZZY.decide_array(x, box, found)
    mirror = FUZZY.decide_array(-x, box, True)
    for i in range(0, 400, 13):
        d = FUZZY.decide(float(x[i]), float(box[i]), bool(found[i]))
        assert arr[i] == pytest.approx(d) if False else (arr[i].command == d.command)
        assert arr.left_rate[i] == pytest.approx(d.left_rate, abs=1e-12)
        assert arr.right_rate[i] == pytest.approx(d.right_rate, abs=1e-12)
    ok = found
    np.testing.assert_allclose(arr.left_rate[ok], mirror.right_rate[ok], atol=1e-12)
    assert set(arr.command.tolist()) <= {"", "P"} and (arr.command == "P").sum() == (~found).sum()


def test_bad_measurements() -> None:
    with pytest.raises(ValueError, match="box_size_px"):
        FUZZY.decide(0.0, -1.0, True)
    with pytest.raises(ValueError, match="x_offset_px"):
        FUZZY.decide(float("nan"), 10.0, True)
    with pytest.raises(ValueError, match="box_size_px"):
        FUZZY.decide_array([0.0, 1.0], [10.0, float("inf")])


def test_smooth_enough_for_a_17x17_bilinear_table() -> None:
    """The firmware's 17 x 17 tables of the default rule base stay within 1 % of the range.

    Nodes every 16 codes: x_offset_px = 2.5 * (-128 + 16 i), box_size_px = 16 j (the last,
    256, beyond the uint8 codes, as the table's edge), fitted by codegen's default minimax
    fit and checked on every code pair.  The surface is far from bilinear nowhere: plain
    node sampling (no fit) stays within 1.6 %, and the fit halves the worst cell.
    """
    from codegen.controller import tables_for
    from codegen.report import error_report
    from codegen.source import load_rules
    from codegen.tables import sample_rule_base

    tables = tables_for(default_rules_path())
    report = error_report(tables, sample_rule_base(load_rules(default_rules_path()), tables.quant))
    assert [o.name for o in report.outputs] == ["left_rate", "right_rate"]
    for o in report.outputs:
        assert o.max_error_pct <= 100 * DEFAULT_RULES_TABLE_MAX_ERROR, (
            f"{o.name}: {o.max_error_pct:.3f} % of range"
        )
    s = FUZZY.system
    gx = 2.5 * np.arange(-128, 129, 16)
    gb = np.arange(0, 257, 16).astype(float)
    nodes = s.evaluate(x_offset_px=gx[:, None], box_size_px=gb[None, :])
    cx, cb = np.meshgrid(np.arange(-128, 128), np.arange(0, 256), indexing="ij")
    true = s.evaluate(x_offset_px=2.5 * cx, box_size_px=cb.astype(float))
    i, fx = (cx + 128) // 16, ((cx + 128) % 16) / 16.0
    j, fb = cb // 16, (cb % 16) / 16.0
    for o in s.outputs:
        t = nodes[o.name]
        est = (t[i, j] * (1 - fx) + t[i + 1, j] * fx) * (1 - fb) + (
            t[i, j + 1] * (1 - fx) + t[i + 1, j + 1] * fx
        ) * fb
        err = np.abs(est - true[o.name]).max() / (o.range[1] - o.range[0])
        assert err <= 2 * DEFAULT_RULES_TABLE_MAX_ERROR, f"{o.name}: {100 * err:.3f} % of range"
