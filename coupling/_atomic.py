"""Result files written atomically, with SHA-256 checksums.

A file is written under a temporary name in its own folder and renamed into place with
``os.replace`` (atomic on POSIX and Windows within one file system): a reader sees the old file
or the new one, never half of one, and two writers of the same path leave one whole file. A
checksum that travels with the data (an attribute of a netCDF file, a ``sha256sum``-style
manifest for a folder of outputs) lets a reader tell a damaged file from a good one.

A folder of outputs is published as a whole by `staged_folder`: the run writes into a fresh
folder beside the target and, once every file is whole, the files are renamed into the target
with the old manifest and report removed first and the new ones moved last. An interrupted or
failed run leaves the target as it was; a folder without its manifest is known to be incomplete.

`mesh.atomic` holds the same two primitives for ``mesh`` and ``fem``: ``coupling`` imports
neither of them (``docs/interfaces.md``), so each side keeps its own copy of these few lines.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import logging
import os
import shutil
import signal
import threading
import uuid
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

__all__ = ["CorruptFileError", "atomic_path", "array_digest", "file_digest", "write_manifest",
           "staged_folder", "write_bytes"]

logger = logging.getLogger(__name__)

#: Name of the checksum manifest of an output folder (``sha256sum -c SHA256SUMS`` checks it).
MANIFEST = "SHA256SUMS"


class CorruptFileError(ValueError):
    """A result file that cannot be read, or whose data do not match its checksum."""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The temporary name keeps the suffix (writers that choose a format by it still work) and is
    unique per process and call. On an exception the temporary file is removed and ``path`` is
    left as it was.
    """
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")
    try:
        try:
            yield temporary
            with open(temporary, "rb+") as handle:  # the data reach the disk before the rename
                os.fsync(handle.fileno())
            os.replace(temporary, path)
        except OSError as error:  # a full disk, a file-size limit, no permission: name the file
            if str(path) in str(error):
                raise
            raise OSError(error.errno, f"cannot write {path}: {error.strerror or error}") from None
    finally:
        temporary.unlink(missing_ok=True)


def write_bytes(path: str | Path, data) -> Path:
    """Write ``data`` (bytes-like) to ``path`` atomically (`atomic_path`).

    netCDF files are built in memory (``xarray.Dataset.to_netcdf()`` with no path) and written
    with this: when HDF5 itself meets a full disk it reports the error and then crashes the
    interpreter at exit (seen: rc 139 under ``ulimit -f``); a plain Python write fails cleanly.
    """
    with atomic_path(path) as temporary:
        temporary.write_bytes(bytes(data))
    return Path(path)


def write_netcdf_bytes(path: str | Path, dataset, **to_netcdf) -> Path:
    """Build ``dataset`` (an xarray Dataset) as netCDF bytes in memory and write them with
    `write_bytes`.

    While a Dask distributed client is the default scheduler, xarray guards its writes with a
    distributed lock named after the target, which an in-memory target cannot name (``Semaphore or
    Lock <BytesIO> not known``, seen at the end of a 2.5D sweep on Dask). The dataset is in memory,
    so the build runs on the synchronous scheduler, with a local lock.
    """
    try:
        import dask
    except ImportError:  # no Dask: xarray uses a local lock anyway
        return write_bytes(path, dataset.to_netcdf(**to_netcdf))
    with dask.config.set(scheduler="synchronous"):
        data = dataset.to_netcdf(**to_netcdf)
    return write_bytes(path, data)


def array_digest(*arrays) -> str:
    """SHA-256 of arrays (values, dtype and shape; a tuple of names becomes a string array), hex."""
    digest = hashlib.sha256()
    for array in arrays:
        a = np.ascontiguousarray(np.asarray(array))
        digest.update(f"{a.dtype.str}{a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_manifest(folder: str | Path, files: Iterable[str | Path]) -> Path:
    """Write ``folder/SHA256SUMS`` (``<sha256>  <relative path>`` per line) atomically."""
    folder = Path(folder)
    lines = [f"{file_digest(f)}  {Path(os.path.relpath(f, folder)).as_posix()}\n"
             for f in sorted({Path(f) for f in files})]
    target = folder / MANIFEST
    with atomic_path(target) as temporary:
        temporary.write_text("".join(lines))
    return target


#: Marker of a staging folder in its name: ``.<target name>.partial-<pid>-<random>``.
_PARTIAL = ".partial-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_stages(target: Path) -> None:
    """Remove staging folders of ``target`` left by killed runs (their process is gone)."""
    for stage in target.parent.glob(f".{target.name}{_PARTIAL}*"):
        try:
            pid = int(stage.name[len(f".{target.name}{_PARTIAL}"):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _alive(pid):
            logger.info("removing %s, left by an interrupted run (process %d)", stage, pid)
            shutil.rmtree(stage, ignore_errors=True)


def _manifest_files(folder: Path) -> list[str]:
    """Relative paths listed in ``folder/SHA256SUMS`` (empty if there is none)."""
    try:
        text = (folder / MANIFEST).read_text()
    except (OSError, UnicodeDecodeError):
        return []
    return [line.split("  ", 1)[1] for line in text.splitlines() if "  " in line]


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (main thread only), so that a publication
    is not cut in half by Ctrl-C; a signal received meanwhile is delivered afterwards."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def staged_folder(target: str | Path, *, last: Iterable[str] = ("report.md", MANIFEST)) -> Iterator[Path]:
    """Yield a fresh, empty folder beside ``target``; on success publish its files into ``target``.

    The body writes every output into the yielded folder. If it raises (a full disk, Ctrl-C, a
    bad value found late), the staging folder is removed and ``target`` is left exactly as it
    was. On success, with SIGINT/SIGTERM held: the ``last`` files (the report and the
    manifest) are removed from ``target``, then the files listed in its old manifest that this
    run did not write, then every staged file is renamed into ``target`` (same file system:
    no copy, no new disk space), the ``last`` files at the end. Files of ``target`` that no
    manifest lists (a shipped dataset, sub-folders of other jobs) are kept. A run killed with
    SIGKILL during the renames leaves no manifest, so the folder reads as incomplete; its
    staging folder is removed by the next run.

    Why not rename the whole folder into place: a results folder also holds files no run
    writes (``results/turin/soil_frf.nc``, benchmark folders), which a swap would drop.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, f"output folder {target} exists and is not a folder: "
                                 "choose another --out", str(target))
    _remove_stale_stages(target)
    stage = target.parent / f".{target.name}{_PARTIAL}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    stage.mkdir()
    try:
        try:
            yield stage
        except OSError as error:  # name the file as the user knows it, and say what was kept
            text = (error.strerror if error.strerror and error.filename is None else str(error))
            text = text.replace(str(stage), str(target))
            raise OSError(error.errno, f"{text}; {target} is left as it was") from None
        last = list(last)
        written = sorted(p.relative_to(stage).as_posix() for p in stage.rglob("*") if p.is_file())
        with _signals_deferred():
            target.mkdir(exist_ok=True)
            earlier = _manifest_files(target)
            for name in last:
                (target / name).unlink(missing_ok=True)
            for name in sorted(set(earlier) - set(written) - set(last)):
                stale = target / name
                if stale.is_file():
                    logger.info("removing %s: an output of an earlier run that this run does not write", stale)
                    stale.unlink()
            order = [n for n in written if n not in last] + [n for n in last if n in written]
            for name in order:
                (target / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(stage / name, target / name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
