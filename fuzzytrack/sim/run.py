"""Closed-loop simulation: plant, camera and controller interconnected with python-control.

The loop is ``control.interconnect`` of three discrete-time systems at the camera rate
(30 Hz by default), connected by signal name:

    scenario ──ball_x_m, ball_y_m, ball_visible, lighting──┐
                                                            ▼
    plant (x_m, y_m, theta_rad) ──────────────────────► camera ──found, x_offset_px, box_size_px──► controller
      ▲                                                                                                  │
      └────────────────────────────── left_rate, right_rate ◄───────────────────────────────────────────┘

and :func:`control.input_output_response` runs it over the scenario's time grid.  The
camera's shift register carries the frame of latency, so the loop has no algebraic
cycle.  The controller block is static: it calls ``controller.decide`` (python-control
may evaluate a static block several times per step; the block memoises the last
input, and every controller here is a pure function of its inputs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzytrack.sim.camera import CameraParams, GeometricSensor, Sensor, make_camera, project_ball
from fuzzytrack.sim.dropout import DropoutModel
from fuzzytrack.sim.plant import PLANT_STATES, DriveParams, make_plant
from fuzzytrack.sim.scenarios import Scenario

__all__ = [
    "COMMAND_CODES",
    "SCENARIO_INPUTS",
    "ScenarioSignals",
    "SimConfig",
    "SimRun",
    "frame_count",
    "make_closed_loop",
    "make_controller_block",
    "save_run",
    "scenario_signals",
    "simulate",
]

#: Command letters as numbers on the controller block's ``command_code`` output (-1: none).
COMMAND_CODES: str = "PFSBLR"
SCENARIO_INPUTS: tuple[str, ...] = ("ball_x_m", "ball_y_m", "ball_visible", "lighting")


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Everything about a simulated run except the scenario and the controller.

    Parameters
    ----------
    dt_s : float
        Frame period (1/30 s: the paper's webcam rate).
    drive : DriveParams
        Robot mechanics.
    camera : CameraParams
        Camera geometry and measurement errors.
    dropout : DropoutModel, optional
        Detection dropouts (:mod:`fuzzytrack.sim.dropout`); i.i.d. at
        ``camera.dropout_prob`` when None.
    """

    dt_s: float = 1.0 / 30.0
    drive: DriveParams = field(default_factory=DriveParams)
    camera: CameraParams = field(default_factory=CameraParams)
    dropout: DropoutModel | None = None


@dataclass(frozen=True)
class SimRun:
    """One simulated run, per frame (every array has shape ``(n,)``).

    ``found``, ``x_offset_px``, ``box_size_px`` are what the controller saw (noisy,
    delayed); ``true_found``, ``true_x_offset_px``, ``true_box_size_px`` the
    noise-free, undelayed image of the ball at the same frame (from the true poses).
    ``command`` holds the letter of the decision or ``""`` for a continuous controller.
    """

    scenario: str
    controller: str
    seed: int
    dt_s: float
    t_s: npt.NDArray[np.float64]
    x_m: npt.NDArray[np.float64]
    y_m: npt.NDArray[np.float64]
    theta_rad: npt.NDArray[np.float64]
    left_sps: npt.NDArray[np.float64]
    right_sps: npt.NDArray[np.float64]
    ball_x_m: npt.NDArray[np.float64]
    ball_y_m: npt.NDArray[np.float64]
    ball_visible: npt.NDArray[np.bool_]
    lighting: npt.NDArray[np.float64]
    found: npt.NDArray[np.bool_]
    x_offset_px: npt.NDArray[np.float64]
    box_size_px: npt.NDArray[np.float64]
    left_rate: npt.NDArray[np.float64]
    right_rate: npt.NDArray[np.float64]
    command: npt.NDArray[np.str_]
    true_found: npt.NDArray[np.bool_]
    true_x_offset_px: npt.NDArray[np.float64]
    true_box_size_px: npt.NDArray[np.float64]
    vision: bool = False
    config: SimConfig = field(default_factory=SimConfig)

    @property
    def ball_distance_m(self) -> npt.NDArray[np.float64]:
        """Distance from the robot's axle centre to the ball centre (m)."""
        return np.asarray(np.hypot(self.ball_x_m - self.x_m, self.ball_y_m - self.y_m))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def make_controller_block(controller: Controller, *, frame_width: int = 640, dt: float = 1.0 / 30.0) -> Any:
    """A static discrete-time block around ``controller.decide``.

    Inputs ``found, x_offset_px, box_size_px``; outputs ``left_rate, right_rate,
    command_code`` (index into :data:`COMMAND_CODES`, -1 for none).
    """
    half = frame_width / 2.0
    # python-control's static-I/O fixed point evaluates this block first with the
    # inputs of the previous pass, so a one-entry memo would miss; keep a few.
    memo: dict[tuple[float, float, float], list[float]] = {}

    def out(t: float, x: Any, u: npt.NDArray[np.float64], _: Any) -> list[float]:
        key = (float(u[0]), float(u[1]), float(u[2]))
        hit = memo.get(key)
        if hit is None:
            found = key[0] > 0.5
            xo = min(half, max(-half, key[1])) if found else 0.0
            d = controller.decide(xo, max(0.0, key[2]) if found else 0.0, found)
            code = COMMAND_CODES.index(d.command) if d.command is not None else -1
            if len(memo) >= 8:
                memo.clear()
            hit = memo[key] = [d.left_rate, d.right_rate, float(code)]
        return hit

    return ct.nlsys(
        None,
        out,
        dt=dt,
        inputs=["found", "x_offset_px", "box_size_px"],
        outputs=["left_rate", "right_rate", "command_code"],
        name="controller",
    )


