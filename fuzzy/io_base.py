"""What every rule-file reader and writer shares (``.fis``, ``.fcl``, ``.fll``).

Errors that name the file and the line, reading and writing the text of a file, and
building the :class:`fuzzy.FuzzySystem` at the end of a parse, so that an inconsistent
rule base is reported as a :class:`fuzzy.errors.RuleFileError` like any other defect.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Final, Literal

from fuzzy.atomic import write_text_atomic
from fuzzy.errors import RuleFileError
from fuzzy.model import InputVariable, OutputVariable, RuleBlock
from fuzzy.system import FuzzySystem

__all__ = ["LineErrors", "build_system", "check_unique_names", "read_rule_text", "write_rule_text"]


#: Longest quotation of the offending text in an error (a whole line can be megabytes).
GOT_CHARS: Final[int] = 80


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
        """The error at ``line`` (None: the whole file); ``got`` is cut to :data:`GOT_CHARS`."""
        quoted = None if got is None else repr(got)
        if quoted is not None and len(quoted) > GOT_CHARS:  # cut after escaping (\U0001da8c is 10)
            quoted = quoted[: GOT_CHARS - 4] + "...'"
        msg = f"expected {expected}" + (f", got {quoted}" if quoted is not None else "")
        return RuleFileError(msg, file=self.file, line=line, expected=expected)

    def at(self, line: int) -> Callable[[str, str], RuleFileError]:
        """``err(expected, got)`` for one line, as :mod:`fuzzy.io_text` takes it."""
        return lambda expected, got: self(line, expected, got)


def cut(text: str, n: int = 40) -> str:
    """``text`` cut to ``n`` characters for an ``expected ...`` phrase (names from a file can be long)."""
    return text if len(text) <= n else text[: n - 3] + "..."


def read_rule_text(path: str | Path) -> tuple[str, Path]:
    """The text of a rule file and its path; undecodable bytes become U+FFFD.

    Raises
    ------
    fuzzy.errors.RuleFileError
        When the file cannot be read, naming it and the reason.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise RuleFileError(f"cannot read: {exc.strerror or exc}", file=p) from None
    nul = data.find(b"\x00")
    if nul >= 0:  # text formats never hold NUL: a binary file (an image, a compiled model, ...)
        raise RuleFileError(
            f"not a text rule file (binary data, a NUL byte at offset {nul})",
            file=p,
            line=data.count(b"\n", 0, nul) + 1,
            expected="a text file",
        )
    return data.decode("utf-8", errors="replace"), p


def write_rule_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:mod:`fuzzy.atomic`); returns the path."""
    return write_text_atomic(path, text)


def check_unique_names(error: LineErrors, named: Sequence[tuple[str, int]]) -> None:
    """Refuse a variable name given twice, at the line of the second.

    Parameters
    ----------
    error : LineErrors
        Makes the error of the file being read.
    named : sequence of (name, line)
        Every input and output variable with the line that defines it, in file order.
    """
    first: dict[str, int] = {}
    for name, line in named:
        if name in first:
            raise error(line, f"a variable name not used before (line {first[name]} defines {name!r})", name)
        first[name] = line


def build_system(
    name: str,
    inputs: Sequence[InputVariable],
    outputs: Sequence[OutputVariable],
    blocks: Sequence[RuleBlock],
    kind: Literal["mamdani", "sugeno"] | None = None,
    *,
    source: str,
    rule_lines: Sequence[Sequence[int]] = (),
    variable_lines: Mapping[str, int] | None = None,
    fallback_line: int = 1,
) -> FuzzySystem:
    """The parsed system; ``kind`` None is Mamdani when any output integrates, else Sugeno.

    Parameters
    ----------
    rule_lines : sequence of sequences of int
        The line of each rule, block by block, so that an inconsistent rule is reported at
        its line.
    variable_lines : mapping, optional
        The line defining each variable (for errors about a variable's terms).
    fallback_line : int
        The line named when the error points at no rule or variable.

    Raises
    ------
    fuzzy.errors.RuleFileError
        When the parts do not make a consistent rule base, naming ``source`` and the line.
    """
    if kind is None:
        kind = "mamdani" if any(o.defuzzifier.is_integral for o in outputs) else "sugeno"
    try:
        return FuzzySystem(name, tuple(inputs), tuple(outputs), tuple(blocks), kind, source=source)
    except ValueError as exc:
        message = str(exc)
        line = fallback_line
        m = re.match(r"rule (\d+)(?: of block (\d+))?:", message)
        v = re.match(r"(?:output|input) '([^']+)'", message)
        if m:
            rule, block = int(m.group(1)) - 1, int(m.group(2) or 1) - 1
            if block < len(rule_lines) and rule < len(rule_lines[block]):
                line = rule_lines[block][rule]
        elif v and variable_lines and v.group(1) in variable_lines:
            line = variable_lines[v.group(1)]
        raise RuleFileError(message, file=source, line=line, expected="a consistent rule base") from None
