"""The whole site file checked before any work starts: one call, every problem in one message.

Each package parses its own sections (``docs/interfaces.md``): `coupling.site.CouplingSite`,
`mesh.TunnelDomain`, `mesh.MeshSettings`, `mesh.receivers_from_site`, `fem.settings.FemSettings`;
each rejects unknown keys (naming the nearest valid one) and values outside their range (naming
the key, the value, the range and the unit). `check_site` runs them all -- a problem in one
section does not hide those of the others -- and adds what no single section can see:

* unknown top-level sections, with the nearest valid name;
* Poisson's ratios of soil and lining in (0, 0.5): the parameter classes admit the
  thermodynamic range (-1, 0.5), but no soil or concrete has a negative ratio, and one in a
  site file is a typing error;
* receivers outside the model: inside the tunnel bore (``r < inner_radius_m`` by more than the
  1 mm location tolerance of `fem.fem3d.frf`) or beyond the study area (``r > R_o + study_radial_m``,
  in the absorbing zone, whose response is damped on purpose);
* the train beyond the pad window (an error, as in `coupling.coupled.check_pad_window`);
* a pad window longer than the soil FRF distances (``[model] study_length_m`` for the FEM, the
  dataset's ``max_distance_m`` for a given file): a `coupling.coupled.SoilRangeWarning`, because
  it is the paper's own configuration (10 m of FEM, 40 pads at 1 m) -- pads farther apart are
  coupled through the rail only. ``strict=True`` makes it, and every other warning, an error;
* with ``fem=True``, each band's memory: the mesh size from its size rule (`mesh.estimate`) and
  the solve's peak (`fem.memory`); a band that would not fit is refused with its estimate, the
  limit, and the highest band edge that would fit.

The FEM-specific checks (memory, FRF reach = study length) are those of the 3D model
(``[fem] model = "fem3d"``, the default); another soil model is checked by its own code.
"""

from __future__ import annotations

import difflib
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

from .memory import band_fix_advice, check_memory, dofs_from_nodes, solve_memory_bytes
from .memory import memory_limit_bytes as _memory_limit
from .settings import FemSettings

__all__ = ["SECTIONS", "BandEstimate", "SiteCheck", "SiteError", "check_site"]

#: Top-level keys of a site file and the package that reads each.
SECTIONS = {"name": "coupling", "operation": "coupling", "vehicle": "coupling", "train": "coupling",
            "rail": "coupling", "roughness": "coupling", "prediction": "coupling", "tunnel": "mesh",
            "soil": "mesh", "model": "mesh", "mesh": "mesh", "fem": "fem", "receivers": "mesh, coupling",
            "assessment": "coupling"}

_LOCATION_TOLERANCE_M = 1e-3


class SiteError(ValueError):
    """Every problem found in a site file; ``problems`` lists them one by one."""

    def __init__(self, problems: list[str], source: str = "site file"):
        self.problems = tuple(problems)
        super().__init__(f"{source}: {len(problems)} problem(s):\n" + "\n".join(f"  - {p}" for p in problems))


@dataclass(frozen=True)
class BandEstimate:
    """Estimated size and memory of one band's FEM solve."""

    f_max_hz: float
    nodes: int
    dofs: int
    solver: str
    memory_bytes: float


@dataclass(frozen=True)
class SiteCheck:
    """What `check_site` found besides errors: warnings and, with ``fem=True``, the band estimates."""

    warnings: tuple[str, ...]
    bands: tuple[BandEstimate, ...] = ()


