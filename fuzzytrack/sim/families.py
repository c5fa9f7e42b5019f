"""Scenario families: distributions of scenarios with train / validation / test seed splits.

An experiment spec is a TOML (or JSON, same structure) file; the packaged default is
``fuzzytrack/sim/data/experiment.toml``.  Every run is one (family, split, seed) and is
reproducible from it: :meth:`Family.scenario` draws the geometry from the seed, and the
scenario's measurement-error seed is derived from it too.  Format::

    [experiment]
    duration_s = 20            # families without their own duration_s
    plant = "ramp"             # "ramp" | "no-ramp"  (fuzzytrack.sim.variants)
    dropout = "iid"            # "iid" | "burst"
    controllers = ["crisp", "fuzzy", "fuzzy-fixed"]

    [dropout.iid]              # fuzzytrack.sim.dropout.IidDropout
    prob = 0.02
    [dropout.burst]            # fuzzytrack.sim.dropout.GilbertElliott
    p_good_to_bad = 0.0046
    p_bad_to_good = 0.27
    fitted_from = "..."        # `fuzzytrack experiment fit-dropout LOG` prints this table

    [splits]                   # default seed ranges [first, stop), half-open
    train = [0, 10000]
    validation = [10000, 20000]
    test = [20000, 30000]

    [[family]]
    name = "static_in_view"
    motion = "static"          # see MOTIONS for each motion's parameters
    range_m = {dist = "uniform", low = 0.8, high = 2.5}
    bearing_deg = {dist = "uniform", low = -25, high = 25}
    robot_theta_deg = 0        # optional; any parameter may be a number or a distribution
    occlusion = {probability = 0.5, start_s = {dist = "uniform", low = 2, high = 6},
                 length_s = {dist = "uniform", low = 1, high = 3}}
    lighting = {probability = 0.3, level = {dist = "uniform", low = 0.3, high = 0.7},
                start_s = 3, ramp_s = 1, hold_s = 3}
    vision = false             # true: render frames and run the real detector
    splits = {train = [0, 100], validation = [100, 150], test = [150, 200]}   # optional
    faults = {drop_rate = 0.01, link_cut = {start_s = 5, duration_s = 1}}    # optional

    [[family]]
    name = "named"
    motion = "named"           # the seven named scenarios (fuzzytrack/sim/data/scenarios.json)
    scenarios = "builtin"      # or a list of names; one fixed-geometry family each,
                               # called "named/<scenario>"; the seed seeds only the errors

    [faults]                   # optional: wire faults of every family without its own
    drop_rate = 0.0            # (fuzzytrack.sim.faults; firmware loops only)
    corrupt_rate = 0.0
    link_cut = {start_s = 5, duration_s = 1}

A family's ``faults`` wins over its named scenario's (scenarios.json), which wins over the
spec's ``[faults]``; the command line's ``--wire-drop``, ``--wire-corrupt`` and
``--link-cut`` replace fields of all of them.  Faults act on the firmware loop's wire
only (``experiment run --firmware``); the Python loop has no wire.

Distributions: ``constant`` (``value``), ``uniform`` (``low``, ``high``), ``normal``
(``mean``, ``sd``, optional ``low``/``high`` clip), ``choice`` (``values``), ``loguniform``
(``low``, ``high``).  World frame: x forward from the robot's start, y left, metres;
bearings counter-clockwise from +x (negative: right of the robot).
"""

from __future__ import annotations

import json
import math
import tomllib
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fuzzytrack.sim.dropout import DropoutModel, GilbertElliott, IidDropout
from fuzzytrack.sim.faults import WireFaults, parse_faults
from fuzzytrack.sim.scenarios import Scenario, load_scenarios
from fuzzytrack.sim.variants import PLANT_VARIANTS

__all__ = [
    "DISTRIBUTIONS",
    "MOTIONS",
    "SPLITS",
    "ExperimentSpec",
    "Family",
    "SpecError",
    "default_spec_path",
    "load_spec",
]

