"""Run folders and atomic writes: nothing already written is lost when a run is killed.

A run folder holds ``config.toml`` (the resolved config), ``seed_<k>.npz`` + ``seed_<k>.json``
(each seed's tables with visit counts and metadata), ``episodes.csv`` (one row per finished
training episode), ``progress.json`` (the checkpoint that ``--resume`` continues from),
``validation.json``, ``evaluation.json`` and ``summary.json``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import stat
from pathlib import Path
from typing import Any, Iterable, Iterator

from .errors import ArtifactError

__all__ = ["RUN_FORMAT_VERSION", "atomic_open", "atomic_write_text", "atomic_write_npz", "check_replaceable", "output_file", "write_results", "write_json", "read_json", "EpisodeLog", "RunDir"]

RUN_FORMAT_VERSION = 1


@contextlib.contextmanager
def atomic_open(path: Path, mode: str = "w") -> Iterator[Any]:
    """A file object (``mode`` "w" text, "wb" binary) whose content replaces ``path`` only when
    the block ends without an error: written to a temporary file in the same folder, synced, then
    renamed (atomic on POSIX). Only a regular file is ever replaced (never a symlink, FIFO,
    device or folder); a write that fails (read-only folder, full disk) removes its temporary
    file and is one :class:`ArtifactError` line naming the file."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode {mode!r} is not 'w' or 'wb'")
    path = Path(path)
    check_replaceable(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        from .locks import writable_or_error

        raise writable_or_error(path, "file", exc) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` through :func:`atomic_open`."""
    with atomic_open(path) as fh:
        fh.write(text)


def atomic_write_npz(path: Path, **arrays: Any) -> None:
    """Write ``arrays`` as an uncompressed ``.npz`` through :func:`atomic_open` (read back with
    ``numpy.load(path, allow_pickle=False)``)."""
    import numpy as np

    with atomic_open(path, "wb") as fh:
        np.savez(fh, **arrays)


def check_replaceable(path: Path, what: str = "file") -> None:
    """Nothing but a regular file is replaced: a symlink, FIFO, socket, device or folder at
    ``path`` is an ArtifactError (``--force`` replaces files of ours, never /dev/null)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError:
        return  # the write itself says what is wrong
    if not stat.S_ISREG(st.st_mode):
        kind = ("a symbolic link" if stat.S_ISLNK(st.st_mode) else "a folder" if stat.S_ISDIR(st.st_mode)
                else "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "a device")
        raise ArtifactError(f"{what} {path} is {kind}, not a regular file: it is never replaced; choose another path")


def write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def read_json(path: Path, what: str) -> dict[str, Any]:
    """A JSON object written by :func:`write_json`; anything else (missing, truncated, not UTF-8,
    not an object) is an ArtifactError naming the file."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ArtifactError(f"{what} {path} not found") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ArtifactError(f"{what} {path} is truncated or not JSON ({exc})") from None
    except OSError as exc:
        raise ArtifactError(f"{what} {path} cannot be read ({exc.strerror or exc})") from None
    if not isinstance(data, dict):
        raise ArtifactError(f"{what} {path} is damaged: a JSON object was expected, got {type(data).__name__}")
    return data


class EpisodeLog:
    """Append-only per-episode CSV; on resume it is cut back to the checkpoint's row count."""

    def __init__(self, path: Path, fields: Iterable[str], keep_rows: int | None = None) -> None:
        self.path, self.fields = Path(path), list(fields)
        if keep_rows is None or not self.path.exists():
            atomic_write_text(self.path, ",".join(self.fields) + "\n")
            self.rows = 0
        else:
            with open(self.path, newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
            if not rows or rows[0] != self.fields:
                raise ArtifactError(f"{self.path} has an unexpected header; the run folder is damaged")
            if len(rows) - 1 < keep_rows:
                raise ArtifactError(f"{self.path} has {len(rows) - 1} rows, the checkpoint expects {keep_rows}")
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerows(rows[: keep_rows + 1])
            atomic_write_text(self.path, buf.getvalue())
            self.rows = keep_rows
        self._fh = open(self.path, "a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._fh, fieldnames=self.fields, lineterminator="\n")

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow(row)
        self.rows += 1

    def flush(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self.flush()
        self._fh.close()


class RunDir:
    """Paths of one run folder."""

    def __init__(self, path: str | os.PathLike[str], create: bool = False) -> None:
        self.path = Path(path)
        if create:
            self.path.mkdir(parents=True, exist_ok=True)
        elif not self.path.is_dir():
            raise ArtifactError(f"run folder {self.path} not found; pass the folder 'landing run' or "
                                f"'landing train' wrote (see --out)")

    config = property(lambda self: self.path / "config.toml")
    episodes = property(lambda self: self.path / "episodes.csv")
    progress = property(lambda self: self.path / "progress.json")
    validation = property(lambda self: self.path / "validation.json")
    evaluation = property(lambda self: self.path / "evaluation.json")
    summary = property(lambda self: self.path / "summary.json")

    def tables(self, seed: int) -> Path:
        return self.path / f"seed_{seed}.npz"

    def trained_seeds(self) -> list[int]:
        seeds = []
        for p in self.path.glob("seed_*.npz"):
            try:
                seeds.append(int(p.stem.split("_", 1)[1]))
            except ValueError:
                continue
        return sorted(seeds)


@contextlib.contextmanager
def output_file(path: str | os.PathLike[str], force: bool, what: str = "--out") -> Iterator[Path]:
    """Claim an output file for a command (``landing eval --out F``, ``matrix --out F``) before
    its work starts: its folder exists and is writable, no other process writes it (a lock,
    :mod:`landing.locks`), it is not there or ``force`` replaces it, and it is a regular file
    (never a FIFO, symlink or device). Held until the block ends."""
    from .errors import ConfigError
    from .locks import hold_file

    path = Path(path)
    with hold_file(path, what):
        check_replaceable(path, what)
        if path.exists() and not force:
            raise ConfigError(f"{what} {path} exists; pass --force to replace it or choose another file")
        yield path


def write_results(path: Path, data: Any) -> None:
    """:func:`write_json`, and if that fails (a full disk, a folder made read-only meanwhile) the
    computed results go to a file in the temporary folder that the error names."""
    import tempfile

    try:
        write_json(path, data)
    except ArtifactError as exc:
        keep = Path(tempfile.gettempdir()) / f"landing-{Path(path).name}.{os.getpid()}.json"
        try:
            write_json(keep, data)
        except ArtifactError:
            raise ArtifactError(f"{exc}; the results could not be kept elsewhere either") from None
        raise ArtifactError(f"{exc}; the results are kept in {keep}") from None
