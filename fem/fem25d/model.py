"""The physical model of the 2.5D cross-section: materials, geometry, footprint, receivers.

Everything here is read from the site file (``[tunnel]``, ``[[soil.layers]]``, ``[model]``,
``[rail]`` footprint keys and ``[[receivers]]``) or built directly for the no-tunnel validation.
Keys that other packages own are read, not re-validated beyond what the 2.5D model needs; a
missing or bad value raises a ``ValueError`` naming the key, the value, the range and the unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from coupling.site import expand_receivers
from mesh.params import Soil

__all__ = ["Material", "Receiver", "SectionModel", "MIN_LAYER_THICKNESS_M"]

#: Thinnest soil layer, and the smallest gap between a layer interface and the lining, that the
#: section mesher is asked to fill (m): about the smallest element of the default mesh (a quarter of
#: the 0.30 m pad footprint). Thinner layers make slivers, or elements far smaller than the wave
#: rule needs; merge such a layer with its neighbour.
MIN_LAYER_THICKNESS_M = 0.1


def _number(value, key: str, unit: str, *, low: float = 0.0, high: float = math.inf, closed_low: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{key} must be a number in {unit}, got {value!r} ({type(value).__name__})")
    value = float(value)
    ok = (value >= low if closed_low else value > low) and value < high and math.isfinite(value)
    if not ok:
        bracket = "[" if closed_low else "("
        raise ValueError(f"{key} must be in {bracket}{low}, {high}) {unit}, got {value} {unit}")
    return value


def _get(section: Mapping, key: str, where: str):
    if key not in section:
        raise ValueError(f"the site file lacks {where}.{key}")
    return section[key]


@dataclass(frozen=True)
class Material:
    """An isotropic, linear, hysteretically damped solid.

    Parameters
    ----------
    name : str
        Label (site-file name of the layer, or ``"lining"``).
    shear_wave_speed_m_s : float
        Undamped shear-wave speed ``sqrt(mu / rho)``.
    poisson_ratio : float
        In (-1, 0.5).
    density_kg_m3 : float
        Mass density.
    damping_ratio : float
        Hysteretic damping ratio ``xi``; the moduli are multiplied by ``1 + 2i xi``.
    """

    name: str
    shear_wave_speed_m_s: float
    poisson_ratio: float
    density_kg_m3: float
    damping_ratio: float

    def __post_init__(self) -> None:
        _number(self.shear_wave_speed_m_s, f"{self.name}: shear_wave_speed_m_s", "m/s")
        _number(self.poisson_ratio, f"{self.name}: poisson_ratio", "(dimensionless)", low=-1.0, high=0.5)
        _number(self.density_kg_m3, f"{self.name}: density_kg_m3", "kg/m^3")
        _number(self.damping_ratio, f"{self.name}: damping_ratio", "(dimensionless)", low=0.0, high=0.5, closed_low=True)

    @classmethod
    def from_youngs(cls, name: str, *, youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float, damping_ratio: float) -> Material:
        """A material from Young's modulus (Pa) instead of the shear-wave speed."""
        youngs = _number(youngs_modulus_pa, f"{name}: youngs_modulus_pa", "Pa")
        nu = _number(poisson_ratio, f"{name}: poisson_ratio", "(dimensionless)", low=-1.0, high=0.5)
        rho = _number(density_kg_m3, f"{name}: density_kg_m3", "kg/m^3")
        return cls(name, math.sqrt(youngs / (2 * (1 + nu)) / rho), nu, rho, damping_ratio)

    @property
    def shear_modulus_pa(self) -> float:
        """Undamped shear modulus ``mu`` (Pa)."""
        return self.density_kg_m3 * self.shear_wave_speed_m_s**2

    @property
    def lame_lambda_pa(self) -> float:
        """Undamped first Lame parameter ``lambda`` (Pa)."""
        nu = self.poisson_ratio
        return 2 * self.shear_modulus_pa * nu / (1 - 2 * nu)

    @property
    def p_wave_speed_m_s(self) -> float:
        """Undamped P-wave speed ``sqrt((lambda + 2 mu) / rho)`` (m/s)."""
        return math.sqrt((self.lame_lambda_pa + 2 * self.shear_modulus_pa) / self.density_kg_m3)

    @property
    def complex_factor(self) -> complex:
        """``1 + 2i xi``: the hysteretic factor of the moduli (time dependence exp(+i w t))."""
        return 1 + 2j * self.damping_ratio


@dataclass(frozen=True)
class Receiver:
    """A cross-section point observed at every longitudinal distance (FEM axes, m)."""

    name: str
    x_m: float
    y_m: float


