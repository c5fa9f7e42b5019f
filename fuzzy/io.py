"""Load and save rule files; the extension picks the format.

=========  ============================  ============  =====================================
suffix     format                        read / write  output sampling (integral defuzzifiers)
=========  ============================  ============  =====================================
``.fis``   MATLAB Fuzzy Logic Toolbox    yes / yes     101 points, both ends (MATLAB)
``.fcl``   IEC 61131-7 Fuzzy Control     yes / yes     fuzzylite midpoints, resolution 100
``.fll``   fuzzylite FuzzyLite Language  yes / yes     fuzzylite midpoints, the file's resolution
=========  ============================  ============  =====================================

``FILE.py:NAME`` (:func:`split_spec`) names a rule base written in Python: :func:`load`
*runs* the file (as a script, ``__name__`` not ``"__main__"``) and takes its global
``NAME``, a scikit-fuzzy ``ControlSystem`` (converted by :func:`fuzzy.from_skfuzzy`) or a
:class:`FuzzySystem`.  Every command that takes a rule file takes this spec through
:func:`load`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from fuzzy.defuzz import FUZZYLITE_MACHEPS, Defuzzifier
from fuzzy.errors import RuleFileError
from fuzzy.io_base import read_rule_text, write_rule_text
from fuzzy.system import FuzzySystem

__all__ = [
    "FORMATS",
    "Conversion",
    "Reading",
    "comment_block",
    "convert",
    "default_rules_path",
    "dumps",
    "hand_rules_path",
    "leading_comments",
    "load",
    "loads",
    "read",
    "save",
    "split_spec",
]

#: Suffixes :func:`load` and :func:`save` understand.
FORMATS: Final[tuple[str, ...]] = (".fis", ".fcl", ".fll")


def default_rules_path() -> Path:
    """The packaged default rule base of the ball follower (``fuzzy/data/ball_follow.fis``).

    Since issue 15 it is the hand-written one (:func:`hand_rules_path`) with its output
    sets tuned by ``fuzzytrack tune`` (its comment block records how).
    """
    return Path(__file__).resolve().parent / "data" / "ball_follow.fis"


def hand_rules_path() -> Path:
    """The hand-written rule base the default was tuned from (``fuzzy/data/ball_follow_hand.fis``).

    ``--rules fuzzy/data/ball_follow_hand.fis`` runs it; ``fuzzy/data/ball_follow_skfuzzy.py``
    is the same rule base in scikit-fuzzy's API.
    """
    return Path(__file__).resolve().parent / "data" / "ball_follow_hand.fis"


def _readers() -> dict[str, Callable[[str, str | Path], FuzzySystem]]:
    from fuzzy import io_fcl, io_fis, io_fll

    return {
        ".fis": lambda text, file: io_fis.loads_fis(text, file=file),
        ".fcl": lambda text, file: io_fcl.loads_fcl(text, file=file),
        ".fll": lambda text, file: io_fll.loads_fll(text, file=file),
    }


def _writers() -> dict[str, Callable[[FuzzySystem], str]]:
    from fuzzy import io_fcl, io_fis, io_fll

    return {".fis": io_fis.dumps_fis, ".fcl": io_fcl.dumps_fcl, ".fll": io_fll.dumps_fll}


def _suffix(path: str | Path, table: dict[str, object]) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in table:
        expected = f"a file ending in {', '.join(sorted(table))}"
        raise RuleFileError(
            f"unknown rule file type {suffix or '(none)'!r}; expected {expected}",
            file=path,
            expected=expected,
        )
    return suffix


def loads(text: str, fmt: str, *, file: str | Path = "<string>") -> FuzzySystem:
    """Parse rule-file text in format ``fmt`` (``"fis"``, ``"fcl"`` or ``"fll"``)."""
    readers = _readers()
    key = "." + fmt.lstrip(".").lower()
    if key not in readers:
        raise RuleFileError(f"unknown format {fmt!r}", file=file, expected=", ".join(sorted(readers)))
    return readers[key](text, file)


def split_spec(spec: str | Path) -> tuple[Path, str | None]:
    """The file of a rule spec and the Python global it names.

    ``"rules.fis"`` gives ``(Path("rules.fis"), None)``; ``"model.py:NAME"`` gives
    ``(Path("model.py"), "NAME")`` (``NAME`` a Python identifier).
    """
    text = str(spec)
    file, sep, name = text.rpartition(":")
    if sep and file.lower().endswith(".py") and name.isidentifier():
        return Path(file), name
    return Path(spec), None


def load(path: str | Path) -> FuzzySystem:
    """Read a rule file (``.fis``, ``.fcl`` or ``.fll`` by its extension) or ``FILE.py:NAME``.

    ``FILE.py:NAME`` runs the Python file (module docstring).

    Raises
    ------
    fuzzy.errors.RuleFileError
        For an unknown extension, an unreadable file or malformed content, naming the
        file, the line and what was expected; for a Python file that raises, lacks
        ``NAME`` or whose ``NAME`` cannot be converted.
    """
    file, name = split_spec(path)
    if name is not None:
        from fuzzy.skfuzzy_import import load_python

        return load_python(file, name)
    if Path(path).suffix.lower() == ".py":
        raise RuleFileError(
            "a Python rule base is named FILE.py:NAME, NAME the global holding its ControlSystem",
            file=path,
            expected="FILE.py:NAME",
        )
    readers = _readers()
    suffix = _suffix(path, dict(readers))
    text, p = read_rule_text(path)
    return readers[suffix](text, p)


@dataclass(frozen=True, slots=True)
class Reading:
    """A rule file as read: the system, the conventions the reader applied, its comments.

    Parameters
    ----------
    system : FuzzySystem
        The rule base.
    conventions : tuple of str
        One line per convention the reader chose to make sense of the file (MATLAB's
        zero padding dropped, jFuzzyLogic's dialect and its operator pairs, ...); empty
        when the file says everything itself.
    comments : tuple of str
        The file's leading comment block, one entry per line without the comment markers
        (the provenance of a tuned rule base lives there; :func:`save` can write it back).
    """

    system: FuzzySystem
    conventions: tuple[str, ...]
    comments: tuple[str, ...]


def read(path: str | Path) -> Reading:
    """Read a rule file like :func:`load`, and say which conventions it applied.

    Raises
    ------
    fuzzy.errors.RuleFileError
        As :func:`load`.
    """
    from fuzzy import io_fcl, io_fis

    if split_spec(path)[1] is not None or Path(path).suffix.lower() == ".py":
        return Reading(load(path), (), ())  # a Python rule base: no file conventions, no comments
    readers = _readers()
    suffix = _suffix(path, dict(readers))
    text, p = read_rule_text(path)
    conventions: tuple[str, ...] = ()
    if suffix == ".fis":
        system, conventions = io_fis.parse_fis(text, file=p)
    elif suffix == ".fcl":
        system, conventions = io_fcl.parse_fcl(text, file=p)
    else:
        system = readers[suffix](text, p)
    return Reading(system, conventions, leading_comments(text, suffix))


#: Line-comment markers of each format (FCL's block comments are read too).
_COMMENT_MARKS: Final[dict[str, tuple[str, ...]]] = {".fis": ("%", "#"), ".fll": ("#",), ".fcl": ("//",)}


def leading_comments(text: str, fmt: str) -> tuple[str, ...]:
    """The comment lines before a file's first statement, markers and one space removed.

    Parameters
    ----------
    text : str
        The file's text.
    fmt : str
        ``"fis"``, ``"fcl"`` or ``"fll"`` (with or without the dot).
    """
    key = "." + fmt.lstrip(".").lower()
    marks = _COMMENT_MARKS.get(key, ())
    out: list[str] = []
    lines = iter(text.splitlines())
    for raw in lines:
        line = raw.strip()
        if not line:
            if out:
                out.append("")
            continue
        if key == ".fcl" and line.startswith(("(*", "/*")):
            closer = "*)" if line.startswith("(*") else "*/"
            body = [line[2:]]
            while closer not in body[-1]:
                nxt = next(lines, None)
                if nxt is None:
                    return tuple(out)  # unclosed: the reader reports it
                body.append(nxt.strip())
            body[-1] = body[-1].split(closer, 1)[0]
            out += [b.strip() for b in body if b.strip()]
            continue
        mark = next((m for m in marks if line.startswith(m)), None)
        if mark is None:
            break
        out.append(line[len(mark) :].removeprefix(" ").rstrip())
    while out and not out[-1]:
        out.pop()
    return tuple(out)


def comment_block(comments: tuple[str, ...] | list[str], fmt: str) -> str:
    """``comments`` as leading comment lines of format ``fmt`` (empty string for none)."""
    key = "." + fmt.lstrip(".").lower()
    if not comments:
        return ""
    mark = {".fis": "%", ".fll": "#", ".fcl": "//"}[key]
    return "".join(f"{mark} {c}".rstrip() + "\n" for c in comments) + "\n"


def dumps(system: FuzzySystem, fmt: str, *, comments: tuple[str, ...] | list[str] = ()) -> str:
    """The text of ``system`` in format ``fmt`` (``"fis"``, ``"fcl"`` or ``"fll"``).

    ``comments`` become the file's leading comment block (see :func:`leading_comments`).
    """
    writers = _writers()
    key = "." + fmt.lstrip(".").lower()
    if key not in writers:
        raise ValueError(f"unknown format {fmt!r}; expected one of {', '.join(sorted(writers))}")
    return comment_block(comments, key) + writers[key](system)


def save(system: FuzzySystem, path: str | Path, *, comments: tuple[str, ...] | list[str] = ()) -> Path:
    """Write ``system`` to ``path`` in the format of its extension, atomically; returns the path.

    ``comments`` become the file's leading comment block (a :class:`Reading`'s comments
    keep a converted file's provenance).
    """
    writers = _writers()
    suffix = _suffix(path, dict(writers))
    return write_rule_text(path, comment_block(comments, suffix) + writers[suffix](system))


@dataclass(frozen=True, slots=True)
class Conversion:
    """A system rewritten to the conventions of another format, and what changed.

    Parameters
    ----------
    system : FuzzySystem
        The converted system (it can be saved in the target format).
    changes : tuple of str
        One line per semantic change (sampling, no-rule value, rule triggering, ...),
        empty when the conversion is exact.
    """

    system: FuzzySystem
    changes: tuple[str, ...]


def convert(system: FuzzySystem, fmt: str) -> Conversion:
    """Adopt the conventions of format ``fmt`` so that the system can be written in it.

    ``.fis`` (MATLAB): 101 end-point samples, the middle of the range where no rule fires,
    every positive strength fires, no hedge carrying, no lock_range.  ``.fll``/``.fcl``
    (fuzzylite): midpoint samples at the same resolution, ``nan`` where no rule fires
    (``"hold"`` kept), rules fire above 1e-6, hedges carried (fuzzylite 6); ``"raise"``
    becomes ``"default"``.  Each change of meaning is listed in
    :attr:`Conversion.changes`; formats that cannot hold a feature at all still raise
    from :func:`dumps` (complemented conclusions in FLL/FCL, nested rules in ``.fis``).
    """
    key = fmt.lstrip(".").lower()
    if key not in ("fis", "fcl", "fll"):
        raise ValueError(f"unknown format {fmt!r}; expected fis, fcl or fll")
    changes: list[str] = []
    outputs = []
    for o in system.outputs:
        d = o.defuzzifier
        new = o
        if key == "fis":
            mid = (o.range[0] + o.range[1]) / 2.0
            if d.is_integral and (d.sampling, d.resolution) != ("endpoints", 101):
                changes.append(f"{o.name}: {d.resolution} {d.sampling} samples -> MATLAB's 101 end points")
                new = dataclasses.replace(new, defuzzifier=Defuzzifier(d.method, 101, "endpoints"))
            if o.no_rule != "default" or not (o.default == mid):
                changes.append(f"{o.name}: no-rule {o.no_rule} {o.default!r} -> MATLAB's mid-range {mid!r}")
                new = dataclasses.replace(new, no_rule="default", default=mid)
            if o.lock_range:
                changes.append(f"{o.name}: lock_range dropped (MATLAB has none)")
                new = dataclasses.replace(new, lock_range=False)
        else:
            if d.is_integral and d.sampling != "midpoints":
                changes.append(
                    f"{o.name}: {d.resolution} {d.sampling} samples -> {d.resolution} fuzzylite midpoints"
                )
                new = dataclasses.replace(new, defuzzifier=Defuzzifier(d.method, d.resolution, "midpoints"))
            if o.no_rule == "raise":
                changes.append(f"{o.name}: no-rule policy raise -> default {o.default!r}")
                new = dataclasses.replace(new, no_rule="default")
        outputs.append(new)
    blocks = []
    threshold = 0.0 if key == "fis" else FUZZYLITE_MACHEPS
    carry = key != "fis"
    has_hedged = any(c.hedges for r in system.rules for c in r.consequents)
    for b in system.blocks:
        if b.activation_threshold != threshold:
            changes.append(f"rule block {b.name or '(unnamed)'}: strengths fire above {threshold:g}")
        if b.carry_hedges != carry and has_hedged:
            how = "carried" if carry else "per conclusion"
            changes.append(f"rule block {b.name or '(unnamed)'}: conclusion hedges {how}")
        blocks.append(dataclasses.replace(b, activation_threshold=threshold, carry_hedges=carry))
    inputs = system.inputs
    if key in ("fis", "fcl") and any(v.lock_range for v in inputs):
        changes.append("inputs: lock_range dropped (the format has none)")
        inputs = tuple(dataclasses.replace(v, lock_range=False) for v in inputs)
    converted = dataclasses.replace(system, inputs=inputs, outputs=tuple(outputs), blocks=tuple(blocks))
    return Conversion(converted, tuple(changes))
