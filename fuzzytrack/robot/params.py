"""Controller parameter files: the tuned settings of the ``crisp-tuned`` and ``linear`` baselines.

A small JSON file, what ``fuzzytrack tune crisp|linear`` writes as ``DIR/tuned.json`` and
what ``--rules FILE`` gives those controllers in ``demo``, ``experiment`` and ``track``::

    {"controller": "linear",
     "gains": {"k_turn": 1.2, "turn_max": 0.35, "k_speed": 1.5,
               "forward_max": 0.8, "back_max": 0.5, "target_box_px": 140},
     "provenance": {...}}

    {"controller": "crisp-tuned",
     "rates": {"F": [0.7, 0.7], "L": [-0.2, 0.2], "R": [0.2, -0.2], "B": [-0.5, -0.5]},
     "provenance": {...}}

``gains`` are :class:`fuzzy.linear.LinearGains` fields (missing ones keep their
defaults); ``rates`` are letters of :class:`fuzzy.CommandRates` (missing letters keep
the shipped rates; the crisp thresholds are always the paper's).  ``provenance`` is free
text for people (objective, spec, seeds, optimiser, scores) and is not read.

Without a file the controllers take the packaged tuned parameters
(:func:`packaged_params_path`): ``fuzzy/data/crisp_tuned.json`` and
``fuzzy/data/linear_tuned.json``, from ``fuzzytrack tune crisp|linear --spec default
--budget 200 --popsize 8 --seed 1`` (their ``provenance`` records the run), so that
``crisp-tuned`` and ``linear`` name the tuned rivals everywhere.  The untuned starting
points stay :class:`fuzzy.linear.LinearGains` defaults and :class:`fuzzy.CommandRates`.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates
from fuzzy.linear import LinearController, LinearGains

__all__ = [
    "PACKAGED_PARAMS",
    "dumps_params",
    "load_crisp_tuned",
    "load_linear",
    "packaged_params_path",
    "read_params",
]

#: The packaged parameter file of each controller that reads one (under ``fuzzy/data``).
PACKAGED_PARAMS: dict[str, str] = {
    "crisp-tuned": "crisp_tuned.json",
    "linear": "linear_tuned.json",
    "linear-fixed": "linear_tuned.json",
}


def packaged_params_path(controller: str) -> Path:
    """The packaged tuned parameter file of ``controller`` (a key of :data:`PACKAGED_PARAMS`)."""
    import fuzzy

    try:
        name = PACKAGED_PARAMS[controller]
    except KeyError:
        raise ValueError(f"no packaged parameters for controller {controller!r}") from None
    return Path(fuzzy.__file__).resolve().parent / "data" / name


def read_params(path: str | Path, controller: str) -> dict[str, Any]:
    """The JSON object of a parameter file for ``controller``.

    Raises
    ------
    ValueError
        The file is unreadable, not JSON, not an object, or for another controller
        (one line naming the file).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{p}: cannot read parameter file ({exc.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}:{exc.lineno}: not a JSON parameter file ({exc.msg})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{p}: a parameter file is a JSON object")
    got = data.get("controller")
    if got != controller:
        raise ValueError(f"{p}: parameters are for controller {got!r}, not {controller!r}")
    return data


def load_linear(path: str | Path | None) -> LinearController:
    """The ``linear`` controller with the gains of a parameter file (the packaged tuned ones when None)."""
    if path is None:
        path = packaged_params_path("linear")
    data = read_params(path, "linear")
    gains = data.get("gains", {})
    if not isinstance(gains, dict):
        raise ValueError(f"{path}: 'gains' must be an object")
    return LinearController(LinearGains.from_mapping(gains, where=f"{path}: gains"))


def load_crisp_tuned(path: str | Path | None) -> CrispController:
    """The paper's crisp thresholds with a parameter file's letter rates (packaged tuned ones if None)."""
    if path is None:
        path = packaged_params_path("crisp-tuned")
    data = read_params(path, "crisp-tuned")
    rates = data.get("rates", {})
    if not isinstance(rates, dict):
        raise ValueError(f"{path}: 'rates' must be an object")
    bad = sorted(set(rates) - set("PFSBLR"))
    if bad:
        raise ValueError(f"{path}: rates: unknown command letter {bad[0]!r} (expected P F S B L R)")
    try:
        pairs = {k: (float(v[0]), float(v[1])) for k, v in rates.items() if len(v) == 2}
        if len(pairs) != len(rates):
            raise ValueError("each letter takes [left_rate, right_rate]")
        cr = replace(CommandRates(), **pairs)
    except (TypeError, ValueError, IndexError) as exc:
        raise ValueError(f"{path}: rates: {exc}") from None
    return CrispController(rates=cr, name="crisp-tuned")


def dumps_params(controller: str, values: dict[str, Any], provenance: dict[str, Any]) -> str:
    """The text of a parameter file: ``values`` under ``gains`` (linear) or ``rates`` (crisp-tuned)."""
    key = {"linear": "gains", "crisp-tuned": "rates"}[controller]
    return json.dumps({"controller": controller, key: values, "provenance": provenance}, indent=2) + "\n"