#: Split names, in order.
SPLITS: tuple[str, ...] = ("train", "validation", "test")
#: Distribution names and their required fields.
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "uniform": ("low", "high"),
    "normal": ("mean", "sd"),
    "choice": ("values",),
    "loguniform": ("low", "high"),
}
#: Motion names and their parameters (each a number or a distribution).
MOTIONS: dict[str, tuple[str, ...]] = {
    "static": ("range_m", "bearing_deg"),
    "crossing": ("ahead_m", "speed_mps", "half_width_m", "direction"),
    "weave": ("start_m", "speed_mps", "amplitude_m", "period_s"),
    "approach_retreat": ("centre_m", "amplitude_m", "period_s", "bearing_deg"),
    "circle": ("radius_m", "period_s", "phase_deg"),
    "named": (),
}
_COMMON = ("robot_theta_deg",)
_FAMILY_KEYS = {
    "name",
    "description",
    "motion",
    "duration_s",
    "occlusion",
    "lighting",
    "vision",
    "splits",
    "faults",
}


class SpecError(ValueError):
    """A spec that does not follow the format; the message names the file and the field."""


def default_spec_path() -> Path:
    """The packaged ``fuzzytrack/sim/data/experiment.toml``."""
    return Path(str(resources.files("fuzzytrack.sim") / "data" / "experiment.toml"))


def _number(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SpecError(f"{where}: must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution (see the module notes)."""

    kind: str
    args: Mapping[str, Any]

    def draw(self, rng: np.random.Generator) -> float:
        """One value."""
        a = self.args
        if self.kind == "constant":
            return float(a["value"])
        if self.kind == "uniform":
            return float(rng.uniform(a["low"], a["high"]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a["low"]), math.log(a["high"]))))
        if self.kind == "normal":
            v = float(rng.normal(a["mean"], a["sd"]))
            return float(min(a.get("high", math.inf), max(a.get("low", -math.inf), v)))
        values = a["values"]
        return float(values[int(rng.integers(0, len(values)))])


def _distribution(where: str, v: Any) -> Distribution:
    if not isinstance(v, Mapping):
        return Distribution("constant", {"value": _number(where, v)})
    kind = v.get("dist")
    if kind not in DISTRIBUTIONS:
        raise SpecError(
            f"{where}.dist: unknown distribution {kind!r} (expected one of {', '.join(DISTRIBUTIONS)})"
        )
    allowed = {"dist", *DISTRIBUTIONS[kind], *(("low", "high") if kind == "normal" else ())}
    extra = sorted(set(v) - allowed)
    if extra:
        raise SpecError(f"{where}: unknown field {extra[0]!r} for distribution {kind!r}")
    args: dict[str, Any] = {}
    for key in DISTRIBUTIONS[kind]:
        if key not in v:
            raise SpecError(f"{where}: distribution {kind!r} needs field {key!r}")
    if kind == "choice":
        values = v["values"]
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}.values: must be a non-empty list of numbers")
        args["values"] = [_number(f"{where}.values", x) for x in values]
    else:
        for key in v:
            if key != "dist":
                args[key] = _number(f"{where}.{key}", v[key])
    if kind in ("uniform", "loguniform") and not args["low"] <= args["high"]:
        raise SpecError(f"{where}: low must be <= high, got {args['low']} > {args['high']}")
    if kind == "loguniform" and args["low"] <= 0:
        raise SpecError(f"{where}: loguniform needs low > 0, got {args['low']}")
    if kind == "normal" and args["sd"] < 0:
        raise SpecError(f"{where}.sd: must be >= 0, got {args['sd']}")
    return Distribution(kind, args)


