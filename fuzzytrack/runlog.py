"""Run logs: one JSON Lines file per run, written and flushed record by record.

Layout of a run log (UTF-8, one JSON object per line):

1. a header record, ``{"type": "header", "schema": "fuzzytrack.runlog",
   "schema_version": 1, ...}`` (:class:`RunHeader`);
2. one ``{"type": "frame", ...}`` record per processed frame (:class:`FrameRecord`);
3. any number of ``{"type": "event", ...}`` records interleaved with the frames
   (:class:`EventRecord`): link lost / reconnected, source failed, stop.

Each record is written with a single ``write`` of the whole line and then flushed,
so a writer that is killed leaves every completed line intact and at most one
truncated last line, which :func:`read_runlog` accepts with a
:class:`TruncatedRunLogWarning`.  Any other defect (bad JSON before the last line,
unknown record type, missing or mistyped field, wrong schema version) raises
:class:`RunLogError` naming the file and the line.

One module (about 620 lines) on purpose: the records, the writer, the reader and the
CSV export are one schema, and the reader's checks and the CSV columns are derived
from the record dataclasses here, so splitting them would put the fields and the
rules that read them in different files.
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass
from datetime import UTC, datetime
from functools import cache
from pathlib import Path
from types import TracebackType, UnionType
from typing import IO, Any, Final, Union, get_args, get_origin, get_type_hints

from fuzzy.atomic import atomic_output
from fuzzy.version import fuzzytrack_version

__all__ = [
    "CSV_COLUMNS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "EventRecord",
    "FrameRecord",
    "LinkRecord",
    "LinkTotals",
    "RunHeader",
    "RunLog",
    "RunLogError",
    "RunLogWriter",
    "TrueState",
    "TruncatedRunLogWarning",
    "read_runlog",
    "to_csv",
]

#: The ``schema`` field of every header.
SCHEMA: Final = "fuzzytrack.runlog"
#: Bumped whenever a field changes meaning or a required field is added.
SCHEMA_VERSION: Final = 1


class RunLogError(ValueError):
    """A run log that does not follow the schema; the message names the file and line."""


class TruncatedRunLogWarning(UserWarning):
    """The last line of a run log was cut off (the writer stopped mid-line); it was skipped."""


def _now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


@dataclass(frozen=True, slots=True, kw_only=True)
class RunHeader:
    """First record of a run log.

    Parameters
    ----------
    controller : str
        ``"crisp"`` or ``"fuzzy"`` (or another controller's ``name``).
    source : str
        Where the frames came from: camera index, video path, ``"simulator"``.
    frame_width, frame_height : int
        Frame size in pixels.
    detector : str
        Detector name, e.g. ``"paper"``, ``"fast"``, ``"simulated"``.
    detector_params : dict
        The detector's parameters (JSON-ready values).
    rule_file : str or None
        Rule file of a fuzzy controller; None for the crisp one.
    rule_sha256 : str or None
        sha256 (hex) of ``rule_file``'s bytes.
    mode : str
        How commands reach the robot: ``"legacy"`` (the paper's bytes), ``"rates"``
        (host-side rate frames), ``"on-chip"`` (measurement frames), ``"simulated"``.
    port : str or None
        The serial URL, or None without a link.
    scenario : dict or None
        For simulated runs, the scenario (name and parameters); None for real runs.
    start_time : str
        ISO 8601 UTC time the run started.
    fuzzytrack_version : str
        Version of the package that wrote the log.
    extra : dict
        Anything else worth keeping (JSON-ready).
    """

    controller: str
    source: str
    frame_width: int
    frame_height: int
    detector: str
    detector_params: dict[str, Any] = field(default_factory=dict)
    rule_file: str | None = None
    rule_sha256: str | None = None
    mode: str = "legacy"
    port: str | None = None
    scenario: dict[str, Any] | None = None
    start_time: str = field(default_factory=_now_iso)
    fuzzytrack_version: str = field(default_factory=fuzzytrack_version)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The header line's JSON object, with ``type``, ``schema`` and ``schema_version`` first."""
        return {"type": "header", "schema": SCHEMA, "schema_version": SCHEMA_VERSION, **asdict(self)}


@dataclass(slots=True, kw_only=True)
class LinkTotals:
    """Running totals of one serial link: the counters every frame record logs.

    :class:`fuzzytrack.robot.link.LinkCounters` extends them with the counters that
    are not logged; :class:`LinkRecord` is them plus the link's state after a frame.

    Parameters
    ----------
    sent, acked, corrupt, lost, unsent, reconnects : int
        Messages written, messages whose status reply arrived, corrupt replies (bad
        CRC), messages given up on without a reply, messages that could not be written
        (port down), successful reconnections.
    disconnects, unmatched, garbage_bytes, late : int
        On the host: times the port vanished, replies that answered no message, received
        bytes that were no part of a valid reply, replies that arrived after their message
        had expired (counted in ``acked``, no longer in ``lost``).
    chip_rx_dropped, chip_frame_errors : int
        The chip's ``rx_dropped`` and ``frame_errors`` (uint8, wrapping on the wire)
        unwrapped: summed changes between successive status replies since the link opened
        (exact while fewer than 256 are added between two replies).
    """

    sent: int = 0
    acked: int = 0
    corrupt: int = 0
    lost: int = 0
    unsent: int = 0
    reconnects: int = 0
    disconnects: int = 0
    unmatched: int = 0
    garbage_bytes: int = 0
    late: int = 0
    chip_rx_dropped: int = 0
    chip_frame_errors: int = 0


@dataclass(slots=True, kw_only=True)
class LinkRecord(LinkTotals):
    """The serial link's state after one frame's exchange: the totals (:class:`LinkTotals`) and

    Parameters
    ----------
    connected : bool
        Whether the port was open at the end of the frame; a run of False is a gap.
    acked_this_frame : bool
        Whether this frame's own message was acknowledged before the next frame.
    chip_command : str or None
        Command letter in the latest status reply (None for rates, or no reply yet).
    chip_left_rate_q, chip_right_rate_q : int or None
        Target rates (int8 codes) in the latest status reply.
    chip_flags : int or None
        ``flags`` byte of the latest status reply (bit 0: watchdog stop).

    Notes
    -----
    Not frozen, unlike the other records: a frozen dataclass cannot extend the
    mutable :class:`LinkTotals` the link counts in.
    """

    connected: bool
    acked_this_frame: bool = False
    chip_command: str | None = None
    chip_left_rate_q: int | None = None
    chip_right_rate_q: int | None = None
    chip_flags: int | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class TrueState:
    """Ground truth of a simulated run, in the world frame (metres, radians, counter-clockwise).

    Parameters
    ----------
    robot_x_m, robot_y_m, robot_heading_rad : float
        Robot position and heading.
    ball_x_m, ball_y_m : float
        Ball position.
    extra : dict of str to float
        Further simulator state (wheel speeds, distances, ...).
    """

    robot_x_m: float
    robot_y_m: float
    robot_heading_rad: float
    ball_x_m: float
    ball_y_m: float
    extra: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameRecord:
    """One processed frame.

    Parameters
    ----------
    t_s : float
        Seconds since the run started (host monotonic clock, or simulated time).
    frame_index : int
        The source's frame index.
    frame_timestamp_s : float or None
        The source's own timestamp of the frame.
    found : bool
        Whether the detector found the ball.
    x_offset_px, box_size_px, cx_px, cy_px, radius_px : float or None
        Detection fields (None when not found); see :class:`vision.Detection`.
    bbox : list of int or None
        ``[x, y, w, h]`` of the ball's bounding box.
    command : str or None
        The decided command letter (None for a continuous controller).
    left_rate, right_rate : float
        Decided wheel rates, fractions of the maximum step rate.
    detect_s, loop_s : float or None
        Time spent in the detector and in the whole loop iteration.
    link : LinkRecord or None
        Link state after this frame's exchange (None without a link).
    truth : TrueState or None
        Ground truth of a simulated run.
    """

    t_s: float
    frame_index: int
    frame_timestamp_s: float | None = None
    found: bool
    x_offset_px: float | None = None
    box_size_px: float | None = None
    cx_px: float | None = None
    cy_px: float | None = None
    radius_px: float | None = None
    bbox: list[int] | None = None
    command: str | None = None
    left_rate: float = 0.0
    right_rate: float = 0.0
    detect_s: float | None = None
    loop_s: float | None = None
    link: LinkRecord | None = None
    truth: TrueState | None = None

    def to_dict(self) -> dict[str, Any]:
        """The frame line's JSON object."""
        out: dict[str, Any] = {"type": "frame"}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, LinkRecord | TrueState):
                value = asdict(value)
            out[f.name] = value
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class EventRecord:
    """Something that happened between frames.

    Parameters
    ----------
    t_s : float
        Seconds since the run started.
    event : str
        ``"link_lost"``, ``"link_restored"``, ``"source_failed"``, ``"stop"``, ...
    detail : str
        Human-readable detail (the error message, the port).
    frame_index : int or None
        The frame being processed, if any.
    """

    t_s: float
    event: str
    detail: str = ""
    frame_index: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event line's JSON object."""
        return {"type": "event", **asdict(self)}


@dataclass(frozen=True, slots=True)
class RunLog:
    """A run log read back: the header, the frame records and the events, in file order.

    Parameters
    ----------
    header : RunHeader
    records : list of FrameRecord
    events : list of EventRecord
    path : Path or None
    truncated : bool
        True when the last line was cut off and skipped.
    """

    header: RunHeader
    records: list[FrameRecord]
    events: list[EventRecord]
    path: Path | None = None
    truncated: bool = False

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[FrameRecord]:
        return iter(self.records)


def _json_safe(value: Any) -> Any:
    """Strict JSON has no NaN/inf: they become null (a detector's "no value")."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def _dumps(obj: Mapping[str, Any]) -> str:
    try:
        return json.dumps(obj, allow_nan=False, separators=(",", ":"))
    except ValueError:
        return json.dumps(_json_safe(dict(obj)), allow_nan=False, separators=(",", ":"))


class RunLogWriter:
    """Write a run log, one flushed line per record.

    Parameters
    ----------
    path : path
        The ``.jsonl`` file to create (overwritten if it exists).
    header : RunHeader
        Written immediately as the first line.

    Examples
    --------
    >>> with RunLogWriter(path, header) as log:  # doctest: +SKIP
    ...     log.write(FrameRecord(t_s=0.0, frame_index=0, found=False))
    """

    def __init__(self, path: str | Path, header: RunHeader) -> None:
        self.path = Path(path)
        self.header = header
        self._fh: IO[str] | None = self.path.open("w", encoding="utf-8", newline="\n")
        self.frames_written = 0
        self._write_line(header.to_dict())

    def _write_line(self, obj: Mapping[str, Any]) -> None:
        if self._fh is None:
            raise ValueError(f"run log {self.path} is closed")
        # One write() of the complete line, then flush: a kill leaves whole lines.
        self._fh.write(_dumps(obj) + "\n")
        self._fh.flush()

    def write(self, record: FrameRecord | EventRecord) -> None:
        """Append one frame or event record and flush it to the OS."""
        self._write_line(record.to_dict())
        if isinstance(record, FrameRecord):
            self.frames_written += 1

    def event(self, t_s: float, event: str, detail: str = "", frame_index: int | None = None) -> None:
        """Shorthand for ``write(EventRecord(...))``."""
        self.write(EventRecord(t_s=t_s, event=event, detail=detail, frame_index=frame_index))

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._fh is None

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# --- reading -----------------------------------------------------------------------------------
#
# Each record's schema is its dataclass: a field without a default is required, and a
# value's JSON type must match the field's type hint (a float field takes any JSON
# number; a nested record's field takes an object, read into that record).


@dataclass(frozen=True, slots=True)
class _FieldRule:
    name: str
    types: tuple[type, ...]
    required: bool
    record: type | None  # a nested record class, read from a JSON object


def _json_types(hint: Any) -> tuple[tuple[type, ...], type | None]:
    """The JSON value types a type hint admits, and the nested record class if any."""
    members = get_args(hint) if get_origin(hint) in (Union, UnionType) else (hint,)
    out: list[type] = []
    record: type | None = None
    for m in members:
        if m is type(None):
            out.append(type(None))
        elif is_dataclass(m):
            assert isinstance(m, type)
            out.append(dict)
            record = m
        elif m is float:
            out.extend((int, float))  # JSON writes 1.0 as 1
        else:
            origin = get_origin(m)
            out.append(origin if isinstance(origin, type) else m)
    return tuple(dict.fromkeys(out)), record


@cache
def _rules(cls: type) -> tuple[_FieldRule, ...]:
    hints = get_type_hints(cls)
    rules = []
    for f in fields(cls):
        types, record = _json_types(hints[f.name])
        if cls is TrueState and float in types:
            # Non-finite truth values are written as null (strict JSON) and read back as NaN.
            types = (*types, type(None))
        required = f.default is MISSING and f.default_factory is MISSING
        rules.append(_FieldRule(f.name, types, required, record))
    return tuple(rules)


def _type_names(types: tuple[type, ...]) -> str:
    names = {int: "a number", float: "a number", type(None): "null", bool: "true/false", str: "a string"}
    return " or ".join(dict.fromkeys(names.get(t, t.__name__) for t in types))


def _check_fields(obj: dict[str, Any], cls: type, where: str) -> dict[str, Any]:
    """``obj``'s fields checked against ``cls``'s and nested records built; the keyword arguments."""
    rules = _rules(cls)
    missing = [r.name for r in rules if r.required and r.name not in obj]
    if missing:
        raise RunLogError(f"{where}: {cls.__name__} record misses field(s) {', '.join(missing)}")
    unknown = sorted(obj.keys() - {r.name for r in rules})
    if unknown:
        raise RunLogError(f"{where}: {cls.__name__} record has unknown field(s) {', '.join(unknown)}")
    out = dict(obj)
    for r in rules:
        if r.name not in obj:
            continue
        value = obj[r.name]
        # bool is an int in Python, not in the schema.
        if not isinstance(value, r.types) or (isinstance(value, bool) and bool not in r.types):
            got = "bool" if isinstance(value, bool) else type(value).__name__
            raise RunLogError(f"{where}: field {r.name!r} must be {_type_names(r.types)}, got {got}")
        if r.record is not None and value is not None:
            out[r.name] = r.record(**_check_fields(obj[r.name], r.record, f"{where} ({r.name})"))
        elif cls is TrueState and value is None:
            out[r.name] = math.nan
    return out


def _parse_header(obj: dict[str, Any], where: str) -> RunHeader:
    if obj.get("type") != "header" or obj.get("schema") != SCHEMA:
        raise RunLogError(f"{where}: not a fuzzytrack run log (expected a header with schema {SCHEMA!r})")
    version = obj.get("schema_version")
    if version != SCHEMA_VERSION:
        raise RunLogError(
            f"{where}: run log schema_version {version!r} is not supported (this reader: {SCHEMA_VERSION})"
        )
    body = {k: v for k, v in obj.items() if k not in ("type", "schema", "schema_version")}
    return RunHeader(**_check_fields(body, RunHeader, where))


def _parse_frame(obj: dict[str, Any], where: str) -> FrameRecord:
    body = {k: v for k, v in obj.items() if k != "type"}
    return FrameRecord(**_check_fields(body, FrameRecord, where))


def _parse_event(obj: dict[str, Any], where: str) -> EventRecord:
    body = {k: v for k, v in obj.items() if k != "type"}
    return EventRecord(**_check_fields(body, EventRecord, where))


def read_runlog(path: str | Path) -> RunLog:
    """Read a run log written by :class:`RunLogWriter` (or any writer of the same schema).

    Parameters
    ----------
    path : path
        The ``.jsonl`` file.

    Returns
    -------
    RunLog

    Raises
    ------
    RunLogError
        The file is empty, the first line is not a header of this schema version, or a
        line (other than a truncated last one) is not a valid record; the message says
        ``FILE:LINE: what``.

    Warns
    -----
    TruncatedRunLogWarning
        The last line has no newline and is not complete JSON; it is skipped.
    """
    p = Path(path)
    data = p.read_bytes()
    if not data:
        raise RunLogError(f"{p}: empty file, expected a run log header on line 1")
    lines = data.split(b"\n")
    ends_with_newline = lines[-1] == b""
    if ends_with_newline:
        lines.pop()
    header: RunHeader | None = None
    records: list[FrameRecord] = []
    events: list[EventRecord] = []
    truncated = False
    for number, raw in enumerate(lines, start=1):
        where = f"{p}:{number}"
        last = number == len(lines)
        try:
            obj = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            if last and not ends_with_newline and number > 1:
                warnings.warn(
                    f"{where}: last line is truncated ({len(raw)} bytes, no newline); skipped it",
                    TruncatedRunLogWarning,
                    stacklevel=2,
                )
                truncated = True
                break
            raise RunLogError(f"{where}: not valid JSON ({exc})") from None
        if not isinstance(obj, dict):
            raise RunLogError(f"{where}: expected a JSON object, got {type(obj).__name__}")
        if header is None:
            header = _parse_header(obj, where)
            continue
        kind = obj.get("type")
        try:
            if kind == "frame":
                records.append(_parse_frame(obj, where))
            elif kind == "event":
                events.append(_parse_event(obj, where))
            else:
                raise RunLogError(f"{where}: unknown record type {kind!r}; expected 'frame' or 'event'")
        except TypeError as exc:  # pragma: no cover - guarded by _check_fields
            raise RunLogError(f"{where}: {exc}") from None
    if header is None:
        raise RunLogError(f"{p}:1: no complete header line")
    return RunLog(header=header, records=records, events=events, path=p, truncated=truncated)


# CSV columns follow FrameRecord's fields: the bbox as four columns, a nested record's
# scalar fields under a prefix, free-form dicts (``extra``) left out.
_CSV_BBOX: Final = ("bbox_x", "bbox_y", "bbox_w", "bbox_h")
_CSV_PREFIX: Final = {"link": "link_", "truth": "true_"}


def _csv_layout() -> tuple[tuple[str, str | None, str], ...]:
    """``(column, record field, nested field)`` per column; ``""`` for a top-level field."""
    out: list[tuple[str, str | None, str]] = []
    for r in _rules(FrameRecord):
        if r.name == "bbox":
            out.extend((col, None, "") for col in _CSV_BBOX)
        elif r.record is not None:
            prefix = _CSV_PREFIX[r.name]
            out.extend((prefix + n.name, r.name, n.name) for n in _rules(r.record) if dict not in n.types)
        else:
            out.append((r.name, "", ""))
    return tuple(out)


_CSV_LAYOUT: Final = _csv_layout()
#: Columns of :func:`to_csv`, in order.
CSV_COLUMNS: Final[tuple[str, ...]] = tuple(col for col, _, _ in _CSV_LAYOUT)


def _csv_row(rec: FrameRecord) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for col, outer, inner in _CSV_LAYOUT:
        if outer == "":
            row[col] = getattr(rec, col)
        elif outer is not None:
            sub = getattr(rec, outer)
            row[col] = getattr(sub, inner) if sub is not None else None
    bbox = rec.bbox if rec.bbox is not None else [None] * 4
    row.update(zip(_CSV_BBOX, bbox, strict=True))
    return row


def to_csv(log: RunLog | str | Path, path: str | Path) -> Path:
    """Export the frame records of a run log as CSV (one row per frame, :data:`CSV_COLUMNS`).

    Parameters
    ----------
    log : RunLog or path
        A run log, or the path of one (read with :func:`read_runlog`).
    path : path
        The CSV file to write. Missing values are empty cells; booleans are ``True``/``False``.

    Returns
    -------
    Path
        ``path``.
    """
    run = log if isinstance(log, RunLog) else read_runlog(log)
    out = Path(path)
    with atomic_output(out, keep_suffix=False) as tmp, tmp.open("x", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(CSV_COLUMNS), extrasaction="ignore")
        writer.writeheader()
        for rec in run.records:
            writer.writerow(_csv_row(rec))
    return out
