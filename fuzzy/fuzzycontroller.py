"""The fuzzy ball-following controller: a rule base with the signals of :class:`fuzzy.Controller`.

With a ball in view, the rule base alone decides: ``left_rate`` and ``right_rate`` are
its outputs for ``x_offset_px`` and ``box_size_px`` (clipped to [-1, 1]) and the
decision carries no command letter (``command`` is None: the rates are continuous).

With no ball (``found`` False), as in the paper, the robot searches by spinning in
place: the decision is the paper's search command ``'P'`` with the search rates of
:class:`fuzzy.CommandRates` (``(0.3, -0.3)`` by default), without consulting the rule
base.  That is the only case with a letter, so a log shows when the robot searched.

Where this differs from the crisp baseline on purpose (the hand-written rule base,
``fuzzy/data/ball_follow_hand.fis``; the default ``fuzzy/data/ball_follow.fis`` is it
with the output sets' positions tuned, so its rates differ by a few hundredths, e.g.
0.012 instead of exactly 0 on the 'near' plateau):

* boxes below 10 px with a ball found count as a far ball (drive toward it), not as
  search — the vision pipeline reports no ball for circles below its minimum radius;
* the stop is a target, not a band: the robot slows down as the box grows from 80 px
  and still creeps forward at 130..144 px, the rates are exactly 0 on the 'near'
  plateau (144..160 px, inside the paper's 130..230 px band, just past its 136 px
  target), and it backs off slowly above it (-0.25 at 208 px) up to the crisp back-off
  rate (-0.5) from 240 px (below the 255 px the uint8 box code on the wire can carry),
  where crisp stops anywhere from 130 to 230 px and backs off at once above 230 px;
* direction and distance blend: a ball just outside the crisp 70 px band turns the
  robot partly while it drives on; at the stop size an off-centre ball turns it in place
  (0.25 at 160 px, where crisp's S ignores the offset), and a ball far off centre makes
  it pivot rather than turn in place while it is still far.

``engine="skfuzzy"`` evaluates the rule base with scikit-fuzzy itself
(``skfuzzy_bridge.to_skfuzzy`` once, then ``ControlSystemSimulation.compute()`` per
frame): slow, for cross-checks and for scikit-fuzzy users who want their engine in the
loop.  The controller is then named ``fuzzy-skfuzzy``, so that run logs and reports say
which engine ran.  Inputs are clipped to each input's range first (scikit-fuzzy reads
membership 0 outside its universe, fuzzytrack evaluates the sets there); where no rule
fires, the output's no-rule policy applies as in fuzzytrack.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Final, Literal

import numpy as np
import numpy.typing as npt

from fuzzy.controller import ControllerKind, decide_rates_array
from fuzzy.decision import CommandRates, Decision, DecisionArray
from fuzzy.errors import NoRuleFiredError
from fuzzy.io import default_rules_path, load
from fuzzy.system import FuzzySystem

__all__ = ["ENGINES", "INPUT_NAMES", "OUTPUT_NAMES", "Engine", "FuzzyController"]

Engine = Literal["fuzzytrack", "skfuzzy"]

#: Inference engines a :class:`FuzzyController` can run on.
ENGINES: Final[tuple[str, ...]] = ("fuzzytrack", "skfuzzy")

#: The inputs and outputs a ball-following rule base must have.
INPUT_NAMES: tuple[str, str] = ("x_offset_px", "box_size_px")
OUTPUT_NAMES: tuple[str, str] = ("left_rate", "right_rate")


class FuzzyController:
    """A :class:`fuzzy.Controller` driven by a fuzzy rule base.

    Parameters
    ----------
    system : FuzzySystem, optional
        Rule base with inputs ``x_offset_px``, ``box_size_px`` and outputs
        ``left_rate``, ``right_rate``; the packaged default (:func:`fuzzy.default_rules_path`)
        when omitted.
    search_rates : tuple of float, optional
        Wheel rates while no ball is in view; ``CommandRates().P`` when omitted.
    engine : {'fuzzytrack', 'skfuzzy'}
        Who evaluates the rule base (module docstring); ``name`` is ``fuzzy`` or
        ``fuzzy-skfuzzy``.

    Raises
    ------
    ValueError
        When the rule base lacks one of the four signals.
    """

    name: str = "fuzzy"
    kind: ClassVar[ControllerKind] = "rates"

    def __init__(
        self,
        system: FuzzySystem | None = None,
        *,
        search_rates: tuple[float, float] | None = None,
        engine: Engine = "fuzzytrack",
    ) -> None:
        if engine not in ENGINES:
            raise ValueError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
        self.engine: Engine = engine
        self.system = system if system is not None else load(default_rules_path())
        missing = [n for n in INPUT_NAMES if n not in self.system.input_names]
        missing += [n for n in OUTPUT_NAMES if n not in self.system.output_names]
        if missing or len(self.system.inputs) != 2:
            raise ValueError(
                f"rule base {self.system.source or self.system.name!r}: a ball-following controller needs "
                f"exactly the inputs {', '.join(INPUT_NAMES)} and the outputs {', '.join(OUTPUT_NAMES)}; "
                f"missing {', '.join(missing) or 'nothing, but it has other inputs'}"
            )
        rates = search_rates if search_rates is not None else CommandRates().P
        if len(rates) != 2 or not all(-1.0 <= float(v) <= 1.0 for v in rates):
            raise ValueError(f"search_rates must be two rates in [-1, 1], got {rates!r}")
        self.search_rates = (float(rates[0]), float(rates[1]))
        self._control_system: Any = None
        if engine == "skfuzzy":
            from fuzzy.skfuzzy_bridge import to_skfuzzy

            self.name = "fuzzy-skfuzzy"
            self._control_system = to_skfuzzy(self.system)

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        *,
        search_rates: tuple[float, float] | None = None,
        engine: Engine = "fuzzytrack",
    ) -> FuzzyController:
        """A controller on the rule file at ``path`` (``.fis``, ``.fcl``, ``.fll`` or ``FILE.py:NAME``)."""
        return cls(load(path), search_rates=search_rates, engine=engine)

    def __repr__(self) -> str:
        return (
            f"FuzzyController(system={self.system.name!r}, source={self.system.source!r}, "
            f"engine={self.engine!r})"
        )

    def _skfuzzy_rates(self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]) -> dict[str, Any]:
        from fuzzy.skfuzzy_bridge import simulate

        ins = [self.system.input(n) for n in INPUT_NAMES]
        x = np.clip(x, *ins[0].range)
        box = np.clip(box, *ins[1].range)
        from skfuzzy.control.exceptions import CrispValueCalculatorError
        from skfuzzy.defuzzify.exceptions import EmptyMembershipError

        # scikit-fuzzy refuses an input that no rule reads
        read = {a.label for a in self._control_system.antecedents}
        given = {k: v for k, v in (("x_offset_px", x), ("box_size_px", box)) if k in read}
        try:
            out = simulate(self._control_system, **given)
            # one point: scikit-fuzzy (lenient) leaves out an output where no rule fired
            return {o: out[o] if o in out else self._no_rule(o, None) for o in OUTPUT_NAMES}
        except (CrispValueCalculatorError, EmptyMembershipError) as exc:  # some point fired no rule
            if not np.ndim(x) and not np.ndim(box):
                return {o: self._no_rule(o, exc) for o in OUTPUT_NAMES}
        # Arrays: point by point, so that only the points where no rule fired get the policy.
        flat = [
            self._skfuzzy_rates(np.asarray(a), np.asarray(b))
            for a, b in zip(x.ravel(), box.ravel(), strict=True)
        ]
        return {k: np.array([float(f[k]) for f in flat]).reshape(np.shape(x)) for k in OUTPUT_NAMES}

    def _no_rule(self, name: str, exc: Exception | None) -> float:
        out = self.system.output(name)
        if out.no_rule == "raise":
            raise NoRuleFiredError(name, 1) from exc
        return float(out.default)

    @staticmethod
    def _check(x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]) -> None:
        if not np.all(np.isfinite(x)):
            raise ValueError(f"x_offset_px must be finite, got {x[~np.isfinite(x)].ravel()[:3]}")
        if not np.all(np.isfinite(box)) or np.any(box < 0):
            raise ValueError(
                f"box_size_px must be finite and >= 0, got {box[~np.isfinite(box) | (box < 0)].ravel()[:3]}"
            )

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Decide for one frame; see :class:`fuzzy.Controller` and the module docstring."""
        if not found:
            return Decision("P", *self.search_rates)
        x = float(x_offset_px)
        box = float(box_size_px)
        if not (np.isfinite(x) and np.isfinite(box) and box >= 0):
            self._check(np.asarray([x]), np.asarray([box]))
        if self.engine == "skfuzzy":
            sk = self._skfuzzy_rates(np.asarray(x), np.asarray(box))
            left = min(1.0, max(-1.0, float(sk["left_rate"])))
            right = min(1.0, max(-1.0, float(sk["right_rate"])))
            return Decision(None, left, right)
        point = self.system.evaluate_point({"x_offset_px": x, "box_size_px": box})
        if point is not None:
            values = dict(zip(self.system.output_names, point, strict=True))
        else:
            out = self.system.evaluate(x_offset_px=x, box_size_px=box)
            values = {k: float(v) for k, v in out.items()}
        left = min(1.0, max(-1.0, values["left_rate"]))
        right = min(1.0, max(-1.0, values["right_rate"]))
        return Decision(None, left, right)

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Vectorised :meth:`decide` over broadcast arrays; ``command`` ``'P'`` where no ball, else ``''``."""
        return decide_rates_array(
            x_offset_px, box_size_px, found, rates=self._rates, search_rates=self.search_rates
        )

    def _rates(
        self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        self._check(x, box)
        if self.engine == "skfuzzy":
            out = self._skfuzzy_rates(x, box)
        else:
            out = self.system.evaluate(x_offset_px=x, box_size_px=box)
        return np.clip(out["left_rate"], -1.0, 1.0), np.clip(out["right_rate"], -1.0, 1.0)
