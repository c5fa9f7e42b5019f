"""Quantisers: rounding, ends, clipping, round trips (conventions of firmware/PROTOCOL.md)."""

from __future__ import annotations

import numpy as np
import pytest

from codegen.fixedpoint import (
    InputQuant,
    OutputQuant,
    ball_quantisation,
    c_identifier,
    default_quantisation,
    round_half_away,
)


def test_round_half_away_from_zero() -> None:
    assert round_half_away([0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49, -0.49]).tolist() == [
        1,
        2,
        3,
        -1,
        -2,
        -3,
        0,
        0,
    ]


def test_round_rejects_nan() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        round_half_away([1.0, np.nan])


def test_ball_inputs_follow_the_protocol() -> None:
    x, box = ball_quantisation().inputs
    # PROTOCOL.md: 2.5 px per code, the paper's 70 px band is exactly 28 codes; 71 px is still 28.
    assert x.quantise([70.0, 71.0, -70.0, 1.25, -1.25, 0.0]).tolist() == [28, 28, -28, 1, -1, 0]
    assert (x.code_min, x.code_max, x.c_type, x.c_name) == (-128, 127, "int8_t", "x_offset_q")
    assert (box.code_min, box.code_max, box.c_type, box.c_name) == (0, 255, "uint8_t", "box_size_q")


def test_input_ends_and_clipping() -> None:
    x, box = ball_quantisation().inputs
    assert x.quantise([-320.0, 317.5, 318.75, 320.0, -1000.0, 1000.0]).tolist() == [
        -128,
        127,
        127,
        127,
        -128,
        127,
    ]
    assert box.quantise([0.0, -3.0, 254.5, 255.0, 255.49, 256.0, 480.0]).tolist() == [
        0,
        0,
        255,
        255,
        255,
        255,
        255,
    ]


def test_input_round_trip_every_code() -> None:
    for q in ball_quantisation().inputs:
        codes = q.codes()
        assert codes.size == 256
        assert np.array_equal(q.quantise(q.dequantise(codes)), codes)
        assert np.array_equal(q.index(codes), np.arange(256))


def test_index_rejects_out_of_range_codes() -> None:
    with pytest.raises(ValueError, match="box_size_px codes"):
        ball_quantisation().inputs[1].index([256])


def test_output_rates_follow_the_protocol() -> None:
    left = ball_quantisation().outputs[0]
    # PROTOCOL.md: clamp(round(rate * 127), -127, 127); the P rates 0.3 / -0.3 are 38 / -38.
    assert left.quantise([0.3, -0.3, 0.7, -0.5, 1.0, -1.0, 1.5, -1.5]).tolist() == [
        38,
        -38,
        89,
        -64,
        127,
        -127,
        127,
        -127,
    ]
    assert left.quantise([0.5 / 127, -0.5 / 127]).tolist() == [1, -1]
    codes = np.arange(-127, 128)
    assert np.array_equal(left.quantise(left.dequantise(codes)), codes)
    assert left.lsb == pytest.approx(1 / 127)


def test_output_with_offset_range() -> None:
    tip = OutputQuant("tip", 0.0, 30.0)
    assert tip.quantise([0.0, 15.0, 30.0]).tolist() == [-127, 0, 127]
    assert float(tip.dequantise(127)) == pytest.approx(30.0)


def test_generic_inputs_spread_over_their_range() -> None:
    q = default_quantisation([("service", (0.0, 10.0)), ("food", (-5.0, 5.0))], [("tip", (0.0, 30.0))])
    s, f = q.inputs
    assert not s.signed and s.quantise([0.0, 10.0]).tolist() == [0, 255]
    assert f.quantise([-5.0, 5.0]).tolist() == [0, 255]
    assert float(f.dequantise(255)) == pytest.approx(5.0)


def test_default_quantisation_needs_two_inputs() -> None:
    with pytest.raises(ValueError, match="exactly two inputs, this one has 3: a, b, c"):
        default_quantisation([("a", (0, 1)), ("b", (0, 1)), ("c", (0, 1))], [("y", (0, 1))])
    with pytest.raises(ValueError, match="at least one output"):
        default_quantisation([("a", (0, 1)), ("b", (0, 1))], [])


def test_bad_quantiser_parameters() -> None:
    with pytest.raises(ValueError, match="scale must be finite and > 0"):
        InputQuant("x", signed=True, scale=0.0)
    with pytest.raises(ValueError, match="lo < hi"):
        OutputQuant("y", 1.0, 1.0)


def test_c_identifier() -> None:
    assert c_identifier("x_offset_px") == "x_offset"
    assert c_identifier("left_rate") == "left_rate"
    assert c_identifier("2nd-input") == "v_2nd_input"


def test_one_number_path_equals_the_array_path() -> None:
    # The wire (fuzzytrack.robot.protocol) quantises one number per frame in plain Python;
    # it must give the array path's codes everywhere, halves and clipping included.
    from codegen.fixedpoint import OutputQuant, ball_quantisation, round_half_away_one

    values = np.concatenate([np.arange(-400.0, 400.0, 0.25), [0.5, -0.5, 2.5, -2.5, 1e9, -1e9]])
    assert [round_half_away_one(float(v)) for v in values] == round_half_away(values).tolist()
    q = ball_quantisation()
    odd = OutputQuant("y", -3.0, 7.0)
    for quant in (*q.inputs, *q.outputs, odd):
        assert [quant.quantise_one(float(v)) for v in values] == quant.quantise(values).tolist()
    for out in (q.outputs[0], odd):
        codes = np.arange(-127, 128)
        assert [out.dequantise_one(int(c)) for c in codes] == out.dequantise(codes).tolist()
    with pytest.raises(ValueError, match="non-finite"):
        round_half_away_one(float("nan"))
