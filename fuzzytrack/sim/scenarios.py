"""Named, seeded simulation scenarios, kept in a JSON data file users can extend.

The packaged file is ``fuzzytrack/sim/data/scenarios.json``; :func:`load_scenarios` reads it and
any extra files (later files add scenarios or replace ones of the same name).  One
scenario is an object::

    {"name": "static_off_centre", "description": "...", "duration_s": 12, "seed": 1,
     "robot": {"x_m": 0, "y_m": 0, "theta_deg": 0},
     "ball": {"type": "static", "x_m": 1.5, "y_m": -0.5},
     "hidden": [[5.0, 7.0]],          # optional: intervals (s) with the ball occluded
     "lighting": [[0, 1.0], [4, 0.4]],# optional: piecewise-linear light level (1 = nominal)
     "vision": false,                 # optional: render frames and run the real detector
     "faults": {"drop_rate": 0.01, "link_cut": {"start_s": 5, "duration_s": 1}}}
                                      # optional: wire faults of the firmware loop
                                      # (fuzzytrack.sim.faults; the Python loop has no wire)

World frame: x forward from the robot's start, y to its left, metres; angles counter-
clockwise.  Ball motions (``ball.type``):

``static``      ``x_m``, ``y_m``
``waypoints``   ``points``: ``[[t_s, x_m, y_m], ...]`` with increasing times, linear in
                between, held before the first and after the last
``circle``      ``cx_m``, ``cy_m``, ``radius_m``, ``period_s`` (> 0 counter-clockwise,
                < 0 clockwise), ``phase_deg`` (start angle)
``zigzag``      ``start``: ``[x_m, y_m]``, ``velocity``: ``[vx, vy]`` m/s, ``amplitude_m``,
                ``period_s``: a triangle wave across the direction of travel
``oscillate``   ``centre``: ``[x_m, y_m]``, ``direction_deg``, ``amplitude_m``, ``period_s``:
                ``centre + amplitude sin(2 pi t / period)`` along the direction
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from fuzzytrack.sim.faults import WireFaults, parse_faults

__all__ = ["BALL_MOTIONS", "Scenario", "ScenarioError", "default_scenarios_path", "load_scenarios"]

#: Required numeric fields of each ball motion type (besides ``type``).
BALL_MOTIONS: dict[str, tuple[str, ...]] = {
    "static": ("x_m", "y_m"),
    "waypoints": ("points",),
    "circle": ("cx_m", "cy_m", "radius_m", "period_s"),
    "zigzag": ("start", "velocity", "amplitude_m", "period_s"),
    "oscillate": ("centre", "direction_deg", "amplitude_m", "period_s"),
}


class ScenarioError(ValueError):
    """A scenario file or entry that does not follow the format; the message names file and field."""


@dataclass(frozen=True)
class Scenario:
    """One named, seeded scenario (see the module notes for the fields)."""

    name: str
    description: str
    duration_s: float
    seed: int
    ball: Mapping[str, Any]
    robot_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hidden: tuple[tuple[float, float], ...] = ()
    lighting: tuple[tuple[float, float], ...] = ((0.0, 1.0),)
    vision: bool = False
    source: str = field(default="", compare=False)
    # Left out of repr, so that runs without faults keep their experiment chunk ids;
    # a family's fingerprint adds it when set (fuzzytrack.analysis.experiments).
    faults: WireFaults | None = field(default=None, repr=False)

    def ball_xy(self, t_s: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Ball centre ``(x_m, y_m)`` at times ``t_s`` (arrays of the shape of ``t_s``)."""
        t = np.asarray(t_s, dtype=float)
        b = self.ball
        kind = b["type"]
        if kind == "static":
            return np.full(t.shape, float(b["x_m"])), np.full(t.shape, float(b["y_m"]))
        if kind == "waypoints":
            pts = np.asarray(b["points"], dtype=float)
            return np.interp(t, pts[:, 0], pts[:, 1]), np.interp(t, pts[:, 0], pts[:, 2])
        if kind == "circle":
            a = math.radians(float(b.get("phase_deg", 0.0))) + 2 * np.pi * t / float(b["period_s"])
            r = float(b["radius_m"])
            return float(b["cx_m"]) + r * np.cos(a), float(b["cy_m"]) + r * np.sin(a)
        if kind == "zigzag":
            x0, y0 = (float(v) for v in b["start"])
            vx, vy = (float(v) for v in b["velocity"])
            speed = math.hypot(vx, vy) or 1.0
            nx, ny = -vy / speed, vx / speed
            period = float(b["period_s"])
            # Triangle wave in [-1, 1] starting at 0 and rising.
            tri = 2.0 / np.pi * np.arcsin(np.sin(2 * np.pi * t / period))
            lat = float(b["amplitude_m"]) * tri
            return x0 + vx * t + nx * lat, y0 + vy * t + ny * lat
        if kind == "oscillate":
            cx, cy = (float(v) for v in b["centre"])
            d = math.radians(float(b["direction_deg"]))
            s = float(b["amplitude_m"]) * np.sin(2 * np.pi * t / float(b["period_s"]))
            return cx + s * math.cos(d), cy + s * math.sin(d)
        raise ScenarioError(f"scenario {self.name!r}: unknown ball.type {kind!r}")  # pragma: no cover

    def ball_visible(self, t_s: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """False inside the ``hidden`` intervals (half-open ``[t0, t1)``)."""
        t = np.asarray(t_s, dtype=float)
        vis = np.ones(t.shape, dtype=bool)
        for t0, t1 in self.hidden:
            vis &= ~((t >= t0) & (t < t1))
        return vis

    def lighting_level(self, t_s: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Light level (1 = nominal), piecewise linear in the ``lighting`` points."""
        pts = np.asarray(self.lighting, dtype=float)
        return np.interp(np.asarray(t_s, dtype=float), pts[:, 0], pts[:, 1])


def default_scenarios_path() -> Path:
    """The packaged ``fuzzytrack/sim/data/scenarios.json``."""
    return Path(str(resources.files("fuzzytrack.sim") / "data" / "scenarios.json"))


def _num(where: str, obj: Mapping[str, Any], key: str, *, positive: bool = False) -> float:
    if key not in obj:
        raise ScenarioError(f"{where}: missing field {key!r}")
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"{where}: field {key!r} must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ScenarioError(f"{where}: field {key!r} must be > 0, got {v!r}")
    return float(v)


def _pair(where: str, obj: Mapping[str, Any], key: str) -> None:
    v = obj.get(key)
    if not (isinstance(v, list) and len(v) == 2 and all(isinstance(a, int | float) for a in v)):
        raise ScenarioError(f"{where}: field {key!r} must be a pair of numbers [a, b], got {v!r}")


def _check_ball(where: str, ball: Any) -> None:
    if not isinstance(ball, dict) or "type" not in ball:
        raise ScenarioError(f"{where}: field 'ball' must be an object with a 'type'")
    kind = ball["type"]
    if kind not in BALL_MOTIONS:
        raise ScenarioError(f"{where}: ball.type must be one of {', '.join(BALL_MOTIONS)}, got {kind!r}")
    w = f"{where}: ball ({kind})"
    for key in BALL_MOTIONS[kind]:
        if key in ("start", "velocity", "centre"):
            _pair(w, ball, key)
        elif key == "points":
            pts = ball.get("points")
            if (
                not isinstance(pts, list)
                or not pts
                or not all(
                    isinstance(p, list) and len(p) == 3 and all(isinstance(v, int | float) for v in p)
                    for p in pts
                )
            ):
                raise ScenarioError(f"{w}: 'points' must be a non-empty list of [t_s, x_m, y_m] numbers")
            times = [p[0] for p in pts]
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise ScenarioError(f"{w}: 'points' times must increase")
        elif key == "period_s" and kind == "circle":
            if _num(w, ball, key) == 0:
                raise ScenarioError(f"{w}: field 'period_s' must not be 0")
        else:
            _num(w, ball, key, positive=key in ("period_s", "radius_m"))


def _parse(entry: Any, where: str, source: str) -> Scenario:
    if not isinstance(entry, dict):
        raise ScenarioError(f"{where}: each scenario must be a JSON object")
    name = entry.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ScenarioError(f"{where}: field 'name' must be a non-empty string of letters, digits, _ or -")
    where = f"{where} ({name})"
    duration = _num(where, entry, "duration_s", positive=True)
    seed = entry.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{where}: field 'seed' must be an integer >= 0, got {seed!r}")
    _check_ball(where, entry.get("ball"))
    robot = entry.get("robot", {})
    if not isinstance(robot, dict):
        raise ScenarioError(f"{where}: field 'robot' must be an object")
    pose = (
        _num(where, {"x_m": 0.0, **robot}, "x_m"),
        _num(where, {"y_m": 0.0, **robot}, "y_m"),
        math.radians(_num(where, {"theta_deg": 0.0, **robot}, "theta_deg")),
    )
    hidden = entry.get("hidden", [])
    if not isinstance(hidden, list) or not all(
        isinstance(h, list) and len(h) == 2 and all(isinstance(v, int | float) for v in h) and h[0] < h[1]
        for h in hidden
    ):
        raise ScenarioError(
            f"{where}: field 'hidden' must be a list of [t_start_s, t_end_s] with start < end"
        )
    lighting = entry.get("lighting", [[0.0, 1.0]])
    if (
        not isinstance(lighting, list)
        or not lighting
        or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(v, int | float) for v in p) and p[1] >= 0
            for p in lighting
        )
    ):
        raise ScenarioError(f"{where}: field 'lighting' must be a non-empty list of [t_s, level >= 0]")
    vision = entry.get("vision", False)
    if not isinstance(vision, bool):
        raise ScenarioError(f"{where}: field 'vision' must be true or false")
    desc = entry.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(f"{where}: field 'description' must be a string")
    faults = None
    if "faults" in entry:
        try:
            faults = parse_faults(f"{where}: faults", entry["faults"], duration_s=duration)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    return Scenario(
        name=name,
        description=desc,
        duration_s=duration,
        seed=seed,
        ball=dict(entry["ball"]),
        robot_pose=pose,
        hidden=tuple((float(a), float(b)) for a, b in hidden),
        lighting=tuple((float(a), float(b)) for a, b in lighting),
        vision=vision,
        source=source,
        faults=faults,
    )


def load_scenarios(paths: Iterable[str | Path] = (), *, include_default: bool = True) -> dict[str, Scenario]:
    """Scenarios by name, from the packaged file and then each of ``paths`` in order.

    Each file holds ``{"scenarios": [...]}`` or a bare list of scenario objects.

    Raises
    ------
    ScenarioError
        Naming the file, the scenario (index and name) and the field at fault.
    """
    files = [default_scenarios_path()] if include_default else []
    files += [Path(p) for p in paths]
    out: dict[str, Scenario] = {}
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
        entries = data.get("scenarios") if isinstance(data, dict) else data
        if not isinstance(entries, list):
            raise ScenarioError(f'{path}: expected a list of scenarios or {{"scenarios": [...]}}')
        for i, entry in enumerate(entries):
            sc = _parse(entry, f"{path}: scenario {i}", str(path))
            out[sc.name] = sc
    return out
