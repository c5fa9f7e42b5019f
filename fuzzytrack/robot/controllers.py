"""The controller registry: every controller the application can build, by name.

One entry per controller (:class:`ControllerSpec`: name -> factory), registered here
with :func:`register_controller`; every command that takes ``--controller`` (track,
decide, compare, demo) and the benchmarks build controllers through
:func:`make_controller`.  The built-in entries:

* ``crisp``: the paper's threshold rule (:class:`fuzzy.crisp.CrispController`);
* ``fuzzy``: the fuzzy inference system (:class:`fuzzy.fuzzycontroller.FuzzyController`);
* ``fuzzy-fixed``: the codegen fixed-point model of the PIC tables
  (:class:`codegen.controller.FixedPointController`);
* ``crisp-tuned``: the paper's crisp thresholds with tuned letter rates, from a parameter
  file (:mod:`fuzzytrack.robot.params`; ``--rules FILE``, e.g. ``fuzzytrack tune crisp``'s
  ``tuned.json``; without one the packaged ``fuzzy/data/crisp_tuned.json``);
* ``linear``: saturated proportional steering and speed (:class:`fuzzy.linear.LinearController`),
  gains from a parameter file (``fuzzytrack tune linear``'s ``tuned.json``; without one the
  packaged tuned gains, ``fuzzy/data/linear_tuned.json``);
* ``linear-fixed``: the linear law as fixed-point tables (``codegen.controller.linear_tables``,
  the fuzzy tables' grid and Q formats, so the firmware runs them), gains as for ``linear``;
* ``fuzzy-skfuzzy``: the fuzzy controller evaluated by scikit-fuzzy's own ``compute()``
  (``FuzzyController(engine="skfuzzy")``; slow, a cross-check), what ``--engine skfuzzy``
  makes of ``fuzzy`` (:func:`with_engine`).

Factories import their controller lazily, so importing the registry (for the CLI's
``--controller`` choices) loads neither numpy nor scikit-fuzzy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fuzzy.controller import Controller

__all__ = [
    "CONTROLLER_NAMES",
    "ControllerSpec",
    "controller_names",
    "controller_spec",
    "make_controller",
    "register_controller",
    "with_engine",
]


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """One registered controller.

    Parameters
    ----------
    name : str
        The ``--controller`` value and the controller's ``name`` in logs.
    factory : callable
        ``factory(rules)`` builds the controller; ``rules`` is a rule file, a
        ``FILE.py:NAME`` spec (:func:`fuzzy.load`) or None (the packaged default rule base).
    uses_rules : bool
        Whether the controller is built from a rule file (``--rules`` applies).
    summary : str
        One line for help texts.
    packaged_rules : bool
        Whether ``factory(None)`` builds it from the packaged rule base
        (:func:`fuzzy.default_rules_path`), so that a run log can name that file and its hash.
    """

    name: str
    factory: Callable[[str | Path | None], Controller]
    uses_rules: bool
    summary: str
    packaged_rules: bool = False


_REGISTRY: dict[str, ControllerSpec] = {}


def register_controller(
    name: str,
    factory: Callable[[str | Path | None], Controller],
    *,
    uses_rules: bool,
    summary: str,
    packaged_rules: bool = False,
) -> ControllerSpec:
    """Add a controller to the registry.

    Raises
    ------
    ValueError
        ``name`` is already registered.
    """
    if name in _REGISTRY:
        raise ValueError(f"controller {name!r} is already registered")
    spec = ControllerSpec(
        name=name, factory=factory, uses_rules=uses_rules, summary=summary, packaged_rules=packaged_rules
    )
    _REGISTRY[name] = spec
    return spec


def controller_names() -> tuple[str, ...]:
    """The registered names, in registration order."""
    return tuple(_REGISTRY)


def controller_spec(name: str) -> ControllerSpec:
    """The entry called ``name``.

    Raises
    ------
    ValueError
        No such controller; the message lists the known ones.
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; expected one of {', '.join(_REGISTRY)}") from None


