"""Experiments: (family, split, seed) runs of several controllers, batched, on any executor, resumable.

The evaluation API is :func:`evaluate`: an experiment spec
(:func:`fuzzytrack.sim.families.load_spec`), a split, a seed count and controller
factories give the runs table, one row per (family, split, seed, controller) with every
task metric of :mod:`fuzzytrack.analysis.metrics`::

    spec = load_spec()                       # the packaged default
    rows = evaluate(spec, split="validation", seeds=50,
                    controllers={"crisp": ControllerFactory("crisp"),
                                 "fuzzy": ControllerFactory("fuzzy", rules="my.json")})

Work is cut into *chunks*: up to ``batch`` seeds of one family for one controller, run
together by :func:`fuzzytrack.sim.batch.simulate_batch`.  A chunk's rows depend on its
contents only, so every executor gives the same table:

``local`` (default)
    :class:`concurrent.futures.ProcessPoolExecutor` with ``workers`` processes (all
    cores by default; ``workers=1`` runs in this process).
``dask://HOST:PORT``
    A Dask ``distributed`` scheduler already running there (``dask scheduler`` and
    ``dask worker HOST:PORT`` on the machines), through :class:`distributed.Client`.

With an output folder, each finished chunk is written to ``DIR/chunks/<id>.csv``
atomically (temporary file, then :func:`os.replace`), and a later call with the same
folder reads the finished chunks instead of running them again: an interrupted
experiment resumes where it stopped, losing at most the chunks in flight.  The chunk id
is a hash of everything that determines its rows (family definition, split, seeds,
controller, rule file contents, plant, dropout model, vision, and for firmware
rows the wire faults and the command line's fault overrides).

Rows of a firmware loop also carry the link metrics
(:data:`fuzzytrack.analysis.metrics.LINK_METRICS`: watchdog stops, time stopped, the
wire's and the chip's error counters); rows of the Python loop leave them empty (NaN):
it has no wire and no watchdog.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fuzzy.controller import Controller
from fuzzytrack.analysis.metrics import LINK_METRICS, TASK_METRICS, TaskSettings, task_metrics_of_batch
from fuzzytrack.sim.batch import frame_count, simulate_batch
from fuzzytrack.sim.dropout import DropoutModel
from fuzzytrack.sim.families import ExperimentSpec, Family
from fuzzytrack.sim.faults import FaultOverrides
from fuzzytrack.sim.variants import sim_config

__all__ = [
    "CONTROLLER_CACHE_SIZE",
    "FIRMWARE_CACHE_SIZE",
    "KEY_COLUMNS",
    "RUN_COLUMNS",
    "Chunk",
    "ControllerFactory",
    "ExperimentResult",
    "LRUCache",
    "StackedChunk",
    "controllers_from_names",
    "evaluate",
    "parse_executor",
    "plan_chunks",
    "plan_stacked_chunks",
    "read_rows",
    "run_chunk",
    "run_stacked_chunk",
    "write_csv_atomic",
]

#: Columns that identify a run.
KEY_COLUMNS: tuple[str, ...] = ("family", "split", "seed", "controller", "plant", "dropout", "vision")
#: Every column of ``runs.csv`` (the link metrics last: empty for the Python loop).
RUN_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, *TASK_METRICS, *LINK_METRICS)
#: Seeds per chunk by default: large enough for numpy to pay off, small enough to resume.
DEFAULT_BATCH = 500


@dataclass(frozen=True, slots=True)
class ControllerFactory:
    """A picklable recipe for a controller: a registry name and an optional rule file.

    ``fuzzy-fixed`` is the codegen fixed-point model of the rule base
    (:class:`codegen.controller.FixedPointController`) when the registry does not know it.
    """

    name: str
    rules: str | None = None

    def __call__(self) -> Controller:
        """Build the controller."""
        from fuzzytrack.robot.controllers import make_controller

        try:
            if self.rules is None or self.name == "crisp":
                return make_controller(self.name)
            return make_controller(self.name, rules=self.rules)
        except ValueError:
            if self.name != "fuzzy-fixed":
                raise
        from codegen.controller import FixedPointController

        return FixedPointController.from_rules(self.rules)

    def fingerprint(self) -> str:
        """Name plus the sha256 of the rule file's bytes (the rows depend on both).

        Without a rule file, the packaged file the controller is built from (the default
        rule base, or the packaged tuned parameters of ``crisp-tuned`` and ``linear``) is
        hashed, so that chunks kept from before a packaged default changed are not reused.
        """
        if self.rules is None:
            packaged = _packaged_file(self.name)
            if packaged is None:
                return self.name
            return f"{self.name}:packaged:{hashlib.sha256(packaged.read_bytes()).hexdigest()}"
        path = Path(self.rules)
        if not path.is_file() and ":" in self.rules:  # a Python spec, FILE.py:NAME
            path = Path(self.rules.rsplit(":", 1)[0])
        try:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise ValueError(f"{self.rules}: cannot read rule file ({exc.strerror})") from None
        return f"{self.name}:{self.rules}:{digest}"


def _packaged_file(name: str) -> Path | None:
    """The packaged file controller ``name`` is built from without a rule file, None when none."""
    from fuzzy.io import default_rules_path
    from fuzzytrack.robot.controllers import controller_spec
    from fuzzytrack.robot.params import PACKAGED_PARAMS, packaged_params_path

    if name in PACKAGED_PARAMS:
        return packaged_params_path(name)
    try:
        spec = controller_spec(name)
    except ValueError:
        return default_rules_path() if name == "fuzzy-fixed" else None
    return default_rules_path() if spec.packaged_rules else None


def _chosen(spec: ExperimentSpec, families: Sequence[str] | None) -> list[Family]:
    return list(spec.families) if not families else [spec.family(f) for f in families]


def _family_fingerprint(family: Family) -> str:
    # Faults are out of Family's repr, so that fault-free families keep their ids.
    text = repr(family) + (f" faults={family.faults!r}" if family.faults is not None else "")
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Chunk:
    """Runs of one controller simulated together: ``(family index, seed)`` pairs of equal length."""

    families: tuple[Family, ...]
    runs: tuple[tuple[int, int], ...]
    split: str
    label: str
    factory: Callable[[], Controller]
    fingerprint: str
    plant: str
    dropout: DropoutModel
    vision: bool
    firmware: str = ""  # "host": through the firmware in the loop (fuzzytrack.sim.firmware_loop)
    fault_overrides: FaultOverrides | None = None  # command-line fields replacing the runs' faults

    @property
    def chunk_id(self) -> str:
        """Hash of everything the rows depend on."""
        text = repr(
            (
                [_family_fingerprint(f) for f in self.families],
                self.runs,
                self.split,
                self.label,
                self.fingerprint,
                self.plant,
                self.dropout,
                self.vision,
                # "link": firmware rows carry the link metrics (older chunks did not).
                *((self.firmware, "link") if self.firmware else ()),
                *((self.fault_overrides,) if self.fault_overrides is not None else ()),
            )
        )
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


@dataclass(frozen=True)
class StackedChunk:
    """Runs of several controllers simulated as one batch: each controller on every ``runs`` pair.

    The batch holds ``len(labels) * len(runs)`` runs, controller-major; each controller
    decides for its own runs (:class:`fuzzytrack.sim.stacked.StackedController`), so
    the rows are those of one :class:`Chunk` per controller.
    """

    families: tuple[Family, ...]
    runs: tuple[tuple[int, int], ...]
    split: str
    labels: tuple[str, ...]
    factories: tuple[Callable[[], Controller], ...]
    fingerprints: tuple[str, ...]
    plant: str
    dropout: DropoutModel

    @property
    def n_runs(self) -> int:
        """Runs in the batch (controllers times ``runs``)."""
        return len(self.labels) * len(self.runs)

    @property
    def chunk_id(self) -> str:
        """Hash of everything the rows depend on."""
        text = repr(
            (
                "stacked",
                [_family_fingerprint(f) for f in self.families],
                self.runs,
                self.split,
                self.labels,
                self.fingerprints,
                self.plant,
                self.dropout,
            )
        )
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def plan_stacked_chunks(
    spec: ExperimentSpec,
    *,
    split: str,
    seeds: int | None,
    controllers: Mapping[str, Callable[[], Controller]],
    stack: int,
    plant: str | None = None,
    dropout: str | None = None,
    families: Sequence[str] | None = None,
    batch: int = DEFAULT_BATCH,
) -> list[StackedChunk]:
    """Chunks of up to ``stack`` controllers each, every one on the same runs (geometric camera).

    Each chunk holds up to ``batch`` runs per controller (the runs cut as
    :func:`plan_chunks` cuts them, longest first).
    """
    if stack <= 0:
        raise ValueError(f"stack must be > 0, got {stack}")
    plain = plan_chunks(
        spec,
        split=split,
        seeds=seeds,
        controllers=dict(list(controllers.items())[:1]),
        plant=plant,
        dropout=dropout,
        families=families,
        batch=batch,
    )
    items = list(controllers.items())
    groups = [items[i : i + stack] for i in range(0, len(items), stack)]
    out: list[StackedChunk] = []
    for group in groups:
        fps = tuple(f.fingerprint() if isinstance(f, ControllerFactory) else lab for lab, f in group)
        for c in plain:
            out.append(
                StackedChunk(
                    c.families,
                    c.runs,
                    split,
                    tuple(lab for lab, _ in group),
                    tuple(f for _, f in group),
                    fps,
                    c.plant,
                    c.dropout,
                )
            )
    return out


def plan_chunks(
    spec: ExperimentSpec,
    *,
    split: str,
    seeds: int | None,
    controllers: Mapping[str, Callable[[], Controller]],
    plant: str | None = None,
    dropout: str | None = None,
    vision: bool = False,
    families: Sequence[str] | None = None,
    batch: int = DEFAULT_BATCH,
    firmware: str | None = None,
    fault_overrides: FaultOverrides | None = None,
) -> list[Chunk]:
    """The chunks of an experiment.

    Runs of all families with the same number of frames share batches (up to ``batch``
    runs each); runs with rendered vision get a chunk each, so that they spread over the
    workers.
    """
    if batch <= 0:
        raise ValueError(f"batch must be > 0, got {batch}")
    if not controllers:
        raise ValueError("no controller to run")
    chosen = _chosen(spec, families)
    dname = dropout if dropout is not None else spec.dropout_name
    if dname not in spec.dropouts:
        raise ValueError(
            f"{spec.path}: dropout model {dname!r} is not defined (have {', '.join(spec.dropouts)})"
        )
    model = spec.dropouts[dname]
    pl = plant if plant is not None else spec.plant
    config = sim_config(pl)  # unknown variant names fail here, before any work
    # Longest runs first, so that runs of similar length share a batch (a batch runs
    # for its longest run's frames).
    plain: list[tuple[int, int, int]] = []
    rendered: list[tuple[int, int, int]] = []
    for fi, fam in enumerate(chosen):
        n = frame_count(fam.duration_s, config.dt_s)
        (rendered if vision and fam.vision else plain).extend((n, fi, s) for s in fam.seeds(split, seeds))
    plain.sort(key=lambda r: (-r[0], r[1], r[2]))
    parts = [plain[i : i + batch] for i in range(0, len(plain), batch)]
    parts_r = [[r] for r in rendered]
    fams = tuple(chosen)
    out: list[Chunk] = []
    overrides = fault_overrides if fault_overrides is not None and not fault_overrides.empty else None
    # With a firmware, every controller also runs through it, labelled "NAME+FIRMWARE"
    # (not "@": that names a controller's own file).
    loops = [("", label, factory) for label, factory in controllers.items()]
    if firmware:
        loops += [(firmware, f"{label}+{firmware}", factory) for label, factory in controllers.items()]
    for fw, label, factory in loops:
        fp = factory.fingerprint() if isinstance(factory, ControllerFactory) else label
        for part, is_rendered in [*((p, False) for p in parts), *((p, True) for p in parts_r)]:
            if fw and is_rendered:
                raise ValueError("--firmware runs on the geometric camera model only (drop --vision)")
            used = sorted({fi for _, fi, _ in part})
            local = {fi: j for j, fi in enumerate(used)}
            out.append(
                Chunk(
                    tuple(fams[fi] for fi in used),
                    tuple((local[fi], s) for _, fi, s in part),
                    split,
                    label,
                    factory,
                    fp,
                    pl,
                    model,
                    is_rendered,
                    fw,
                    overrides if fw else None,
                )
            )
    return out


class LRUCache:
    """A mapping of at most ``maxsize`` entries that drops the least recently used one.

    ``on_evict`` (e.g. closing a simulator session) is called with each dropped value.
    The worker processes' caches are these, so that a long tuning run (thousands of
    candidate controllers, each ~1 MB of tables) does not grow a worker's memory.
    """

    def __init__(self, maxsize: int, on_evict: Callable[[Any], None] | None = None) -> None:
        if maxsize <= 0:
            raise ValueError(f"LRUCache: maxsize must be > 0, got {maxsize}")
        self.maxsize = maxsize
        self.on_evict = on_evict
        self._items: OrderedDict[Any, Any] = OrderedDict()

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: object) -> bool:
        return key in self._items

    def get_or_make(self, key: Any, make: Callable[[], Any]) -> Any:
        """The value of ``key``, made by ``make()`` (and kept) when absent."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        value = make()
        self._items[key] = value
        while len(self._items) > self.maxsize:
            _, old = self._items.popitem(last=False)
            if self.on_evict is not None:
                self.on_evict(old)
        return value

    def clear(self) -> None:
        """Drop every entry (calling ``on_evict`` on each)."""
        while self._items:
            _, old = self._items.popitem(last=False)
            if self.on_evict is not None:
                self.on_evict(old)


