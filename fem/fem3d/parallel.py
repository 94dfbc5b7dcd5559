"""The units of work of a FEM sweep: chunks of frequencies, solved where their band's model lives.

A band's frequencies are cut into contiguous **chunks** (`plan_chunks`, a fixed size independent
of the number of workers). A chunk is the unit of everything that must not depend on how the
sweep is run:

* **a task**: `solve_chunk` solves one chunk. Serially the chunks run in order in this process;
  on Dask each chunk is one task. The band's mesh is scattered to every worker once
  (``client.scatter(mesh, broadcast=True)``) and every task refers to it; the assembled operators,
  the constraints, the solver's symbolic analysis, the load and the observation rows are built on
  each worker the first time one of its tasks needs them and kept in that process (`_ModelCache`)
  for the band's later chunks: they never travel, and are built once per worker, not once per
  frequency;
* **a fresh start of the solver**: each chunk begins with a new factorisation (the reduced sweep
  of `fem.fem3d.reduced`, ``[fem] sweep = "reduced"``, builds its basis from the chunk's frequencies
  only; PARDISO's factorisation reuse of the per-frequency sweep, ``[fem] reuse_iterations``,
  works within a chunk), so a chunk gives the same numbers whichever worker solves it and
  whatever ran before it -- serial and distributed runs, and a run resumed after a kill, agree
  to round-off;
* **the unit of resumption**: the client writes each frequency of a finished chunk at once
  (``f_<hz>.npz``, atomically, with the SHA-256 of its arrays inside: `save_frequency`);
  `load_frequency` verifies it, and a damaged file is reported, deleted and solved again. A chunk
  with any frequency missing is solved again whole (from its fresh start, so the missing values
  are the ones an uninterrupted run gives); only the missing files are written. Inside a reduced
  chunk (up to 90 frequencies, one basis) the basis is kept after each expansion point
  (`BasisCheckpoint`, ``<entry>/chunks/<chunk>/point_<k>.npz``): a chunk solved again starts from
  the points done and goes on as the uninterrupted sweep would, so a kill (of the whole run, or
  of one Dask worker, whose tasks the scheduler gives to another) loses at most the expansion
  point in progress in each chunk in flight (per-frequency chunks: the chunk in flight).

Before a band's model is assembled on a worker its memory is estimated from the mesh's actual dof
count (`fem.memory`) and compared with the worker's memory limit (Dask's, or the process's
default limit): a band that would not fit is refused with the estimate instead of dying in the
middle of a factorisation.

**Routing by memory.** On a cluster whose workers differ, each band's tasks state their memory
estimate to the scheduler as a Dask resource, ``resources={"MEMORY": bytes}`` (`MEMORY_RESOURCE`),
and each worker declares what it has (``dask worker ... --resources MEMORY=64e9``; the local
cluster of `coupling.distributed.dask_client` declares each worker's memory limit). Dask then
runs a band's chunks only on workers whose declared memory covers the estimate, and no more of
them at once on a worker than its declaration holds: the 300 Hz band goes to the big machine while
the small ones solve the low bands. The estimate is made on the client from the band's mesh
before anything is submitted; a band that no worker can hold is refused there, with the estimate
and the fixes (a worker with that many GB, ``[fem] model = "fem2.5d"``, a lower
``frequency_max_hz``: `fem.memory.band_fix_advice`), instead of waiting forever for a worker that
will not come. Workers that declare no ``MEMORY`` get no 3D band task as soon as one worker
declares it; when none does, bands go anywhere and are checked against the largest worker's Dask
memory limit. A worker's own guard compares with its declaration (else its Dask memory limit).
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from mesh.atomic import array_digest, atomic_path

from ..damping import DampingModel
from ..memory import InsufficientMemoryError, band_fix_advice, check_memory, dofs_from_nodes, solve_memory_bytes
from ..memory import memory_limit_bytes as default_memory_limit
from .reduced import CHUNK_FREQUENCIES, DEFAULT_TOLERANCE, SWEEPS, ReducedSweep

__all__ = ["BandJob", "DEFAULT_CHUNK_FREQUENCIES", "MEMORY_RESOURCE", "plan_chunks", "band_memory", "band_resources",
           "solve_chunk", "run_chunks", "release_model", "checkpoint_path", "save_frequency", "load_frequency",
           "BasisCheckpoint", "basis_checkpoint_folder", "discard_basis_checkpoint"]

logger = logging.getLogger(__name__)

#: Frequencies per chunk, per ``[fem] sweep``. Per frequency: small enough that two workers share a
#: 60-frequency band evenly and a kill loses little, large enough for factorisation reuse. Reduced:
#: long chunks (`fem.fem3d.reduced.CHUNK_FREQUENCIES`).
DEFAULT_CHUNK_FREQUENCIES = {"reduced": CHUNK_FREQUENCIES, "per_frequency": 6}

#: The Dask worker resource, bytes, by which 3D band tasks are routed (see the module docstring).
MEMORY_RESOURCE = "MEMORY"


@dataclass(frozen=True, eq=False)
class BandJob:
    """What a worker needs, besides the mesh, to build a band's model and observe its solution.

    Attributes
    ----------
    key : str
        Identifies the band (site hash and band edge): a worker keeps one model per key.
    f_max_hz : float
    order : int
    damping : DampingModel
    solver, precision : str
    reuse_iterations : int
        Per-frequency sweep only (`fem.fem3d.solvers.PardisoSolver`).
    distance_m : ndarray
        FRF distances, m.
    footprint_length_m, footprint_width_m : float
    receiver_xy_m : ndarray, shape (nr, 2)
    memory_limit_bytes : float or None
        Limit of the memory guard; default: the worker's Dask memory limit, else
        `fem.memory.memory_limit_bytes`.
    sweep : {"reduced", "per_frequency"}
        How a chunk is solved (``[fem] sweep``): `fem.fem3d.reduced.ReducedSweep`, or one solve per frequency.
    reduced_tolerance : float
        The reduced sweep's largest relative residual.
    checkpoint_dir : str or None
        Where the reduced sweep keeps each chunk's basis after every expansion point
        (`BasisCheckpoint`; a folder every worker can reach), ``None``: not kept.
    """

    key: str
    f_max_hz: float
    order: int
    damping: DampingModel
    solver: str
    precision: str
    reuse_iterations: int
    distance_m: np.ndarray
    footprint_length_m: float
    footprint_width_m: float
    receiver_xy_m: np.ndarray
    memory_limit_bytes: float | None = None
    sweep: str = "reduced"
    reduced_tolerance: float = DEFAULT_TOLERANCE
    checkpoint_dir: str | None = None


def plan_chunks(frequencies_hz: np.ndarray, size: int = DEFAULT_CHUNK_FREQUENCIES["per_frequency"]) -> list[np.ndarray]:
    """Contiguous chunks of at most ``size`` frequencies, in order, as equal in size as they can be."""
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"chunk size must be an integer >= 1 frequency, got {size!r}")
    frequencies = np.asarray(frequencies_hz, dtype=float)
    if frequencies.size == 0:
        return []
    return np.array_split(frequencies, -(-frequencies.size // size))


class _ModelCache:
    """The one band model of this process (a Dask worker, or the client in a serial sweep)."""

    key: str | None = None
    model = None
    load: np.ndarray | None = None
    observe: sp.csr_matrix | None = None

    @classmethod
    def get(cls, job: BandJob, mesh):
        if cls.key != job.key:
            cls.release()
            cls.model, cls.load, cls.observe = _build_model(job, mesh)
            cls.key = job.key
        return cls.model, cls.load, cls.observe

    @classmethod
    def release(cls) -> None:
        if cls.model is not None:
            cls.model.close()
        cls.key = cls.model = cls.load = cls.observe = None


def _worker_memory_limit() -> float | None:
    """This Dask worker's memory: its declared `MEMORY_RESOURCE`, else its Dask memory limit
    (``None`` outside a worker, or for a worker without either)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not inside a Dask worker
        return None
    declared = (getattr(worker, "state", None) and worker.state.total_resources or {}).get(MEMORY_RESOURCE)
    if declared:
        return float(declared)
    limit = getattr(getattr(worker, "memory_manager", None), "memory_limit", None)
    return float(limit) if limit else None


