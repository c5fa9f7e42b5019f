"""Plots of rule bases and of the crisp baseline, as :class:`matplotlib.figure.Figure` objects.

Every function builds its figure with ``matplotlib.figure.Figure`` (no ``pyplot``),
so it never selects or switches the user's matplotlib backend: save it with
``fig.savefig(path)``, or show it in Jupyter as a cell's last expression or with
``display(fig)``.

- :func:`plot_memberships`: one panel per variable, its sets' membership functions;
- :func:`plot_surface`: outputs over the plane of the first two inputs, with the
  crisp baseline's regions for the ball inputs ``x_offset_px`` / ``box_size_px``;
- :func:`plot_decision_map`: the crisp controller's letters over the input plane;
- :func:`plot_activations`: every rule's firing strength at one input point;
- :func:`plot_rule_viewer`: MATLAB's Rule Viewer, one row per rule (:mod:`fuzzy.viewer`).

Units come from the signal names (fuzzytrack's convention: ``x_offset_px``, ``lost_s``;
``*_rate`` is a fraction of the maximum step rate), see :func:`unit_of`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from fuzzy.crisp import CrispController
from fuzzy.decision import COMMANDS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from fuzzy.model import InputVariable, OutputVariable
    from fuzzy.system import FuzzySystem
    from fuzzy.viewer import RuleView

__all__ = [
    "BALL_INPUTS",
    "CRISP_REGION_GID",
    "RULE_VIEWER_GID",
    "label_with_unit",
    "plot_activations",
    "plot_decision_map",
    "plot_memberships",
    "plot_rule_viewer",
    "plot_surface",
    "unit_of",
]

#: The ball-following inputs over whose plane the crisp regions are drawn.
BALL_INPUTS = ("x_offset_px", "box_size_px")
#: ``gid`` of the lines that mark the crisp regions' boundaries (to find them in a figure).
CRISP_REGION_GID = "crisp-region"
#: ``gid`` prefix of the rule viewer's axes: ``rule-K-VARIABLE`` per rule, ``output-NAME`` last.
RULE_VIEWER_GID = "rule-viewer"

#: Unit by name suffix (fuzzytrack's signal names carry their unit).
_UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_px", "px"),
    ("_s", "s"),
    ("_m", "m"),
    ("_mps", "m/s"),
    ("_deg", "deg"),
    ("_pct", "%"),
    ("_rate", "fraction of max step rate"),
)


def unit_of(name: str) -> str | None:
    """The unit a signal name carries by its suffix (``x_offset_px`` -> ``px``), or None."""
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return unit
    return None


def label_with_unit(name: str) -> str:
    """``name (unit)``, or just ``name`` when its name carries no unit."""
    unit = unit_of(name)
    return f"{name} ({unit})" if unit else name


def plot_memberships(
    system: FuzzySystem,
    *,
    fig: Figure | None = None,
    layout: Literal["column", "row"] = "column",
    samples: int = 801,
) -> Figure:
    """Plot every variable's membership functions, one panel per variable.

    Parameters
    ----------
    system : FuzzySystem
        The rule base; inputs first, then outputs.
    fig : Figure, optional
        An empty figure to draw into; a new one sized for the panels by default.
    layout : {"column", "row"}
        Panels stacked in one column (legends beside them) or side by side in one row.
    samples : int
        Points per variable range at which each set is evaluated.

    Returns
    -------
    Figure
        ``len(system.inputs) + len(system.outputs)`` axes.  ``constant`` output terms
        (Sugeno) are vertical lines; other ``function`` terms are not drawn.
    """
    variables: list[InputVariable | OutputVariable] = [*system.inputs, *system.outputs]
    if not variables:
        raise ValueError(f"plot_memberships: system {system.name!r} has no variables")
    n = len(variables)
    column = layout == "column"
    most = max(len(v.terms) for v in variables)
    if fig is None:
        legend_w = 1.6 * max(1, math.ceil(most / 8))
        fig = Figure(
            figsize=(5.5 + legend_w, max(2.2, 0.18 * min(most, 8) + 1.0) * n)
            if column
            else (4.2 * n, 3.2 + 0.25 * math.ceil(most / 4))
        )
    axes = fig.subplots(n, 1, squeeze=False)[:, 0] if column else fig.subplots(1, n, squeeze=False)[0]
    n_inputs = len(system.inputs)
    for k, (ax, v) in enumerate(zip(axes, variables, strict=True)):
        lo, hi = v.range
        x = np.linspace(lo, hi, samples) if hi > lo else np.array([lo])
        for t in v.terms:
            if t.is_function:
                if t.kind == "constant":
                    ax.axvline(t.params[0], label=t.name, lw=1.5)
                continue
            ax.plot(x, t.membership(x), label=t.name, lw=1.5)
        ax.set_xlim(lo, hi if hi > lo else lo + 1)
        ax.set_ylim(-0.02, 1.05 * max([1.0, *(t.height for t in v.terms)]))
        ax.set_title(f"{'input' if k < n_inputs else 'output'} {v.name}", fontsize=10)
        if column or k == 0:
            ax.set_ylabel("membership")
        ax.set_xlabel(label_with_unit(v.name), fontsize=9)
        if v.terms:
            # Many sets: more legend columns (beside the panel) or rows (below it), so no
            # entry falls off the figure; the figure grows to hold them.
            n_sets = len(v.terms)
            if column:
                ax.legend(
                    fontsize=8,
                    loc="center left",
                    bbox_to_anchor=(1.01, 0.5),
                    ncol=max(1, math.ceil(n_sets / 8)),
                    frameon=False,
                )
            else:
                ax.legend(
                    fontsize=8,
                    loc="upper center",
                    bbox_to_anchor=(0.5, -0.22),
                    ncol=min(n_sets, 4),
                    frameon=False,
                )
    fig.suptitle(f"{system.name}: membership functions", fontsize=11)
    # bbox_inches="tight" at save time keeps legends placed outside the axes in the image;
    # tight_layout only knows the axes.
    fig.tight_layout()
    return fig


def _crisp_regions(ax: Axes, controller: CrispController, box_top: float) -> None:
    """Draw the crisp baseline's regions (P, F, L, R, S, B) on an (x_offset_px, box_size_px) plane.

    Boundaries: ``box = min_box_px`` (P below), ``stop_min_px`` and ``stop_max_px``
    (S between, B above), and ``|x| = centre_band_px`` between ``min_box_px`` and
    ``stop_min_px`` (F inside, L / R outside).
    """
    c = controller
    style: dict[str, Any] = {"color": "white", "lw": 1.2, "ls": "--", "gid": CRISP_REGION_GID}
    for box in (c.min_box_px, c.stop_min_px, c.stop_max_px):
        ax.axhline(box, **style)
    for x in (-c.centre_band_px, c.centre_band_px):
        ax.plot([x, x], [c.min_box_px, c.stop_min_px], **style)
    half = c.frame_width / 2
    middle = (c.min_box_px + c.stop_min_px) / 2
    labels = [
        ("P", 0.0, c.min_box_px / 2),
        ("L", -(half + c.centre_band_px) / 2, middle),
        ("F", 0.0, middle),
        ("R", (half + c.centre_band_px) / 2, middle),
        ("S", 0.0, (c.stop_min_px + c.stop_max_px) / 2),
        ("B", 0.0, (c.stop_max_px + max(box_top, c.stop_max_px)) / 2),
    ]
    for text, x, y in labels:
        ax.text(x, y, text, color="white", ha="center", va="center", fontsize=11, fontweight="bold")


def plot_surface(
    system: FuzzySystem,
    output: str | Sequence[str] | None = None,
    *,
    n: int = 161,
    crisp_regions: bool = True,
    controller: CrispController | None = None,
    levels: int | Sequence[float] = 9,
    inputs: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    three_d: bool = False,
) -> Figure:
    """Draw outputs over the plane of two inputs, one panel per output (MATLAB's Surface Viewer).

    Inputs not drawn are held fixed: at ``fixed[name]``, else the middle of their range.
    With one input each panel is a line plot.

    Parameters
    ----------
    system : FuzzySystem
        The rule base.
    output : str or sequence of str, optional
        The outputs to draw; all of ``system.outputs`` by default.
    n : int
        Grid points per input (at least 2); the image is ``(n, n)``, rows along the
        second input, columns along the first.
    crisp_regions : bool
        When the drawn inputs are ``x_offset_px`` and ``box_size_px`` (in that order), draw the
        crisp baseline's region boundaries (dashed, ``gid`` :data:`CRISP_REGION_GID`)
        and letters over each map.
    controller : CrispController, optional
        Whose thresholds give the regions; ``CrispController()`` (the paper's) by default.
    levels : int or sequence of float
        Contour levels (``Axes.contour``).
    inputs : sequence of two str, optional
        The inputs along the horizontal and vertical axes; the first two by default.
    fixed : mapping of str to float, optional
        Values of the other inputs.
    three_d : bool
        Also draw each output as a 3-D surface beside its map.

    Returns
    -------
    Figure
        Per output one image axes with a colour bar labelled with the output's name and
        unit (two inputs or more), followed by a 3-D axes when ``three_d``.

    Raises
    ------
    ValueError
        For unknown input names, an input both drawn and fixed, or ``n < 2``.
    """
    if n < 2:
        raise ValueError(f"plot_surface: n must be at least 2, got {n}")
    if not system.inputs:
        raise ValueError(f"plot_surface: system {system.name!r} has no inputs")
    names = (
        system.output_names if output is None else ((output,) if isinstance(output, str) else tuple(output))
    )
    outs = [system.output(name) for name in names]
    if not outs:
        raise ValueError(f"plot_surface: no outputs to draw for system {system.name!r}")
    chosen = tuple(inputs) if inputs is not None else system.input_names[:2]
    known = set(system.input_names)
    for name in (*chosen, *(fixed or {})):
        if name not in known:
            raise ValueError(f"plot_surface: no input {name!r}; inputs are {', '.join(system.input_names)}")
    if len(set(chosen)) != len(chosen) or len(chosen) != min(2, len(system.inputs)):
        raise ValueError(
            f"plot_surface: expected {min(2, len(system.inputs))} different inputs to draw, "
            f"got {list(chosen)}"
        )
    both = sorted(set(chosen) & set(fixed or {}))
    if both:
        raise ValueError(f"plot_surface: input {both[0]!r} is both drawn and fixed")
    drawn = [system.input(name) for name in chosen]
    held_at: dict[str, float] = {
        v.name: float((fixed or {}).get(v.name, (v.range[0] + v.range[1]) / 2))
        for v in system.inputs
        if v.name not in chosen
    }
    per_output = 2 if three_d and len(drawn) == 2 else 1
    fig = Figure(figsize=(5.4 * len(outs) * per_output, 4.6))
    if len(drawn) == 1:
        axes = fig.subplots(1, len(outs), squeeze=False)[0]
        a = drawn[0]
        x = np.linspace(a.range[0], a.range[1], n)
        values = system.evaluate(**{a.name: x})
        for ax, o in zip(axes, outs, strict=True):
            ax.plot(x, values[o.name])
            ax.set_xlabel(label_with_unit(a.name))
            ax.set_ylabel(label_with_unit(o.name))
            ax.set_title(o.name)
    else:
        a, b = drawn
        xa, xb = np.meshgrid(np.linspace(a.range[0], a.range[1], n), np.linspace(b.range[0], b.range[1], n))
        grid: dict[str, npt.ArrayLike] = {a.name: xa, b.name: xb, **held_at}
        values = system.evaluate(**grid)
        ball = crisp_regions and (a.name, b.name) == BALL_INPUTS
        crisp = controller if controller is not None else CrispController()
        for k, o in enumerate(outs):
            ax = fig.add_subplot(1, len(outs) * per_output, k * per_output + 1)
            lo, hi = o.range
            vmin, vmax = (lo, hi) if hi > lo else (None, None)
            im = ax.imshow(
                values[o.name],
                origin="lower",
                extent=(a.range[0], a.range[1], b.range[0], b.range[1]),
                aspect="auto",
                cmap="coolwarm",
                vmin=vmin,
                vmax=vmax,
            )
            finite = values[o.name][np.isfinite(values[o.name])]
            if finite.size and np.ptp(finite) > 0:
                ax.contour(xa, xb, values[o.name], levels=levels, colors="k", linewidths=0.4)
            if ball:
                _crisp_regions(ax, crisp, b.range[1])
                ax.set_xlim(a.range[0], a.range[1])
                ax.set_ylim(b.range[0], b.range[1])
            ax.set_xlabel(label_with_unit(a.name))
            ax.set_ylabel(label_with_unit(b.name))
            ax.set_title(o.name)
            bar = fig.colorbar(im, ax=ax)
            bar.set_label(label_with_unit(o.name))
            if per_output == 2:
                ax3 = fig.add_subplot(1, len(outs) * per_output, k * per_output + 2, projection="3d")
                ax3.plot_surface(
                    xa,
                    xb,
                    values[o.name],
                    cmap="coolwarm",
                    vmin=vmin,
                    vmax=vmax,
                    linewidth=0,
                    antialiased=True,
                )
                ax3.set_xlabel(label_with_unit(a.name), fontsize=8)
                ax3.set_ylabel(label_with_unit(b.name), fontsize=8)
                ax3.set_zlabel(label_with_unit(o.name), fontsize=8)
                ax3.set_title(f"{o.name} (3-D)")
    held = ", ".join(f"{k} = {v:g}" for k, v in held_at.items())
    fig.suptitle(f"{system.name}: outputs over the input plane" + (f" ({held})" if held else ""), fontsize=11)
    fig.tight_layout()
    return fig


def plot_decision_map(
    controller: CrispController,
    *,
    n: int = 161,
    box_range: tuple[float, float] | None = None,
) -> Figure:
    """Draw the crisp controller's command letters over the (x_offset_px, box_size_px) plane.

    Parameters
    ----------
    controller : CrispController
        The thresholds; ``x_offset_px`` spans ``±frame_width / 2``.
    n : int
        Grid points per input (at least 2); the image is ``(n, n)``, rows along
        ``box_size_px``, columns along ``x_offset_px``.
    box_range : (float, float), optional
        ``box_size_px`` span; ``(0, 1.5 * stop_max_px)`` by default, so B shows.

    Returns
    -------
    Figure
        One axes; its mesh holds each grid point's index into :data:`fuzzy.COMMANDS`.
    """
    if n < 2:
        raise ValueError(f"plot_decision_map: n must be at least 2, got {n}")
    half = controller.frame_width / 2
    lo, hi = box_range if box_range is not None else (0.0, 1.5 * controller.stop_max_px)
    if not hi > lo >= 0:
        raise ValueError(f"plot_decision_map: box_range must satisfy 0 <= low < high, got {(lo, hi)}")
    x, box = np.meshgrid(np.linspace(-half, half, n), np.linspace(lo, hi, n))
    letters = controller.decide_array(x, box, True).command
    order = list(COMMANDS)
    index = np.zeros(letters.shape, dtype=int)
    for k, letter in enumerate(order):
        index[letters == letter] = k
    fig = Figure(figsize=(6, 4.4))
    ax = fig.subplots()
    cmap = ListedColormap([f"C{k}" for k in range(len(order))])
    ax.pcolormesh(x, box, index, cmap=cmap, vmin=-0.5, vmax=len(order) - 0.5, shading="auto")
    for letter in order:
        mask = letters == letter
        if mask.any():
            ax.text(
                x[mask].mean(), box[mask].mean(), letter, ha="center", va="center", fontsize=14, weight="bold"
            )
    ax.set_xlabel("x_offset_px")
    ax.set_ylabel("box_size_px")
    ax.set_title(
        f"crisp command (band ±{controller.centre_band_px:g} px, stop {controller.stop_min_px:g}.."
        f"{controller.stop_max_px:g} px)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_activations(system: FuzzySystem, **inputs: float) -> Figure:
    """Bar chart of every rule's firing strength at one input point.

    Parameters
    ----------
    system : FuzzySystem
        The rule base.
    **inputs : float
        One value per input, by name (as :meth:`FuzzySystem.activations` takes them).

    Returns
    -------
    Figure
        One axes, one bar per rule of ``system.rules`` (rule ``k`` at ``x = k``,
        1-based), its height the strength.
    """
    strengths = np.asarray(system.activations(**inputs), dtype=float).reshape(len(system.rules), -1)
    if strengths.shape[1] != 1:
        raise ValueError(f"plot_activations: expected one value per input, got {inputs}")
    ks = np.arange(1, len(system.rules) + 1)
    fig = Figure(figsize=(max(6.0, 0.35 * len(ks)), 3))
    ax = fig.subplots()
    ax.bar(ks, strengths[:, 0])
    ax.set_xticks(ks)
    ax.set_xlabel("rule")
    ax.set_ylabel("firing strength")
    where = ", ".join(f"{k}={float(v):g}" for k, v in inputs.items())
    ax.set_title(f"rule activations at {where}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_rule_viewer(view: RuleView) -> Figure:
    """MATLAB's Rule Viewer: one row per rule, a last row with each output's aggregate.

    Parameters
    ----------
    view : RuleView
        From :func:`fuzzy.viewer.view_rules`.

    Returns
    -------
    Figure
        A grid of ``len(view.rules) + 1`` rows and one column per input, then per output.
        Input cells: the proposition's membership function, the part under its degree
        shaded, the input value as a vertical red line.  Output cells: the consequent's
        set (outline) and the implied set the rule contributes (filled: cut by ``min``,
        scaled by ``prod``); a weighted output shows a stem at the term's value, as tall as
        the strength.  Last row: the aggregated set and the crisp value (thick line).
        Each axes has ``gid`` ``rule-K-VARIABLE`` (rule rows) or ``output-NAME``.
    """
    in_names = list(view.inputs)
    out_names = [o.name for o in view.outputs]
    cols = in_names + out_names
    n_rows = len(view.rules) + 1
    fig = Figure(figsize=(2.3 * len(cols) + 1.6, max(3.0, 0.62 * n_rows + 1.2)))
    axes = fig.subplots(n_rows, len(cols), squeeze=False, sharex="col")
    out_view = {o.name: o for o in view.outputs}
    for r, row in enumerate(view.rules):
        for c, name in enumerate(cols):
            ax = axes[r][c]
            ax.set_gid(f"rule-{row.number}-{name}")
            for ant in row.antecedents:
                if ant.variable != name:
                    continue
                ax.plot(ant.x, ant.membership, color="tab:blue", lw=0.9)
                ax.fill_between(ant.x, 0.0, np.minimum(ant.membership, ant.degree), color="gold", alpha=0.8)
            if name in view.inputs:
                ax.axvline(view.inputs[name], color="tab:red", lw=1.0)
            for con in row.consequents:
                if con.output != name:
                    continue
                if out_view[name].y.size:
                    ax.plot(con.y, con.membership, color="tab:blue", lw=0.7)
                    ax.fill_between(con.y, 0.0, con.implied, color="tab:blue", alpha=0.55)
                elif np.isfinite(con.y[0]):
                    ax.vlines(con.y[0], 0.0, con.strength, color="tab:blue", lw=2.5)
            ax.set_ylim(0.0, 1.05)
            ax.set_yticks([])
            ax.tick_params(labelsize=7, labelbottom=False)
        axes[r][0].set_ylabel(
            f"{row.number}: {row.firing:.3g}", rotation=0, ha="right", va="center", fontsize=8
        )
    last = axes[-1]
    for c, name in enumerate(cols):
        ax = last[c]
        ax.set_yticks([])
        ax.tick_params(labelsize=7)
        if name in view.inputs:
            ax.set_gid(f"rule-input-{name}")
            ax.axvline(view.inputs[name], color="tab:red", lw=1.0)
            ax.set_xlabel(f"{label_with_unit(name)}\n= {view.inputs[name]:g}", fontsize=8)
            ax.set_ylim(0.0, 1.05)
            continue
        o = out_view[name]
        ax.set_gid(f"output-{name}")
        if o.y.size:
            ax.fill_between(o.y, 0.0, o.aggregated, color="tab:blue", alpha=0.7)
            ax.set_xlim(o.y[0], o.y[-1])
        else:
            for row in view.rules:
                for con in row.consequents:
                    if con.output == name and np.isfinite(con.y[0]):
                        ax.vlines(con.y[0], 0.0, con.strength, color="tab:blue", lw=2.5)
        ax.set_ylim(0.0, 1.05)
        if np.isfinite(o.value):
            ax.axvline(o.value, color="k", lw=2.2)
        ax.set_xlabel(f"{label_with_unit(name)}\n= {o.value:.4g} ({o.method})", fontsize=8)
    last[0].set_ylabel("aggregate", rotation=0, ha="right", va="center", fontsize=8)
    for c, name in enumerate(cols):
        axes[0][c].set_title(name, fontsize=9)
    where = ", ".join(f"{k} = {v:g}" for k, v in view.inputs.items())
    fig.suptitle(f"{view.system}: rule viewer at {where} (row label: rule: firing strength)", fontsize=10)
    fig.subplots_adjust(
        left=1.2 / fig.get_size_inches()[0],
        right=0.98,
        top=1 - 0.5 / fig.get_size_inches()[1],
        bottom=0.9 / fig.get_size_inches()[1],
        hspace=0.15,
        wspace=0.12,
    )
    return fig