#: Controllers kept per worker process: a tuning generation's candidates and the
#: validation of its best fit many times over (a fixed-point controller holds ~1 MB).
CONTROLLER_CACHE_SIZE = 64
#: Firmware back ends (host library, gpsim sessions) kept open per worker process.
FIRMWARE_CACHE_SIZE = 2

_CONTROLLERS = LRUCache(CONTROLLER_CACHE_SIZE)


def _controller_key(label: str, factory: Callable[[], Controller], fingerprint: str) -> Any:
    # A hashable factory (a frozen dataclass) is its own key: the same candidate under
    # another label (a tuning run's validation of a training candidate) is built once.
    try:
        hash(factory)
    except TypeError:
        return (label, fingerprint)
    return (fingerprint if isinstance(factory, ControllerFactory) else "", factory)


def _controller(label: str, factory: Callable[[], Controller], fingerprint: str) -> Controller:
    """The controller of ``factory``, built once per worker process (controllers are pure)."""
    ctl: Controller = _CONTROLLERS.get_or_make(_controller_key(label, factory, fingerprint), factory)
    return ctl


def _metrics_by_run(batch: Any, lengths: Sequence[int], config: Any) -> list[dict[str, Any]]:
    """Task metrics of every run of a batch, each cut to its own number of frames."""
    settings = TaskSettings.for_config(config)
    per_run: list[dict[str, Any]] = [{} for _ in lengths]
    for n in sorted(set(lengths)):
        idx = [i for i, m in enumerate(lengths) if m == n]
        for i, m in zip(
            idx, task_metrics_of_batch(batch.select(idx, n), settings=settings).rows(), strict=True
        ):
            per_run[i] = m
    return per_run


