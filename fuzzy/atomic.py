"""Writing files so that a failed write never leaves a truncated or half-updated output.

Every file the project writes for people (rule files, generated C tables, reports, plots,
experiment results, ball models) goes through :func:`atomic_output`: the content is written
to a temporary file in the destination's folder and renamed over the destination with
:func:`os.replace`, which POSIX makes atomic within one file system.  A failure (disk full,
a file-size limit, a permission) removes the temporary file, keeps the old destination
untouched, and raises :class:`FileWriteError` naming the destination.

The helper lives in :mod:`fuzzy` because it is the lowest package every writer may import
(``codegen`` and ``fuzzytrack`` sit above it); :mod:`vision` imports nothing from the
project, so its one writer (``BallModel.save``) is called by ``fuzzytrack vision-fit`` with
the temporary path of :func:`atomic_output`.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path

__all__ = ["FileWriteError", "atomic_output", "write_text_atomic", "write_texts_atomic"]


class FileWriteError(OSError):
    """A destination that could not be written; its previous content (if any) is kept.

    Parameters
    ----------
    path : Path
        The destination.
    reason : str
        Why, in words (``File too large``, ``No space left on device``).
    """

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"cannot write {path}: {reason} (the previous file, if any, is unchanged)")
        self.path = path
        self.reason = reason


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return str(exc) or type(exc).__name__


def _temp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")


@contextlib.contextmanager
def atomic_output(path: str | Path, *, keep_suffix: bool = True) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed to ``path`` when the block succeeds.

    Parameters
    ----------
    path : str or Path
        The destination; its folder is created if missing.
    keep_suffix : bool
        End the temporary name with the destination's suffix, for writers that pick a
        format by extension (``Figure.savefig``); otherwise it ends in ``.tmp``, so that a
        run killed mid-write leaves nothing a ``*.csv`` glob would pick up.

    Yields
    ------
    Path
        Where to write: a hidden name in the destination's folder.

    Raises
    ------
    FileWriteError
        When the folder cannot be made, the block raises OSError or MemoryError, or the
        rename fails; the temporary file is removed and the destination left as it was.
    """
    dest = Path(path)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileWriteError(dest, _reason(exc)) from None
    tmp = _temp_path(dest)
    if keep_suffix and dest.suffix:
        tmp = tmp.with_suffix(f".tmp{dest.suffix}")
    try:
        yield tmp
        os.replace(tmp, dest)
    except (OSError, MemoryError) as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, FileWriteError):
            raise
        raise FileWriteError(dest, _reason(exc)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write(tmp: Path, text: str) -> None:
    # open(..., "x") creates the file with the umask's permissions (mkstemp would give 0600).
    with open(tmp, "x", encoding="utf-8", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path.

    Raises
    ------
    FileWriteError
        Naming ``path``; its old content is kept.
    """
    dest = Path(path)
    with atomic_output(dest, keep_suffix=False) as tmp:
        _write(tmp, text)
    return dest


def write_texts_atomic(files: Mapping[str | Path, str]) -> list[Path]:
    """Write several files so that either all are new or none changed (up to the renames).

    Every temporary file is written first; only when all succeeded are they renamed, in the
    order given (e.g. the ``.h`` before the ``.c`` that includes it).

    Raises
    ------
    FileWriteError
        Naming the file that failed; no destination has changed then.
    """
    dests = [Path(p) for p in files]
    temps: list[Path] = []
    try:
        for dest, text in zip(dests, files.values(), strict=True):
            try:
                dest.parent.mkdir(parents=True, exist_ok=True)
                tmp = _temp_path(dest)
                temps.append(tmp)
                _write(tmp, text)
            except (OSError, MemoryError) as exc:
                raise FileWriteError(dest, _reason(exc)) from None
        for dest, tmp in zip(dests, temps, strict=True):
            try:
                os.replace(tmp, dest)
            except OSError as exc:
                raise FileWriteError(dest, _reason(exc)) from None
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
    return dests