def band_memory(job: BandJob, mesh, limit_bytes: float) -> tuple[str, int, float]:
    """``(solver, dofs, estimated peak bytes)`` of ``job``'s band on ``mesh`` (`fem.memory`), the
    ``"auto"`` solver chosen as it would be under ``limit_bytes``. The dofs are the mesh's own:
    3 per node, and for P2 also 3 per edge (a Kuhn grid, `mesh.structured`, has 7 edges per interior node
    where Gmsh's tetrahedra have about 6.4, `fem.memory.P2_NODES_PER_VERTEX`)."""
    dofs = (dofs_from_nodes(mesh.skfem.nvertices, order=1) if job.order == 1
            else 3 * (mesh.skfem.nvertices + mesh.skfem.nedges))
    from .model import absorbing_kind

    solver, required = solve_memory_bytes(dofs, solver=job.solver, precision=job.precision, order=job.order,
                                          limit_bytes=limit_bytes, sweep=job.sweep, absorbing=absorbing_kind(mesh))
    return solver, dofs, required


def _describe(job: BandJob, mesh, dofs: int, solver: str) -> str:
    return (f"the FEM band <= {job.f_max_hz:g} Hz ({mesh.skfem.nvertices:,} nodes, about {dofs:,} dofs, "
            f"solver {solver})")