def make_closed_loop(controller: Controller, sensor: Sensor, config: SimConfig) -> Any:
    """The interconnected closed loop (inputs :data:`SCENARIO_INPUTS`, outputs every signal)."""
    plant = make_plant(config.drive, dt=config.dt_s)
    camera = make_camera(config.camera, sensor, dt=config.dt_s)
    block = make_controller_block(controller, frame_width=config.camera.width_px, dt=config.dt_s)
    outputs = [
        *PLANT_STATES,
        "found",
        "x_offset_px",
        "box_size_px",
        "left_rate",
        "right_rate",
        "command_code",
    ]
    return ct.interconnect(
        [plant, camera, block],
        inputs=list(SCENARIO_INPUTS),
        outputs=outputs,
        name="closed_loop",
        dt=config.dt_s,
    )


def frame_count(duration_s: float, dt_s: float) -> int:
    """Frames in a run of ``duration_s``, both ends included (the first at ``t = 0``)."""
    # The 1e-9 keeps a duration that is a whole number of frames from losing its last
    # frame to rounding (e.g. 20 s / (1/30 s) = 599.9999999).
    return math.floor(duration_s / dt_s + 1e-9) + 1


@dataclass(frozen=True)
class ScenarioSignals:
    """A scenario sampled at each frame; every array has shape ``(n,)``."""

    t_s: npt.NDArray[np.float64]
    ball_x_m: npt.NDArray[np.float64]
    ball_y_m: npt.NDArray[np.float64]
    visible: npt.NDArray[np.bool_]
    lighting: npt.NDArray[np.float64]


def scenario_signals(scenario: Scenario, dt_s: float) -> ScenarioSignals:
    """The scenario's inputs at each frame: the one place both the reference loop and the
    firmware loop sample a scenario."""
    t = np.arange(frame_count(scenario.duration_s, dt_s), dtype=np.float64) * dt_s
    bx, by = scenario.ball_xy(t)
    return ScenarioSignals(t, bx, by, scenario.ball_visible(t), scenario.lighting_level(t))


def simulate(
    scenario: Scenario,
    controller: Controller,
    *,
    config: SimConfig | None = None,
    sensor: Sensor | None = None,
) -> SimRun:
    """Run ``controller`` through ``scenario`` in closed loop.

    Parameters
    ----------
    scenario : Scenario
        Ball motion, occlusions, lighting, seed, duration.
    controller : fuzzy.Controller
        Anything with ``decide(x_offset_px, box_size_px, found)``.
    config : SimConfig, optional
        Rates and models; defaults when omitted.
    sensor : Sensor, optional
        What measures each frame; the seeded pinhole model (:class:`GeometricSensor`)
        when omitted.  Pass a :class:`fuzzytrack.sim.render.VisionSensor` for vision in the loop.

    Returns
    -------
    SimRun
        The per-frame trace.  The same scenario, seed and controller give the same run.
    """
    cfg = config if config is not None else SimConfig()
    sig = scenario_signals(scenario, cfg.dt_s)
    t, bx, by, vis, light = sig.t_s, sig.ball_x_m, sig.ball_y_m, sig.visible, sig.lighting
    if sensor is None:
        sensor = GeometricSensor(cfg.camera, n_frames=t.size, seed=scenario.seed, dropout=cfg.dropout)
    loop = make_closed_loop(controller, sensor, cfg)
    x0 = np.zeros(loop.nstates)
    x0[:3] = scenario.robot_pose
    resp = ct.input_output_response(loop, t, np.vstack([bx, by, vis.astype(float), light]), x0)
    y = np.asarray(resp.outputs)
    pose = y[0:3]
    proj = project_ball(cfg.camera, pose[0], pose[1], pose[2], bx, by)
    codes = y[10].astype(int)
    letters = np.array([COMMAND_CODES[c] if c >= 0 else "" for c in codes], dtype="<U1")
    return SimRun(
        scenario=scenario.name,
        controller=str(controller.name),
        seed=scenario.seed,
        dt_s=cfg.dt_s,
        t_s=t,
        x_m=pose[0].copy(),
        y_m=pose[1].copy(),
        theta_rad=pose[2].copy(),
        left_sps=y[3].copy(),
        right_sps=y[4].copy(),
        ball_x_m=bx,
        ball_y_m=by,
        ball_visible=vis,
        lighting=light,
        found=y[5] > 0.5,
        x_offset_px=y[6].copy(),
        box_size_px=y[7].copy(),
        left_rate=y[8].copy(),
        right_rate=y[9].copy(),
        command=letters,
        true_found=proj.found & vis,
        true_x_offset_px=np.where(vis, proj.x_offset_px, 0.0),
        true_box_size_px=np.where(vis, proj.box_size_px, 0.0),
        vision=scenario.vision,
        config=cfg,
    )


