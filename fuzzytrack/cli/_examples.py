"""One example per ``fuzzytrack`` command, shown at the end of its ``--help``.

Keys are the command as typed after ``fuzzytrack`` (``rules surface``); values are
whole command lines.  ``tests/fuzzytrack/cli/test_help.py`` checks that every command
has one and that each parses.
"""

from __future__ import annotations

__all__ = ["EXAMPLES"]

EXAMPLES: dict[str, tuple[str, ...]] = {
    "decide": ("fuzzytrack decide --controller fuzzy --x-offset -80 --box-size 60",),
    "rules": ("fuzzytrack rules show fuzzy/data/ball_follow.fis",),
    "rules check": ("fuzzytrack rules check fuzzy/data/ball_follow.fis",),
    "rules show": ("fuzzytrack rules show fuzzy/data/ball_follow.fis --json",),
    "rules plot": ("fuzzytrack rules plot fuzzy/data/ball_follow.fis --out mfs.png",),
    "rules surface": ("fuzzytrack rules surface tipper.fis --inputs food,service --3d --out surface.png",),
    "rules convert": ("fuzzytrack rules convert fuzzy/data/ball_follow.fis ball_follow.fll",),
    "eval": (
        "fuzzytrack eval tipper.fis service=2 food=1 --plot viewer.png",
        "fuzzytrack eval tipper.fis --csv points.csv --out tips.csv",
    ),
    "track": ("fuzzytrack track --source video.mp4 --port virtual --controller fuzzy --log run.jsonl",),
    "virtual-robot": ("fuzzytrack virtual-robot --link /tmp/robot --duration 60",),
    "compare": ("fuzzytrack compare fuzzytrack-demo/runs/*.jsonl --out compare-report",),
    "demo": ("fuzzytrack demo --out fuzzytrack-demo --scenario crossing --quiet",),
    "describe": ("fuzzytrack describe --out describe --turn-rates 0.2:1.0:0.1 --controller fuzzy",),
    "codegen": ("fuzzytrack codegen fuzzy/data/ball_follow.fis --grid 17x17 --out tables --plot",),
    "firmware": ("fuzzytrack firmware build --target 16f877a",),
    "firmware build": ("fuzzytrack firmware build --target 16f877a --json",),
    "firmware bench": ("fuzzytrack firmware bench --target 18f4550",),
    "detect": ("fuzzytrack detect photo.jpg --detector fast --json --annotate boxed.png",),
    "vision-eval": ("fuzzytrack vision-eval labels.csv --detector paper --detector fast",),
    "vision-fit": ("fuzzytrack vision-fit labels.csv --out ball_model.json --cv 5",),
    "notebooks": ("fuzzytrack notebooks --html notebooks-html",),
    "log": ("fuzzytrack log export run.jsonl --csv run.csv",),
    "log export": ("fuzzytrack log export run.jsonl --csv run.csv",),
    "experiment": ("fuzzytrack experiment run fuzzytrack/sim/data/experiment.toml --out exp --seeds 5",),
    "experiment run": (
        "fuzzytrack experiment run fuzzytrack/sim/data/experiment.toml --out exp --split test --seeds 20",
    ),
    "experiment report": ("fuzzytrack experiment report exp",),
    "experiment compare": (
        "fuzzytrack experiment compare default --out cmp --seeds 20 "
        "--controller crisp-tuned --controller linear",
    ),
    "tune": (
        "fuzzytrack tune fuzzy/data/ball_follow.fis --spec default --out tuned --budget 100 --symmetric",
    ),
    "experiment fit-dropout": (
        "fuzzytrack experiment fit-dropout track-video.jsonl --ball-free shared-video",
    ),
}
