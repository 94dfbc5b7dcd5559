"""Which soil model produces a site's FRF dataset, cached by a content hash.

The site file's ``[fem] model`` chooses (`docs/interfaces.md`, `docs/fem25d.md`):

``"fem3d"`` (the default, the paper's model)
    The 3D quarter model of `fem.fem3d.sweep`: band meshes, Rayleigh or hysteretic damping, a graded
    absorbing zone. FRFs exist up to the study length (10 m for Turin); beyond it they are zero.
``"fem2.5d"``
    The wavenumber-domain cross-section model of `fem.fem25d`, for tunnels that do not change
    along their axis: FRFs at every distance up to ``max_distance_m`` (the whole pad window),
    hysteretic damping, a PML.

Both return a `coupling.soil_frf.SoilFRF` whose ``attrs["model"]`` names the model and whose
``attrs["site_hash"]`` is :func:`request_key` of the site, so a shipped or cached dataset is used
only for the site it was made for.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import asdict, replace
from pathlib import Path

from coupling.site import expand_receivers

from .fem3d.sweep import DEFAULT_CACHE_DIR
from .fem3d.sweep import compute_soil_frf as compute_3d
from .fem3d.sweep import request_key as request_key_3d
from .settings import FemSettings

__all__ = ["MODELS", "soil_model", "request_key", "cached_soil_frf", "compute_site_soil_frf", "read_cache_entry",
           "claimed"]

logger = logging.getLogger(__name__)

MODELS = ("fem3d", "fem2.5d")
#: Version of the 2.5D request; bump it when a change of `fem.fem25d` changes its results.
MODEL_VERSION_25D = "fem2.5d-2"
#: Version of the 2.5D PML check (`fem.fem25d.frf._checked_band_section`), part of the request of a
#: site that turns the check on; bump it when the check's decisions change.
PML_CHECK_VERSION = "richardson-2"


def soil_model(site: dict) -> str:
    """The soil model of a site: ``site["fem"]["model"]``, default ``"fem3d"``."""
    return FemSettings.from_site(site).model


def settings_25d(fem: FemSettings):
    """The 2.5D settings of a site's run (what the dataset and its hash are computed with)."""
    from .fem25d import Fem25dSettings

    # One worker process per core, at most two: the bands are independent (measured identical
    # to the serial run, docs/fem25d.md).
    return Fem25dSettings(distance_step_m=fem.distance_step_m, pml_max_refinements=fem.pml_max_refinements,
                          element_order=fem.section_element_order, workers=max(1, min(2, os.cpu_count() or 1)))