def _splits(where: str, v: Any, default: Mapping[str, tuple[int, int]] | None) -> dict[str, tuple[int, int]]:
    if v is None:
        if default is None:
            raise SpecError(f"{where}: no 'splits' and no default [splits] table")
        return dict(default)
    if not isinstance(v, Mapping):
        raise SpecError(f"{where}: must be a table of train/validation/test seed ranges")
    extra = sorted(set(v) - set(SPLITS))
    if extra:
        raise SpecError(f"{where}.{extra[0]}: unknown split (expected {', '.join(SPLITS)})")
    out: dict[str, tuple[int, int]] = {}
    for name in SPLITS:
        if name not in v:
            raise SpecError(f"{where}.{name}: missing seed range [first, stop)")
        r = v[name]
        if not (
            isinstance(r, list)
            and len(r) == 2
            and all(isinstance(x, int) and not isinstance(x, bool) for x in r)
        ):
            raise SpecError(f"{where}.{name}: must be [first, stop) with two integers, got {r!r}")
        if r[0] < 0:
            raise SpecError(f"{where}.{name}: seeds must be >= 0, got {r!r}")
        if r[1] <= r[0]:
            raise SpecError(f"{where}.{name}: split is empty ([{r[0]}, {r[1]}) holds no seed)")
        out[name] = (int(r[0]), int(r[1]))
    for i, a in enumerate(SPLITS):
        for b in SPLITS[i + 1 :]:
            (a0, a1), (b0, b1) = out[a], out[b]
            if a0 < b1 and b0 < a1:
                raise SpecError(f"{where}: seed ranges of {a!r} [{a0}, {a1}) and {b!r} [{b0}, {b1}) overlap")
    return out


def _derive(name: str, seed: int, stream: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, zlib.crc32(name.encode("utf-8")), stream])


@dataclass(frozen=True)
class Family:
    """A distribution of scenarios with seed splits (see the module notes).

    ``fixed`` holds the scenario of a fixed-geometry family (a named scenario).
    """

    name: str
    description: str
    motion: str
    duration_s: float
    params: Mapping[str, Distribution]
    splits: Mapping[str, tuple[int, int]]
    occlusion: Mapping[str, Any] | None = None
    lighting: Mapping[str, Any] | None = None
    vision: bool = False
    fixed: Scenario | None = field(default=None, compare=False)
    # Out of repr (the experiments' chunk ids hash it): the fingerprint adds it when set.
    faults: WireFaults | None = field(default=None, repr=False)

    def seeds(self, split: str, count: int | None = None) -> range:
        """The seeds of a split (the first ``count`` of them when given)."""
        if split not in self.splits:
            raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
        a, b = self.splits[split]
        if count is not None:
            if count <= 0:
                raise ValueError(f"seed count must be > 0, got {count}")
            b = min(b, a + count)
        return range(a, b)

    def noise_seed(self, seed: int) -> int:
        """The measurement-error seed of run ``seed`` (independent of the geometry draws)."""
        return int(_derive(self.name, seed, 1).generate_state(1)[0])

    def scenario(self, seed: int) -> Scenario:
        """The scenario of run ``seed``: geometry drawn from ``seed``, errors seeded from it."""
        noise = self.noise_seed(seed)
        if self.fixed is not None:
            return Scenario(
                name=self.name,
                description=self.fixed.description,
                duration_s=self.duration_s,
                seed=noise,
                ball=self.fixed.ball,
                robot_pose=self.fixed.robot_pose,
                hidden=self.fixed.hidden,
                lighting=self.fixed.lighting,
                vision=self.vision,
                source=f"family {self.name}",
                faults=self.faults,
            )
        rng = np.random.default_rng(_derive(self.name, seed, 0))
        p = {k: d.draw(rng) for k, d in self.params.items()}
        ball = _ball(self.motion, p)
        theta = math.radians(p.get("robot_theta_deg", 0.0))
        hidden: tuple[tuple[float, float], ...] = ()
        occ = self.occlusion
        if occ is not None and rng.random() < occ["probability"]:
            t0 = occ["start_s"].draw(rng)
            hidden = ((t0, t0 + max(occ["length_s"].draw(rng), 1e-3)),)
        light: tuple[tuple[float, float], ...] = ((0.0, 1.0),)
        li = self.lighting
        if li is not None and rng.random() < li["probability"]:
            level, t0 = li["level"].draw(rng), li["start_s"].draw(rng)
            ramp, hold = max(li["ramp_s"].draw(rng), 1e-3), li["hold_s"].draw(rng)
            light = (
                (0.0, 1.0),
                (t0, 1.0),
                (t0 + ramp, level),
                (t0 + ramp + hold, level),
                (t0 + 2 * ramp + hold, 1.0),
            )
        return Scenario(
            name=self.name,
            description=self.description,
            duration_s=self.duration_s,
            seed=noise,
            ball=ball,
            robot_pose=(0.0, 0.0, theta),
            hidden=hidden,
            lighting=light,
            vision=self.vision,
            source=f"family {self.name} seed {seed}",
            faults=self.faults,
        )


