"""Host tests of the portable firmware (``firmware/src``), built with gcc.

* the C unit tests (``make -C firmware host-test``: sanitizers, 100,000 random
  bytes into the parser against a reference model, timing, watchdog);
* ``libfwhost.so`` through ctypes against independent references:
  ``fuzzytrack.sim.stepgen`` tick for tick, the paper's crisp rule as implemented by
  ``fuzzy.CrispController`` (Abdullah et al., section III), the letter rates of
  ``fuzzy.CommandRates``, the shared vectors ``firmware/protocol/vectors.txt``
  (CRCs recomputed here by polynomial division), and the codegen fixed-point
  model (``codegen.tables.TableSet.evaluate_codes``) against the C it emits.
"""

from __future__ import annotations

import ctypes
import os
import random
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from codegen.fixedpoint import round_half_away
from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates
from fuzzytrack.sim.stepgen import DEFAULT_CONFIG, StepGen, StepGenConfig, TimedTargets, simulate

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
VECTORS = FIRMWARE / "protocol" / "vectors.txt"

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None or shutil.which("make") is None,
    reason="needs gcc and make (apt-get install gcc make)",
)

#: CRC-8/SMBUS generator x^8 + x^2 + x + 1 (PROTOCOL.md).
POLY = 0x107


def crc8_division(data: bytes) -> int:
    """CRC as the remainder of ``data * x^8`` divided by the generator over GF(2)."""
    m = int.from_bytes(data, "big") << 8
    for bit in range(len(data) * 8 + 7, 7, -1):
        if m >> bit & 1:
            m ^= POLY << (bit - 8)
    return m & 0xFF


def _make(*args: str) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(["make", "-C", str(FIRMWARE), *args], capture_output=True, text=True, check=False)
    assert r.returncode == 0, f"make {' '.join(args)} failed:\n{r.stdout}\n{r.stderr}"
    return r


