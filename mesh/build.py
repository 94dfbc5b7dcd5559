"""Build (or load from the cache) the meshes: :func:`build` for the tunnel, :func:`build_full_space`
for the no-tunnel validation domain.

Every input is checked and the whole plan (:class:`~mesh.geometry.Layout` and
:class:`~mesh.sizing.SizeRule`) is made before Gmsh starts. Gmsh then builds the OCC geometry,
the physical groups and a single ``MathEval`` background size field
(:class:`~mesh.sizing.SizeField`; sizes from points, curvature and boundaries are switched off
so that the field alone decides), meshes in 3D (HXT by default: 5.1M tetrahedra in 14 s here
where the default algorithm took 272 s) and writes ``mesh.msh``. That file is read back through
meshio, for a fresh mesh exactly as for a cached one, so both paths hand over the same object.
Gmsh writes only elements that belong to physical groups, so every volume is in one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from . import _validate as v
from . import cache as _cache
from .geometry import Layout, build_geometry
from .lining import bending_wavelength_m, constrain_lining, lining_grid
from .params import ALGORITHMS_3D, FullSpaceDomain, MeshSettings, TunnelDomain
from .report import (MeshReport, RegionEdges, edge_lengths, over_bound_note, radius_ratio,
                     tet_volumes)
from .sizing import SizeField, SizeRule, absorbing_thickness, size_rule
from .structured import grid_axes, structured_meshio
from .tunnel_mesh import TunnelMesh, from_meshio

__all__ = ["build", "build_full_space", "plan_tunnel", "plan_full_space", "load"]

logger = logging.getLogger(__name__)


def _check_band(f_max_hz, band_min_hz):
    f_max_hz = v.positive("f_max_hz", f_max_hz, "Hz")
    if band_min_hz is not None:
        band_min_hz = v.in_range("band_min_hz", band_min_hz, "Hz", 0.0, f_max_hz, low_open=True)
    return f_max_hz, band_min_hz


def _check_absorbing(thickness: float, rule: SizeRule) -> None:
    if thickness < rule.bound_m:
        raise ValueError(
            f"absorbing_thickness_m = {thickness:g} m is invalid: thinner than one element; must "
            f"be >= the element size bound {rule.bound_m:.4g} m at f_max = {rule.f_max_hz:g} Hz")


def _check_interface(y: float, radius: float, what: str) -> None:
    if abs(abs(y) - radius) < 1e-3 * radius:
        raise ValueError(f"soil interface bottom_y_m = {y} m is invalid: it touches the {what} "
                         f"(|y| = {radius:g} m), a degenerate geometry; move it by a few mm")


def plan_tunnel(domain: TunnelDomain, f_max_hz: float, *, settings: MeshSettings,
                band_min_hz: float | None = None) -> tuple[Layout, SizeRule]:
    """Check the inputs and lay out the tunnel model, without starting Gmsh.

    Parameters and errors as for :func:`build`.
    """
    if not isinstance(domain, TunnelDomain):
        raise TypeError(f"domain must be a TunnelDomain, got {type(domain).__name__}")
    if not isinstance(settings, MeshSettings):
        raise TypeError(f"settings must be a MeshSettings, got {type(settings).__name__}")
    f_max_hz, band_min_hz = _check_band(f_max_hz, band_min_hz)
    tunnel, soil, extent = domain.tunnel, domain.soil, domain.extent
    ri, ro = tunnel.inner_radius_m, tunnel.outer_radius_m

    def rule_for(layers) -> SizeRule:
        return size_rule(
            f_max_hz, slowest_shear_wave_speed_m_s=min(soil.layers[i].shear_wave_speed_m_s for i in layers),
            settings=settings, lining_thickness_m=tunnel.lining_thickness_m,
            lining_bending_wavelength_m=bending_wavelength_m(tunnel.lining_material,
                                                             tunnel.lining_thickness_m, f_max_hz),
            footprint_half_sides_m=(0.5 * domain.footprint.length_m, 0.5 * domain.footprint.width_m))

    thickness = absorbing_thickness(
        extent.absorbing_thickness_m, cap_m=extent.absorbing_thickness_cap_m,
        fastest_wave_speed_m_s=max(l.material.pressure_wave_speed_m_s for l in soil.layers),
        band_min_hz=band_min_hz)
    rs = ro + extent.study_radial_m
    ra = rs + thickness
    for y in soil.interfaces_y_m:
        _check_interface(y, rs, "study-area boundary")
        _check_interface(y, ra, "outer cylinder")
    spans, present = [], []
    for i in range(len(soil.layers)):
        low, high = soil.layer_span_y_m(i)
        low, high = max(low, -ra), min(high, ra)
        if high > low:
            spans.append((low, high))
            present.append(i)
    layout = Layout("tunnel", ri, ro, rs, ra, extent.study_length_m,
                    extent.study_length_m + thickness, tuple(spans), tuple(present),
                    0.5 * domain.footprint.length_m, 0.5 * domain.footprint.width_m,
                    extent.absorbing, band_min_hz, extent.pml_design_frequency)
    rule = rule_for(present)
    _check_absorbing(thickness, rule)
    return layout, rule


def plan_full_space(domain: FullSpaceDomain, f_max_hz: float, *, settings: MeshSettings,
                    band_min_hz: float | None = None) -> tuple[Layout, SizeRule]:
    """Check the inputs and lay out the no-tunnel model, without starting Gmsh."""
    if not isinstance(domain, FullSpaceDomain):
        raise TypeError(f"domain must be a FullSpaceDomain, got {type(domain).__name__}")
    if not isinstance(settings, MeshSettings):
        raise TypeError(f"settings must be a MeshSettings, got {type(settings).__name__}")
    f_max_hz, band_min_hz = _check_band(f_max_hz, band_min_hz)
    vs = domain.material.shear_wave_speed_m_s
    rule = size_rule(f_max_hz, slowest_shear_wave_speed_m_s=vs, settings=settings)
    thickness = absorbing_thickness(domain.absorbing_thickness_m, cap_m=domain.absorbing_thickness_cap_m,
                                    fastest_wave_speed_m_s=domain.material.pressure_wave_speed_m_s,
                                    band_min_hz=band_min_hz)
    rs, ls = domain.study_radius_m, domain.study_length_m
    layout = Layout("full_space", 0.0, 0.0, rs, rs + thickness, ls, ls + thickness,
                    ((-(rs + thickness), rs + thickness),), (0,), absorbing=domain.absorbing,
                    band_min_hz=band_min_hz, pml_design_frequency=domain.pml_design_frequency)
    _check_absorbing(thickness, rule)
    return layout, rule


def build(domain: TunnelDomain, f_max_hz: float, *, settings: MeshSettings | None = None,
          band_min_hz: float | None = None,
          cache_dir: str | Path | None = _cache.DEFAULT_CACHE_DIR,
          threads: int = 1) -> TunnelMesh:
    """Mesh the quarter tunnel model for frequencies up to ``f_max_hz``.

    Parameters
    ----------
    domain : TunnelDomain
        Tunnel, soil layers, model extent, pad footprint (``TunnelDomain.from_site(site)``).
    f_max_hz : float
        Highest frequency the mesh serves, Hz (> 0); sets the element size.
    settings : MeshSettings, optional
        Size rule and Gmsh settings; default ``MeshSettings()``.
    band_min_hz : float, optional
        Lowest frequency the mesh serves, Hz, in (0, f_max_hz]; sets the ``"auto"`` absorbing
        thickness (without it: the cap).
    cache_dir : str or Path or None, default: "results/cache/mesh"
        Cache directory (relative to the working directory); ``None`` disables the cache.
    threads : int, default: 1
        Gmsh threads.

    Returns
    -------
    TunnelMesh

    Raises
    ------
    ValueError, TypeError
        For a bad input, naming it, before Gmsh runs: ``f_max_hz <= 0``, an absorbing zone
        thinner than one element, an interface touching a model surface; negative radii or
        overlapping layers are already rejected by the parameter classes.
    """
    settings = MeshSettings() if settings is None else settings
    layout, rule = plan_tunnel(domain, f_max_hz, settings=settings, band_min_hz=band_min_hz)
    if settings.soil_mesh == "structured":
        return _build_structured(layout, rule, settings, domain.materials)
    return _build(layout, rule, settings, domain.materials, cache_dir, threads)


def build_full_space(domain: FullSpaceDomain, f_max_hz: float, *,
                     settings: MeshSettings | None = None, band_min_hz: float | None = None,
                     cache_dir: str | Path | None = _cache.DEFAULT_CACHE_DIR,
                     threads: int = 1) -> TunnelMesh:
    """Mesh the no-tunnel validation domain (homogeneous full space, origin at the load).

    Same parameters and result fields as :func:`build`; ``boundaries`` has no ``tunnel_inner``
    or ``footprint``, ``invert_nodes`` are the nodes of the axis ``x = y = 0`` and
    ``load_node`` is the node at the origin.
    """
    settings = MeshSettings() if settings is None else settings
    if settings.soil_mesh != "unstructured":
        raise ValueError(f"mesh.soil_mesh = {settings.soil_mesh!r} is invalid for the no-tunnel validation domain: "
                         "it is meshed by Gmsh only; use soil_mesh = \"unstructured\"")
    layout, rule = plan_full_space(domain, f_max_hz, settings=settings, band_min_hz=band_min_hz)
    return _build(layout, rule, settings, domain.materials, cache_dir, threads)


def load(path: str | Path, *, layout: Layout, rule: SizeRule, materials) -> TunnelMesh:
    """Read a mesh directory written by :func:`build` (``mesh.msh`` and ``report.json``)."""
    import meshio

    path = Path(path)
    report = MeshReport.read_json(path / "report.json")
    msh = meshio.read(path / "mesh.msh", file_format="gmsh")
    return from_meshio(msh, layout=layout, rule=rule, materials=materials,
                       path=path / "mesh.msh", report=report)


@contextlib.contextmanager
def _gmsh_model(name: str, threads: int):
    """A fresh Gmsh model; initialises and finalises Gmsh only if it was not running.

    Gmsh shares the process's OpenMP runtime (libgomp) with MKL, and meshing with
    ``General.NumThreads`` leaves that runtime at Gmsh's thread count for the rest of the process,
    although ``omp_get_max_threads`` still reports the old one: PARDISO then factors on one core.
    Measured: Turin's 61-150 Hz 3D band, its mesh built in the same process, ran at 1.1 cores
    (361 s) against 1.75 cores (247 s) with the mesh read from the cache. So the runtime's thread
    count is set back on the way out (`threadpoolctl`).
    """
    import gmsh
    from threadpoolctl import ThreadpoolController

    openmp = ThreadpoolController().select(user_api="openmp").lib_controllers
    openmp_threads = [library.num_threads for library in openmp]
    started = not gmsh.isInitialized()
    if started:
        gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(name)
    gmsh.logger.start()
    try:
        gmsh.option.setNumber("General.NumThreads", threads)
        yield gmsh
    finally:
        for line in gmsh.logger.get():
            if line.startswith("Warning"):
                logger.warning("gmsh: %s", line)
            elif line.startswith("Error"):
                logger.error("gmsh: %s", line)
        gmsh.logger.stop()
        gmsh.model.remove()
        if started:
            gmsh.finalize()
        for library, count in zip(openmp, openmp_threads):
            library.set_num_threads(count)


def _gmsh_version() -> str:
    import gmsh

    return gmsh.__version__


def _build(layout: Layout, rule: SizeRule, settings: MeshSettings, materials, cache_dir,
           threads: int) -> TunnelMesh:
    threads = v.integer("threads", threads, minimum=1)
    key = _cache.cache_key(layout, rule, settings, _gmsh_version())
    hit = _cache.lookup(cache_dir, key)
    if hit is not None:
        tm = load(hit, layout=layout, rule=rule, materials=materials)
        tm.report.cached = True
        return tm

    root = Path(cache_dir) if cache_dir is not None else None
    if root is not None:
        root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix="metrovib-mesh-", dir=root))
    try:
        t0 = time.perf_counter()
        with _gmsh_model(f"metrovib-{layout.kind}", threads) as gmsh:
            grid = lining_grid(layout, rule) if layout.has_tunnel else None
            entities = build_geometry(gmsh, layout, lining=grid)
            if grid is not None:
                constrain_lining(gmsh, grid, layout,
                                 [t for n, tags in entities.volumes.items()
                                  if n.startswith("lining:") for t in tags])
            _physical_groups(gmsh, entities)
            field = gmsh.model.mesh.field.add("MathEval")
            gmsh.model.mesh.field.setString(field, "F", SizeField(rule, layout).expression)
            gmsh.model.mesh.field.setAsBackgroundMesh(field)
            for option in ("MeshSizeFromPoints", "MeshSizeFromCurvature",
                           "MeshSizeExtendFromBoundary"):
                gmsh.option.setNumber(f"Mesh.{option}", 0)
            gmsh.option.setNumber("Mesh.Algorithm3D", ALGORITHMS_3D[settings.algorithm_3d])
            gmsh.option.setNumber("Mesh.Binary", 1)
            t1 = time.perf_counter()
            logger.info("meshing %s for f_max %g Hz (target %.4f m)", layout.kind,
                        rule.f_max_hz, rule.target_m)
            gmsh.model.mesh.generate(3)
            t2 = time.perf_counter()
            gmsh.write(str(staging / "mesh.msh"))
        import meshio

        msh = meshio.read(staging / "mesh.msh", file_format="gmsh")
        tm = from_meshio(msh, layout=layout, rule=rule, materials=materials)
        report = _report(tm, settings, key, t1 - t0, t2 - t1, time.perf_counter() - t0)
        if root is None:  # nothing to keep: the mesh is in memory
            shutil.rmtree(staging, ignore_errors=True)
            return dataclasses.replace(tm, report=report)
        report.write_json(staging / "report.json")
        path = _cache.commit(staging, root, key)
        return dataclasses.replace(tm, report=report, path=path / "mesh.msh")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _build_structured(layout: Layout, rule: SizeRule, settings: MeshSettings, materials) -> TunnelMesh:
    """The polar grid of `mesh.structured` (numpy, a second or two: not cached)."""
    t0 = time.perf_counter()
    msh = structured_meshio(layout, rule)
    t1 = time.perf_counter()
    tm = from_meshio(msh, layout=layout, rule=rule, materials=materials)
    key = _cache.cache_key(layout, rule, settings, "structured")
    report = _report(tm, settings, key, 0.0, t1 - t0, time.perf_counter() - t0)
    report.notes[:] = [_grid_note(layout, rule)]
    return dataclasses.replace(tm, report=report)


def _grid_note(layout: Layout, rule: SizeRule) -> str:
    """The structured grid's largest spacings in the study soil against the bound."""
    radii, angles, lengths = grid_axes(layout, rule)
    study_r = radii[(radii >= layout.lining_outer_radius_m - 1e-9) & (radii <= layout.study_radius_m + 1e-9)]
    study_z = lengths[lengths <= layout.study_length_m + 1e-9]
    chord = 2.0 * layout.study_radius_m * np.sin(0.5 * np.diff(angles)).max()
    largest = max(np.diff(study_r).max(), np.diff(study_z).max(), chord)
    return (f"structured grid {len(radii)} x {len(angles)} x {len(lengths)} nodes (r, angle, z): largest study-soil "
            f"spacing {largest:.4g} m = {largest / rule.bound_m:.3f} x the bound {rule.bound_m:.4g} m (radial "
            f"{np.diff(study_r).max():.4g}, chord at the study radius {chord:.4g}, axial {np.diff(study_z).max():.4g} m); "
            "the tetrahedra's face and body diagonals (up to sqrt 3 x the spacing) are the longer edges above")


