"""fuzzy.viewer and fuzzy.plotting.plot_rule_viewer / plot_surface: the MATLAB-style viewers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzy import default_rules_path, load
from fuzzy.defuzz import defuzzify_sampled
from fuzzy.plotting import label_with_unit, plot_rule_viewer, plot_surface
from fuzzy.viewer import view_rules
from tests.tolerances import FUZZY_EXACT_TOL, MATLAB_TIPPER_ABS_TOL

TIPPER = Path("reference") / "fuzzylite" / "original" / "mamdani" / "matlab" / "tipper.fis"


def test_rule_viewer_on_matlab_tipper(shared: Path) -> None:
    """MATLAB's tipper at (service, food) = (2, 1).

    Reference: MATLAB's documentation gives ``evalfis(fis, [2 1]) = 7.0169``; the firing
    degrees follow from MATLAB's documented membership functions (gaussmf
    ``exp(-(x-c)^2 / (2 sigma^2))``, trapmf) and OR = max: rule 1 (service poor or food
    rancid) max(exp(-4/4.5), 1) = 1; rule 2 (service good) exp(-9/4.5); rule 3 (service
    excellent or food delicious) max(exp(-64/4.5), 0).
    """
    system = load(shared / TIPPER)
    view = view_rules(system, service=2, food=1)
    expected = (1.0, math.exp(-9 / 4.5), math.exp(-64 / 4.5))
    assert view.firing == pytest.approx(expected, abs=FUZZY_EXACT_TOL)
    first = view.rules[0].antecedents
    assert [(a.variable, a.term) for a in first] == [("service", "poor"), ("food", "rancid")]
    assert first[0].degree == pytest.approx(math.exp(-4 / 4.5), abs=FUZZY_EXACT_TOL)
    assert first[1].degree == pytest.approx(1.0, abs=FUZZY_EXACT_TOL)
    tip = view.output("tip")
    assert tip.value == pytest.approx(7.0169, abs=MATLAB_TIPPER_ABS_TOL)
    # The drawn aggregate is the one the engine defuzzified: its centroid is the output.
    again = defuzzify_sampled("centroid", tip.y, tip.aggregated[None, :], "endpoints")[0]
    assert again == pytest.approx(tip.value, abs=1e-9)
    # min implication: rule 2's set "average" is cut at its firing degree.
    implied = view.rules[1].consequents[0].implied
    assert implied.max() == pytest.approx(expected[1], abs=FUZZY_EXACT_TOL)

    fig = plot_rule_viewer(view)
    gids = {ax.get_gid() for ax in fig.axes}
    assert {f"rule-{k}-{n}" for k in (1, 2, 3) for n in ("service", "food", "tip")} <= gids
    assert "output-tip" in gids
    rows = {round(ax.get_position().y0, 3) for ax in fig.axes}
    assert len(rows) == len(system.rules) + 1  # one row per rule plus the aggregate
    out_ax = next(ax for ax in fig.axes if ax.get_gid() == "output-tip")
    marks = [ln.get_xdata()[0] for ln in out_ax.get_lines()]
    assert any(abs(float(x) - tip.value) < 1e-9 for x in marks)


def test_prod_implication_scales_the_consequent(shared: Path) -> None:
    import dataclasses

    system = load(shared / TIPPER)
    block = dataclasses.replace(system.blocks[0], implication="prod")
    scaled = dataclasses.replace(system, blocks=(block,))
    view = view_rules(scaled, service=2, food=1)
    con = view.rules[1].consequents[0]
    np.testing.assert_allclose(con.implied, con.membership * view.firing[1], atol=FUZZY_EXACT_TOL)
    assert view.output("tip").value == pytest.approx(float(scaled.evaluate(service=2, food=1)["tip"]))


def test_viewer_rejects_unknown_inputs() -> None:
    system = load(default_rules_path())
    with pytest.raises(ValueError, match="no input"):
        view_rules(system, nope=1.0, x_offset_px=0.0, box_size_px=50.0)


def test_surface_chosen_inputs_fixed_values_and_3d(shared: Path) -> None:
    system = load(shared / TIPPER)
    fig = plot_surface(system, inputs=["food", "service"], three_d=True, n=21)
    assert [ax.get_xlabel() for ax in fig.axes[:1]] == ["food"]
    assert any(ax.name == "3d" for ax in fig.axes)
    ball = load(default_rules_path())
    fig = plot_surface(ball, output="left_rate", n=11)
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bars and bars[0].get_ylabel() == "left_rate (fraction of max step rate)"
    assert label_with_unit("x_offset_px") == "x_offset_px (px)"
    with pytest.raises(ValueError, match="both drawn and fixed"):
        plot_surface(system, inputs=["food", "service"], fixed={"food": 1.0})
    with pytest.raises(ValueError, match="no input 'nope'"):
        plot_surface(system, inputs=["food", "nope"])


def _many_sets_fll(n: int) -> str:
    terms = "\n".join(f"  term: set_{k:02d} Triangle {k - 1} {k} {k + 1}" for k in range(n))
    return (
        "Engine: many\nInputVariable: x\n  enabled: true\n  range: -1 "
        f"{n}\n{terms}\nOutputVariable: y\n  enabled: true\n  range: 0 1\n"
        "  default: nan\n  defuzzifier: Centroid 100\n  aggregation: Maximum\n"
        "  term: low Triangle 0 0 1\n  term: high Triangle 0 1 1\n"
        "RuleBlock: rules\n  conjunction: Minimum\n  disjunction: Maximum\n  implication: Minimum\n"
        "  activation: General\n  rule: if x is set_00 then y is low\n"
    )


def test_memberships_legend_with_many_sets_stays_inside_the_figure() -> None:
    from fuzzy import loads
    from fuzzy.plotting import plot_memberships

    system = loads(_many_sets_fll(20), "fll")
    fig = plot_memberships(system)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    legend = fig.axes[0].get_legend()
    assert legend is not None and len(legend.get_texts()) == 20
    # 20 sets: several columns, not one list taller than the panel.
    columns = {round(t.get_window_extent(renderer).x0) for t in legend.get_texts()}
    assert len(columns) >= 3
    box = legend.get_window_extent(renderer)
    fig_box = fig.bbox
    assert box.y0 >= fig_box.y0 - 1 and box.y1 <= fig_box.y1 + 1  # no entry cut off vertically
