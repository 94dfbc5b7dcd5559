"""The 2.5D soil FRF sweep: one section solve per (frequency, axial wavenumber), then a cosine
transform to every longitudinal distance.

Per frequency band (:class:`~fem.fem25d.settings.Fem25dSettings`) the cross-section is meshed for
the band's upper frequency, the PML stretched for its lower frequency, the operators
``K0, K1, K2, M`` assembled once and the sparse analysis done once. Per frequency the axial
wavenumbers come from :func:`~fem.fem25d.wavenumbers.wavenumber_grid`; per wavenumber one
factorisation and one solve give

- the footprint-averaged vertical displacement of the loaded footprint, ``a(k)``, and
- the vertical displacement at each receiver, ``r(k)``,

for the unit vertical load spread uniformly over the footprint (width ``W`` across the track on
the section, length ``L`` along it: the transform of the axial spread is ``sinc(k L / 2)``). The
invert receptance at distance ``d`` is the cosine transform of ``sinc(k L/2)**2 a(k)`` (load and
average over the same footprint), the receiver receptance that of ``sinc(k L/2) r(k)``.

Bands share nothing but the section model, so they are the unit of parallel work: in order in
this process, or one Dask task each (the model scattered to every worker once, the costliest
highest bands first), with the same numbers either way: each band's mesh, operators, reduced
basis and solver live inside its task, and BLAS/MKL run single-threaded in both.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import time
import uuid
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from mesh.section import SectionGeometry, build_section

from .model import Material, SectionModel
from .operators import assemble_operators
from .pml import PerfectlyMatchedLayer, stretch_length_for_reflection
from .reduced import ReducedBasis
from .settings import Fem25dSettings
from .._threads import limited_threads
from .cost import check_sweep_memory, estimate_sweep
from .solvers import make_solver
from .wavenumbers import cosine_transform_weights, refine_for_transform, sinc, wavenumber_grid

__all__ = ["SectionFRF", "compute_section_frf", "compute_soil_frf", "section_geometry", "element_size_function",
           "check_receivers", "section_pml"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SectionFRF:
    """Raw result of a 2.5D sweep (before it becomes a :class:`coupling.soil_frf.SoilFRF`).

    Attributes
    ----------
    frequency_hz : (nf,) ndarray
    distance_m : (nd,) ndarray
    invert_m_per_n : (nf, nd) complex ndarray
        Footprint-averaged vertical receptance at the loaded footprint's line.
    receiver_m_per_n : (nf, nr, nd) complex ndarray
    stats : dict
        ``bands`` (unknowns, elements, seconds per band, and per frequency the wavenumber error
        control's ``refinement_rounds`` and ``transform_error_ratio``), ``wavenumbers`` (samples
        per frequency), ``solves`` (factorisations per frequency).
    """

    frequency_hz: np.ndarray
    distance_m: np.ndarray
    invert_m_per_n: np.ndarray
    receiver_m_per_n: np.ndarray
    stats: dict


def section_geometry(model: SectionModel, settings: Fem25dSettings) -> SectionGeometry:
    """The half cross-section to mesh for a model.

    Full space (the paper's case): the inner region is the lining plus the soil margin on every
    side, the PML all round. Half-space (``model.surface_y_m`` set): the top edge is the free ground
    surface, and the inner region reaches the margin beyond the lining *and* beyond the farthest and
    the deepest receiver, so that a surface line out to 50 m lies inside the unstretched soil.
    """
    margin = model.study_margin_m if settings.study_margin_m is None else settings.study_margin_m
    radius = (model.inner_radius_m + model.lining_thickness_m) if model.has_tunnel else 0.0
    extent = radius + margin
    if model.surface_y_m is None:
        half_width, bottom, top = extent, -extent, extent
        low, high = -extent - settings.pml_thickness_m, extent + settings.pml_thickness_m
    else:
        half_width = max([extent] + [abs(r.x_m) + margin for r in model.receivers])
        bottom = min([-extent] + [r.y_m - margin for r in model.receivers])
        top = model.surface_y_m
        low, high = bottom - settings.pml_thickness_m, top
    interfaces = tuple(y for y in model.interfaces_y_m if low < y < high)
    return SectionGeometry(
        half_width_m=half_width, bottom_y_m=bottom, top_y_m=top, pml_thickness_m=settings.pml_thickness_m,
        inner_radius_m=model.inner_radius_m if model.has_tunnel else None,
        lining_thickness_m=model.lining_thickness_m if model.has_tunnel else 0.0,
        interfaces_y_m=interfaces, footprint_half_width_m=0.5 * model.footprint_width_m,
        free_surface=model.surface_y_m is not None,
    )


def section_pml(geometry: SectionGeometry, stretch_length_m: float) -> PerfectlyMatchedLayer:
    """The PML of a section: right and bottom, and on top only without a free surface."""
    top = math.inf if geometry.free_surface else geometry.top_y_m
    return PerfectlyMatchedLayer(geometry.half_width_m, geometry.bottom_y_m, top, geometry.pml_thickness_m,
                                 stretch_length_m)


def check_receivers(model: SectionModel, settings: Fem25dSettings) -> None:
    """Refuse receivers outside the unstretched region of the section (in the PML the response is
    damped on purpose). A half-space section grows to its receivers, so only a full space can
    refuse one here; the model itself refuses points above the surface or in the bore."""
    geometry = section_geometry(model, settings)
    for r in model.receivers:
        if not (abs(r.x_m) <= geometry.half_width_m and geometry.bottom_y_m <= r.y_m <= geometry.top_y_m):
            raise ValueError(
                f"receiver {r.name!r} at ({r.x_m}, {r.y_m}) m lies outside the unstretched region "
                f"|x| <= {geometry.half_width_m} m, {geometry.bottom_y_m} <= y <= {geometry.top_y_m} m of the "
                "full-space section; raise study_margin_m, or give the site a ground surface "
                "([tunnel] axis_depth_m), whose section reaches every receiver"
            )


def receiver_reach_m(model: SectionModel, geometry: SectionGeometry) -> float:
    """The largest in-section distance from the load point to a receiver (m; 0 without receivers):
    it sets the wavenumber sampling of the far field and the cost of resolving it."""
    load_x, load_y = geometry.load_point_m
    return max([math.hypot(abs(r.x_m) - load_x, r.y_m - load_y) for r in model.receivers], default=0.0)


def _layer_at(model: SectionModel, y: float) -> int:
    return int(np.searchsorted(-np.asarray(model.interfaces_y_m, dtype=float), -y, side="right"))


def element_size_function(model: SectionModel, settings: Fem25dSettings, frequency_max_hz: float, *,
                          pml_refinement: float = 1.0):
    """Target element size ``h(x, y)`` (m) for a band.

    The smallest of: the wavelength rule of the material there (node spacing
    ``lambda_S / nodes_per_wavelength`` at ``frequency_max_hz``), ``max_element_size_m``, the
    lining thickness over ``lining_elements`` (in the lining, grading away from it), a
    refinement around the load, ``footprint_width / (2 footprint_elements)`` there, growing with
    ``grading``, and
    ``pml_thickness_m / pml_elements`` in the PML, whose stretched field varies faster than
    the physical wavelength. In the PML (and one element before it) that size is divided by
    ``pml_refinement``: the band's PML check (:func:`_checked_band_section`) compares the band's
    mesh with one of larger PML elements (``pml_refinement < 1``) and refines it (``> 1``).
    """
    if not (isinstance(pml_refinement, (int, float)) and math.isfinite(pml_refinement) and pml_refinement > 0):
        raise ValueError(f"pml_refinement must be a finite number > 0 (division of the PML's element size), "
                         f"got {pml_refinement!r}")
    order = settings.element_order

    def rule(material: Material) -> float:
        return min(settings.max_element_size_m,
                   order * material.shear_wave_speed_m_s / (settings.nodes_per_wavelength * frequency_max_hz))

    per_layer = [rule(m) for m in model.layers]
    h_load = 0.5 * model.footprint_width_m / settings.footprint_elements
    load_x, load_y = (0.0, -model.inner_radius_m) if model.has_tunnel else (0.0, 0.0)
    if model.has_tunnel:
        h_lining = min(model.lining_thickness_m / settings.lining_elements, rule(model.lining))
        r_out = model.inner_radius_m + model.lining_thickness_m
    else:
        h_lining, r_out = math.inf, 0.0

    geometry = section_geometry(model, settings)
    h_pml = settings.pml_thickness_m / settings.pml_elements

    def size(x: float, y: float) -> float:
        h = h_load + settings.grading * math.hypot(x - load_x, y - load_y)
        depth = max(x - geometry.half_width_m, geometry.bottom_y_m - y,
                    -math.inf if geometry.free_surface else y - geometry.top_y_m)
        if model.has_tunnel:
            r = math.hypot(x, y)
            h = min(h, h_lining + settings.grading * max(r - r_out, 0.0))
            if r <= r_out:
                return min(h, h_lining)
        h = min(h, per_layer[_layer_at(model, y)])
        return min(h, h_pml) / pml_refinement if depth > -h_pml else h

    return size


def _materials(model: SectionModel, geometry: SectionGeometry) -> tuple:
    """Materials by mesh region for a geometry whose interfaces may be a subset of the model's."""
    kept = list(geometry.interfaces_y_m)
    # region 1 + i of the mesh is the i-th layer between the kept interfaces; find its model layer
    layers = []
    bounds = [math.inf] + kept + [-math.inf]
    for top, bottom in zip(bounds, bounds[1:]):
        middle = (min(top, geometry.y_max_m) + max(bottom, geometry.bottom_y_m - geometry.pml_thickness_m)) / 2
        layers.append(model.layers[_layer_at(model, middle)])
    return ((model.lining or model.layers[0]), *layers)


def compute_section_frf(
    model: SectionModel,
    frequency_hz,
    *,
    settings: Fem25dSettings | None = None,
    client=None,
    progress: bool = True,
    checkpoint_dir=None,
    memory_limit_bytes: float | None = None,
) -> SectionFRF:
    """Vertical receptances of a cross-section model versus longitudinal distance.

    Parameters
    ----------
    model : SectionModel
        Materials, geometry, footprint and receivers.
    frequency_hz : array_like, shape (nf,)
        Frequencies (Hz), > 0, strictly increasing.
    settings : Fem25dSettings, optional
        Numerical settings (defaults if omitted).
    client : distributed.Client, optional
        Solve the bands as Dask tasks on this client's cluster
        (`coupling.distributed.dask_client` in the scripts); ``settings.workers`` is then ignored.
        Without one, ``settings.workers == 1`` solves the bands in order in this process and
        ``settings.workers > 1`` on a local Dask cluster of that many single-threaded workers,
        started for this call -- except inside a Dask task, which solves them in place.
    progress : bool, default: True
        A progress bar over frequencies (advanced per frequency in this process, per band on Dask).
    checkpoint_dir : str or Path, optional
        Keep each finished band here (``band_<lower>-<upper>Hz_<digest>.npz``, written atomically
        with the SHA-256 of its arrays; the digest covers the model, the settings and the band's
        frequencies). A sweep killed or interrupted resumes with the bands already done, so the
        loss is bounded by one band (minutes); the result is bit for bit that of an
        uninterrupted run, since bands share nothing. A damaged checkpoint is reported and
        solved again.
    memory_limit_bytes : float, optional
        Refuse the sweep before any band starts if its largest band's estimated peak
        (`fem.fem25d.cost`) exceeds this (default `fem.memory.memory_limit_bytes`). The estimate
        of time and memory is logged first; the progress bar counts estimated seconds of work,
        not frequencies, so its rate and remaining time hold while the costly bands run.

    Returns
    -------
    SectionFRF
    """
    from tqdm.auto import tqdm

    settings = settings or Fem25dSettings()
    frequency = np.asarray(frequency_hz, dtype=float)
    if frequency.ndim != 1 or frequency.size == 0:
        raise ValueError(f"frequency_hz must be a non-empty 1-D array, got shape {frequency.shape}")
    if not np.all(np.isfinite(frequency)) or frequency.min() <= 0 or np.any(np.diff(frequency) <= 0):
        raise ValueError(f"frequency_hz must be finite, > 0 Hz and strictly increasing, got {frequency}")
    distance = settings.distance_m
    check_receivers(model, settings)
    invert = np.zeros((frequency.size, distance.size), dtype=complex)
    receivers = np.zeros((frequency.size, len(model.receivers), distance.size), dtype=complex)
    stats = {"bands": [], "wavenumbers": np.zeros(frequency.size, dtype=int),
             "solves": np.zeros(frequency.size, dtype=int)}
    bands = settings.bands(frequency)
    workers = settings.workers if client is None else max(1, len(client.scheduler_info()["workers"]))
    plan = estimate_sweep(model, frequency, settings, workers=workers)
    # a long run says what it will cost before it starts, at a level the scripts show by default
    logger.log(logging.WARNING if plan.seconds > 600 else logging.INFO, "estimate of the %s", plan.summary())
    check_sweep_memory(plan, limit_bytes=memory_limit_bytes)
    weight = {b.lower_hz: b.seconds / b.frequencies for b in plan.bands}  # estimated s per frequency
    store = None if checkpoint_dir is None else _BandStore(checkpoint_dir, model, settings, frequency)
    done = [] if store is None else [(indices, store.load(lower, upper, indices)) for lower, upper, indices in bands]
    done = [(indices, result) for indices, result in done if result is not None]
    if done:
        logger.info("2.5D sweep: resuming, %d of %d bands already done (%s)", len(done), len(bands), checkpoint_dir)
    finished = {float(frequency[indices[0]]) for indices, _ in done}
    bands = [b for b in bands if float(frequency[b[2][0]]) not in finished]
    in_process = client is None and (settings.workers == 1 or len(bands) <= 1 or _inside_dask_worker())
    bar = tqdm(total=sum(b.seconds for b in plan.bands), desc="2.5D FRF", disable=not progress,
               initial=sum(weight[float(frequency[i[0]])] * i.size for i, _ in done),
               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s of estimated work [{elapsed}<{remaining}]")
    for indices, (band_invert, band_receivers, wavenumbers, solves, band_stats) in done:
        invert[indices], receivers[indices] = band_invert, band_receivers
        stats["wavenumbers"][indices], stats["solves"][indices] = wavenumbers, solves
        stats["bands"].append(band_stats)
    if not bands:
        results = (item for item in ())  # a generator: closing() below closes it
    elif in_process:
        results = ((indices, _solve_band(model, settings, lower, upper, frequency[indices],
                                         lambda n, w=weight[lower]: _advance(bar, n * w)))
                   for lower, upper, indices in bands)
    elif client is not None:
        results = _dask_bands(client, model, settings, bands, frequency)
    else:
        results = _local_cluster_bands(min(settings.workers, len(bands)), model, settings, bands, frequency)
    with bar, contextlib.closing(results):  # closing: a failed band cancels the others at once
        for indices, (band_invert, band_receivers, wavenumbers, solves, band_stats) in results:
            invert[indices], receivers[indices] = band_invert, band_receivers
            stats["wavenumbers"][indices], stats["solves"][indices] = wavenumbers, solves
            stats["bands"].append(band_stats)
            if store is not None:
                store.save(indices, band_invert, band_receivers, wavenumbers, solves, band_stats)
            if not in_process:  # a Dask task reports its band when it is done
                _advance(bar, weight[float(frequency[indices[0]])] * indices.size)
    stats["bands"].sort(key=lambda b: b["lower_hz"])
    return SectionFRF(frequency, distance, invert, receivers, stats)


def _advance(bar, seconds: float) -> None:
    """Advance the progress bar by estimated seconds of work, never past its total (the bands'
    shares add up to it only to rounding)."""
    bar.update(min(seconds, max(bar.total - bar.n, 0.0)))


class _BandStore:
    """Finished bands of one sweep on disk (see ``checkpoint_dir`` of `compute_section_frf`)."""

    def __init__(self, folder, model: SectionModel, settings: Fem25dSettings, frequency: np.ndarray):
        from pathlib import Path

        self.folder = Path(folder)
        self.frequency = frequency
        self.request = hashlib.sha256(f"{model!r}|{settings!r}".encode()).hexdigest()

    def _path(self, indices: np.ndarray):
        f = self.frequency[indices]
        digest = hashlib.sha256(self.request.encode() + np.ascontiguousarray(f).tobytes()).hexdigest()[:16]
        return self.folder / f"band_{f[0]:g}-{f[-1]:g}Hz_{digest}.npz"

    def load(self, lower: float, upper: float, indices: np.ndarray):
        from mesh.atomic import array_digest

        path = self._path(indices)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = [data[k] for k in ("invert", "receivers", "wavenumbers", "solves")]
                stats, checksum = json.loads(str(data["stats"])), str(data["sha256"])
            if checksum != array_digest(*arrays):
                raise ValueError("its arrays do not match their SHA-256")
        except Exception as error:  # noqa: BLE001 -- a truncated zip raises any of several errors
            logger.warning("2.5D band checkpoint %s is damaged (%s): solving the band again", path, error)
            path.unlink(missing_ok=True)
            return None
        return (*arrays, stats)

    def save(self, indices, invert, receivers, wavenumbers, solves, stats) -> None:
        from mesh.atomic import array_digest, atomic_path

        self.folder.mkdir(parents=True, exist_ok=True)
        arrays = [np.asarray(a) for a in (invert, receivers, wavenumbers, solves)]
        with atomic_path(self._path(indices)) as temporary:
            np.savez(temporary, invert=arrays[0], receivers=arrays[1], wavenumbers=arrays[2], solves=arrays[3],
                     stats=json.dumps(stats, default=lambda value: value.item()), sha256=array_digest(*arrays))


def _inside_dask_worker() -> bool:
    """True in a Dask task (e.g. one value of a parameter study): its sweep runs in place, since
    the cluster's cores are already busy and a worker process may not start a cluster of its own."""
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return False
    return True


def _dask_bands(client, model: SectionModel, settings: Fem25dSettings, bands, frequency: np.ndarray):
    """Solve ``bands`` as Dask tasks; yield ``(indices, band result)`` as each finishes.

    The section model is scattered to every worker once; each task meshes and assembles its own
    band (nothing else is shared between bands). Higher bands have finer meshes and cost more, so
    they are submitted first and with the higher priority: they start first, and the cheap low
    bands fill in around them.
    """
    from distributed import as_completed

    shared = client.scatter(model, broadcast=True, hash=False)
    run = uuid.uuid4().hex[:8]
    futures = {client.submit(_solve_band, shared, settings, lower, upper, frequency[indices],
                             priority=rank, key=f"fem25d-band-{lower:g}-{upper:g}Hz-{run}"): indices
               for rank, (lower, upper, indices) in reversed(list(enumerate(bands)))}
    logger.info("2.5D sweep: %d bands as Dask tasks on %d workers", len(futures),
                len(client.scheduler_info()["workers"]))
    try:
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        client.cancel(list(futures))
        client.cancel([shared])


def _local_cluster_bands(workers: int, model: SectionModel, settings: Fem25dSettings, bands, frequency):
    """`_dask_bands` on a local cluster of ``workers`` single-threaded processes, closed afterwards."""
    from distributed import Client

    from coupling.distributed import local_cluster

    with local_cluster(workers) as cluster, Client(cluster) as client:
        yield from _dask_bands(client, model, settings, bands, frequency)


def _direct_sweep(operators, solver, k: np.ndarray, omega: float):
    """Footprint and receiver responses with one factorisation per wavenumber."""
    a = np.empty(k.size, dtype=complex)
    r = np.empty((operators.receivers.shape[0], k.size), dtype=complex)
    for j, kj in enumerate(k):
        solver.factor(operators.values(kj, omega, upper=solver.takes_upper))
        u = solver.solve(operators.load)
        a[j] = operators.footprint_average @ u
        r[:, j] = operators.receivers @ u
    return a, r, k.size


def band_pml(model: SectionModel, settings: Fem25dSettings, geometry: SectionGeometry,
             lower_hz: float) -> PerfectlyMatchedLayer:
    """The PML of a band whose lowest frequency is ``lower_hz``.

    Its stretch length: ``settings.pml_stretch_wavelengths`` P wavelengths of the fastest soil at
    ``lower_hz`` if set; else the weakest stretch whose estimated reflection ``exp(-2 q ell)`` of
    the least absorbed wave that shapes the FRF meets ``settings.pml_reflection_tolerance``
    (:func:`~fem.fem25d.pml.stretch_length_for_reflection`). That wave travels nearly along the
    axis, ``k`` close to the slowest soil's ``k_S``, where its in-section wavenumber ``q`` is
    smallest: at least ``sqrt(2 xi) k_S`` through the damping, and structure in ``k`` finer than
    ``1 / max_distance_m`` does not show at the dataset's distances (``|q| >= sqrt(2 k_S / d_max)``
    there); at low frequency, where ``k_S d_max`` is small, every wave that matters has
    ``|q| ~ k_S``. So ``q = k_S min(1, max(sqrt(2 xi), sqrt(2 / (k_S d_max))))``.
    """
    fastest = max(m.p_wave_speed_m_s for m in model.layers)
    if settings.pml_stretch_wavelengths is not None:
        stretch = settings.pml_stretch_wavelengths * fastest / lower_hz
    else:
        k_s = 2 * math.pi * lower_hz / min(m.shear_wave_speed_m_s for m in model.layers)
        xi = max(min(m.damping_ratio for m in model.layers), 0.005)
        q = k_s * min(1.0, max(math.sqrt(2 * xi), math.sqrt(2 / (k_s * settings.max_distance_m))))
        stretch = stretch_length_for_reflection(settings.pml_reflection_tolerance, q)
    return section_pml(geometry, stretch)  # no PML above a free surface


def _solve_band(model: SectionModel, settings: Fem25dSettings, lower: float, upper: float,
                frequency: np.ndarray, tick=None):
    """One band: mesh, PML, operators, analysis, then every frequency of the band.

    Returns ``(invert, receivers, wavenumbers, solves, stats)`` for the band's frequencies.
    A module-level function so that Dask workers can run bands side by side; BLAS and MKL
    threads are limited to ``settings.threads`` meanwhile (:mod:`fem._threads`).
    """
    with limited_threads(settings.threads):
        return _solve_band_unlimited(model, settings, lower, upper, frequency, tick)


class _BandSection:
    """A band's meshed section, operators and solver: the transformed FRFs of one frequency at a time."""

    def __init__(self, model: SectionModel, settings: Fem25dSettings, upper: float, pml: PerfectlyMatchedLayer,
                 *, pml_refinement: float = 1.0):
        geometry = section_geometry(model, settings)
        self.model, self.settings = model, settings
        self.section = build_section(geometry, element_size_function(model, settings, upper,
                                                                     pml_refinement=pml_refinement))
        self.operators = assemble_operators(self.section, _materials(model, geometry), model, pml,
                                            order=settings.element_order)
        self.solver = make_solver(self.operators.pattern, settings.solver)
        self.basis = (ReducedBasis(self.operators, self.solver, max_size=settings.reduced_max_size)
                      if settings.wavenumber_solver == "reduced" else None)
        self.n_solves = 0  # sparse factorisations so far
        layers = model.layers
        self._grid = dict(shear_speeds_m_s=[m.shear_wave_speed_m_s for m in layers],
                          p_speeds_m_s=[m.p_wave_speed_m_s for m in layers],
                          damping_ratio=min(m.damping_ratio for m in layers),
                          footprint_length_m=model.footprint_length_m,
                          receiver_distance_m=receiver_reach_m(model, geometry) + geometry.footprint_half_width_m,
                          sampling=settings.sampling)

    def integrands(self, k: np.ndarray, omega: float) -> np.ndarray:
        """Rows: ``sinc^2 a(k)`` (invert) and ``sinc r(k)`` per receiver, at wavenumbers ``k``."""
        if self.basis is not None:
            before = self.basis.n_solves
            a, r = self.basis.sweep(k, omega, tolerance=self.settings.reduced_tolerance)
            self.n_solves += self.basis.n_solves - before
        else:
            a, r, n = _direct_sweep(self.operators, self.solver, k, omega)
            self.n_solves += n
        load = sinc(0.5 * k * self.model.footprint_length_m)
        return np.vstack([load**2 * a, load * r])

    def transform(self, f: float):
        """``(k, transformed, report)`` at ``f`` Hz: every wavenumber evaluated, the FRFs at the
        settings' distances, shape ``(nd, 1 + n_receivers)``, and the sampling's report."""
        omega = 2 * math.pi * f
        s = self.settings.sampling
        k, _, transformed, report = refine_for_transform(
            wavenumber_grid(omega, **self._grid), lambda k: self.integrands(k, omega), self.settings.distance_m,
            tolerance=s.transform_tolerance, floor=s.transform_floor, max_rounds=s.max_refinements)
        return k, transformed, report

    def transform_at(self, k: np.ndarray, f: float) -> np.ndarray:
        """The FRFs at ``f`` Hz from the samples ``k`` (no refinement), shape ``(nd, 1 + n_receivers)``."""
        return cosine_transform_weights(k, self.settings.distance_m) @ self.integrands(k, 2 * math.pi * f).T

    def release(self) -> None:
        self.solver.release()


#: The PML check's comparison mesh has PML elements this many times larger than the band's; a
#: refinement divides the band's PML elements by it.
PML_REFINEMENT_STEP = 1.5

#: Convergence order of the FRFs in the PML's element size that the check's Richardson estimate
#: assumes, per element order: half an order below the nodal rate ``order + 1`` of Lagrange
#: elements, so that the estimate errs high. Measured for P2 on Turin's 17-32 and 271-300 Hz bands
#: (three meshes, PML elements 1.5x apart): 2.85 and 2.79 (docs/fem25d.md, "The PML check").
PML_CONVERGENCE_ORDER = {1: 1.5, 2: 2.5, 3: 3.5}


def pml_error_ratio(coarse: np.ndarray, fine: np.ndarray, settings: Fem25dSettings, *,
                    of_coarse: bool = False) -> float:
    """The PML check's estimated error of ``fine`` (or of ``coarse``) over its tolerance.

    ``coarse`` and ``fine`` are FRFs of meshes whose PML elements are :data:`PML_REFINEMENT_STEP`
    times apart. Richardson's estimate of the error of the finer is ``|coarse - fine| / (step^p - 1)``,
    of the coarser ``step^p`` times that, ``p`` from :data:`PML_CONVERGENCE_ORDER`. It is taken
    relative to ``max(|u|, transform_floor * max_d |u|)`` of the estimated FRFs ``u``, over
    distances and outputs (the columns), as the transform's own control measures its error, so a
    far receiver is judged at its own level, and divided by ``pml_tolerance``."""
    growth = PML_REFINEMENT_STEP ** PML_CONVERGENCE_ORDER[settings.element_order]
    level = np.abs(coarse if of_coarse else fine)
    scale = np.maximum(level, settings.sampling.transform_floor * level.max(axis=0, keepdims=True))
    error = np.abs(coarse - fine) / (growth - 1) * (growth if of_coarse else 1.0)
    return float(np.max(error / np.where(scale > 0, scale, 1.0)) / settings.pml_tolerance)


def _checked_band_section(model, settings, upper, pml, top_hz):
    """The band's section whose PML is resolved at the band's highest frequency ``top_hz``.

    The PML's discretisation error is measured, not assumed, from the top frequency solved on
    meshes whose PML elements are :data:`PML_REFINEMENT_STEP` times apart, **at the same
    wavenumbers** (so the sampling's error cancels), by Richardson's estimate
    (:func:`pml_error_ratio`):

    1. the band's mesh against one of larger PML elements (fewer unknowns): if the band's mesh
       is within ``pml_tolerance`` at every distance and output, it is kept;
    2. if not, a mesh of PML elements that many times smaller is solved. The coarser mesh of step
       1 can lie outside the asymptotic range, where the estimate runs high, so the band's mesh is
       judged again from this finer pair and kept if it passes. Otherwise the finer mesh becomes
       the band's, judged by the same pair, and refined in turn if it fails: at most
       ``pml_max_refinements`` refinements, with a warning if the last mesh fails.

    Returns ``(section, top, check)``: ``top`` the ``(k, transformed, report)`` of ``top_hz``
    (``None`` without a check, ``pml_max_refinements = 0``), ``check`` a dict of the refinement,
    the kept mesh's estimated error ratio and the check's factorisations; the unused sections are
    released.
    """
    current = _BandSection(model, settings, upper, pml)
    refinement, ratio, check_solves = 1.0, math.nan, 0
    if not settings.pml_max_refinements:  # no check: the band's frequencies in order, as before it
        return current, None, {"pml_refinement": refinement, "pml_error_ratio": ratio, "pml_check_solves": 0}
    try:
        top = current.transform(top_hz)
        coarser = _BandSection(model, settings, upper, pml, pml_refinement=1 / PML_REFINEMENT_STEP)
        try:
            ratio = pml_error_ratio(coarser.transform_at(top[0], top_hz), top[1], settings)
            check_solves += coarser.n_solves
        finally:
            coarser.release()
        for _ in range(settings.pml_max_refinements):
            if ratio <= 1:
                break
            finer = _BandSection(model, settings, upper, pml, pml_refinement=refinement * PML_REFINEMENT_STEP)
            try:
                values = finer.transform_at(top[0], top_hz)
                kept = pml_error_ratio(top[1], values, settings, of_coarse=True)
                if kept > 1:  # the finer mesh becomes the band's
                    ratio = pml_error_ratio(top[1], values, settings)
                    top = finer.transform(top_hz)
            except BaseException:
                finer.release()
                raise
            if kept <= 1:  # the band's mesh passes after all
                ratio = kept
                check_solves += finer.n_solves
                finer.release()
                break
            check_solves += current.n_solves
            current.release()
            current, refinement = finer, refinement * PML_REFINEMENT_STEP
    except BaseException:
        current.release()
        raise
    if ratio > 1:
        logger.warning("band up to %.0f Hz: after %d refinements the PML still changes the FRFs at %.0f Hz by "
                       "%.2g times pml_tolerance; raise pml_max_refinements or pml_elements",
                       upper, settings.pml_max_refinements, top_hz, ratio)
    return current, top, {"pml_refinement": refinement, "pml_error_ratio": ratio, "pml_check_solves": check_solves}


def _solve_band_unlimited(model, settings, lower, upper, frequency, tick):
    start = time.perf_counter()
    geometry = section_geometry(model, settings)
    pml = band_pml(model, settings, geometry, lower)
    top_hz = float(frequency.max())
    band, top, check = _checked_band_section(model, settings, upper, pml, top_hz)
    setup = time.perf_counter() - start
    distance = settings.distance_m
    invert = np.zeros((frequency.size, distance.size), dtype=complex)
    receivers = np.zeros((frequency.size, len(model.receivers), distance.size), dtype=complex)
    wavenumbers = np.zeros(frequency.size, dtype=int)
    solves = np.zeros(frequency.size, dtype=int)
    refinement = []  # (bisection rounds, estimated transform error / tolerance) per frequency
    try:
        for i, f in enumerate(frequency):
            before = band.n_solves
            k, transformed, report = top if top is not None and f == top_hz else band.transform(f)
            solves[i] = band.n_solves - before
            invert[i] = transformed[:, 0]
            receivers[i] = transformed[:, 1:].T
            wavenumbers[i] = k.size
            refinement.append((report.rounds, report.error_ratio))
            if tick is not None:
                tick(1)
    finally:
        band.release()
    # the top frequency's factorisations, and the PML check's, were made before the loop
    solves[np.flatnonzero(frequency == top_hz)] += band.n_solves - int(solves.sum()) + check["pml_check_solves"]
    stats = {"lower_hz": lower, "upper_hz": upper, "n_dofs": band.operators.n_dofs,
             "n_elements": band.section.n_elements, "setup_s": setup, "seconds": time.perf_counter() - start,
             "solver": band.solver.name, "refinement_rounds": [r for r, _ in refinement],
             "transform_error_ratio": [e for _, e in refinement], **check}
    logger.info("band %.0f-%.0f Hz: %d unknowns (PML refined %.2gx), %.1f s", lower, upper,
                band.operators.n_dofs, check["pml_refinement"], stats["seconds"])
    return invert, receivers, wavenumbers, solves, stats


def compute_soil_frf(site: Mapping, frequency_hz, *, settings: Fem25dSettings | None = None, client=None,
                     progress: bool = True, checkpoint_dir=None, memory_limit_bytes: float | None = None):
    """The 2.5D soil FRF dataset of a site, as a :class:`coupling.soil_frf.SoilFRF`.

    Parameters
    ----------
    site : mapping
        The parsed site file (e.g. ``tomllib.load(open("sites/turin.toml", "rb"))``).
    frequency_hz : array_like, shape (nf,)
        Frequencies (Hz), > 0, strictly increasing.
    settings : Fem25dSettings, optional
        Numerical settings.
    client : distributed.Client, optional
        Solve the bands on this Dask cluster (see `compute_section_frf`).
    progress : bool, default: True
        A progress bar over frequencies.
    checkpoint_dir : str or Path, optional
        Keep finished bands there and resume from them (see `compute_section_frf`).
    memory_limit_bytes : float, optional
        The memory guard's limit (see `compute_section_frf`).

    Returns
    -------
    coupling.soil_frf.SoilFRF
        ``attrs["model"] == "fem2.5d"``.
    """
    settings = settings or Fem25dSettings()
    model = SectionModel.from_site(site)
    result = compute_section_frf(model, frequency_hz, settings=settings, client=client, progress=progress,
                                 checkpoint_dir=checkpoint_dir, memory_limit_bytes=memory_limit_bytes)
    return to_soil_frf(result, model, settings, site_name=str(site.get("name", "")))


def _json_number(value: float):
    """``value`` rounded for a JSON attribute, ``None`` for NaN (JSON has no NaN)."""
    return None if not math.isfinite(value) else round(float(value), 4)


def to_soil_frf(result: SectionFRF, model: SectionModel, settings: Fem25dSettings, *, site_name: str = ""):
    """Wrap a :class:`SectionFRF` as the FRF dataset, with provenance attributes."""
    from coupling.soil_frf import SoilFRF

    bands = result.stats["bands"]
    attrs = {
        "model": "fem2.5d",
        "site": site_name,
        "mesh": "; ".join(f"{b['lower_hz']:g}-{b['upper_hz']:g} Hz: P{settings.element_order}, {b['n_dofs']} dofs"
                          + (f", PML elements {b['pml_refinement']:g}x finer"
                             if b.get("pml_refinement", 1.0) > 1 else "") for b in bands),
        "solver": bands[0]["solver"] if bands else "",
        "wavenumbers_per_frequency": f"{int(result.stats['wavenumbers'].min())}-{int(result.stats['wavenumbers'].max())}",
        "factorisations": str(int(result.stats["solves"].sum())),
        "wavenumber_solver": settings.wavenumber_solver,
        "damping": "hysteretic",
        "timings": json.dumps({f"{b['lower_hz']:g}-{b['upper_hz']:g} Hz": {
            "dofs": b["n_dofs"], "setup_s": round(b["setup_s"], 3), "seconds": round(b["seconds"], 3),
            **({"pml_refinement": b["pml_refinement"], "pml_error_ratio": _json_number(b["pml_error_ratio"])}
               if math.isfinite(b.get("pml_error_ratio", math.nan)) else {})} for b in bands}),
    }
    if model.surface_y_m is not None:  # the section's drawing for the surface figures (coupling.prediction)
        attrs["surface_y_m"] = repr(float(model.surface_y_m))
        attrs["interfaces_y_m"] = " ".join(repr(float(y)) for y in model.interfaces_y_m)
        if model.has_tunnel:
            attrs["tunnel_inner_radius_m"] = repr(float(model.inner_radius_m))
            attrs["lining_thickness_m"] = repr(float(model.lining_thickness_m))
    return SoilFRF(
        frequency_hz=result.frequency_hz,
        distance_m=result.distance_m,
        invert_m_per_n=result.invert_m_per_n,
        receiver_names=tuple(r.name for r in model.receivers),
        receiver_xy_m=np.array([[r.x_m, r.y_m] for r in model.receivers]).reshape(-1, 2),
        receiver_m_per_n=result.receiver_m_per_n,
        attrs=attrs,
    )