def _ball(motion: str, p: Mapping[str, float]) -> dict[str, Any]:
    if motion == "static":
        b = math.radians(p["bearing_deg"])
        return {"type": "static", "x_m": p["range_m"] * math.cos(b), "y_m": p["range_m"] * math.sin(b)}
    if motion == "crossing":
        side = 1.0 if p["direction"] >= 0 else -1.0  # +1: from the left to the right
        w = p["half_width_m"]
        t_end = 2 * w / max(p["speed_mps"], 1e-6)
        return {
            "type": "waypoints",
            "points": [[0.0, p["ahead_m"], side * w], [t_end, p["ahead_m"], -side * w]],
        }
    if motion == "weave":
        return {
            "type": "zigzag",
            "start": [p["start_m"], 0.0],
            "velocity": [p["speed_mps"], 0.0],
            "amplitude_m": p["amplitude_m"],
            "period_s": p["period_s"],
        }
    if motion == "approach_retreat":
        b = math.radians(p["bearing_deg"])
        return {
            "type": "oscillate",
            "centre": [p["centre_m"] * math.cos(b), p["centre_m"] * math.sin(b)],
            "direction_deg": p["bearing_deg"],
            "amplitude_m": p["amplitude_m"],
            "period_s": p["period_s"],
        }
    return {
        "type": "circle",
        "cx_m": 0.0,
        "cy_m": 0.0,
        "radius_m": p["radius_m"],
        "period_s": p["period_s"] if p["period_s"] != 0 else 1.0,
        "phase_deg": p["phase_deg"],
    }


@dataclass(frozen=True)
class ExperimentSpec:
    """A parsed spec: families (named ones expanded), variants and default controllers."""

    path: str
    families: tuple[Family, ...]
    plant: str
    dropout_name: str
    dropouts: Mapping[str, DropoutModel]
    controllers: tuple[str, ...]

    @property
    def dropout(self) -> DropoutModel:
        """The selected dropout model."""
        return self.dropouts[self.dropout_name]

    def family(self, name: str) -> Family:
        """The family called ``name``."""
        for f in self.families:
            if f.name == name:
                return f
        raise ValueError(
            f"{self.path}: no family {name!r}; known: {', '.join(f.name for f in self.families)}"
        )


def _positive(where: str, v: Any) -> float:
    x = _number(where, v)
    if x <= 0:
        raise SpecError(f"{where}: must be > 0, got {v!r}")
    return x


def _event(where: str, v: Any, keys: Sequence[str]) -> dict[str, Any] | None:
    if v is None:
        return None
    if not isinstance(v, Mapping):
        raise SpecError(f"{where}: must be a table")
    extra = sorted(set(v) - {"probability", *keys})
    if extra:
        raise SpecError(f"{where}.{extra[0]}: unknown field (expected probability, {', '.join(keys)})")
    prob = _number(f"{where}.probability", v.get("probability", 1.0))
    if not 0 <= prob <= 1:
        raise SpecError(f"{where}.probability: must be in [0, 1], got {prob}")
    out: dict[str, Any] = {"probability": prob}
    for key in keys:
        if key not in v:
            raise SpecError(f"{where}.{key}: missing")
        out[key] = _distribution(f"{where}.{key}", v[key])
    return out


def _faults(where: str, v: Any, duration_s: float) -> WireFaults | None:
    if v is None:
        return None
    try:
        return parse_faults(where, v, duration_s=duration_s)
    except ValueError as exc:
        raise SpecError(str(exc)) from None