class FwHost:
    """ctypes view of ``libfwhost.so`` (``firmware/hal/host/fwhost.h``)."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.CDLL(str(path))
        u8p = ctypes.POINTER(ctypes.c_uint8)
        sigs: dict[str, tuple[list[object], object]] = {
            "fwhost_reset": ([], None),
            "fwhost_rx": ([u8p, ctypes.c_uint16], None),
            "fwhost_advance_ticks": ([ctypes.c_uint32], None),
            "fwhost_tick_hz": ([], ctypes.c_uint32),
            "fwhost_tx_read": ([u8p, ctypes.c_uint16], ctypes.c_uint16),
            "fwhost_position": ([ctypes.c_uint8], ctypes.c_int32),
            "fwhost_pulses": ([ctypes.c_uint8], ctypes.c_uint32),
            "fwhost_rate_q": ([ctypes.c_uint8], ctypes.c_int8),
            "fwhost_target_q": ([ctypes.c_uint8], ctypes.c_int8),
            "fwhost_dir": ([ctypes.c_uint8], ctypes.c_uint8),
            "fwhost_step_level": ([ctypes.c_uint8], ctypes.c_uint8),
            "fwhost_timing_violations": ([], ctypes.c_uint32),
            "fwhost_config_modulus": ([], ctypes.c_uint32),
            "fwhost_config_ramp_ticks": ([], ctypes.c_uint32),
            "fwhost_config_watchdog_ramp_ticks": ([], ctypes.c_uint32),
            "fwhost_config_frame_timeout_ramp_ticks": ([], ctypes.c_uint32),
            "fis_eval": (
                [ctypes.c_int8, ctypes.c_uint8, ctypes.POINTER(ctypes.c_int8), ctypes.POINTER(ctypes.c_int8)],
                None,
            ),
        }
        for name, (argtypes, restype) in sigs.items():
            fn = getattr(lib, name)
            fn.argtypes = argtypes
            fn.restype = restype
        self.lib = lib
        self._buf = (ctypes.c_uint8 * 4096)()

    def reset(self) -> None:
        self.lib.fwhost_reset()

    def rx(self, data: bytes) -> bytes:
        """Feed bytes; return everything the chip sent meanwhile."""
        buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        self.lib.fwhost_rx(buf, len(data))
        out = bytearray()
        while n := self.lib.fwhost_tx_read(self._buf, len(self._buf)):
            out += bytes(self._buf[:n])
        return bytes(out)

    def advance(self, ticks: int) -> None:
        self.lib.fwhost_advance_ticks(ticks)

    def fis_eval(self, x: int, box: int) -> tuple[int, int]:
        left, right = ctypes.c_int8(), ctypes.c_int8()
        self.lib.fis_eval(x, box, ctypes.byref(left), ctypes.byref(right))
        return left.value, right.value

    def motor(self, m: int) -> tuple[int, int, int, int, int, int]:
        """(rate_q, target_q, pulses, position, step level, dir level) of motor m."""
        lib = self.lib
        return (
            int(lib.fwhost_rate_q(m)),
            int(lib.fwhost_target_q(m)),
            int(lib.fwhost_pulses(m)),
            int(lib.fwhost_position(m)),
            int(lib.fwhost_step_level(m)),
            int(lib.fwhost_dir(m)),
        )


@pytest.fixture(scope="module")
def fw(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FwHost]:
    """The host library built from the checkout (generated tables, or the test double)."""
    build = tmp_path_factory.mktemp("fwbuild")
    _make("host-lib", f"BUILD={build}")
    yield FwHost(build / "host" / "libfwhost.so")


def rate_frame(seq: int, left: int, right: int) -> bytes:
    body = bytes([0x02, seq & 0xFF, left & 0xFF, right & 0xFF])
    return b"\xa5" + body + bytes([crc8_division(body)])


def meas_frame(seq: int, flags: int, x: int, box: int) -> bytes:
    body = bytes([0x01, seq & 0xFF, flags, x & 0xFF, box])
    return b"\xa5" + body + bytes([crc8_division(body)])


def s8(b: int) -> int:
    return b - 256 if b > 127 else b


# --- the C unit tests -----------------------------------------------------------------


@pytest.mark.slow
def test_c_unit_tests_pass_under_sanitizers(tmp_path: Path) -> None:
    r = _make("host-test", f"BUILD={tmp_path}")
    assert "100000 random bytes" in r.stdout and "firmware == reference" in r.stdout, r.stdout
    assert " 0 failures" in r.stdout, r.stdout
    assert "-fsanitize=undefined,address" in r.stdout


# --- configuration ------------------------------------------------------------------


def test_stepgen_config_matches_the_build(fw: FwHost) -> None:
    lib = fw.lib
    assert lib.fwhost_tick_hz() == DEFAULT_CONFIG.tick_hz
    assert lib.fwhost_config_modulus() == DEFAULT_CONFIG.modulus
    assert lib.fwhost_config_ramp_ticks() == DEFAULT_CONFIG.ramp_ticks
    assert lib.fwhost_config_watchdog_ramp_ticks() == DEFAULT_CONFIG.watchdog_ramp_ticks
    assert lib.fwhost_config_frame_timeout_ramp_ticks() == DEFAULT_CONFIG.frame_timeout_ramp_ticks


def test_documented_rates() -> None:
    # firmware/README.md: 1000 steps/s at code 127, 3,937 steps/s^2, stop 500..502 ms.
    cfg = DEFAULT_CONFIG
    assert cfg.modulus == 635
    assert cfg.max_rate_steps_per_s == pytest.approx(1000.0)
    assert cfg.accel_steps_per_s2 == pytest.approx(3937.0, abs=0.5)
    assert cfg.watchdog_s == pytest.approx((0.5, 0.502))
    assert cfg.steps_per_s(-128) == -cfg.max_rate_steps_per_s
    with pytest.raises(ValueError, match="modulus"):
        StepGenConfig(max_step_hz=3000)


# --- stepgen against the C ------------------------------------------------------------


def _compare(fw: FwHost, gen: StepGen, where: str) -> None:
    for m in (0, 1):
        mm = gen.motors[m]
        want = (mm.rate_q, mm.target_q, mm.pulses, mm.position, mm.step, mm.dir)
        assert fw.motor(m) == want, f"{where}, motor {m}: C {fw.motor(m)} != model {want}"


def test_stepgen_matches_c_tick_for_tick(fw: FwHost) -> None:
    rng = random.Random(6)
    fw.reset()
    gen = StepGen()
    ticks = 0
    for seg in range(60):
        kind = rng.random()
        if kind < 0.6:
            data = rate_frame(seg, rng.randint(-128, 127), rng.choice([0, 127, -127, rng.randint(-128, 127)]))
        elif kind < 0.9:
            data = rng.choice(b"PFSBLR").to_bytes(1, "big")
        else:
            data = b"\x00"  # not a valid input: no kick, no reply
        reply = fw.rx(data)
        if reply:
            assert len(reply) == 9
            gen.command(s8(reply[3]), s8(reply[4]))
        # Mostly short stretches, some past the 500 ms watchdog (2,510 ticks).
        n = rng.choice([rng.randint(1, 400), rng.randint(400, 2000), rng.randint(2400, 4000)])
        for _ in range(n):
            fw.advance(1)
            gen.tick()
            ticks += 1
            _compare(fw, gen, f"segment {seg}, tick {ticks}")
    assert gen.watchdog_events > 0, "the script never reached the watchdog"
    assert sum(m.pulses for m in gen.motors) > 1000
    assert fw.lib.fwhost_timing_violations() == 0


def test_stepgen_advance_equals_single_ticks() -> None:
    rng = random.Random(1)
    for trial in range(30):
        a, b = StepGen(), StepGen()
        for _ in range(12):
            left, right = rng.randint(-128, 127), rng.randint(-128, 127)
            a.command(left, right)
            b.command(left, right)
            n = rng.choice([rng.randint(0, 50), rng.randint(50, 3000), rng.randint(3000, 9000)])
            a.advance(n)
            for _ in range(n):
                b.tick()
            assert a == b, f"trial {trial}: advance({n}) differs from {n} ticks"


def test_simulate_counts_exact_steps() -> None:
    # At a steady code q the accumulator gains q * modulus every modulus ticks: exactly q steps.
    cfg = DEFAULT_CONFIG
    ramp = 127 * cfg.ramp_ticks
    gen = simulate([TimedTargets(0, 127, -64)], ramp + 1000)
    p0 = (gen.motors[0].pulses, gen.motors[1].pulses)
    for _ in range(50):  # a valid input every 254 ms keeps the watchdog quiet
        gen.command(127, -64)
        gen.advance(2 * cfg.modulus)
    assert gen.watchdog_events == 0
    assert gen.motors[0].pulses - p0[0] == 127 * 100
    assert gen.motors[1].pulses - p0[1] == 64 * 100
    assert gen.motors[1].position < 0 and gen.motors[1].dir == 0
    with pytest.raises(ValueError, match="after the end"):
        simulate([TimedTargets(10, 1, 1)], 5)


# --- the controller on the chip ---------------------------------------------------------


def test_crisp_on_chip_matches_crisp_controller_on_every_code(fw: FwHost) -> None:
    # PROTOCOL.md: x_offset_q is 2.5 px per code, box_size_q 1 px per code; the chip's
    # crisp rule must agree with fuzzy.CrispController (the paper's rule) on all 65536.
    ctl = CrispController()
    fw.reset()
    letters = bytearray()
    for x in range(-128, 128):
        for box in range(256):
            reply = fw.rx(meas_frame(x, 0x01, x, box))
            assert len(reply) == 9 and reply[8] == crc8_division(reply[1:8])
            letters.append(reply[2])
    got = np.frombuffer(bytes(letters), dtype=np.uint8).reshape(256, 256)
    xs = np.arange(-128, 128)[:, None] * 2.5
    boxes = np.arange(256)[None, :].astype(float)
    want = ctl.decide_array(xs, boxes, True).command
    assert (got == np.vectorize(ord)(want)).all()


def test_letter_rates_are_command_rates_in_codes(fw: FwHost) -> None:
    rates = CommandRates()
    fw.reset()
    for letter in "PFSBLR":
        reply = fw.rx(letter.encode())
        want = round_half_away(np.asarray(rates.of(letter)) * 127)  # type: ignore[arg-type]
        assert (s8(reply[3]), s8(reply[4])) == tuple(int(v) for v in want), letter
        assert reply[2] == ord(letter) and reply[7] == 0x08


# --- the shared vectors ---------------------------------------------------------------


def _vectors() -> list[tuple[int, str, list[bytes], bytes]]:
    """(line, kind, byte runs of the left side split at ``..`` = 10 ms idle, right side)."""
    out = []
    for lineno, raw in enumerate(VECTORS.read_text(encoding="utf-8").splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        kind, _, rest = line.partition(" ")
        lhs, eq, rhs = rest.partition("=")
        assert kind in ("crc", "rx") and eq, f"{VECTORS}:{lineno}: expected 'crc ... = ..' or 'rx ... = ...'"
        out.append((lineno, kind, [bytes.fromhex(run) for run in lhs.split("..")], bytes.fromhex(rhs)))
    return out


def test_vectors_file_crcs_are_crc8_smbus() -> None:
    vectors = _vectors()
    assert crc8_division(b"123456789") == 0xF4  # the CRC-8/SMBUS check value
    for lineno, kind, runs, rhs in vectors:
        if kind == "crc":
            assert rhs == bytes([crc8_division(b"".join(runs))]), f"vectors.txt:{lineno}"
        else:
            for k in range(0, len(rhs), 9):
                reply = rhs[k : k + 9]
                assert reply[0] == 0x5A and reply[8] == crc8_division(reply[1:8]), f"vectors.txt:{lineno}"
    assert sum(1 for v in vectors if v[1] == "rx") >= 30


def test_vectors_replay_through_the_library(fw: FwHost) -> None:
    idle_ticks = int(fw.lib.fwhost_tick_hz()) // 100  # ".." = 10 ms
    for lineno, kind, runs, rhs in _vectors():
        if kind == "rx":
            fw.reset()
            got = b""
            for i, run in enumerate(runs):
                if i:
                    fw.advance(idle_ticks)
                got += fw.rx(run)
            assert got == rhs, f"vectors.txt:{lineno}"


# --- the generated fuzzy controller -----------------------------------------------------


@pytest.mark.slow
def test_fis_eval_built_on_host_equals_codegen_model(tmp_path: Path, repo_root: Path) -> None:
    from codegen.generate import generate
    from codegen.grid import Grid

    tables_dir = tmp_path / "tables"
    gen = generate(
        repo_root / "fuzzy" / "data" / "ball_follow.fis", tables_dir, grid=Grid.uniform(9, 9), progress=False
    )
    _make("host-lib", f"BUILD={tmp_path / 'build'}", f"TABLES={tables_dir}")
    fw = FwHost(tmp_path / "build" / "host" / "libfwhost.so")
    xs, boxes = np.meshgrid(np.arange(-128, 128), np.arange(256), indexing="ij")
    model = gen.tables.evaluate_codes(xs, boxes)
    got = np.array([[fw.fis_eval(int(x), int(b)) for b in range(256)] for x in range(-128, 128)])
    np.testing.assert_array_equal(got[..., 0], model["left_rate"])
    np.testing.assert_array_equal(got[..., 1], model["right_rate"])
    # ... and the measurement frame path applies exactly those rates (flags fuzzy | found).
    fw.reset()
    for x, box in [(0, 60), (-128, 0), (127, 255), (28, 130), (-60, 240)]:
        reply = fw.rx(meas_frame(1, 0x03, x, box))
        assert reply[2] == 0x00 and reply[7] == 0x06
        assert (s8(reply[3]), s8(reply[4])) == (
            model["left_rate"][x + 128, box],
            model["right_rate"][x + 128, box],
        )


def _c_declarations(header: Path) -> set[str]:
    """``#define NAME VALUE`` lines and prototypes/externs of a C header, whitespace-normalised."""
    text = re.sub(r"/\*.*?\*/", " ", header.read_text(encoding="utf-8"), flags=re.S)
    lines = text.splitlines()
    out = {" ".join(ln.split()) for ln in lines if ln.startswith("#define FIS_")}
    code = " ".join(ln for ln in lines if not ln.startswith("#"))
    out.update(" ".join(st.split()) for st in code.split(";") if re.search(r"\bfis_\w+\s*[\[(]", st))
    return out


