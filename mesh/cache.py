"""Content-addressed mesh cache.

A mesh is fully determined by its geometry (:class:`~mesh.geometry.Layout`), its size bounds
(:class:`~mesh.sizing.SizeRule`), the mesh settings, the Gmsh version and the layout of the
files written here (:data:`FORMAT_VERSION`). Their canonical JSON is hashed (SHA-256); the entry
``<cache_dir>/<key>/`` holds ``mesh.msh`` and ``report.json``. Materials are not part of the key:
they do not change the mesh and are attached when it is loaded.

**Integrity.** An entry is written to a temporary directory, its files' SHA-256 recorded in
``SHA256SUMS`` (the format of ``sha256sum -c``), and the directory renamed into place, so an
interrupted run never leaves half an entry, and of two runs storing the same entry at once one
wins whole and the other's copy is dropped. `lookup` checks the sums before the entry is used: a
damaged entry (a file truncated or changed on disk) is reported with a warning, moved aside and
removed, and the mesh is built again. An entry written before the sums existed (no
``SHA256SUMS``; it was stored by the same rename, so it is whole) gets its sums on first use.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import uuid
from dataclasses import asdict
from pathlib import Path

from .atomic import atomic_path, file_digest

__all__ = ["FORMAT_VERSION", "DEFAULT_CACHE_DIR", "cache_key", "entry", "lookup", "commit",
           "verify"]

logger = logging.getLogger(__name__)

#: Bump when what is written (physical-group names, file layout) changes.
FORMAT_VERSION = 2  # 2: structured lining (mesh.lining)

#: The files of an entry, and the checksum manifest that lists them.
FILES = ("mesh.msh", "report.json")
MANIFEST = "SHA256SUMS"

#: Default cache location, relative to the working directory (gitignored in the repository).
DEFAULT_CACHE_DIR = Path("results/cache/mesh")


#: Layout fields that do not change the mesh (only how `fem` solves on it), left out of the key.
NOT_IN_KEY = ("pml_design_frequency",)


def cache_key(layout, rule, settings, gmsh_version: str) -> str:
    """SHA-256 of the canonical JSON of everything that determines the mesh (`NOT_IN_KEY` aside)."""
    geometry = {k: value for k, value in asdict(layout).items() if k not in NOT_IN_KEY}
    payload = {"format": FORMAT_VERSION, "gmsh": gmsh_version, "layout": geometry,
               "rule": asdict(rule), "settings": asdict(settings)}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def entry(cache_dir: str | Path, key: str) -> Path:
    """Directory of the entry ``key``."""
    return Path(cache_dir) / key[:20]


def lookup(cache_dir: str | Path | None, key: str) -> Path | None:
    """The complete, undamaged entry for ``key``, or ``None`` (a damaged one is removed)."""
    if cache_dir is None:
        return None
    path = entry(cache_dir, key)
    if not path.is_dir():
        return None
    problem = verify(path)
    if problem is None:
        logger.info("mesh cache hit %s", path)
        return path
    logger.warning("mesh cache entry %s is damaged (%s): removing it and meshing again", path, problem)
    _discard(path)
    return None


def verify(path: str | Path) -> str | None:
    """``None`` if the entry at ``path`` is whole and matches its checksums, else what is wrong."""
    path = Path(path)
    missing = [name for name in FILES if not (path / name).is_file()]
    if missing:
        return f"missing {', '.join(missing)}"
    manifest = path / MANIFEST
    if not manifest.is_file():
        _write_manifest(path)  # an entry from before the checksums: whole by construction
        return None
    recorded = {}
    for line in manifest.read_text().splitlines():
        digest, _, name = line.partition("  ")
        recorded[name] = digest
    for name in FILES:
        if recorded.get(name) != file_digest(path / name):
            return f"{name} does not match its SHA-256 in {MANIFEST}"
    return None


def commit(staging: Path, cache_dir: str | Path, key: str) -> Path:
    """Record the checksums of the finished ``staging`` directory and move it into the cache as
    the entry for ``key``; if another run stored the entry first, keep that one."""
    _write_manifest(staging)
    target = entry(cache_dir, key)
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        try:
            os.replace(staging, target)
            return target
        except OSError:  # the entry exists: another process stored it first, or it is damaged
            if verify(target) is None:
                break
            _discard(target)
    shutil.rmtree(staging, ignore_errors=True)
    return target


def _write_manifest(path: Path) -> None:
    with atomic_path(path / MANIFEST) as temporary:
        temporary.write_text("".join(f"{file_digest(path / name)}  {name}\n" for name in FILES))


def _discard(path: Path) -> None:
    """Move an entry aside (atomically, so no reader sees half of it) and delete it."""
    aside = path.with_name(f"{path.name}.damaged-{uuid.uuid4().hex[:8]}")
    try:
        os.replace(path, aside)
    except OSError:  # already moved by another process
        return
    shutil.rmtree(aside, ignore_errors=True)