def _other_fixes(job: BandJob) -> str:
    return ("lower mesh.elements_per_wavelength, use fem.precision = \"single\""
            + (" or fem.sweep = \"per_frequency\" (no reduced basis)" if job.sweep == "reduced" else ""))


def band_resources(job: BandJob, mesh, client) -> dict[str, float] | None:
    """The Dask resources of ``job``'s chunk tasks, checked against the cluster's workers first.

    Returns ``{MEMORY_RESOURCE: estimate_bytes}`` when at least one worker declares the resource,
    ``None`` when none does (then the estimate is checked against the largest Dask memory limit).

    Raises
    ------
    fem.memory.InsufficientMemoryError
        No worker declares (or, without declarations, has) the memory the band needs; the message
        gives the estimate and the fixes.
    """
    workers = client.scheduler_info(n_workers=-1)["workers"]
    declared = {address: float(info.get("resources", {})[MEMORY_RESOURCE]) for address, info in workers.items()
                if MEMORY_RESOURCE in info.get("resources", {})}
    limits = [float(info["memory_limit"]) for info in workers.values() if info.get("memory_limit")]
    capacity = max(declared.values()) if declared else max(limits) if limits else None
    limit = job.memory_limit_bytes or capacity
    if limit is None:  # workers without any memory limit: the worker-side guard decides
        return None
    solver, dofs, required = band_memory(job, mesh, limit)
    what = _describe(job, mesh, dofs, solver)
    if not declared:
        check_memory(what, required, limit_bytes=limit,
                     change=f"{band_fix_advice(required)}; or {_other_fixes(job)}")
        return None
    if job.memory_limit_bytes is not None and required > job.memory_limit_bytes:
        check_memory(what, required, limit_bytes=job.memory_limit_bytes,
                     change=f"{band_fix_advice(required)}; or {_other_fixes(job)}")
    if required > capacity:
        raise InsufficientMemoryError(
            f"{what} needs about {required / 1e9:.1f} GB, more than any Dask worker declares: the largest "
            f"{MEMORY_RESOURCE} resource of the {len(declared)} workers that declare one is {capacity / 1e9:.1f} GB "
            f"(of {len(workers)} workers); {band_fix_advice(required)}; or {_other_fixes(job)}")
    fitting = sum(memory >= required for memory in declared.values())
    logger.info("%s: about %.1f GB, routed to the %d of %d workers that declare that much %s", what,
                required / 1e9, fitting, len(workers), MEMORY_RESOURCE)
    return {MEMORY_RESOURCE: required}