def run_chunk(chunk: Chunk) -> list[dict[str, Any]]:
    """Simulate one chunk and return its rows (column names :data:`RUN_COLUMNS`).

    Controllers are built once per worker process and reused (they are pure functions of
    their inputs; :data:`CONTROLLER_CACHE_SIZE` are kept).
    """
    ctl = _controller(chunk.label, chunk.factory, chunk.fingerprint)
    config = sim_config(chunk.plant, chunk.dropout)
    scenarios = [chunk.families[fi].scenario(s) for fi, s in chunk.runs]
    if chunk.firmware:
        return _firmware_rows(chunk, ctl, config, scenarios)
    sensors: list[Any] | None = None
    if chunk.vision:
        from fuzzytrack.sim.render import VisionSensor

        sensors = [VisionSensor(config.camera, seed=sc.seed) for sc in scenarios]
    lengths = [frame_count(sc.duration_s, config.dt_s) for sc in scenarios]
    batch = simulate_batch(scenarios, ctl, config=config, sensors=sensors, n_frames=max(lengths))
    per_run = _metrics_by_run(batch, lengths, config)
    rows = []
    for (fi, seed), m in zip(chunk.runs, per_run, strict=True):
        row: dict[str, Any] = {
            "family": chunk.families[fi].name,
            "split": chunk.split,
            "seed": seed,
            "controller": chunk.label,
            "plant": chunk.plant,
            "dropout": chunk.dropout.name,
            "vision": chunk.vision,
        }
        row.update(m)
        rows.append(row)
    return rows