def _physical_groups(gmsh, entities) -> None:
    for dim, groups in ((3, entities.volumes), (2, entities.surfaces)):
        for name, tags in groups.items():
            if tags:
                gmsh.model.addPhysicalGroup(dim, tags, name=name)
    gmsh.model.addPhysicalGroup(1, entities.invert, name="invert")
    gmsh.model.addPhysicalGroup(0, [entities.load], name="load")


def _report(tm: TunnelMesh, settings: MeshSettings, key: str, geometry_s: float, mesh_s: float,
            total_s: float) -> MeshReport:
    """Measure ``tm`` against its rule (see :mod:`mesh.report`)."""
    mesh, layout, rule = tm.skfem, tm.layout, tm.rule
    points, tets = mesh.p.T, mesh.t.T
    field = SizeField(rule, layout)
    names = tm.subdomain_names
    regions, study_within, study_count = [], 0.0, 0
    selections = [("study soil", [n for n in names if n.endswith(":study")
                                  and not n.startswith("lining")], rule.bound_m)]
    if layout.has_tunnel:
        selections.append(("study lining", ["lining:study"], rule.lining_bound_m))
    selections.append(("absorbing", [n for n in names if n.endswith(":absorbing")], None))
    for label, group, bound in selections:
        elements = np.concatenate([mesh.subdomains[n] for n in group])
        lengths, midpoints = edge_lengths(points, tets[elements])
        target = field(midpoints)
        region = RegionEdges.measure(label, lengths, midpoints,
                                     target / rule.size_factor if bound is None else bound,
                                     target)
        regions.append(region)
        if bound is not None:
            study_within += region.fraction_within * region.edge_count
            study_count += region.edge_count
    volumes = tet_volumes(points, tets)
    quality = radius_ratio(points, tets)
    geometry = {"inner_radius_m": layout.inner_radius_m,
                "lining_outer_radius_m": layout.lining_outer_radius_m,
                "study_radius_m": layout.study_radius_m, "outer_radius_m": layout.outer_radius_m,
                "study_length_m": layout.study_length_m, "outer_length_m": layout.outer_length_m,
                "absorbing_thickness_m": layout.absorbing_thickness_m}
    notes = [n for n in (over_bound_note(r, settings.size_factor) for r in regions[:-1]) if n]
    return MeshReport(
        kind=layout.kind, f_max_hz=rule.f_max_hz, element_order=rule.element_order,
        elements_per_wavelength=rule.elements_per_wavelength, size_factor=rule.size_factor,
        slowest_shear_wave_speed_m_s=rule.slowest_shear_wave_speed_m_s, bound_m=rule.bound_m,
        node_count=int(mesh.nvertices), element_count=int(mesh.nelements),
        boundary_facets={k: int(len(f)) for k, f in tm.boundaries.items()},
        invert_node_count=int(len(tm.invert_nodes)), regions=regions,
        study_fraction_within=study_within / study_count,
        quality_min=float(quality.min()), quality_mean=float(quality.mean()),
        volumes_m3={n: float(volumes[mesh.subdomains[n]].sum()) for n in names},
        analytic_volumes_m3=layout.analytic_volumes_m3(), geometry=geometry,
        algorithm_3d=settings.algorithm_3d, gmsh_version=_gmsh_version(),
        geometry_time_s=geometry_s, mesh_time_s=mesh_s, total_time_s=total_s, key=key,
        notes=notes)