def check_site(site: dict, *, base_dir: str | Path = ".", fem: bool = False,
               frf_max_distance_m: float | None = None, memory_limit_bytes: float | None = None,
               strict: bool = False, source: str = "site file") -> SiteCheck:
    """Validate a parsed site file before any work starts.

    Parameters
    ----------
    site : dict
        The parsed TOML.
    base_dir : str or Path, default: "."
        Folder of the site file (for a roughness table).
    fem : bool, default: False
        The 3D FEM will run: check each band's memory, and the pad window against
        ``[model] study_length_m``.
    frf_max_distance_m : float, optional
        Largest distance of the soil FRF dataset that will be used (a given file), m.
    memory_limit_bytes : float, optional
        Memory limit of the solves (default `fem.memory.memory_limit_bytes`).
    strict : bool, default: False
        Warnings are errors.
    source : str, default: "site file"
        Name of the site for the message (its path).

    Returns
    -------
    SiteCheck

    Raises
    ------
    SiteError
        A ``ValueError`` listing every problem found, each naming the key, the value, the
        allowed range and the unit.
    """
    import mesh
    from coupling.coupled import SoilRangeWarning, check_pad_window, soil_range_message
    from coupling.assessment import AssessmentSettings
    from coupling.site import CouplingSite

    problems: list[str] = []
    notes: list[str] = []

    def parse(what: Callable):
        try:
            return what()
        except (ValueError, TypeError) as error:
            problems.append(str(error))
            return None

    if not isinstance(site, dict):
        raise TypeError(f"site must be a dict (parsed TOML), got {type(site).__name__}")
    for key in sorted(set(site) - set(SECTIONS)):
        near = difflib.get_close_matches(key, list(SECTIONS), n=1, cutoff=0.6)
        problems.append(f"unknown site section [{key}]" + (f" (did you mean [{near[0]}]?)" if near else "")
                        + f"; allowed: {sorted(SECTIONS)}")
    fem_table = site.get("fem", {})
    known = {f.name for f in fields(FemSettings)}
    if isinstance(fem_table, dict):
        for key in sorted(set(fem_table) - known):
            near = difflib.get_close_matches(key, sorted(known), n=1, cutoff=0.6)
            problems.append(f"unknown key {key!r} in site section [fem]"
                            + (f" (did you mean {near[0]!r}?)" if near else "") + f"; allowed: {sorted(known)}")
    coupling = parse(lambda: CouplingSite.from_site(site, base_dir=base_dir))
    # [assessment] (coupling.assessment): criteria names, traffic, building transfer file
    parse(lambda: AssessmentSettings.from_site(site).transfer(base_dir=base_dir))
    domain = parse(lambda: mesh.TunnelDomain.from_site(site))
    settings = parse(lambda: mesh.MeshSettings.from_site(site))
    fem_settings = None
    if isinstance(fem_table, dict) and not set(fem_table) - known:
        fem_settings = parse(lambda: FemSettings.from_site(site))
    model_name = fem_table.get("model", "fem3d") if isinstance(fem_table, dict) else "fem3d"
    fem = fem and model_name == "fem3d"
    receivers = None
    if coupling is not None and model_name != "fem2.5d":  # every receiver form as points, x >= 0 (quarter model)
        from coupling.site import expand_receivers

        receivers = parse(lambda: mesh.receivers_from_site({"receivers": list(expand_receivers(site))}))

    if domain is not None:
        materials = [(f"soil.layers[{i}].poisson_ratio", layer.poisson_ratio)
                     for i, layer in enumerate(domain.soil.layers)]
        materials.append(("tunnel.lining_poisson_ratio", domain.tunnel.lining_poisson_ratio))
        for key, nu in materials:
            if not 0.0 < nu < 0.5:
                problems.append(f"{key} = {nu!r} is invalid for a soil or a concrete lining: must lie in "
                                "(0, 0.5) (-)")
        if model_name == "fem2.5d":
            problems += _section_problems(site)
        else:
            problems += _surface_cuts_3d(domain)
            problems += _interfaces_cutting_the_tunnel(domain)
            if receivers is not None:
                problems += _receivers_outside(receivers, domain)
    if coupling is not None:
        parse(lambda: check_pad_window(coupling.train, coupling.pads))
        reach = frf_max_distance_m
        if reach is None and fem and domain is not None:
            reach = domain.extent.study_length_m
        message = None if reach is None else soil_range_message(coupling.pads, float(reach))
        if message is not None:
            notes.append(message)

    bands: list[BandEstimate] = []
    if fem and None not in (domain, settings, fem_settings) and not problems:
        limit = _memory_limit(memory_limit_bytes)
        for estimate in _band_estimates(domain, settings, fem_settings, limit):
            bands.append(estimate)
            try:
                check_memory(f"the FEM band <= {estimate.f_max_hz:g} Hz ({estimate.nodes:,} nodes, "
                             f"{estimate.dofs:,} dofs, solver {estimate.solver})", estimate.memory_bytes,
                             limit_bytes=limit,
                             change=f"{_what_fits(domain, settings, fem_settings, estimate, limit)}; or "
                                    f"{band_fix_advice(estimate.memory_bytes)}")
            except ValueError as error:
                problems.append(str(error))

    if strict:
        problems += [f"(strict) {note}" for note in notes]
    if problems:
        raise SiteError(problems, source)
    for note in notes:
        warnings.warn(note, SoilRangeWarning, stacklevel=2)
    return SiteCheck(tuple(notes), tuple(bands))


def _receivers_outside(receivers, domain) -> list[str]:
    inner = domain.tunnel.inner_radius_m
    study = domain.tunnel.outer_radius_m + domain.extent.study_radial_m
    out = []
    for r in receivers:
        radius = math.hypot(r.x_m, r.y_m)
        where = f"receiver {r.name!r} at (x_m, y_m) = ({r.x_m}, {r.y_m}) m, radius {radius:.4g} m,"
        if radius < inner - _LOCATION_TOLERANCE_M:
            out.append(f"{where} is inside the tunnel bore: the radius must lie in [{inner:g}, {study:g}] m "
                       "(tunnel.inner_radius_m to the study area's outer radius)")
        elif radius > study + _LOCATION_TOLERANCE_M:
            out.append(f"{where} is beyond the study area: the radius must lie in [{inner:g}, {study:g}] m; "
                       "enlarge model.study_radial_m to observe farther away, or set [fem] model = \"fem2.5d\", "
                       "whose section reaches every receiver (and the ground surface, docs/fem25d.md)")
    return out


