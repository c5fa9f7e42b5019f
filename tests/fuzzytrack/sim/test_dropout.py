"""fuzzytrack.sim.dropout: the i.i.d. and Gilbert-Elliott models and the fit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.sim.camera import CameraParams, GeometricSensor, draw_errors
from fuzzytrack.sim.dropout import GilbertElliott, IidDropout, fit_from_runlog, fit_gilbert_elliott


def test_iid_is_the_simulators_original_draw() -> None:
    # Before issue 14 GeometricSensor drew: normal, normal, then random(n) < p from one generator.
    rng = np.random.default_rng(5)
    rng.normal(0, 2.0, 300)
    rng.normal(0, 2.0, 300)
    expected = rng.random(300) < 0.02
    assert (draw_errors(CameraParams(), n_frames=300, seed=5).dropped == expected).all()
    assert (GeometricSensor(CameraParams(), n_frames=300, seed=5)._drop == expected).all()
    assert IidDropout(0.5).sample(np.random.default_rng(0), 1000).mean() == pytest.approx(0.5, abs=0.05)


def test_gilbert_elliott_bursts_have_the_stated_length_and_rate() -> None:
    model = GilbertElliott(p_good_to_bad=0.01, p_bad_to_good=0.2)
    mask = model.sample(np.random.default_rng(1), 400_000)
    # Stationary loss p_gb / (p_gb + p_bg) = 1/21; mean burst 1 / p_bg = 5 frames.
    assert mask.mean() == pytest.approx(1 / 21, rel=0.05)
    edges = np.diff(mask.astype(int))
    bursts = np.count_nonzero(edges == 1)
    assert mask.sum() / bursts == pytest.approx(5.0, rel=0.05)
    iid = IidDropout(1 / 21).sample(np.random.default_rng(1), 400_000)
    assert iid.sum() / np.count_nonzero(np.diff(iid.astype(int)) == 1) < 1.1  # i.i.d.: bursts of ~1


def test_fit_counts_transitions_by_hand() -> None:
    seq = [True, True, False, False, True, True, True, False, True]
    fit = fit_gilbert_elliott([seq])
    # From a hit: TT, TF, TT, TT, TF -> 2 of 5 go to a miss; from a miss: FF, FT, FT -> 2 of 3 recover.
    assert fit.model.p_good_to_bad == pytest.approx(2 / 5)
    assert fit.model.p_bad_to_good == pytest.approx(2 / 3)
    assert (fit.misses, fit.bursts, fit.burst_lengths) == (3, 2, (2, 1))
    # Transitions are not counted across the cut between two segments.
    split = fit_gilbert_elliott([[True, False, True], [True, True]])
    assert split.model.p_good_to_bad == pytest.approx(1 / 2)
    with pytest.raises(ValueError, match="no frames"):
        fit_gilbert_elliott([])


def test_frame_rate_rescaling_keeps_burst_seconds() -> None:
    m = GilbertElliott(0.01, 0.25)
    same = m.at_frame_rate(30, 30)
    assert same.p_bad_to_good == pytest.approx(0.25)
    faster = m.at_frame_rate(24, 30)
    # Mean stay in seconds: 1 / (rate) with rate = -ln(1 - p) * fps, the same at both rates.
    assert -math.log(1 - faster.p_bad_to_good) * 30 == pytest.approx(-math.log(1 - 0.25) * 24)


@pytest.mark.slow
@pytest.mark.shared
def test_shipped_burst_model_is_the_fit_of_the_shared_video(shared: Path, tmp_path: Path) -> None:
    from fuzzytrack.cli import main
    from fuzzytrack.sim.families import load_spec
    from vision.labels import load_ball_free

    log = tmp_path / "video.jsonl"
    video = shared / "data" / "video" / "green-ball-640x480.mp4"
    assert main(["track", "--source", str(video), "--port", "none", "--log", str(log)]) == 0
    fit = fit_from_runlog(log, absent=load_ball_free())
    assert fit.frame_rate_hz is not None
    model = fit.model.at_frame_rate(fit.frame_rate_hz, 30.0)
    shipped = load_spec().dropouts["burst"]
    assert isinstance(shipped, GilbertElliott)
    assert shipped.p_good_to_bad == pytest.approx(model.p_good_to_bad, rel=1e-9)
    assert shipped.p_bad_to_good == pytest.approx(model.p_bad_to_good, rel=1e-9)
