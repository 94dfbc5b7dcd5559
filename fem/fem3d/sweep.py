"""Frequency sweep of the tunnel model into a `coupling.soil_frf.SoilFRF`, cached and resumable.

The sweep runs band by band (site file ``[fem] bands_hz``): each band gets its own mesh, sized
for the band's upper edge by the rule ``d <= Vs / (n f_max)``, so the many low frequencies are
solved on small meshes. Per band: assemble once, analyse the pattern once, then per chunk of
frequencies a reduced sweep (`fem.fem3d.reduced`: two or three factorisations and a few dozen solves
stand for up to 60 frequencies; ``[fem] sweep = "per_frequency"`` factors and solves at each one); the
FRFs are rows of a fixed observation matrix (`fem.fem3d.frf`).

**Chunks and Dask.** A band's frequencies are cut into contiguous chunks (`fem.fem3d.parallel`), each
one task: in order in this process, or, given a Dask ``client``, on the cluster's workers, the
band's mesh scattered to each worker once and its model (operators, analysis, load, observation
rows) built once per worker. Each chunk starts from a fresh factorisation, so the numbers do not
depend on where or in which order the chunks ran. Before a band's model is assembled its memory
is estimated (`fem.memory`) and a band that would not fit is refused.

**Cache and resumption.** Results live in ``cache_dir/<key>/``, where ``key`` is a SHA-256 of
everything that changes them: the ``[tunnel] [soil] [model] [mesh] [fem]`` sections, the
receivers' positions and names, the pad footprint, and `MODEL_VERSION` (bumped whenever the
numerical method changes). Each frequency of a finished chunk is written at once (``f_<hz>.npz``,
atomically, with the SHA-256 of its arrays inside); an interrupted sweep -- the process killed, or
one Dask worker -- resumes with the frequencies already done (a chunk missing any of them is solved
again, so the missing values are those of an uninterrupted run), and an identical request is
a hit on ``frf.nc``. Inside a reduced chunk the basis is kept after each expansion point
(``chunks/<chunk>/point_<k>.npz``, `fem.fem3d.parallel.BasisCheckpoint`), so a chunk solved again goes on
from its last point: a kill loses one expansion point per chunk in flight, not the chunk. The
chunk's basis is removed once its frequencies are written, ``chunks/`` once ``frf.nc`` is. A damaged
checkpoint or ``frf.nc`` is reported, deleted and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coupling.site import expand_receivers

from ..settings import FemSettings
from .materials import as_elastic_material
from .parallel import (DEFAULT_CHUNK_FREQUENCIES, BandJob, discard_basis_checkpoint, load_frequency, plan_chunks,
                       run_chunks, save_frequency)

__all__ = ["MODEL_VERSION", "compute_soil_frf", "request_key"]

logger = logging.getLogger(__name__)

#: Version of the numerical method; part of the cache key.
MODEL_VERSION = "fem3d-2"
DEFAULT_CACHE_DIR = Path("results") / "cache" / "frf"


def request_key(site: dict) -> str:
    """Content hash of everything in a site file that changes the FEM FRFs."""
    from mesh.params import PML_DESIGN_FREQUENCY

    rail = site.get("rail", {})
    model = dict(site.get("model", {}))
    if model.get("absorbing") == "pml":  # its default design moved from "lowest" to "centre": key it explicitly
        model.setdefault("pml_design_frequency", PML_DESIGN_FREQUENCY)
    fem = {k: v for k, v in site.get("fem", {}).items() if k != "pml_max_refinements"}  # a 2.5D key
    content = {
        "version": MODEL_VERSION,
        **{name: site.get(name, {}) for name in ("tunnel", "soil", "mesh")},
        "fem": fem,
        "model": model,
        "receivers": list(expand_receivers(site)),
        "footprint": {k: rail.get(k) for k in ("pad_footprint_length_m", "pad_footprint_width_m")},
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()[:16]


def compute_soil_frf(site: dict, *, cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
                     mesh_cache_dir: str | Path | None = None, progress: bool = True,
                     frequencies_hz: np.ndarray | None = None, client=None,
                     chunk_frequencies: int | None = None, memory_limit_bytes: float | None = None):
    """Soil and tunnel FRFs of a site, by the 3D FEM sweep.

    Parameters
    ----------
    site : dict
        The parsed site file.
    cache_dir : str or Path or None, default: "results/cache/frf"
        Where results are cached; ``None`` computes without cache.
    mesh_cache_dir : str or Path or None, optional
        Passed to ``mesh.build`` (default: the mesh package's own cache).
    progress : bool, default: True
        Show a tqdm bar per band.
    frequencies_hz : ndarray, optional
        A subset of the site's frequency grid to compute (benchmarks, tests); default all.
    client : distributed.Client, optional
        Solve the chunks as Dask tasks on this client's cluster (`coupling.distributed.dask_client`);
        default: in this process.
    chunk_frequencies : int, optional
        Frequencies per chunk at most (`fem.fem3d.parallel.plan_chunks`); default 90 for ``[fem] sweep =
        "reduced"``, 6 for "per_frequency" (`fem.fem3d.parallel.DEFAULT_CHUNK_FREQUENCIES`). Part of what
        the numbers depend on (to round-off of the reduced sweep's tolerance), so keep it when
        resuming.
    memory_limit_bytes : float, optional
        Limit of the memory guard (default: the Dask worker's memory limit, else
        `fem.memory.memory_limit_bytes`).

    Returns
    -------
    coupling.soil_frf.SoilFRF
    """
    import mesh as mesh_pkg
    from coupling.soil_frf import SoilFRF

    settings = FemSettings.from_site(site)
    if chunk_frequencies is None:
        chunk_frequencies = DEFAULT_CHUNK_FREQUENCIES[settings.sweep]
    domain = mesh_pkg.TunnelDomain.from_site(site)
    mesh_settings = mesh_pkg.MeshSettings.from_site(site)
    receivers = mesh_pkg.receivers_from_site({"receivers": list(expand_receivers(site))})  # every form as points
    key = request_key(site)
    bands = settings.bands()
    if frequencies_hz is not None:
        wanted = np.asarray(frequencies_hz, dtype=float)
        bands = [(edge, f[np.isin(f, wanted)]) for edge, f in bands]
        bands = [(edge, f) for edge, f in bands if f.size]
        if sum(f.size for _, f in bands) != wanted.size:
            raise ValueError("frequencies_hz must be a subset of the site's [fem] frequency grid")
        key = key + "-" + hashlib.sha256(wanted.tobytes()).hexdigest()[:8]
    frequencies = np.concatenate([f for _, f in bands])
    distance = np.arange(0.0, domain.extent.study_length_m + 1e-9, settings.distance_step_m)
    folder = None if cache_dir is None else Path(cache_dir) / key
    if folder is not None:
        from ..soil_model import read_cache_entry

        final = folder / "frf.nc"
        if final.exists():
            frf = read_cache_entry(final, key, frequencies)  # whole, and this request's answer
            if frf is not None:
                return frf
            final.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)

    receiver_xy = np.array([[r.x_m, r.y_m] for r in receivers]).reshape(-1, 2)
    results: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    timings: dict[str, dict] = {}
    provenance = {"mesh": [], "solver": set()}
    damping = settings.damping_model
    soil_ratio = as_elastic_material(domain.materials[-1]).damping_ratio
    for edge, band in bands:
        chunks = plan_chunks(band, chunk_frequencies)
        for f in band:
            stored = load_frequency(folder, float(f))
            if stored is not None:
                results[float(f)] = stored
        todo = [chunk for chunk in chunks if any(float(f) not in results for f in chunk)]
        if not todo:
            continue
        tm = mesh_pkg.build(domain, edge, settings=mesh_settings, band_min_hz=float(band[0]),
                            **({} if mesh_cache_dir is None else {"cache_dir": mesh_cache_dir}))
        job = BandJob(key=f"{key}-{edge:g}", f_max_hz=float(edge), order=mesh_settings.element_order,
                      damping=damping, solver=settings.solver, precision=settings.precision,
                      reuse_iterations=settings.reuse_iterations, distance_m=distance,
                      footprint_length_m=domain.footprint.length_m, footprint_width_m=domain.footprint.width_m,
                      receiver_xy_m=receiver_xy, memory_limit_bytes=memory_limit_bytes, sweep=settings.sweep,
                      reduced_tolerance=settings.reduced_tolerance,
                      checkpoint_dir=None if folder is None else str(folder / "chunks"))
        missing = sum(float(f) not in results for chunk in todo for f in chunk)
        bar = tqdm(total=missing, desc=f"band <= {edge:g} Hz", unit="freq", disable=not progress)
        factorizations, workers = 0, set()
        timing = timings[f"{edge:g} Hz"] = {"build_s": [], "solve_s": 0.0, "cpu_s": 0.0, "wall_s": 0.0,
                                         "chunks": len(todo), "dofs": 0, "expansion_hz": [],
                                         "largest_residual": 0.0, "restored_points": 0}
        for result in run_chunks(job, tm, todo, client=client):
            for f, invert, receiver in zip(result["frequency_hz"], result["invert"], result["receiver"]):
                if float(f) not in results:  # a frequency stored before keeps its file
                    results[float(f)] = (invert, receiver)
                    save_frequency(folder, float(f), invert, receiver)
                    bar.update(1)
            discard_basis_checkpoint(job, result["frequency_hz"])  # its frequencies are written
            provenance["solver"].add(result["solver"])
            factorizations += result["factorizations"]
            timing["dofs"] = result["dofs"]
            if result["worker"] is not None:
                workers.add(result["worker"])
            for name in ("solve_s", "cpu_s", "wall_s"):
                timing[name] += result[name]
            if result["build_s"] > 0:  # this task built the band's model on its worker
                timing["build_s"].append(result["build_s"])
            if result["reduced"]:
                timing["expansion_hz"] += result["reduced"]["expansion_hz"]
                timing["restored_points"] += result["reduced"]["restored_points"]
                timing["largest_residual"] = max(timing["largest_residual"], result["reduced"]["largest_residual"])
        bar.close()
        if workers:  # the Dask workers that solved the band, one string (the report sums lists)
            timing["workers"] = ", ".join(sorted(workers))
        provenance["mesh"].append(f"{edge:g} Hz: {tm.skfem.nelements} tets, {timing['dofs']} dofs, "
                                  f"{factorizations} factorisations for {sum(c.size for c in todo)} frequencies "
                                  f"in {len(todo)} chunks, {settings.sweep} sweep")

    invert = np.stack([results[float(f)][0] for f in frequencies])
    receiver = np.stack([results[float(f)][1] for f in frequencies])
    realised = damping.realised_ratio(soil_ratio, frequencies)
    frf = SoilFRF(
        frequency_hz=frequencies, distance_m=distance, invert_m_per_n=invert,
        receiver_names=tuple(r.name for r in receivers),
        receiver_xy_m=np.array([[r.x_m, r.y_m] for r in receivers]).reshape(-1, 2),
        receiver_m_per_n=receiver,
        attrs={"model": "fem3d", "site_hash": key, "method": MODEL_VERSION,
               "mesh": "; ".join(provenance["mesh"]) or "all frequencies from cache",
               "solver": ",".join(sorted(provenance["solver"])) or "cache",
               "element_order": str(mesh_settings.element_order), "damping": settings.damping,
               "realised_soil_damping_ratio": json.dumps(np.round(realised, 5).tolist()),
               "timings": json.dumps(timings)},
    )
    if folder is not None:
        frf.to_netcdf(folder / "frf.nc")
        shutil.rmtree(folder / "chunks", ignore_errors=True)  # bases of chunks killed after their frequencies
    return frf

