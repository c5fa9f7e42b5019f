"""``fuzzytrack tune RULES|crisp|linear``: CMA-ES tuning on the train split, early stopping on validation."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register", "run"]


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return v


def _bound(text: str) -> float | None:
    if text == "none":
        return None
    try:
        v = float(text.removesuffix("%"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a percentage or 'none', got {text!r}") from None
    if not (v > 0 and v == v and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive percentage, got {text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``tune`` subcommand."""
    p = sub.add_parser(
        "tune",
        help="tune a rule base, the crisp rates or the linear gains by CMA-ES on an experiment's train split",
        description=(
            "Tune by CMA-ES (ask/tell; each generation's candidates run as one batch on the executor) "
            "on the train split of an experiment spec, with early stopping on its validation split. "
            "RULES (a rule file) tunes the sets' vertices and output positions, evaluated through the "
            "fixed-point tables; 'crisp' tunes the crisp letter rates (paper thresholds); 'linear' the "
            "linear controller's gains.  Writes DIR/tuned.fis (rules) or DIR/tuned.json (crisp, linear) "
            "with provenance, DIR/history.csv, DIR/convergence.png and, for rules, DIR/codegen/ (the tuned "
            "tables and their error report).  The objective is documented in "
            "fuzzytrack.analysis.tuning."
        ),
    )
    p.add_argument("what", metavar="RULES|crisp|linear", help="rule file to tune, or a baseline")
    p.add_argument("--spec", required=True, metavar="SPEC|default", help="experiment spec, or 'default'")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--budget", type=_positive, default=200, metavar="N", help="training evaluations (candidates)"
    )
    p.add_argument("--train-seeds", type=_positive, default=4, metavar="N", help="train seeds per family")
    p.add_argument(
        "--validation-seeds", type=_positive, default=8, metavar="N", help="validation seeds per family"
    )
    p.add_argument("--seed", type=_positive, default=1, metavar="S", help="CMA-ES seed")
    p.add_argument("--popsize", type=_positive, metavar="N", help="CMA-ES population (default: cma's)")
    p.add_argument(
        "--sigma0", type=float, default=0.1, metavar="S", help="initial step, unit-cube coordinates"
    )
    p.add_argument(
        "--patience", type=_positive, default=5, metavar="N", help="validation checks without improvement"
    )
    p.add_argument(
        "--family", metavar="NAME", action="append", default=[], help="only this family; repeatable"
    )
    p.add_argument("--plant", metavar="VARIANT", help="plant variant (default: the spec's)")
    p.add_argument("--dropout", metavar="MODEL", help="dropout model (default: the spec's)")
    p.add_argument("--symmetric", action="store_true", help="keep the left/right mirror image (rules)")
    p.add_argument(
        "--grid-aligned", action="store_true", help="keep input vertices on the codegen grid's nodes"
    )
    p.add_argument("--rule-weights", action="store_true", help="also tune one weight per rule")
    p.add_argument(
        "--through",
        choices=("fuzzy-fixed", "fuzzy"),
        default="fuzzy-fixed",
        help="evaluate rule bases as the PIC's tables or in floating point",
    )
    p.add_argument("--grid", default="17x17", help="codegen grid of the tables")
    p.add_argument("--fit", choices=("minimax", "lsq", "sample"), default="minimax", help="codegen fit")
    p.add_argument(
        "--max-table-error",
        type=_bound,
        default=1.0,
        metavar="PCT|none",
        help="reject rule-base candidates whose --grid tables miss this max error, %% of range "
        "(default 1, codegen's bound; 'none': no bound)",
    )
    p.add_argument(
        "--executor", default="local", metavar="local|dask://HOST:PORT", help="where the simulations run"
    )
    p.add_argument(
        "--workers", type=_positive, metavar="N", help="local worker processes (default: all cores)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an earlier tuning run's files in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


_OUTPUTS = ("tuned.fis", "tuned.json", "history.csv", "convergence.png", "codegen")


def _plot(history: list[dict[str, Any]], path: object, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ev = [h["evaluations"] for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ev, [h["mean_train"] for h in history], ".", color="0.6", label="generation mean (train)")
    ax.plot(ev, [h["best_train"] for h in history], "-", label="best so far (train)")
    val = [
        (e, h["validation"]) for e, h in zip(ev, history, strict=True) if h["validation"] == h["validation"]
    ]
    ax.plot([e for e, _ in val], [v for _, v in val], "o", label="generation best (validation)")
    ax.plot(ev, [h["best_validation"] for h in history], "--", label="best (validation)")
    ax.set_xlabel("training evaluations")
    ax.set_ylabel("objective (lower is better)")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack tune``."""
    import hashlib
    import sys
    from pathlib import Path

    import cma

    from fuzzytrack.analysis.experiments import write_csv_atomic
    from fuzzytrack.analysis.tuning import (
        HISTORY_COLUMNS,
        CrispSpace,
        FuzzySpace,
        LinearSpace,
        ObjectiveWeights,
        Space,
        provenance_comment,
        tune,
    )
    from fuzzytrack.sim.families import load_spec

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a folder")
    clash = [n for n in _OUTPUTS if (out / n).exists()]
    if clash and not args.overwrite:
        raise ValueError(f"--out {out}: already holds {clash[0]} from an earlier run (use --overwrite)")
    spec = load_spec(None if args.spec == "default" else args.spec)
    for name in args.family:
        spec.family(name)
    space: Space
    if args.what == "crisp":
        space = CrispSpace()
    elif args.what == "linear":
        space = LinearSpace()
    else:
        from codegen.source import load_rules

        system = load_rules(args.what)
        space = FuzzySpace(
            system,  # type: ignore[arg-type]
            symmetric=args.symmetric,
            grid_aligned=args.grid_aligned,
            weights=args.rule_weights,
            through=args.through,
            grid=args.grid,
            method=args.fit,
            max_table_error_pct=args.max_table_error,
        )
        space.factory(space.encode())()  # the starting point builds (tables fit) before any run
    weights = ObjectiveWeights()
    res = tune(
        space,
        spec,
        budget=args.budget,
        train_seeds=args.train_seeds,
        validation_seeds=args.validation_seeds,
        seed=args.seed,
        popsize=args.popsize,
        sigma0=args.sigma0,
        patience=args.patience,
        executor=args.executor,
        workers=args.workers,
        plant=args.plant,
        dropout=args.dropout,
        families=args.family or None,
        weights=weights,
        progress=not args.quiet,
    )
    spec_sha = hashlib.sha256(Path(spec.path).read_bytes()).hexdigest() if Path(spec.path).is_file() else ""
    prov = {
        "tuned": f"fuzzytrack tune {args.what} (controller {space.controller})",
        "objective": weights.describe(),
        "spec": f"{spec.path} sha256 {spec_sha}",
        "families": ", ".join(args.family) if args.family else "all",
        "plant": args.plant or spec.plant,
        "dropout": args.dropout or spec.dropout_name,
        "train seeds": f"first {args.train_seeds} of split train per family (the same for every candidate)",
        "validation seeds": f"first {args.validation_seeds} of split validation per family",
        "optimiser": f"CMA-ES (cma {cma.__version__}), seed {args.seed}, "
        f"popsize {args.popsize or 'default'}, "
        f"sigma0 {args.sigma0}, bounds [0, 1], budget {args.budget}, patience {args.patience}",
        "settings": ", ".join(f"{k}={v}" for k, v in space.settings().items()),
        "evaluations": f"{res.evaluations} in {res.generations} generations, "
        f"{res.wall_s:.1f} s wall ({res.stopped})",
        "train objective": f"start {res.train_initial:.6f}, tuned {res.train_best:.6f}",
        "validation objective": f"start {res.validation_initial:.6f}, tuned {res.validation_best:.6f}",
    }
    if isinstance(space, FuzzySpace) and space.max_table_error_pct is not None:
        prov["table error"] = (
            f"candidates whose {args.grid} {args.fit} tables exceed {space.max_table_error_pct:g} % max "
            f"error were rejected unsimulated ({res.rejected} of {res.evaluations}); "
            f"tuned tables {res.table_error_pct:.3f} %"
        )
    out.mkdir(parents=True, exist_ok=True)
    wrote = []
    if isinstance(space, FuzzySpace):
        from fuzzy.io_fis import dumps_fis

        text = provenance_comment(prov) + dumps_fis(space.decode(res.x))
        target = out / "tuned.fis"
    else:
        from fuzzytrack.robot.params import dumps_params

        assert isinstance(space, CrispSpace | LinearSpace)
        text = dumps_params(space.controller, space.values(res.x), prov)
        target = out / "tuned.json"
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(target)
    wrote.append(target)
    codegen_line = ""
    if isinstance(space, FuzzySpace):
        # The tuned tables as `fuzzytrack codegen` generates them, with their error report.
        from codegen.generate import generate
        from codegen.grid import parse_grid

        gen = generate(target, out / "codegen", grid=parse_grid(args.grid), method=args.fit, progress=False)
        wrote.extend(gen.files)
        worst = gen.report.max_error_pct
        codegen_line = f"; tables {args.grid} ({args.fit}): max error {worst:.2f} % of the range " + (
            "(within 1 %)"
            if worst <= 1.0
            else "(above 1 %: `fuzzytrack codegen --max-error 1%` finds a grid)"
        )
    wrote.append(write_csv_atomic(out / "history.csv", HISTORY_COLUMNS, res.history))
    _plot(
        res.history,
        out / "convergence.png",
        f"tune {Path(args.what).name}: CMA-ES, {res.evaluations} evaluations",
    )
    wrote.append(out / "convergence.png")
    print(
        f"train objective {res.train_initial:.4f} -> {res.train_best:.4f}, validation "
        f"{res.validation_initial:.4f} -> {res.validation_best:.4f}; {res.evaluations} evaluations in "
        f"{res.generations} generations, {res.wall_s:.1f} s ({res.stopped}){codegen_line}"
    )
    for w in wrote:
        print(f"wrote {w}", file=sys.stderr)
    return 0
