"""Plots of rule bases and of the crisp baseline, as :class:`matplotlib.figure.Figure` objects.

Every function builds its figure with ``matplotlib.figure.Figure`` (no ``pyplot``),
so it never selects or switches the user's matplotlib backend: save it with
``fig.savefig(path)``, or show it in Jupyter as a cell's last expression or with
``display(fig)``.

- :func:`plot_memberships`: one panel per variable, its sets' membership functions;
- :func:`plot_surface`: outputs over the plane of the first two inputs, with the
  crisp baseline's regions for the ball inputs ``x_offset_px`` / ``box_size_px``;
- :func:`plot_decision_map`: the crisp controller's letters over the input plane;
- :func:`plot_activations`: every rule's firing strength at one input point.
"""

from __future__ import annotations

from collections.abc import Sequence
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

__all__ = [
    "BALL_INPUTS",
    "CRISP_REGION_GID",
    "plot_activations",
    "plot_decision_map",
    "plot_memberships",
    "plot_surface",
]

#: The ball-following inputs over whose plane the crisp regions are drawn.
BALL_INPUTS = ("x_offset_px", "box_size_px")
#: ``gid`` of the lines that mark the crisp regions' boundaries (to find them in a figure).
CRISP_REGION_GID = "crisp-region"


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
    if fig is None:
        fig = Figure(figsize=(7, 2.2 * n) if column else (4.2 * n, 3.2))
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
        if not column:
            ax.set_xlabel(v.name)
        if v.terms:
            if column:
                ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
            else:
                ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{system.name}: membership functions", fontsize=11)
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
) -> Figure:
    """Draw outputs over the plane of the first two inputs, one panel per output.

    Inputs after the second are held at the middle of their range.  With one input
    each panel is a line plot.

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
        When the first two inputs are ``x_offset_px`` and ``box_size_px``, draw the
        crisp baseline's region boundaries (dashed, ``gid`` :data:`CRISP_REGION_GID`)
        and letters over each panel.
    controller : CrispController, optional
        Whose thresholds give the regions; ``CrispController()`` (the paper's) by default.
    levels : int or sequence of float
        Contour levels (``Axes.contour``).

    Returns
    -------
    Figure
        One image axes per output plus its colour bar (two inputs or more).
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
    ins = system.inputs
    mids: dict[str, float] = {v.name: (v.range[0] + v.range[1]) / 2 for v in ins[2:]}
    fig = Figure(figsize=(5.2 * len(outs), 4.4))
    axes = fig.subplots(1, len(outs), squeeze=False)[0]
    if len(ins) == 1:
        x = np.linspace(ins[0].range[0], ins[0].range[1], n)
        values = system.evaluate(**{ins[0].name: x})
        for ax, o in zip(axes, outs, strict=True):
            ax.plot(x, values[o.name])
            ax.set_xlabel(ins[0].name)
            ax.set_ylabel(o.name)
            ax.set_title(o.name)
    else:
        a, b = ins[0], ins[1]
        xa, xb = np.meshgrid(np.linspace(a.range[0], a.range[1], n), np.linspace(b.range[0], b.range[1], n))
        grid: dict[str, npt.ArrayLike] = {a.name: xa, b.name: xb, **mids}
        values = system.evaluate(**grid)
        ball = crisp_regions and (a.name, b.name) == BALL_INPUTS
        crisp = controller if controller is not None else CrispController()
        for ax, o in zip(axes, outs, strict=True):
            lo, hi = o.range
            im = ax.imshow(
                values[o.name],
                origin="lower",
                extent=(a.range[0], a.range[1], b.range[0], b.range[1]),
                aspect="auto",
                cmap="coolwarm",
                vmin=lo if hi > lo else None,
                vmax=hi if hi > lo else None,
            )
            if np.ptp(values[o.name]) > 0:
                ax.contour(xa, xb, values[o.name], levels=levels, colors="k", linewidths=0.4)
            if ball:
                _crisp_regions(ax, crisp, b.range[1])
                ax.set_xlim(a.range[0], a.range[1])
                ax.set_ylim(b.range[0], b.range[1])
            ax.set_xlabel(a.name)
            ax.set_ylabel(b.name)
            ax.set_title(o.name)
            fig.colorbar(im, ax=ax)
    held = ", ".join(f"{k} = {v:g}" for k, v in mids.items())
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
