"""The linear baseline on the firmware: ``libfwhost`` built with the linear tables (issue 15 item 2).

``fuzzytrack codegen linear.json`` writes the linear law as the fuzzy tables' C; the host
build of the unchanged firmware (``make host-lib TABLES=DIR``) must give, on every input
code pair and through the measurement-frame path, exactly the wheel rates of Python's
``linear-fixed`` controller (the codegen model, independent of the C).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.cli import main
from fuzzytrack.robot.controllers import make_controller
from tests.firmware import test_host
from tests.firmware.test_host import FwHost, _make, meas_frame, s8

pytestmark = test_host.pytestmark  # gcc and make

#: The README's tuned linear gains (any gains do; these saturate the turn inside the frame).
GAINS = {"k_turn": 1.04, "turn_max": 0.64, "k_speed": 1.28, "forward_max": 0.73, "back_max": 0.63,
         "target_box_px": 164.0}  # fmt: skip


@pytest.mark.slow
def test_host_firmware_with_linear_tables_gives_linear_fixed_rates_bit_exact(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "linear.json"
    params.write_text(json.dumps({"controller": "linear", "gains": GAINS}), encoding="utf-8")
    tables = tmp_path / "tables"
    assert main(["codegen", str(params), "--out", str(tables)]) == 0
    capsys.readouterr()
    _make("host-lib", f"BUILD={tmp_path / 'build'}", f"TABLES={tables}")
    fw = FwHost(tmp_path / "build" / "host" / "libfwhost.so")
    ctl = make_controller("linear-fixed", rules=params)
    xq, bq = np.meshgrid(np.arange(-128, 128), np.arange(256), indexing="ij")
    # Python: the controller's rates for the inputs each code stands for (2.5 px, 1 px).
    py = ctl.decide_array(xq * 2.5, bq.astype(float), True)
    want_left = np.rint(py.left_rate * 127).astype(int)
    want_right = np.rint(py.right_rate * 127).astype(int)
    got = np.array([[fw.fis_eval(int(x), int(b)) for b in range(256)] for x in range(-128, 128)])
    np.testing.assert_array_equal(got[..., 0], want_left)
    np.testing.assert_array_equal(got[..., 1], want_right)
    # The chip's measurement frame (flags fuzzy | found) applies exactly those wheel rates.
    fw.reset()
    for seq, (x, box) in enumerate([(0, 60), (-128, 0), (127, 255), (28, 130), (-60, 240), (90, 164)]):
        reply = fw.rx(meas_frame(seq, 0x03, x, box))
        assert reply[2] == 0x00 and reply[7] == 0x06
        one = ctl.decide(x * 2.5, float(box), True)
        assert (s8(reply[3]), s8(reply[4])) == (round(one.left_rate * 127), round(one.right_rate * 127))