def _parse_family(
    where: str,
    entry: Any,
    duration: float,
    splits: Mapping[str, tuple[int, int]] | None,
    spec_faults: Mapping[str, Any] | None = None,
    spec_where: str = "faults",
) -> list[Family]:
    if not isinstance(entry, Mapping):
        raise SpecError(f"{where}: each [[family]] must be a table")
    name = entry.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise SpecError(f"{where}.name: must be a non-empty string of letters, digits, _ or -")
    where = f"{where} ({name})"
    motion = entry.get("motion")
    if motion not in MOTIONS:
        raise SpecError(f"{where}.motion: unknown motion {motion!r} (expected one of {', '.join(MOTIONS)})")
    fam_splits = _splits(f"{where}.splits", entry.get("splits"), splits)
    dur = _positive(f"{where}.duration_s", entry["duration_s"]) if "duration_s" in entry else duration
    desc = entry.get("description", "")
    if not isinstance(desc, str):
        raise SpecError(f"{where}.description: must be a string")
    vision = entry.get("vision", False)
    if not isinstance(vision, bool):
        raise SpecError(f"{where}.vision: must be true or false")
    if motion == "named":
        extra = sorted(
            set(entry) - {"name", "description", "motion", "scenarios", "splits", "duration_s", "faults"}
        )
        if extra:
            raise SpecError(f"{where}.{extra[0]}: unknown field for motion 'named'")
        known = load_scenarios()
        wanted = entry.get("scenarios", "builtin")
        if wanted == "builtin":
            names = list(known)
        elif isinstance(wanted, list) and all(isinstance(n, str) for n in wanted) and wanted:
            names = wanted
        else:
            raise SpecError(f'{where}.scenarios: must be "builtin" or a non-empty list of scenario names')
        out = []
        for n in names:
            if n not in known:
                raise SpecError(f"{where}.scenarios: unknown scenario {n!r}; known: {', '.join(known)}")
            sc = known[n]
            dur_n = float(entry["duration_s"]) if "duration_s" in entry else sc.duration_s
            if "faults" in entry:
                faults = _faults(f"{where}.faults", entry["faults"], dur_n)
            elif sc.faults is not None:
                faults = sc.faults
                try:
                    faults.check_duration(dur_n, f"{where}.duration_s (scenario {n!r} faults)")
                except ValueError as exc:
                    raise SpecError(str(exc)) from None
            else:
                faults = _faults(spec_where, spec_faults, dur_n)
            out.append(
                Family(
                    name=f"{name}/{n}",
                    description=sc.description,
                    motion="named",
                    duration_s=dur_n,
                    params={},
                    splits=fam_splits,
                    vision=sc.vision,
                    fixed=sc,
                    faults=faults,
                )
            )
        return out
    allowed = _FAMILY_KEYS | set(MOTIONS[motion]) | set(_COMMON)
    extra = sorted(set(entry) - allowed)
    if extra:
        raise SpecError(
            f"{where}.{extra[0]}: unknown field for motion {motion!r} "
            f"(parameters: {', '.join(MOTIONS[motion] + _COMMON)})"
        )
    params: dict[str, Distribution] = {}
    for key in MOTIONS[motion]:
        if key not in entry:
            raise SpecError(f"{where}.{key}: missing (motion {motion!r} needs {', '.join(MOTIONS[motion])})")
        params[key] = _distribution(f"{where}.{key}", entry[key])
    for key in _COMMON:
        if key in entry:
            params[key] = _distribution(f"{where}.{key}", entry[key])
    return [
        Family(
            name=name,
            description=desc,
            motion=motion,
            duration_s=dur,
            params=params,
            splits=fam_splits,
            occlusion=_event(f"{where}.occlusion", entry.get("occlusion"), ("start_s", "length_s")),
            lighting=_event(
                f"{where}.lighting", entry.get("lighting"), ("level", "start_s", "ramp_s", "hold_s")
            ),
            vision=vision,
            faults=_faults(f"{where}.faults", entry["faults"], dur)
            if "faults" in entry
            else _faults(spec_where, spec_faults, dur),
        )
    ]