def run_stacked_chunk(chunk: StackedChunk) -> list[dict[str, Any]]:
    """Simulate a stacked chunk as one batch; the rows of every controller (controller-major)."""
    from fuzzytrack.sim.stacked import StackedController

    ctls = [
        _controller(lab, f, fp)
        for lab, f, fp in zip(chunk.labels, chunk.factories, chunk.fingerprints, strict=True)
    ]
    config = sim_config(chunk.plant, chunk.dropout)
    scenarios = [chunk.families[fi].scenario(s) for fi, s in chunk.runs]
    lengths = [frame_count(sc.duration_s, config.dt_s) for sc in scenarios]
    n = len(scenarios)
    stacked = StackedController(ctls, [c for c in range(len(ctls)) for _ in range(n)])
    batch = simulate_batch(scenarios * len(ctls), stacked, config=config, n_frames=max(lengths))
    per_run = _metrics_by_run(batch, lengths * len(ctls), config)
    rows = []
    for c, label in enumerate(chunk.labels):
        for (fi, seed), m in zip(chunk.runs, per_run[c * n : (c + 1) * n], strict=True):
            row: dict[str, Any] = {
                "family": chunk.families[fi].name,
                "split": chunk.split,
                "seed": seed,
                "controller": label,
                "plant": chunk.plant,
                "dropout": chunk.dropout.name,
                "vision": False,
            }
            row.update(m)
            rows.append(row)
    return rows