def _request_key_25d(site: dict, fem: FemSettings) -> str:
    rail = site.get("rail", {})
    settings = asdict(settings_25d(fem))
    settings.pop("workers")  # results do not depend on it
    if not settings["pml_max_refinements"]:  # the PML check off computes what the code before it did
        settings.pop("pml_max_refinements")
        settings.pop("pml_tolerance")
    else:  # the check's own method, which changes only the datasets computed with it
        settings["pml_check"] = PML_CHECK_VERSION
    content = {
        "version": MODEL_VERSION_25D,
        **{name: site.get(name, {}) for name in ("tunnel", "soil")},
        "frequency_hz": fem.frequencies_hz().tolist(),
        "receivers": list(expand_receivers(site)),
        "footprint": {k: rail.get(k) for k in ("pad_footprint_length_m", "pad_footprint_width_m")},
        "settings": settings,
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()[:16]


def request_key(site: dict) -> str:
    """Content hash of everything in a site file that changes its soil FRF dataset."""
    fem = FemSettings.from_site(site)
    return request_key_3d(site) if fem.model == "fem3d" else _request_key_25d(site, fem)


def cached_soil_frf(site: dict, *, cache_dir: str | Path = DEFAULT_CACHE_DIR) -> Path | None:
    """The cached dataset of this site (``cache_dir/<request_key>/frf.nc``) if it is valid for
    this request (`read_cache_entry`), else None."""
    path = Path(cache_dir) / request_key(site) / "frf.nc"
    fem = FemSettings.from_site(site)
    return path if read_cache_entry(path, request_key(site), fem.frequencies_hz()) is not None else None


def read_cache_entry(path: str | Path, key: str, frequency_hz):
    """The `SoilFRF` cached at ``path`` if it answers this request, else None (logged).

    An entry is used only if it reads back whole (its checksum), its ``site_hash`` is ``key``
    and its frequencies are ``frequency_hz``: a valid entry of another request placed under
    this key (16 frequencies for a 60-frequency request) is not this request's answer. A
    damaged or foreign entry is reported and left to be recomputed (and overwritten).
    """
    import numpy as np

    from coupling.soil_frf import SoilFRF

    path = Path(path)
    if not path.exists():
        return None
    try:
        frf = SoilFRF.from_netcdf(path)
    except (OSError, ValueError) as error:  # corrupt or truncated
        logger.warning("soil FRF cache entry %s is damaged or unreadable (%s): computing it again", path, error)
        return None
    wanted = np.asarray(frequency_hz, dtype=float)
    found = frf.attrs.get("site_hash")
    if found != key:
        logger.warning("soil FRF cache entry %s was made for site hash %s, not this request's %s: "
                       "computing it again", path, found, key)
        return None
    if frf.frequency_hz.shape != wanted.shape or not np.allclose(frf.frequency_hz, wanted, rtol=1e-12, atol=0):
        logger.warning("soil FRF cache entry %s holds %d frequencies (%g-%g Hz), this request %d (%g-%g Hz): "
                       "computing it again", path, frf.frequency_hz.size, frf.frequency_hz[0],
                       frf.frequency_hz[-1], wanted.size, wanted[0], wanted[-1])
        return None
    logger.info("soil FRF cache hit: %s", path)
    return frf


@contextlib.contextmanager
def claimed(folder: str | Path, *, what: str = "these FRFs") -> Iterator[None]:
    """Hold the claim on a cache entry's folder while it is computed (``folder/.lock``, flock).

    A second process asking for the same entry waits here (logging that it waits, and for
    whom) and then finds the first one's result in the cache instead of doing the work again.
    The lock is the kernel's: it is released when its holder ends, even by SIGKILL, so a killed
    run never leaves a stale claim. On a platform without ``fcntl`` nothing is locked.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no claim; both runs compute, and the atomic writes keep one result
        yield
        return
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            logger.warning("waiting for %s, which is computing %s (%s); its result will be reused",
                           holder, what, folder)
            fcntl.flock(handle, fcntl.LOCK_EX)
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def compute_site_soil_frf(site: dict, *, cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
                          progress: bool = True, client=None, **sweep_options):
    """The soil FRF dataset of a site by its ``[fem] model``, from the cache when present.

    Parameters
    ----------
    site : dict
        The parsed site file.
    cache_dir : str or Path or None, default: results/cache/frf
        Cache folder; None computes without reading or writing a cache.
    progress : bool, default: True
        Progress bars.
    client : distributed.Client, optional
        Run the sweep's tasks (3D chunks, 2.5D bands) on this Dask cluster; default: the 3D sweep
        in this process, the 2.5D bands on a local cluster of up to two workers.
    **sweep_options
        For ``"fem3d"``: passed to `fem.fem3d.sweep.compute_soil_frf` (``mesh_cache_dir``,
        ``memory_limit_bytes``, ...); the 2.5D model takes ``memory_limit_bytes`` only (its
        guard, `fem.fem25d.cost`; a ``TypeError`` names the others).

    Returns
    -------
    coupling.soil_frf.SoilFRF
    """
    fem = FemSettings.from_site(site)
    if fem.model == "fem3d":
        if cache_dir is None or "frequencies_hz" in sweep_options:
            return compute_3d(site, cache_dir=cache_dir, progress=progress, client=client, **sweep_options)
        with claimed(Path(cache_dir) / request_key_3d(site), what="the 3D FRFs"):  # a second run waits, then hits
            return compute_3d(site, cache_dir=cache_dir, progress=progress, client=client, **sweep_options)
    limit = sweep_options.pop("memory_limit_bytes", None)  # the one option both models take
    if sweep_options:
        raise TypeError(f"{', '.join(sorted(sweep_options))}: options of the 3D sweep (fem.fem3d.sweep), "
                        f"but this site's [fem] model is {fem.model!r}")

    from .fem25d import compute_soil_frf as compute_25d

    key = _request_key_25d(site, fem)
    if cache_dir is None:
        frf = compute_25d(site, fem.frequencies_hz(), settings=settings_25d(fem), client=client,
                          progress=progress, memory_limit_bytes=limit)
        return replace(frf, attrs={**frf.attrs, "site_hash": key, "method": MODEL_VERSION_25D})
    entry = Path(cache_dir) / key / "frf.nc"
    cached = read_cache_entry(entry, key, fem.frequencies_hz())
    if cached is not None:
        return cached
    with claimed(entry.parent, what="the 2.5D FRFs"):
        cached = read_cache_entry(entry, key, fem.frequencies_hz())  # computed while we waited?
        if cached is not None:
            return cached
        frf = compute_25d(site, fem.frequencies_hz(), settings=settings_25d(fem), client=client,
                          progress=progress, checkpoint_dir=entry.parent / "bands", memory_limit_bytes=limit)
        frf = replace(frf, attrs={**frf.attrs, "site_hash": key, "method": MODEL_VERSION_25D})
        frf.to_netcdf(entry)
        return frf