def _build_model(job: BandJob, mesh):
    from .frf import invert_operator, receiver_operator
    from .loads import footprint_load
    from .model import HarmonicModel

    limit = job.memory_limit_bytes or _worker_memory_limit() or default_memory_limit()
    solver, dofs, required = band_memory(job, mesh, limit)
    check_memory(_describe(job, mesh, dofs, solver), required, limit_bytes=limit,
                 change=f"{band_fix_advice(required)}; or {_other_fixes(job)}")
    model = HarmonicModel.from_mesh(mesh, order=job.order, damping=job.damping, solver=job.solver,
                                    precision=job.precision,
                                    reuse_iterations=job.reuse_iterations if job.sweep == "per_frequency" else 0)
    load = footprint_load(mesh.skfem, model.element, model.dofs, mesh.boundaries["footprint"])
    observe = sp.vstack([
        invert_operator(mesh.skfem, model.element, model.dofs, mesh.boundaries["tunnel_inner"], job.distance_m,
                        length_m=job.footprint_length_m, width_m=job.footprint_width_m),
        receiver_operator(mesh.skfem, model.element, model.dofs, job.receiver_xy_m.reshape(-1, 2), job.distance_m),
    ]).tocsr()
    return model, load, observe


def solve_chunk(job: BandJob, mesh, frequencies_hz: np.ndarray) -> dict:
    """Solve one chunk of a band; returns its FRFs and how they were obtained.

    Returns
    -------
    dict
        ``frequency_hz`` (n,), ``invert`` (n, nd), ``receiver`` (n, nr, nd) complex, m/N;
        ``solver`` (name), ``factorizations`` (in this chunk), ``dofs``; ``build_s`` (time spent
        building the band's model for this chunk: 0 when the worker had it) and ``solve_s``;
        ``cpu_s`` and ``wall_s`` of the whole call (CPU time over wall time: the share of a core the
        task had); ``worker``: the Dask worker's address (``None`` in this process); ``reduced``: the reduced sweep's ``basis_size``, ``expansion_hz`` (the
        frequencies factored) and ``largest_residual`` (empty for the per-frequency sweep).
    """
    if job.sweep not in SWEEPS:
        raise ValueError(f"BandJob.sweep must be one of {SWEEPS}, got {job.sweep!r}")
    built = _ModelCache.key != job.key
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    model, load, observe = _ModelCache.get(job, mesh)
    t1 = time.perf_counter()
    restart = getattr(model.solver, "restart", None)
    if restart is not None:
        restart()  # a fresh factorisation at the chunk's first frequency: see the module docstring
    before = getattr(model.solver, "factorizations", 0)
    nd, nr = job.distance_m.size, job.receiver_xy_m.reshape(-1, 2).shape[0]
    frequencies = np.asarray(frequencies_hz, dtype=float)
    invert = np.empty((frequencies.size, nd), dtype=complex)
    receiver = np.empty((frequencies.size, nr, nd), dtype=complex)
    reduced = {}
    if job.sweep == "reduced":
        problem = model.problem
        folder = basis_checkpoint_folder(job, frequencies)
        result = ReducedSweep(problem, model.solver, tolerance=job.reduced_tolerance).sweep(
            frequencies, problem.restrict(load), checkpoint=None if folder is None else BasisCheckpoint(folder))
        values = result.observe(observe[:, problem.free])
        invert[:], receiver[:] = values[:, :nd], values[:, nd:].reshape(-1, nr, nd)
        reduced = {"basis_size": result.size, "expansion_hz": result.expansion_hz,
                   "largest_residual": float(result.residual.max()), "restored_points": result.restored_points}
    else:
        for k, f in enumerate(frequencies):
            values = observe @ model.solve(float(f), load)
            invert[k], receiver[k] = values[:nd], values[nd:].reshape(nr, nd)
    return {"frequency_hz": frequencies, "invert": invert, "receiver": receiver, "solver": model.solver.name,
            "factorizations": getattr(model.solver, "factorizations", 0) - before, "dofs": model.problem.size,
            "reduced": reduced, "worker": _worker_address(),
            "build_s": t1 - t0 if built else 0.0, "solve_s": time.perf_counter() - t1,
            "cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - t0}


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def release_model() -> None:
    """Free this process's band model (the end of a serial band; `Client.run` on the workers)."""
    _ModelCache.release()


def run_chunks(job: BandJob, mesh, chunks: list[np.ndarray], *, client=None) -> Iterator[dict]:
    """Solve ``chunks`` of one band, yielding each result (`solve_chunk`) as it is ready.

    Without a ``client``, in order in this process. With one, as Dask tasks: the mesh is
    scattered to every worker once, results come in the order they finish, and the workers'
    models are released when the band is done (or abandoned). The tasks carry the band's memory
    estimate as a resource (`band_resources`: routing by memory, refusal when no worker fits).
    """
    if client is None:
        try:
            for chunk in chunks:
                yield solve_chunk(job, mesh, chunk)
        finally:
            release_model()
        return
    from distributed import as_completed

    resources = band_resources(job, mesh, client)
    shared = client.scatter(mesh, broadcast=True, hash=False)
    futures = [client.submit(solve_chunk, job, shared, chunk, pure=False, resources=resources) for chunk in chunks]
    try:
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.cancel(futures)
        # best-effort cleanup: a worker that died during the sweep (its nanny restarts it) may still
        # be listed, and a broadcast to it must not fail a sweep whose results are all in
        client.run(release_model, on_error="ignore")
        client.cancel([shared])


# --------------------------------------------------------------------------------- checkpoints

def checkpoint_path(folder: Path, frequency_hz: float) -> Path:
    """``f_<frequency>.npz`` in ``folder``."""
    return Path(folder) / f"f_{frequency_hz:.6f}.npz"


def save_frequency(folder: Path | None, frequency_hz: float, invert: np.ndarray, receiver: np.ndarray) -> None:
    """Write one solved frequency atomically, with the SHA-256 of its arrays inside."""
    if folder is None:
        return
    with atomic_path(checkpoint_path(folder, frequency_hz)) as temporary:
        np.savez(temporary, invert=invert, receiver=receiver, sha256=np.array(array_digest(invert, receiver)))


def load_frequency(folder: Path | None, frequency_hz: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(invert, receiver)`` of a frequency solved before, or ``None``; a damaged file is reported,
    deleted and ``None`` returned."""
    if folder is None:
        return None
    path = checkpoint_path(folder, frequency_hz)
    if not path.exists():
        return None
    try:
        with np.load(path) as data:
            invert, receiver, stored = data["invert"], data["receiver"], str(data["sha256"])
    except Exception as error:  # noqa: BLE001 -- a truncated zip raises any of several errors
        problem = f"unreadable ({type(error).__name__}: {error})"
    else:
        if stored == array_digest(invert, receiver):
            return invert, receiver
        problem = "its arrays do not match their SHA-256"
    logger.warning("FEM checkpoint %s is damaged (%s): solving it again", path, problem)
    path.unlink(missing_ok=True)
    return None


class BasisCheckpoint:
    """The reduced basis of one chunk, kept after each expansion point so that a killed sweep
    resumes at its last point (`fem.fem3d.reduced.ReducedSweep.sweep`, ``checkpoint=``).

    Point ``k`` is one file, ``point_<k>.npz`` in ``folder``, written atomically: the basis block
    the point added (complex128, ``n x vectors``), the projections ``V^H A_j V`` and the expansion
    frequencies so far, a digest of the load vector (a checkpoint of another problem is not
    taken) and the SHA-256 of all of them. Only the new block is written at each point, so the
    files together hold the basis once: at most ``(160 + frequencies) x n x 16`` bytes per chunk
    (`fem.fem3d.reduced.DEFAULT_MAX_VECTORS`), about 1.5 GB for the Turin 60 Hz P2 band, against minutes
    of factorisation per point. The client removes the folder once the chunk's frequencies are
    saved (`discard_basis_checkpoint`). Saved exactly (no compression of precision), the basis
    continues to the numbers of an uninterrupted sweep, bit for bit with a deterministic solver
    (SuperLU); PARDISO's sums depend on memory alignment, so with it the points solved after the
    resumption agree to round-off.
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self._rhs_digest = None  # set by `restore`, which the sweep calls first

    def _path(self, point: int) -> Path:
        return self.folder / f"point_{point:03d}.npz"

    def store(self, blocks: list, reduced: list, expansion_hz: list) -> None:
        """Save the last point's block, the projections and the expansion points (atomically)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        block, expansion = blocks[-1], np.asarray(expansion_hz, dtype=float)
        arrays = {"block": block, **{f"reduced_{j}": r for j, r in enumerate(reduced)}, "expansion_hz": expansion,
                  "rhs_sha256": np.array(self._rhs_digest)}
        path = self._path(len(blocks))
        with atomic_path(path) as temporary:
            np.savez(temporary, **arrays, sha256=np.array(array_digest(*arrays.values())))
        logger.info("reduced sweep: basis after expansion point %d (%g Hz) kept in %s (%.0f MB)", len(blocks),
                    expansion[-1], path, block.nbytes / 1e6)

    def restore(self, rhs: np.ndarray) -> tuple[list, list, list] | None:
        """``(blocks, reduced, expansion_hz)`` of the points saved for this load, or ``None``.

        A damaged point file, or one of another problem, is reported and deleted with the points
        after it; the points before it are used.
        """
        self._rhs_digest = array_digest(rhs)
        blocks, last = [], None
        while self._path(len(blocks) + 1).exists():
            path = self._path(len(blocks) + 1)
            data = self._load(path, rhs.size, len(blocks) + 1)
            if data is None:
                for later in self.folder.glob("point_*.npz"):
                    if later.name >= path.name:
                        later.unlink(missing_ok=True)
                break
            blocks.append(data["block"])
            last = data
        if last is None:
            return None
        logger.info("reduced sweep: resuming from %d expansion points kept in %s (%s Hz)", len(blocks), self.folder,
                    ", ".join(f"{x:g}" for x in last["expansion_hz"]))
        return blocks, [last[f"reduced_{j}"] for j in range(3)], last["expansion_hz"].tolist()

    def _load(self, path: Path, n: int, point: int) -> dict | None:
        names = ("block", "reduced_0", "reduced_1", "reduced_2", "expansion_hz", "rhs_sha256")
        try:
            with np.load(path) as stored:
                data = {name: stored[name] for name in names}
                digest = str(stored["sha256"])
        except Exception as error:  # noqa: BLE001 -- a truncated zip raises any of several errors
            problem = f"unreadable ({type(error).__name__}: {error})"
        else:
            if digest != array_digest(*data.values()):
                problem = "its arrays do not match their SHA-256"
            elif str(data["rhs_sha256"]) != self._rhs_digest or data["block"].shape[0] != n \
                    or data["expansion_hz"].size != point:
                logger.warning("reduced-basis checkpoint %s is not used: it was saved for another problem (load or "
                               "size); solving from the point before it", path)
                return None
            else:
                return data
        logger.warning("reduced-basis checkpoint %s is damaged (%s): solving from the point before it", path, problem)
        return None


def basis_checkpoint_folder(job: BandJob, frequencies_hz: np.ndarray) -> Path | None:
    """``<checkpoint_dir>/<band>_<f0>-<f1>Hz_<digest>``: where a reduced chunk keeps its basis
    (`BasisCheckpoint`); ``None`` without a ``checkpoint_dir`` or for the per-frequency sweep.
    The digest covers the band's key, the chunk's frequencies and the sweep's tolerance."""
    if job.checkpoint_dir is None or job.sweep != "reduced":
        return None
    f = np.asarray(frequencies_hz, dtype=float)
    digest = hashlib.sha256(f"{job.key}|{job.reduced_tolerance!r}|".encode() + f.tobytes()).hexdigest()[:12]
    return Path(job.checkpoint_dir) / f"band{job.f_max_hz:g}_{f[0]:g}-{f[-1]:g}Hz_{digest}"


def discard_basis_checkpoint(job: BandJob, frequencies_hz: np.ndarray) -> None:
    """Remove a chunk's kept basis (its frequencies are saved: it will not be needed)."""
    folder = basis_checkpoint_folder(job, frequencies_hz)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