@dataclass(frozen=True)
class SectionModel:
    """The cross-section to model.

    Parameters
    ----------
    layers : tuple of Material
        Soil layers from the top down.
    interfaces_y_m : tuple of float
        Heights of the layer interfaces, top down (one fewer than ``layers``).
    lining : Material or None
        The tunnel lining; ``None`` for the no-tunnel full space (load at the origin).
    inner_radius_m, lining_thickness_m : float
        Tunnel geometry (ignored without a lining).
    study_margin_m : float
        Soil between the lining (or the load point) and the perfectly matched layer.
    footprint_length_m, footprint_width_m : float
        The pad footprint along and across the track; the unit load is spread uniformly over it
        and the invert receptance is averaged over it.
    receivers : tuple of Receiver
        Cross-section points whose vertical receptance is wanted at every distance.
    surface_y_m : float or None, default: None
        Height of the traction-free ground surface above the tunnel axis (the site's
        ``tunnel.axis_depth_m``), or above the load point without a tunnel; ``None``: a full space,
        as in the paper.
    """

    layers: tuple[Material, ...]
    interfaces_y_m: tuple[float, ...] = ()
    lining: Material | None = None
    inner_radius_m: float = 0.0
    lining_thickness_m: float = 0.0
    study_margin_m: float = 5.0
    footprint_length_m: float = 0.20
    footprint_width_m: float = 0.30
    receivers: tuple[Receiver, ...] = ()
    surface_y_m: float | None = None

    def __post_init__(self) -> None:
        if not self.layers:
            raise ValueError("layers must hold at least one soil layer, got none")
        if len(self.interfaces_y_m) != len(self.layers) - 1:
            raise ValueError(
                f"interfaces_y_m must hold {len(self.layers) - 1} heights for {len(self.layers)} "
                f"layers, got {len(self.interfaces_y_m)}"
            )
        _number(self.study_margin_m, "study_margin_m", "m")
        _number(self.footprint_length_m, "footprint_length_m", "m")
        _number(self.footprint_width_m, "footprint_width_m", "m")
        if self.lining is not None:
            _number(self.inner_radius_m, "inner_radius_m", "m")
            _number(self.lining_thickness_m, "lining_thickness_m", "m")
        if self.surface_y_m is not None:
            self._check_surface()
        for r in self.receivers:
            if self.lining is not None and math.hypot(r.x_m, r.y_m) < self.inner_radius_m * (1 - 1e-6):
                raise ValueError(
                    f"receiver {r.name!r} at ({r.x_m}, {r.y_m}) m is inside the tunnel bore (the cavity, "
                    f"radius {self.inner_radius_m} m): move it onto the lining's inner surface or beyond"
                )

    def _check_surface(self) -> None:
        """The half-space checks: tunnel, interfaces and receivers below the surface, meshable layers."""
        top = _number(self.surface_y_m, "tunnel.axis_depth_m (surface height above the axis)", "m")
        r_out = self.inner_radius_m + self.lining_thickness_m if self.has_tunnel else 0.0
        if top <= r_out:
            raise ValueError(
                f"tunnel.axis_depth_m = {top} m puts the tunnel above ground: the lining's outer radius is "
                f"{r_out} m, so the axis must lie deeper than that below the surface")
        if top - r_out < MIN_LAYER_THICKNESS_M:
            raise ValueError(
                f"tunnel.axis_depth_m = {top} m leaves {top - r_out:.3g} m of soil above the lining: at least "
                f"{MIN_LAYER_THICKNESS_M} m is needed to mesh it; lower the tunnel")
        bounds = (top, *self.interfaces_y_m)
        for i, (upper, lower) in enumerate(zip(bounds, bounds[1:])):
            if upper - lower < MIN_LAYER_THICKNESS_M:
                raise ValueError(
                    f"soil.layers[{i}] is {upper - lower:.3g} m thick (from y = {upper} to {lower} m): layers "
                    f"thinner than {MIN_LAYER_THICKNESS_M} m cannot be meshed; merge it with a neighbour")
        if self.has_tunnel:
            for i, y in enumerate(self.interfaces_y_m):
                if abs(y) < r_out + MIN_LAYER_THICKNESS_M:
                    raise ValueError(
                        f"soil.layers[{i}] ends at y = {y} m (depth {top - y:g} m), which cuts the tunnel "
                        f"lining (|y| < outer radius {r_out} m + {MIN_LAYER_THICKNESS_M} m): the 2.5D section "
                        "meshes horizontal interfaces that pass the lining by; move the interface above or "
                        "below the lining")
        for r in self.receivers:
            if r.y_m > top + 1e-6:
                raise ValueError(
                    f"receiver {r.name!r} at (x_m, y_m) = ({r.x_m}, {r.y_m}) m lies above the ground surface "
                    f"(y = {top} m, depth {top - r.y_m:.3g} m): depth_m must be >= 0 m")

    @property
    def has_tunnel(self) -> bool:
        """Whether the section has a lined tunnel."""
        return self.lining is not None

    @property
    def slowest_shear_wave_speed_m_s(self) -> float:
        """The smallest shear-wave speed of all materials (sets the mesh and the wavenumbers)."""
        return min(m.shear_wave_speed_m_s for m in self.materials)

    @property
    def fastest_p_wave_speed_m_s(self) -> float:
        """The largest soil P-wave speed (sets the PML stretch)."""
        return max(m.p_wave_speed_m_s for m in self.layers)

    @property
    def materials(self) -> tuple[Material, ...]:
        """Materials by mesh region: the lining (or a copy of the top layer without a tunnel), then the layers."""
        return ((self.lining or self.layers[0]),) + self.layers

    @classmethod
    def full_space(cls, material: Material, *, study_margin_m: float = 6.0, footprint_length_m: float = 0.20,
                   footprint_width_m: float = 0.30, receivers: tuple[Receiver, ...] = ()) -> SectionModel:
        """A homogeneous full space without a tunnel (the Stokes validation), load at the origin."""
        return cls(layers=(material,), study_margin_m=study_margin_m, footprint_length_m=footprint_length_m,
                   footprint_width_m=footprint_width_m, receivers=receivers)

    @classmethod
    def half_space(cls, profile, *, depth_m: float, study_margin_m: float = 2.0, footprint_length_m: float = 0.20,
                   footprint_width_m: float = 0.30, receivers: tuple[Receiver, ...] = ()) -> SectionModel:
        """A layered half-space without a tunnel (the no-tunnel validation), the load at the origin
        ``depth_m`` below the free surface.

        ``profile``: ``(thickness_m, Material)`` pairs from the surface down, the last with
        ``thickness_m=None`` (the half-space below), as in the site file's ``thickness_m``.
        """
        layers, interfaces, top = [], [], depth_m
        for thickness, material in profile:
            layers.append(material)
            if thickness is not None:
                top -= thickness
                interfaces.append(top)
        return cls(layers=tuple(layers), interfaces_y_m=tuple(interfaces), study_margin_m=study_margin_m,
                   footprint_length_m=footprint_length_m, footprint_width_m=footprint_width_m,
                   receivers=receivers, surface_y_m=depth_m)

    @classmethod
    def from_site(cls, site: Mapping) -> SectionModel:
        """The section of a site file (a dict parsed from TOML, e.g. ``sites/turin.toml``)."""
        tunnel = _get(site, "tunnel", "")
        lining = Material.from_youngs(
            "lining",
            youngs_modulus_pa=_get(tunnel, "lining_youngs_modulus_pa", "tunnel"),
            poisson_ratio=_get(tunnel, "lining_poisson_ratio", "tunnel"),
            density_kg_m3=_get(tunnel, "lining_density_kg_m3", "tunnel"),
            damping_ratio=_get(tunnel, "lining_damping_ratio", "tunnel"),
        )
        layer_tables = _get(_get(site, "soil", ""), "layers", "soil")
        if not isinstance(layer_tables, list) or not layer_tables:
            raise ValueError(f"soil.layers must be a non-empty array of tables, got {layer_tables!r}")
        for i, table in enumerate(layer_tables):
            _number(_get(table, "shear_wave_speed_m_s", f"soil.layers[{i}]"),
                    f"soil.layers[{i}].shear_wave_speed_m_s", "m/s")
        soil = Soil.from_site(site)  # bottom_y_m or thickness_m, checked (mesh.params)
        layers = [Material(layer.name, layer.shear_wave_speed_m_s, layer.poisson_ratio, layer.density_kg_m3,
                           layer.damping_ratio) for layer in soil.layers]
        interfaces = list(soil.interfaces_y_m)
        depth = tunnel.get("axis_depth_m")
        if depth is not None:
            depth = _number(depth, "tunnel.axis_depth_m", "m")
        rail = _get(site, "rail", "")
        model = site.get("model", {})
        receivers = tuple(Receiver(p["name"], p["x_m"], p["y_m"]) for p in expand_receivers(site))
        return cls(
            layers=tuple(layers),
            interfaces_y_m=tuple(interfaces),
            lining=lining,
            inner_radius_m=_number(_get(tunnel, "inner_radius_m", "tunnel"), "tunnel.inner_radius_m", "m"),
            lining_thickness_m=_number(_get(tunnel, "lining_thickness_m", "tunnel"), "tunnel.lining_thickness_m", "m"),
            study_margin_m=_number(model.get("study_radial_m", 5.0), "model.study_radial_m", "m"),
            footprint_length_m=_number(_get(rail, "pad_footprint_length_m", "rail"), "rail.pad_footprint_length_m", "m"),
            footprint_width_m=_number(_get(rail, "pad_footprint_width_m", "rail"), "rail.pad_footprint_width_m", "m"),
            receivers=receivers,
            surface_y_m=depth,
        )