_FIRMWARE = LRUCache(FIRMWARE_CACHE_SIZE, on_evict=lambda fw: fw.close())


def _firmware_rows(chunk: Chunk, ctl: Controller, config: Any, scenarios: list[Any]) -> list[dict[str, Any]]:
    """Rows of a chunk run through the firmware in the loop, one run at a time.

    The chip's own controllers (measurement frames) run its built-in tables, so a
    controller built from its own rule file sends its decisions as rate frames instead.
    """
    from fuzzytrack.analysis.metrics import link_metrics, task_metrics_of_run
    from fuzzytrack.sim.firmware_loop import FirmwareLoopConfig, open_firmware, simulate_firmware

    f = chunk.factory
    own_rules = isinstance(f, ControllerFactory) and f.rules is not None and f.name != "crisp"

    fw = _FIRMWARE.get_or_make(chunk.firmware, lambda: open_firmware(chunk.firmware))
    settings = TaskSettings.for_config(config)
    rows = []
    for (fi, seed), sc in zip(chunk.runs, scenarios, strict=True):
        # The run's own faults (its family's or scenario's), with the command line's fields.
        over = chunk.fault_overrides
        faults = over.apply(sc.faults) if over is not None else sc.faults
        loop = FirmwareLoopConfig(on_chip=False if own_rules else None, faults=faults)
        fl = simulate_firmware(sc, ctl, fw, config=config, loop=loop)
        row: dict[str, Any] = {
            "family": chunk.families[fi].name,
            "split": chunk.split,
            "seed": seed,
            "controller": chunk.label,
            "plant": chunk.plant,
            "dropout": chunk.dropout.name,
            "vision": False,
        }
        row.update(task_metrics_of_run(fl.run, settings=settings).rows()[0])
        row.update(link_metrics(fl).row())
        rows.append(row)
    return rows


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def write_csv_atomic(path: str | Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write ``rows`` as CSV to a temporary file beside ``path``, then move it into place.

    NaN becomes an empty cell and booleans 1/0; floats keep every digit (``repr``).
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c, "")) for c in columns])
    from fuzzy.atomic import write_text_atomic  # the project's one atomic writer

    return write_text_atomic(out, buf.getvalue())