def _surface_cuts_3d(domain) -> list[str]:
    """The 3D quarter model is a full space: refuse a ground surface that cuts its domain."""
    depth = domain.tunnel.axis_depth_m
    if depth is None:
        return []
    extent = domain.extent
    absorbing = (extent.absorbing_thickness_cap_m if extent.absorbing_thickness_m == "auto"
                 else extent.absorbing_thickness_m)
    outer = domain.tunnel.outer_radius_m + extent.study_radial_m + absorbing
    if depth >= outer:
        return []
    return [f"tunnel.axis_depth_m = {depth:g} m: the ground surface cuts the 3D model's domain (outer radius "
            f"{outer:g} m: lining, model.study_radial_m and the absorbing zone), which has no free surface; "
            "set [fem] model = \"fem2.5d\", which models the surface (docs/fem25d.md)"]


def _section_problems(site: dict) -> list[str]:
    """The 2.5D model's own checks of the section: surface, layers, receivers (`fem.fem25d`)."""
    from .fem25d.frf import check_receivers
    from .fem25d.model import SectionModel
    from .soil_model import settings_25d

    try:
        check_receivers(SectionModel.from_site(site), settings_25d(FemSettings.from_site(site)))
    except (ValueError, TypeError) as error:
        return [str(error)]
    return []


#: Clearance between a layer interface and the lining the 3D mesher needs, m: closer, the lining's
#: transfinite blocks and the layer's surface meet in slivers.
_INTERFACE_CLEARANCE_M = 0.05


def _interfaces_cutting_the_tunnel(domain) -> list[str]:
    """Issue 18: the 3D quarter model's lining is built of transfinite blocks that one soil layer
    surrounds, so a horizontal layer interface through (or grazing) the lining cannot be meshed;
    refuse it here, with the fixes, rather than let the mesher fail. The 2.5D section mesh splits
    the lining and the soil along the interface and takes it."""
    outer = domain.tunnel.outer_radius_m
    out = []
    for i, y in enumerate(domain.soil.interfaces_y_m):
        if abs(y) < outer + _INTERFACE_CLEARANCE_M:
            out.append(f"soil.layers[{i}].bottom_y_m = {y:g} m: this layer interface cuts the tunnel (lining outer "
                       f"radius {outer:g} m, the interface must clear it by {_INTERFACE_CLEARANCE_M:g} m: |y| >= "
                       f"{outer + _INTERFACE_CLEARANCE_M:g} m), which the 3D model cannot mesh; move the interface "
                       "above or below the tunnel, or set [fem] model = \"fem2.5d\", whose section mesh takes it")
    return out


def _band_estimates(domain, settings, fem_settings, limit: float) -> list[BandEstimate]:
    return [_estimate(domain, settings, fem_settings, edge, float(frequencies[0]), limit)
            for edge, frequencies in fem_settings.bands()]


def _estimate(domain, settings, fem_settings, f_max_hz: float, band_min_hz: float, limit: float) -> BandEstimate:
    from mesh.estimate import estimate_tunnel_mesh

    nodes = estimate_tunnel_mesh(domain, f_max_hz, settings=settings, band_min_hz=band_min_hz)["nodes"]
    dofs = dofs_from_nodes(nodes, order=settings.element_order)
    solver, memory = solve_memory_bytes(dofs, solver=fem_settings.solver, precision=fem_settings.precision,
                                        order=settings.element_order, limit_bytes=limit, sweep=fem_settings.sweep,
                                        absorbing=domain.extent.absorbing)
    return BandEstimate(f_max_hz, nodes, dofs, solver, memory)


def _what_fits(domain, settings, fem_settings, estimate: BandEstimate, limit: float) -> str:
    """The highest band edge that would fit (search down by 10 % steps, then bisection), as advice."""
    band_min = max([fem_settings.frequency_min_hz] + [b for b in fem_settings.bands_hz if b < estimate.f_max_hz])

    def fits(f_max_hz: float) -> bool | None:  # None: no valid mesh for so low a band edge
        try:
            return _estimate(domain, settings, fem_settings, f_max_hz, band_min, limit).memory_bytes <= limit
        except ValueError:
            return None

    high = estimate.f_max_hz
    low = 0.9 * high
    while low > band_min and fits(low) is False:
        high, low = low, 0.9 * low
    if low <= band_min or not fits(low):
        return ("no band edge above the band's lowest frequency fits: lower mesh.elements_per_wavelength, "
                "model.study_radial_m or model.study_length_m, split fem.bands_hz, or raise the limit")
    for _ in range(8):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if fits(middle) else (low, middle)
    return (f"the highest band edge that fits is about {low:.0f} Hz: lower fem.frequency_max_hz and "
            f"fem.bands_hz to that, or lower mesh.elements_per_wavelength ({settings.elements_per_wavelength:g}), "
            "or raise the limit")
