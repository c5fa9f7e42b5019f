"""Build a controller by its command-line name."""

from __future__ import annotations

from pathlib import Path

from fuzzy.controller import Controller

__all__ = ["CONTROLLER_NAMES", "make_controller"]

#: Names accepted by ``--controller``.
CONTROLLER_NAMES: tuple[str, ...] = ("crisp", "fuzzy")


def make_controller(name: str, *, rules: str | Path | None = None) -> Controller:
    """Return the controller called ``name``.

    Parameters
    ----------
    name : {'crisp', 'fuzzy'}
        ``crisp`` is the paper's threshold rule; ``fuzzy`` the fuzzy inference system.
    rules : path, optional
        Rule file for the fuzzy controller; the packaged default rule base when omitted.
    """
    if name == "crisp":
        from fuzzy.crisp import CrispController

        return CrispController()
    if name == "fuzzy":
        from fuzzy.fuzzycontroller import FuzzyController

        return FuzzyController.from_file(rules) if rules is not None else FuzzyController()
    raise ValueError(f"unknown controller {name!r}; expected one of {', '.join(CONTROLLER_NAMES)}")