_BOOL_COLUMNS = {"vision", "success", "censored", "approach_contact", "ball_contact"}
_TEXT_COLUMNS = {"family", "split", "controller", "plant", "dropout"}


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a ``runs.csv`` (or chunk file) with types restored.

    Raises
    ------
    ValueError
        Naming the file, line and column of a value that does not parse.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{p}: cannot read ({exc.strerror})") from None
    reader = csv.DictReader(io.StringIO(text))
    # A table written before the link metrics existed has none: they read as empty.
    optional = set(LINK_METRICS)
    missing = [c for c in RUN_COLUMNS if c not in (reader.fieldnames or []) and c not in optional]
    if missing:
        raise ValueError(f"{p}: not a runs table (missing column {missing[0]!r})")
    rows = []
    for line, raw in enumerate(reader, start=2):
        row: dict[str, Any] = {}
        for c in RUN_COLUMNS:
            v = raw.get(c, "")
            try:
                if c in _TEXT_COLUMNS:
                    row[c] = v
                elif c == "seed":
                    row[c] = int(v)
                elif c in _BOOL_COLUMNS:
                    row[c] = bool(int(v))
                else:
                    row[c] = float(v) if v != "" else math.nan
            except ValueError:
                raise ValueError(f"{p}:{line}: column {c!r}: cannot read {v!r}") from None
        rows.append(row)
    return rows


class _Inline:
    """Runs chunks in this process, one after the other."""

    slots = 1

    def map_unordered(self, fn: Callable[[Chunk], Any], chunks: Sequence[Chunk]) -> Iterable[tuple[int, Any]]:
        for i, c in enumerate(chunks):
            yield i, fn(c)

    def close(self) -> None:
        pass


