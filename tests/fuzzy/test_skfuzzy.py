"""The default rule base against scikit-fuzzy, the project's reference engine.

scikit-fuzzy's ControlSystemSimulation is built from the same file by
``fuzzy.skfuzzy_bridge.to_skfuzzy`` and evaluated in its array mode on a dense grid (every
SKFUZZY_GRID_STEP_PX pixels in both inputs).  The engines sample the output the same
way (MATLAB's 101 points) but integrate differently: fuzzytrack (like MATLAB) sums the
samples, scikit-fuzzy integrates the piecewise-linear set exactly; the difference must
stay within SKFUZZY_REL_TOL of the output range everywhere.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fuzzy import (
    Conclusion,
    Defuzzifier,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
    Term,
    default_rules_path,
    load,
)
from fuzzy.skfuzzy_bridge import simulate, to_skfuzzy
from tests.tolerances import SKFUZZY_GRID_STEP_PX, SKFUZZY_REL_TOL


@pytest.mark.slow
def test_default_rules_agree_with_skfuzzy_on_a_dense_grid() -> None:
    system = load(default_rules_path())
    step = SKFUZZY_GRID_STEP_PX
    x, b = np.meshgrid(np.arange(-320, 320 + step, step), np.arange(0, 480 + step, step))
    ours = system.evaluate(x_offset_px=x, box_size_px=b)
    ref = simulate(to_skfuzzy(system), x_offset_px=x, box_size_px=b)
    for o in system.outputs:
        err = np.abs(ours[o.name] - ref[o.name]) / (o.range[1] - o.range[0])
        assert err.max() <= SKFUZZY_REL_TOL, (
            f"{o.name}: {err.max():.2e} of range at {np.unravel_index(err.argmax(), err.shape)}"
        )
    assert x.size == 129 * 97


def test_skfuzzy_single_points_and_limits() -> None:
    system = load(default_rules_path())
    cs = to_skfuzzy(system)
    ref = simulate(cs, x_offset_px=-100.0, box_size_px=90.0)
    ours = system.evaluate(x_offset_px=-100.0, box_size_px=90.0)
    for o in system.outputs:
        assert abs(float(ours[o.name]) - float(ref[o.name])) <= SKFUZZY_REL_TOL * (o.range[1] - o.range[0])
    ts = OutputVariable("z", (0, 1), (Term("c", "constant", (1.0,)),), Defuzzifier("wtaver"))
    rule = Rule(Proposition("x_offset_px", "left"), (Conclusion("z", "c"),))
    sugeno = dataclasses.replace(system, outputs=(ts,), blocks=(RuleBlock((rule,)),))
    with pytest.raises(ValueError, match="Takagi-Sugeno"):
        to_skfuzzy(sugeno)
    hedged = dataclasses.replace(
        system,
        blocks=(
            RuleBlock((Rule(Proposition("x_offset_px", "left", ("very",)), system.rules[0].consequents),)),
        ),
    )
    with pytest.raises(ValueError, match="hedge 'very'"):
        to_skfuzzy(hedged)