def save_run(
    run: SimRun,
    path: str | Path,
    *,
    rule_file: str | None = None,
    detector: str | None = None,
    frame_extra: Mapping[str, npt.ArrayLike] | None = None,
    events: Sequence[tuple[float, str, str]] = (),
    header_extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``run`` as a run log (:mod:`fuzzytrack.runlog`) with the true robot and ball state per frame.

    The header's ``scenario`` holds the scenario name and seed and the simulator's
    settings; each frame's ``truth.extra`` holds the wheel step rates, the ball's
    visibility, the light level and the noise-free image (``true_found``,
    ``true_x_offset_px``, ``true_box_size_px``) so that :mod:`fuzzytrack.analysis.compare` can
    recompute the closed-loop metrics from the log alone.  ``frame_extra`` adds per-frame
    values (arrays of shape ``(n,)``) to ``truth.extra``; ``events`` ``(t_s, event,
    detail)`` are written as event lines before the first frame at or after ``t_s``;
    ``header_extra`` goes to the header's ``extra``.
    """
    from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter, TrueState

    cfg = run.config
    header = RunHeader(
        controller=run.controller,
        source="simulator",
        frame_width=cfg.camera.width_px,
        frame_height=cfg.camera.height_px,
        detector=detector or ("vision-in-the-loop" if run.vision else "simulated"),
        detector_params=asdict(cfg.camera),
        rule_file=rule_file,
        mode="simulated",
        extra=dict(header_extra or {}),
        scenario={
            "name": run.scenario,
            "seed": run.seed,
            "dt_s": run.dt_s,
            "vision": run.vision,
            "drive": asdict(cfg.drive),
            "camera": asdict(cfg.camera),
        },
    )
    out = Path(path)
    more = {k: np.asarray(v, dtype=float) for k, v in (frame_extra or {}).items()}
    queue = sorted(events)
    with RunLogWriter(out, header) as log:
        for k in range(len(run)):
            while queue and queue[0][0] <= float(run.t_s[k]) + 1e-12:
                t_e, name, detail = queue.pop(0)
                log.event(t_e, name, detail, frame_index=k)
            found = bool(run.found[k])
            letter = str(run.command[k])
            log.write(
                FrameRecord(
                    t_s=float(run.t_s[k]),
                    frame_index=k,
                    found=found,
                    x_offset_px=float(run.x_offset_px[k]) if found else None,
                    box_size_px=float(run.box_size_px[k]) if found else None,
                    command=letter or None,
                    left_rate=float(run.left_rate[k]),
                    right_rate=float(run.right_rate[k]),
                    truth=TrueState(
                        robot_x_m=float(run.x_m[k]),
                        robot_y_m=float(run.y_m[k]),
                        robot_heading_rad=float(run.theta_rad[k]),
                        ball_x_m=float(run.ball_x_m[k]),
                        ball_y_m=float(run.ball_y_m[k]),
                        extra={
                            "left_sps": float(run.left_sps[k]),
                            "right_sps": float(run.right_sps[k]),
                            "ball_visible": float(run.ball_visible[k]),
                            "lighting": float(run.lighting[k]),
                            "true_found": float(run.true_found[k]),
                            "true_x_offset_px": float(run.true_x_offset_px[k]),
                            "true_box_size_px": float(run.true_box_size_px[k]),
                            **{name: float(v[k]) for name, v in more.items()},
                        },
                    ),
                )
            )
        for t_e, name, detail in queue:  # after the last frame
            log.event(t_e, name, detail)
    return out