def _dropouts(where: str, v: Any) -> dict[str, DropoutModel]:
    out: dict[str, DropoutModel] = {"iid": IidDropout()}
    if v is None:
        return out
    if not isinstance(v, Mapping):
        raise SpecError(f"{where}: must be a table with [dropout.iid] and/or [dropout.burst]")
    extra = sorted(set(v) - {"iid", "burst"})
    if extra:
        raise SpecError(f"{where}.{extra[0]}: unknown dropout model (expected iid, burst)")
    try:
        if "iid" in v:
            t = v["iid"]
            out["iid"] = IidDropout(_number(f"{where}.iid.prob", t.get("prob", 0.02)))
        if "burst" in v:
            t = dict(v["burst"])
            fitted = t.pop("fitted_from", "")
            for k in ("p_good_to_bad", "p_bad_to_good"):
                if k not in t:
                    raise SpecError(f"{where}.burst.{k}: missing")
            allowed = {"p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"}
            bad = sorted(set(t) - allowed)
            if bad:
                raise SpecError(f"{where}.burst.{bad[0]}: unknown field")
            num = {k: _number(f"{where}.burst.{k}", x) for k, x in t.items()}
            out["burst"] = GilbertElliott(
                num["p_good_to_bad"],
                num["p_bad_to_good"],
                num.get("loss_good", 0.0),
                num.get("loss_bad", 1.0),
                fitted_from=str(fitted),
            )
    except (TypeError, AttributeError):
        raise SpecError(f"{where}: [dropout.iid] and [dropout.burst] must be tables") from None
    except ValueError as exc:
        if isinstance(exc, SpecError):
            raise
        raise SpecError(f"{where}: {exc}") from None
    return out


def load_spec(path: str | Path | None = None) -> ExperimentSpec:
    """Read and check an experiment spec (TOML, or JSON for a ``.json`` file); None: the packaged default.

    Raises
    ------
    SpecError
        One line naming the file and the field at fault.
    """
    p = Path(path) if path is not None else default_spec_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"{p}: cannot read spec ({exc.strerror})") from None
    try:
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{p}: not valid TOML ({exc})") from None
    if not isinstance(data, dict):
        raise SpecError(f"{p}: the spec must be a table")
    extra = sorted(set(data) - {"experiment", "dropout", "splits", "family", "faults"})
    if extra:
        raise SpecError(
            f"{p}: unknown top-level field {extra[0]!r} "
            "(expected experiment, dropout, splits, family, faults)"
        )
    spec_faults = data.get("faults")
    if spec_faults is not None:
        _faults(f"{p}: faults", spec_faults, math.inf)  # the form; each family checks its duration
    exp = data.get("experiment", {})
    if not isinstance(exp, dict):
        raise SpecError(f"{p}: [experiment] must be a table")
    bad = sorted(set(exp) - {"duration_s", "plant", "dropout", "controllers"})
    if bad:
        raise SpecError(f"{p}: experiment.{bad[0]}: unknown field")
    duration = _positive(f"{p}: experiment.duration_s", exp.get("duration_s", 20.0))
    plant = exp.get("plant", "ramp")
    if plant not in PLANT_VARIANTS:
        raise SpecError(
            f"{p}: experiment.plant: unknown plant {plant!r} (expected {', '.join(PLANT_VARIANTS)})"
        )
    dropouts = _dropouts(f"{p}: dropout", data.get("dropout"))
    dname = exp.get("dropout", "iid")
    if dname not in dropouts:
        raise SpecError(
            f"{p}: experiment.dropout: {dname!r} is not defined (have {', '.join(dropouts)}; "
            "a burst model needs a [dropout.burst] table)"
        )
    controllers = exp.get("controllers", ["crisp", "fuzzy"])
    if (
        not isinstance(controllers, list)
        or not controllers
        or not all(isinstance(c, str) for c in controllers)
    ):
        raise SpecError(f"{p}: experiment.controllers: must be a non-empty list of controller names")
    splits = _splits(f"{p}: splits", data["splits"], None) if "splits" in data else None
    entries = data.get("family")
    if not isinstance(entries, list) or not entries:
        raise SpecError(f"{p}: no [[family]] tables")
    families: list[Family] = []
    for i, entry in enumerate(entries):
        families += _parse_family(
            f"{p}: family[{i}]", entry, duration, splits, spec_faults, f"{p}: faults (for family[{i}])"
        )
    names = [f.name for f in families]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(f"{p}: family name {dup[0]!r} is used twice")
    return ExperimentSpec(
        path=str(p),
        families=tuple(families),
        plant=plant,
        dropout_name=dname,
        dropouts=dropouts,
        controllers=tuple(controllers),
    )
