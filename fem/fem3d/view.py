"""A 3D view of the quarter model coloured by the response to the unit pad load at one frequency.

`response_displacement` solves the 3D model of a site at chosen frequencies of one band (the mesh
of the band that holds them, the site's damping and solver, the unit vertical load spread over
the pad footprint) and returns the complex displacement at the mesh vertices; `response_field`
is its vertical amplitude at one frequency. `save_response_picture` renders that off-screen with
pyvista (imported only here) on the boundary of the quarter model: the symmetry faces show the
field in the soil, the inner lining surface the field at the invert. `write_response_file`
writes the fields for ParaView through meshio (``.vtu``, or ``.xdmf``): per frequency the
amplitude and phase of each displacement component and the vertical level in dB, with the
mesh's cell fields (material, absorbing depth, region).

The solve costs one factorisation of the band's operator (minutes and a few GB for the Turin
60 Hz band: `docs/fem.md`), so the main job draws this view only on request
(``predict_site.py --view-3d-hz F``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..settings import FemSettings
from .loads import footprint_load
from .model import HarmonicModel

__all__ = ["response_displacement", "response_field", "save_response_picture",
           "write_response_file"]

logger = logging.getLogger(__name__)


def response_displacement(site: dict, frequencies_hz, *,
                          mesh_cache_dir: str | Path | None = None):
    """The site's 3D mesh and the complex displacement (m/N) at its vertices, per frequency.

    Parameters
    ----------
    site : dict
        The parsed site file.
    frequencies_hz : float or sequence of float
        Frequencies (Hz) inside the site's ``[fem]`` range and in one of its bands (one mesh).
    mesh_cache_dir : str or Path, optional
        Passed to ``mesh.build`` (default: the mesh package's own cache).

    Returns
    -------
    (TunnelMesh, ndarray)
        The mesh and ``u`` of shape ``(nf, nvertices, 3)``, FEM axes (x, y up, z), per newton of
        downward force: one factorisation per frequency.
    """
    import mesh as mesh_pkg

    settings = FemSettings.from_site(site)
    frequencies = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if frequencies.ndim != 1 or frequencies.size == 0:
        raise ValueError(f"frequencies_hz must be one frequency or a list of them (Hz), got {frequencies_hz!r}")
    for f in frequencies:
        if not settings.frequency_min_hz <= f <= settings.frequency_max_hz:
            raise ValueError(f"frequency_hz must lie in the site's [fem] range [{settings.frequency_min_hz:g}, "
                             f"{settings.frequency_max_hz:g}] Hz, got {f:g}")
    # The mesh of the sweep's band that holds the frequencies (same f_max and lowest frequency,
    # so the same mesh-cache entry as `fem.fem3d.sweep`).
    bands = [(e, m) for e, m in settings.bands()]
    chosen = {next(i for i, (e, _) in enumerate(bands) if f <= e + 1e-9) for f in frequencies}
    if len(chosen) != 1:
        edges = ", ".join(f"{e:g}" for e, _ in bands)
        raise ValueError(f"frequencies_hz {frequencies.tolist()} fall in {len(chosen)} [fem] bands (upper "
                         f"edges {edges} Hz); each band has its own mesh: choose frequencies of one band")
    edge, members = bands[chosen.pop()]
    lower = min(float(frequencies.min()), float(members[0]))
    domain = mesh_pkg.TunnelDomain.from_site(site)
    mesh_settings = mesh_pkg.MeshSettings.from_site(site)
    tm = mesh_pkg.build(domain, float(edge), settings=mesh_settings, band_min_hz=lower,
                        **({} if mesh_cache_dir is None else {"cache_dir": mesh_cache_dir}))
    model = HarmonicModel.from_mesh(tm, order=mesh_settings.element_order, damping=settings.damping_model,
                                    solver=settings.solver, precision=settings.precision)
    out = np.empty((frequencies.size, tm.skfem.nvertices, 3), dtype=complex)
    try:
        load = footprint_load(tm.skfem, model.element, model.dofs, tm.boundaries["footprint"])
        for i, f in enumerate(frequencies):
            u = model.solve(float(f), load)
            for c in range(3):
                out[i, :, c] = u[model.dofs.nodal_dofs[c]]
            logger.info("3D view: %g Hz on %d nodes, max |u_y| %.3g m/N", f, tm.skfem.nvertices,
                        np.abs(out[i, :, 1]).max())
    finally:
        model.close()
    return tm, out


def response_field(site: dict, frequency_hz: float, *, mesh_cache_dir: str | Path | None = None):
    """The site's 3D mesh and the vertical displacement amplitude (m/N) at its nodes.

    Parameters
    ----------
    site : dict
        The parsed site file.
    frequency_hz : float
        Frequency (Hz), inside the site's ``[fem]`` frequency range.
    mesh_cache_dir : str or Path, optional
        Passed to ``mesh.build`` (default: the mesh package's own cache).

    Returns
    -------
    (TunnelMesh, ndarray)
        The mesh and ``|u_y|`` per newton of downward force at its vertices.
    """
    tm, u = response_displacement(site, float(frequency_hz), mesh_cache_dir=mesh_cache_dir)
    return tm, np.abs(u[0, :, 1])


def write_response_file(tm, frequencies_hz, displacement_m_per_n: np.ndarray, path: str | Path) -> Path:
    """Write the response fields on the 3D mesh for ParaView (meshio; ``.vtu`` or ``.xdmf``).

    Point fields per frequency ``F`` (formatted ``%g``): ``u_amplitude_m_per_n_FHz`` and
    ``u_phase_deg_FHz`` (3 components each, FEM axes x, y up, z; phase of ``exp(+i omega t)``),
    and ``u_y_level_db_re_1m_per_n_FHz``; the mesh's cell fields ``material``,
    ``absorbing_depth_m`` and ``region`` (`mesh.export`).

    Parameters
    ----------
    tm : TunnelMesh
    frequencies_hz : sequence of float, length nf
    displacement_m_per_n : complex ndarray, shape (nf, nvertices, 3)
        As from `response_displacement`.
    path : str or Path
        Output file; the suffix chooses the format.

    Returns
    -------
    Path
    """
    import meshio

    from mesh.export import to_meshio

    path = Path(path)
    if path.suffix not in (".vtu", ".xdmf"):
        raise ValueError(f"path suffix {path.suffix!r} is invalid for a response file: use .vtu or .xdmf")
    frequencies = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    u = np.asarray(displacement_m_per_n)
    expected = (frequencies.size, tm.skfem.nvertices, 3)
    if u.shape != expected:
        raise ValueError(f"displacement_m_per_n must have shape {expected} (frequencies, vertices, "
                         f"components), got {u.shape}")
    out = to_meshio(tm)
    for f, field in zip(frequencies, u):
        tag = f"{f:g}Hz"
        out.point_data[f"u_amplitude_m_per_n_{tag}"] = np.abs(field)
        out.point_data[f"u_phase_deg_{tag}"] = np.degrees(np.angle(field))
        out.point_data[f"u_y_level_db_re_1m_per_n_{tag}"] = 20 * np.log10(
            np.maximum(np.abs(field[:, 1]), 1e-30))
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, out, file_format={".vtu": "vtu", ".xdmf": "xdmf"}[path.suffix])
    return path


def save_response_picture(tm, amplitude_m_per_n: np.ndarray, frequency_hz: float, path: str | Path, *,
                          window_size: tuple[int, int] = (1600, 900), dynamic_range_db: float = 60.0) -> Path:
    """Render the quarter model's boundary coloured by the response level, off-screen, to PNG.

    Parameters
    ----------
    tm : TunnelMesh
        The mesh of `response_field`.
    amplitude_m_per_n : ndarray, shape (nvertices,)
        ``|u_y|`` at the vertices (m/N).
    frequency_hz : float
        For the title (Hz).
    path : str or Path
        Output PNG.
    window_size : (int, int), default: (1600, 900)
    dynamic_range_db : float, default: 60
        The colour scale spans this many dB below the maximum.

    Returns
    -------
    Path
    """
    import pyvista as pv

    amplitude = np.asarray(amplitude_m_per_n, dtype=float)
    mesh = tm.skfem
    if amplitude.shape != (mesh.nvertices,):
        raise ValueError(f"amplitude_m_per_n must hold one value per vertex ({mesh.nvertices}), got {amplitude.shape}")
    level = 20.0 * np.log10(np.maximum(amplitude, amplitude.max() * 10 ** (-dynamic_range_db / 20)))
    cells = np.hstack([np.full((mesh.nelements, 1), 4), mesh.t.T]).ravel()
    grid = pv.UnstructuredGrid(cells, np.full(mesh.nelements, pv.CellType.TETRA), mesh.p.T)
    grid.point_data["level_db"] = level
    surface = grid.extract_surface(algorithm="dataset_surface")
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    plotter.add_mesh(surface, scalars="level_db", cmap="viridis",
                     clim=(level.max() - dynamic_range_db, level.max()),
                     scalar_bar_args={"title": "|u_y| (dB re 1 m/N)"})
    plotter.add_text(f"vertical receptance to a unit pad load at the invert, {frequency_hz:g} Hz\n"
                     f"quarter model: symmetry faces x = 0 and z = 0, {mesh.nvertices} nodes",
                     font_size=10)
    plotter.view_vector((1.0, 0.6, -1.4), viewup=(0.0, 1.0, 0.0))
    plotter.reset_camera()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    plotter.screenshot(str(path))
    plotter.close()
    return path
