"""What every rule-file reader and writer shares (``.fis``, ``.fcl``, ``.fll``).

Errors that name the file and the line, reading and writing the text of a file, and
building the :class:`fuzzy.FuzzySystem` at the end of a parse, so that an inconsistent
rule base is reported as a :class:`fuzzy.errors.RuleFileError` like any other defect.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Literal

from fuzzy.errors import RuleFileError
from fuzzy.model import InputVariable, OutputVariable, RuleBlock
from fuzzy.system import FuzzySystem

__all__ = ["LineErrors", "build_system", "read_rule_text", "write_rule_text"]


class LineErrors:
    """Makes the :class:`RuleFileError` of one file: ``expected X, got 'Y'`` at a line.

    Parameters
    ----------
    file : str
        The file the errors name.
    """

    def __init__(self, file: str) -> None:
        self.file = file

    def __call__(self, line: int | None, expected: str, got: str | None = None) -> RuleFileError:
        """The error at ``line`` (None: the whole file)."""
        msg = f"expected {expected}" + (f", got {got!r}" if got is not None else "")
        return RuleFileError(msg, file=self.file, line=line, expected=expected)

    def at(self, line: int) -> Callable[[str, str], RuleFileError]:
        """``err(expected, got)`` for one line, as :mod:`fuzzy.io_text` takes it."""
        return lambda expected, got: self(line, expected, got)


def read_rule_text(path: str | Path) -> tuple[str, Path]:
    """The text of a rule file and its path; undecodable bytes become U+FFFD.

    Raises
    ------
    fuzzy.errors.RuleFileError
        When the file cannot be read, naming it and the reason.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RuleFileError(f"cannot read: {exc.strerror or exc}", file=p) from None
    return text, p


def write_rule_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path``; returns the path."""
    p = Path(path)
    p.write_text(text, encoding="utf-8")
    return p


def build_system(
    name: str,
    inputs: Sequence[InputVariable],
    outputs: Sequence[OutputVariable],
    blocks: Sequence[RuleBlock],
    kind: Literal["mamdani", "sugeno"] | None = None,
    *,
    source: str,
) -> FuzzySystem:
    """The parsed system; ``kind`` None is Mamdani when any output integrates, else Sugeno.

    Raises
    ------
    fuzzy.errors.RuleFileError
        When the parts do not make a consistent rule base, naming ``source``.
    """
    if kind is None:
        kind = "mamdani" if any(o.defuzzifier.is_integral for o in outputs) else "sugeno"
    try:
        return FuzzySystem(name, tuple(inputs), tuple(outputs), tuple(blocks), kind, source=source)
    except ValueError as exc:
        raise RuleFileError(str(exc), file=source, expected="a consistent rule base") from None