def make_controller(name: str, *, rules: str | Path | None = None) -> Controller:
    """Return the controller called ``name``.

    Parameters
    ----------
    name : str
        One of :func:`controller_names` (``crisp``, ``fuzzy``, ``fuzzy-fixed``, ...).
    rules : path, optional
        Rule file for a controller built from rules (:attr:`ControllerSpec.uses_rules`);
        the packaged default rule base when omitted; ignored by the others.

    Raises
    ------
    ValueError
        Unknown name.
    """
    spec = controller_spec(name)
    return spec.factory(rules if spec.uses_rules else None)


def _crisp(rules: str | Path | None) -> Controller:
    from fuzzy.crisp import CrispController

    return CrispController()


def _fuzzy(rules: str | Path | None) -> Controller:
    from fuzzy.fuzzycontroller import FuzzyController

    return FuzzyController.from_file(rules) if rules is not None else FuzzyController()


def _fuzzy_skfuzzy(rules: str | Path | None) -> Controller:
    from fuzzy.fuzzycontroller import FuzzyController

    if rules is not None:
        return FuzzyController.from_file(rules, engine="skfuzzy")
    return FuzzyController(engine="skfuzzy")


def with_engine(name: str, engine: str) -> str:
    """The registered name of controller ``name`` on inference engine ``engine`` (``--engine``).

    ``("fuzzy", "skfuzzy")`` is ``fuzzy-skfuzzy``; the ``fuzzytrack`` engine keeps the name.

    Raises
    ------
    ValueError
        ``skfuzzy`` for a controller that is not the fuzzy one, or an unknown engine.
    """
    if engine == "fuzzytrack":
        return name
    if engine != "skfuzzy":
        raise ValueError(f"unknown engine {engine!r}; expected fuzzytrack or skfuzzy")
    if name not in ("fuzzy", "fuzzy-skfuzzy"):
        raise ValueError(f"--engine skfuzzy applies only to the fuzzy controller, not {name!r}")
    return "fuzzy-skfuzzy"


def _fuzzy_fixed(rules: str | Path | None) -> Controller:
    from codegen.controller import FixedPointController

    return FixedPointController.from_rules(rules)


def _crisp_tuned(rules: str | Path | None) -> Controller:
    from fuzzytrack.robot.params import load_crisp_tuned

    return load_crisp_tuned(rules)


def _linear(rules: str | Path | None) -> Controller:
    from fuzzytrack.robot.params import load_linear

    return load_linear(rules)


def _linear_fixed(rules: str | Path | None) -> Controller:
    from codegen.controller import FixedPointController, linear_tables
    from codegen.tables import RuleSource
    from fuzzytrack.robot.params import load_linear, packaged_params_path

    path = rules if rules is not None else packaged_params_path("linear-fixed")
    gains = load_linear(path).gains
    source = RuleSource.of_file(path)
    return FixedPointController(linear_tables(gains, source=source), name="linear-fixed")


register_controller("crisp", _crisp, uses_rules=False, summary="the paper's crisp thresholds")
register_controller(
    "fuzzy", _fuzzy, uses_rules=True, summary="the fuzzy inference system", packaged_rules=True
)
register_controller(
    "fuzzy-fixed",
    _fuzzy_fixed,
    uses_rules=True,
    summary="the PIC tables' fixed-point model (codegen)",
    packaged_rules=True,
)
register_controller(
    "fuzzy-skfuzzy",
    _fuzzy_skfuzzy,
    uses_rules=True,
    summary="the fuzzy inference system evaluated by scikit-fuzzy (slow; a cross-check)",
    packaged_rules=True,
)
register_controller(
    "crisp-tuned",
    _crisp_tuned,
    uses_rules=True,
    summary="the paper's crisp thresholds with tuned letter rates (--rules: a tune crisp tuned.json)",
)
register_controller(
    "linear",
    _linear,
    uses_rules=True,
    summary="saturated proportional steering and speed (--rules: a tune linear tuned.json)",
)
register_controller(
    "linear-fixed",
    _linear_fixed,
    uses_rules=True,
    summary="the linear law as the PIC's fixed-point tables (--rules: a tune linear tuned.json)",
)

#: The built-in names (``--controller`` choices): ``("crisp", "fuzzy", "fuzzy-fixed",
#: "fuzzy-skfuzzy", "crisp-tuned", "linear", "linear-fixed")``.
CONTROLLER_NAMES: tuple[str, ...] = controller_names()