class _Local:
    def __init__(self, workers: int) -> None:
        self.pool = ProcessPoolExecutor(max_workers=workers)
        self.slots = workers

    def map_unordered(self, fn: Callable[[Chunk], Any], chunks: Sequence[Chunk]) -> Iterable[tuple[int, Any]]:
        futures = {self.pool.submit(fn, c): i for i, c in enumerate(chunks)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


class _Dask:
    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - distributed is a dependency
            raise ValueError(f"--executor dask needs the 'distributed' package ({exc})") from None
        try:
            self.client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler at {address} ({exc})") from None

    @property
    def slots(self) -> int:
        """Threads of all workers: how many chunks run at once."""
        return max(1, sum(self.client.nthreads().values()))

    def map_unordered(self, fn: Callable[[Chunk], Any], chunks: Sequence[Chunk]) -> Iterable[tuple[int, Any]]:
        from distributed import as_completed as dask_completed

        # pure=False: a chunk is submitted once per call; its key need not be its content.
        futures = self.client.map(fn, list(chunks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            yield index[fut.key], fut.result()

    def close(self) -> None:
        self.client.close()


def parse_executor(text: str, *, workers: int | None = None) -> Any:
    """The executor named ``local`` or ``dask://HOST:PORT`` (any Dask address after ``dask://``)."""
    if text == "local":
        n = workers if workers is not None else (os.cpu_count() or 1)
        if n <= 0:
            raise ValueError(f"--workers must be > 0, got {n}")
        return _Inline() if n == 1 else _Local(n)
    if text.startswith("dask://"):
        rest = text[len("dask://") :]
        if not rest:
            raise ValueError("--executor dask://HOST:PORT needs the scheduler's address")
        address = rest if "://" in rest else f"tcp://{rest}"
        return _Dask(address)
    raise ValueError(f"unknown executor {text!r}; expected local or dask://HOST:PORT")


@dataclass(frozen=True)
class ExperimentResult:
    """The runs table and how it was made."""

    rows: list[dict[str, Any]]
    chunks: int
    reused_chunks: int
    wall_s: float
    simulated_s: float


def _labels(chunk: Chunk | StackedChunk) -> tuple[str, ...]:
    return chunk.labels if isinstance(chunk, StackedChunk) else (chunk.label,)


def _runs_in(chunk: Chunk | StackedChunk) -> int:
    return len(chunk.runs) * len(_labels(chunk))


def evaluate(
    spec: ExperimentSpec,
    *,
    split: str,
    controllers: Mapping[str, Callable[[], Controller]],
    seeds: int | None = None,
    plant: str | None = None,
    dropout: str | None = None,
    vision: bool = False,
    families: Sequence[str] | None = None,
    executor: str | Any = "local",
    workers: int | None = None,
    batch: int = DEFAULT_BATCH,
    out_dir: str | Path | None = None,
    progress: bool = True,
    firmware: str | None = None,
    fault_overrides: FaultOverrides | None = None,
    stack: int | None = None,
) -> ExperimentResult:
    """Run an experiment and return its runs table (see the module notes).

    Parameters
    ----------
    spec : ExperimentSpec
        Families and variants.
    split : {'train', 'validation', 'test'}
        Which seeds.
    controllers : mapping of label to factory
        Each factory (picklable for process and Dask executors, e.g.
        :class:`ControllerFactory`) builds the controller whose rows carry ``label``.
    seeds : int, optional
        The first ``seeds`` seeds of the split of every family (all when None).
    plant, dropout : str, optional
        Variant names (the spec's when None).
    vision : bool
        Render frames and run the detector for families marked ``vision``; otherwise
        every family runs on the geometric camera model.
    families : sequence of str, optional
        Only these families.
    executor : str or executor
        ``"local"``, ``"dask://HOST:PORT"``, or an object from :func:`parse_executor`.
    workers : int, optional
        Local processes (all cores when None).
    batch : int
        Seeds per chunk.
    out_dir : path, optional
        Keep finished chunks under ``out_dir/chunks`` and resume from them.
    progress : bool
        tqdm bar on stderr (runs done, rate, ETA).
    firmware : str, optional
        ``"host"``: every controller also runs with the firmware in the loop
        (:mod:`fuzzytrack.sim.firmware_loop`), its rows labelled ``NAME+host``.
    fault_overrides : FaultOverrides, optional
        Fields replacing every firmware run's own wire faults (its family's or named
        scenario's ``faults``): the command line's ``--wire-drop``, ``--wire-corrupt``,
        ``--link-cut``.
    stack : int, optional
        Up to this many controllers simulated together in one batch
        (:func:`plan_stacked_chunks`; the geometric camera only): the same rows, less
        per-frame work per controller.  None: one chunk per controller.
    """
    from tqdm import tqdm

    chunks: list[Chunk | StackedChunk]
    if stack is not None:
        if vision or firmware:
            raise ValueError(
                "stacked runs use the geometric camera without firmware (drop --vision/--firmware)"
            )
        chunks = list(
            plan_stacked_chunks(
                spec,
                split=split,
                seeds=seeds,
                controllers=controllers,
                stack=stack,
                plant=plant,
                dropout=dropout,
                families=families,
                batch=batch,
            )
        )
    else:
        chunks = list(
            plan_chunks(
                spec,
                split=split,
                seeds=seeds,
                controllers=controllers,
                plant=plant,
                dropout=dropout,
                vision=vision,
                families=families,
                batch=batch,
                firmware=firmware,
                fault_overrides=fault_overrides,
            )
        )
    fn: Callable[[Any], list[dict[str, Any]]] = run_chunk if stack is None else run_stacked_chunk
    t0 = time.perf_counter()
    results: list[list[dict[str, Any]] | None] = [None] * len(chunks)
    folder = Path(out_dir) / "chunks" if out_dir is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        for i, ck in enumerate(chunks):
            f = folder / f"{ck.chunk_id}.csv"
            if f.is_file():
                try:
                    results[i] = read_rows(f)
                except ValueError:
                    results[i] = None  # a damaged chunk is run again
    reused = sum(r is not None for r in results)
    todo = [i for i, r in enumerate(results) if r is None]
    total_runs = sum(_runs_in(c) for c in chunks)
    done_runs = sum(_runs_in(chunks[i]) for i, r in enumerate(results) if r is not None)
    ex = parse_executor(executor, workers=workers) if isinstance(executor, str) else executor
    try:
        with tqdm(
            total=total_runs,
            initial=done_runs,
            desc="experiment",
            unit="run",
            disable=not progress,
            leave=False,
        ) as bar:
            for j, rows in ex.map_unordered(fn, [chunks[i] for i in todo]):
                i = todo[j]
                results[i] = rows
                if folder is not None:
                    write_csv_atomic(folder / f"{chunks[i].chunk_id}.csv", RUN_COLUMNS, rows)
                bar.update(_runs_in(chunks[i]))
    finally:
        if isinstance(executor, str):
            ex.close()
    # Table order whatever the chunking: family (spec order), controller, seed.
    fam_order = {f.name: i for c in chunks for i, f in enumerate(_chosen(spec, families))}
    ctl_order = {label: i for i, label in enumerate(dict.fromkeys(lab for c in chunks for lab in _labels(c)))}
    rows_out = sorted(
        (r for res in results for r in (res or [])),
        key=lambda r: (fam_order[r["family"]], ctl_order[r["controller"]], r["seed"]),
    )
    for r in rows_out:  # the Python loop has no wire: its link metrics are empty
        for metric in LINK_METRICS:
            r.setdefault(metric, math.nan)
    simulated = sum(c.families[fi].duration_s * len(_labels(c)) for c in chunks for fi, _ in c.runs)
    return ExperimentResult(rows_out, len(chunks), reused, time.perf_counter() - t0, simulated)


def controllers_from_names(names: Sequence[str], *, rules: str | None = None) -> dict[str, ControllerFactory]:
    """Factories for controller names (``rules`` applies to the ``fuzzy*`` ones); labels are the names.

    A name may carry its own file and label, ``[LABEL=]NAME[@FILE]``: e.g.
    ``fuzzy-tuned=fuzzy@tuned/tuned.fis`` or ``linear@lin/tuned.json`` (label ``linear``),
    so that one experiment compares controllers built from different files.
    """
    out: dict[str, ControllerFactory] = {}
    for text in names:
        label, sep, rest = text.partition("=")
        if not sep:
            label, rest = "", text
        n, at, own = rest.partition("@")
        if at and not own:
            raise ValueError(f"controller {text!r}: nothing after '@' (expected NAME@FILE)")
        label = label or n
        if label in out:
            raise ValueError(f"controller {label!r} given twice")
        out[label] = ControllerFactory(n, own if at else (rules if n.startswith("fuzzy") else None))
    return out