def test_firmware_uses_the_generated_interface() -> None:
    """One interface: the firmware includes the generated header, and the test double's stand-in
    (tests/double/fuzzy_tables.h, used only without tables) declares a subset of it, verbatim."""
    for src in ("src/control.c", "hal/pic/bench_pic.c", "tests/test_fw.c", "tests/fis_eval_double.c"):
        text = (FIRMWARE / src).read_text(encoding="utf-8")
        assert '#include "fuzzy_tables.h"' in text and "fis.h" not in text, src
    assert not (FIRMWARE / "src" / "fis.h").exists()
    double = _c_declarations(FIRMWARE / "tests" / "double" / "fuzzy_tables.h")
    generated = _c_declarations(FIRMWARE / "generated" / "fuzzy_tables.h")
    assert len(double) == 6 and double <= generated, double - generated


# --- make host-lib rebuilds what changed (issue 16) -------------------------------------------


def _firmware_copy(dst: Path) -> Path:
    """The firmware sources (no build output) in ``dst``, so a test can touch and edit them."""
    fw = dst / "firmware"
    shutil.copytree(FIRMWARE, fw, ignore=shutil.ignore_patterns("build"))
    return fw


def _make_host_lib(fw: Path, *args: str) -> bool:
    """``make host-lib`` in ``fw``; True when it rebuilt libfwhost.so (its mtime moved)."""
    lib = fw / "build" / "host" / "libfwhost.so"
    before = lib.stat().st_mtime_ns if lib.exists() else None
    cmd = ["make", "-C", str(fw), "host-lib", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    return lib.stat().st_mtime_ns != before


_HOST_LIB_INPUTS = (
    "src/config.h",
    "src/stepper.h",
    "src/fw_ram.h",
    "include/hal.h",
    "hal/host/fwhost.h",
    "generated/fuzzy_tables.h",
    "generated/fuzzy_tables.c",
    "src/app.c",
    "Makefile",
)


def test_host_lib_is_rebuilt_when_a_source_or_header_changes(tmp_path: Path) -> None:
    """A header (the portable ones, the host HAL's, the generated tables'), a source or the
    Makefile newer than libfwhost.so rebuilds it; untouched, nothing is rebuilt."""
    fw = _firmware_copy(tmp_path)
    assert _make_host_lib(fw)
    assert not _make_host_lib(fw)
    for changed in _HOST_LIB_INPUTS:
        # Every file (sources and build outputs) 100 s in the past, the changed one 50 s after
        # them: newer than the library whatever the file system's time resolution, and still
        # in the past, so the rebuilt outputs (stamped now) are newer than every input
        # however fast the build was (a future stamp would rebuild again).
        t0 = time.time() - 100.0
        for f in fw.rglob("*"):
            os.utime(f, (t0, t0))
        os.utime(fw / changed, (t0 + 50.0, t0 + 50.0))
        assert _make_host_lib(fw), f"make host-lib did not rebuild libfwhost.so after {changed} changed"
        assert not _make_host_lib(fw), changed


def test_host_lib_is_rebuilt_when_its_defines_change(tmp_path: Path) -> None:
    """A different configuration (framed-only mode, another tables folder) rebuilds the library
    even when no file is newer than it; going back rebuilds again."""
    fw = _firmware_copy(tmp_path)
    assert _make_host_lib(fw)
    assert not _make_host_lib(fw)
    assert _make_host_lib(fw, "FRAMED_ONLY=1")
    assert not _make_host_lib(fw, "FRAMED_ONLY=1")
    empty = tmp_path / "no_tables"  # no fuzzy_tables.c: the test double (an older file)
    empty.mkdir()
    assert _make_host_lib(fw, f"TABLES={empty}")
    assert (fw / "build" / "host" / "libfwhost.fis").read_text().strip() == "double"
    assert _make_host_lib(fw)
    assert (fw / "build" / "host" / "libfwhost.fis").read_text().strip() == "tables"
