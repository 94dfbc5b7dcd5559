"""Parameters of the tunnel domain and its mesh, read from the site file.

Frozen dataclasses for the site-file sections owned by ``mesh`` (``[tunnel]``, ``[soil]``,
``[model]``, ``[mesh]``, the cross-section points of ``[[receivers]]``) and for the no-tunnel
validation domain. Each checks its values on construction, so a bad input fails with a message
naming the key, the value, the allowed range and the unit before Gmsh is ever started; each
section class has a ``from_site(site)`` constructor that also rejects unknown keys.

The rail-pad footprint is read from ``[rail]`` (owned by ``coupling``): the mesh needs its two
dimensions to tag the loaded patch, nothing else from that section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from . import _validate as v

__all__ = [
    "Material", "SoilLayer", "Soil", "Tunnel", "Footprint", "ModelExtent", "MeshSettings",
    "Receiver", "TunnelDomain", "FullSpaceDomain", "receivers_from_site",
]


def _known(cls) -> set[str]:
    return {f.name for f in fields(cls)}


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material with a damping ratio.

    Parameters
    ----------
    name : str
        Label used in reports and physical-group descriptions.
    youngs_modulus_pa : float
        Young's modulus E, Pa (> 0).
    poisson_ratio : float
        Poisson's ratio nu, in (-1, 0.5).
    density_kg_m3 : float
        Mass density rho, kg/m^3 (> 0).
    damping_ratio : float
        Target damping ratio xi, in [0, 1) (hysteretic loss factor eta = 2 xi).
    """

    name: str
    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float
    damping_ratio: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"material name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "youngs_modulus_pa",
                           v.positive("youngs_modulus_pa", self.youngs_modulus_pa, "Pa"))
        object.__setattr__(self, "poisson_ratio", v.in_range(
            "poisson_ratio", self.poisson_ratio, "-", -1.0, 0.5, low_open=True, high_open=True))
        object.__setattr__(self, "density_kg_m3",
                           v.positive("density_kg_m3", self.density_kg_m3, "kg/m^3"))
        object.__setattr__(self, "damping_ratio", v.in_range(
            "damping_ratio", self.damping_ratio, "-", 0.0, 1.0, high_open=True))

    @classmethod
    def from_shear_wave_speed(cls, name: str, *, shear_wave_speed_m_s: float,
                              poisson_ratio: float, density_kg_m3: float,
                              damping_ratio: float) -> "Material":
        """Material from Vs: ``E = 2 rho Vs^2 (1 + nu)``."""
        vs = v.positive("shear_wave_speed_m_s", shear_wave_speed_m_s, "m/s")
        rho = v.positive("density_kg_m3", density_kg_m3, "kg/m^3")
        nu = v.in_range("poisson_ratio", poisson_ratio, "-", -1.0, 0.5,
                        low_open=True, high_open=True)
        return cls(name, 2.0 * rho * vs**2 * (1.0 + nu), nu, rho, damping_ratio)

    @property
    def shear_modulus_pa(self) -> float:
        """Shear modulus ``G = E / (2 (1 + nu))``, Pa."""
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda_pa(self) -> float:
        """First Lamé parameter ``lambda = E nu / ((1 + nu)(1 - 2 nu))``, Pa."""
        nu = self.poisson_ratio
        return self.youngs_modulus_pa * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def shear_wave_speed_m_s(self) -> float:
        """``Vs = sqrt(G / rho)``, m/s."""
        return math.sqrt(self.shear_modulus_pa / self.density_kg_m3)

    @property
    def pressure_wave_speed_m_s(self) -> float:
        """``Vp = sqrt((lambda + 2 G) / rho)``, m/s."""
        return math.sqrt((self.lame_lambda_pa + 2.0 * self.shear_modulus_pa) / self.density_kg_m3)


@dataclass(frozen=True)
class SoilLayer:
    """One horizontal soil layer (site file ``[[soil.layers]]``).

    Parameters
    ----------
    name : str
        Layer name.
    shear_wave_speed_m_s : float
        Vs, m/s (> 0).
    poisson_ratio : float
        nu, in (-1, 0.5).
    density_kg_m3 : float
        rho, kg/m^3 (> 0).
    damping_ratio : float
        xi, in [0, 1).
    bottom_y_m : float or None, default: None
        Height of the layer's lower interface relative to the tunnel axis, m, up positive.
        ``None`` for the last layer, which extends through the bottom of the model.
    thickness_m : float or None, default: None
        With a ground surface (``[tunnel] axis_depth_m``), the layer's thickness, m, instead of
        ``bottom_y_m``: the layers stack from the surface down (`Soil.from_site` turns it into
        ``bottom_y_m``). The last layer has neither: it is the half-space below.
    """

    name: str
    shear_wave_speed_m_s: float
    poisson_ratio: float
    density_kg_m3: float
    damping_ratio: float
    bottom_y_m: float | None = None
    thickness_m: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "shear_wave_speed_m_s", v.positive(
            "shear_wave_speed_m_s", self.shear_wave_speed_m_s, "m/s"))
        material = self.material  # checks the other constants
        object.__setattr__(self, "poisson_ratio", material.poisson_ratio)
        object.__setattr__(self, "density_kg_m3", material.density_kg_m3)
        object.__setattr__(self, "damping_ratio", material.damping_ratio)
        if self.bottom_y_m is not None:
            object.__setattr__(self, "bottom_y_m", v.real("bottom_y_m", self.bottom_y_m, "m"))
        if self.thickness_m is not None:
            object.__setattr__(self, "thickness_m", v.positive("thickness_m", self.thickness_m, "m"))

    @property
    def material(self) -> Material:
        """The layer's :class:`Material`."""
        return Material.from_shear_wave_speed(
            self.name, shear_wave_speed_m_s=self.shear_wave_speed_m_s,
            poisson_ratio=self.poisson_ratio, density_kg_m3=self.density_kg_m3,
            damping_ratio=self.damping_ratio)


@dataclass(frozen=True)
class Soil:
    """Horizontally layered soil, layers listed from the top down.

    Each layer ends at its ``bottom_y_m``; the bottoms must strictly decrease (layers that overlap
    or have zero thickness are rejected) and only the last layer has no bottom.
    """

    layers: tuple[SoilLayer, ...]

    def __post_init__(self):
        layers = tuple(self.layers)
        if not layers or not all(isinstance(layer, SoilLayer) for layer in layers):
            raise TypeError("soil.layers must be a non-empty sequence of SoilLayer")
        for i, layer in enumerate(layers[:-1]):
            if layer.bottom_y_m is None:
                raise ValueError(f"soil.layers[{i}] ({layer.name!r}) needs bottom_y_m (m): only "
                                 "the last layer extends through the bottom of the model")
        if layers[-1].bottom_y_m is not None:
            raise ValueError(f"soil.layers[{len(layers) - 1}] ({layers[-1].name!r}) is the last "
                             f"layer and must not set bottom_y_m (got {layers[-1].bottom_y_m} m)")
        for i in range(1, len(layers) - 1):
            upper, lower = layers[i - 1].bottom_y_m, layers[i].bottom_y_m
            if lower >= upper:
                raise ValueError(
                    f"soil.layers[{i}].bottom_y_m = {lower} m is invalid: layers overlap; it "
                    f"must be < {upper} m, the bottom of soil.layers[{i - 1}] (listed top down)")
        object.__setattr__(self, "layers", layers)

    @property
    def interfaces_y_m(self) -> tuple[float, ...]:
        """Heights of the layer interfaces, m, from the top down."""
        return tuple(layer.bottom_y_m for layer in self.layers[:-1])

    def layer_span_y_m(self, index: int) -> tuple[float, float]:
        """``(bottom, top)`` of layer ``index``, m; infinite at the open ends."""
        top = math.inf if index == 0 else self.layers[index - 1].bottom_y_m
        bottom = self.layers[index].bottom_y_m
        return (-math.inf if bottom is None else bottom), top

    @classmethod
    def from_site(cls, site: dict) -> "Soil":
        """Read ``[[soil.layers]]``."""
        section = site.get("soil", {})
        v.reject_unknown("soil", section, {"layers"})
        rows = section.get("layers", [])
        if not isinstance(rows, list) or not rows:
            raise ValueError("site section [soil] needs at least one [[soil.layers]] table")
        rows = _layers_from_thickness(site, rows)
        layers = []
        for i, row in enumerate(rows):
            v.reject_unknown(f"soil.layers[{i}]", row, _known(SoilLayer))
            try:
                layers.append(SoilLayer(**row))
            except TypeError as err:
                raise TypeError(f"soil.layers[{i}]: {err}") from None
            except ValueError as err:
                raise ValueError(f"soil.layers[{i}]: {err}") from None
        return cls(tuple(layers))


def _layers_from_thickness(site: dict, rows: list) -> list:
    """Rows with ``thickness_m`` given ``bottom_y_m`` (height above the axis): the layers stack from
    the ground surface, ``tunnel.axis_depth_m`` above the axis, down."""
    given = [i for i, row in enumerate(rows) if isinstance(row, dict) and "thickness_m" in row]
    if not given:
        return rows
    tunnel = site.get("tunnel", {})
    depth = tunnel.get("axis_depth_m") if isinstance(tunnel, dict) else None
    if depth is None:
        raise ValueError(f"soil.layers[{given[0]}].thickness_m needs the ground surface: set [tunnel] "
                         "axis_depth_m (m below the surface), or give bottom_y_m (m above the axis)")
    depth = v.real("tunnel.axis_depth_m", depth, "m")
    out, top = [], depth
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            out.append(row)
            continue
        last = i == len(rows) - 1
        if "thickness_m" in row and "bottom_y_m" in row:
            raise ValueError(f"soil.layers[{i}] gives both thickness_m and bottom_y_m: give one "
                             "(thickness_m from the surface down with [tunnel] axis_depth_m)")
        if last:
            if "thickness_m" in row:
                raise ValueError(f"soil.layers[{i}] is the last layer, the half-space below the others: it "
                                 f"must not set thickness_m (got {row['thickness_m']!r} m)")
            out.append(row)
            continue
        if "thickness_m" not in row:
            raise ValueError(f"soil.layers[{i}] needs thickness_m (m): with thickness_m on one layer, every "
                             "layer but the last gives its thickness, from the surface down")
        thickness = v.positive(f"soil.layers[{i}].thickness_m", row["thickness_m"], "m")
        top -= thickness
        out.append({**{k: val for k, val in row.items() if k != "thickness_m"}, "bottom_y_m": top})
    return out


@dataclass(frozen=True)
class Tunnel:
    """Circular tunnel with a concrete lining (site file ``[tunnel]``).

    ``axis_depth_m`` is the depth of the tunnel axis below the ground surface (m); ``None`` (the key
    absent) is the paper's full space, with no surface.
    """

    inner_radius_m: float
    lining_thickness_m: float
    lining_youngs_modulus_pa: float
    lining_poisson_ratio: float
    lining_density_kg_m3: float
    lining_damping_ratio: float
    axis_depth_m: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "inner_radius_m",
                           v.positive("tunnel.inner_radius_m", self.inner_radius_m, "m"))
        object.__setattr__(self, "lining_thickness_m",
                           v.positive("tunnel.lining_thickness_m", self.lining_thickness_m, "m"))
        if self.axis_depth_m is not None:
            depth = v.real("tunnel.axis_depth_m", self.axis_depth_m, "m")
            if depth <= self.outer_radius_m:
                raise ValueError(
                    f"tunnel.axis_depth_m = {depth!r} m is invalid: the lining (outer radius "
                    f"{self.outer_radius_m:g} m) would reach above the ground surface; the axis must lie "
                    f"deeper than {self.outer_radius_m:g} m (omit the key for the paper's full space)")
            object.__setattr__(self, "axis_depth_m", depth)
        try:
            self.lining_material  # checks the elastic constants  # noqa: B018
        except (TypeError, ValueError) as error:  # name the site key, not the Material field
            raise type(error)(f"tunnel.lining_{error}") from None

    @property
    def outer_radius_m(self) -> float:
        """Outer radius of the lining, m."""
        return self.inner_radius_m + self.lining_thickness_m

    @property
    def lining_material(self) -> Material:
        """The lining's :class:`Material` (named ``"lining"``)."""
        return Material("lining", self.lining_youngs_modulus_pa, self.lining_poisson_ratio,
                        self.lining_density_kg_m3, self.lining_damping_ratio)

    @classmethod
    def from_site(cls, site: dict) -> "Tunnel":
        """Read ``[tunnel]``."""
        section = site.get("tunnel", {})
        v.reject_unknown("tunnel", section, _known(cls))
        optional = {"axis_depth_m"}  # absent: the paper's full space
        missing = [f.name for f in fields(cls) if f.name not in section and f.name not in optional]
        if missing:  # a missing section or key is an error: the tunnel has no defaults
            raise ValueError(f"site section [tunnel] {'is missing' if not section else 'lacks'} "
                             f"{', '.join(missing)}: give every key (m, Pa, -, kg/m^3, -), e.g. "
                             "as in sites/turin.toml")
        return cls(**section)


@dataclass(frozen=True)
class Footprint:
    """Rail-pad footprint on the invert over which the unit load is spread.

    Parameters
    ----------
    length_m : float, default: 0.20
        Along the tunnel axis, m (site ``[rail] pad_footprint_length_m``).
    width_m : float, default: 0.30
        Across the rail, measured as arc length on the inner lining surface, m
        (site ``[rail] pad_footprint_width_m``).
    """

    length_m: float = 0.20
    width_m: float = 0.30

    def __post_init__(self):
        object.__setattr__(self, "length_m", v.positive("pad_footprint_length_m",
                                                        self.length_m, "m"))
        object.__setattr__(self, "width_m", v.positive("pad_footprint_width_m",
                                                       self.width_m, "m"))

    @classmethod
    def from_site(cls, site: dict) -> "Footprint":
        """Read the two footprint keys of ``[rail]`` (the rest of that section is not ours)."""
        rail = site.get("rail", {})
        kwargs = {}
        if "pad_footprint_length_m" in rail:
            kwargs["length_m"] = rail["pad_footprint_length_m"]
        if "pad_footprint_width_m" in rail:
            kwargs["width_m"] = rail["pad_footprint_width_m"]
        return cls(**kwargs)


def _absorbing(name: str, value: Any) -> float | str:
    if isinstance(value, str):
        return v.choice(name, value, ("auto",))
    return v.positive(name, value, "m")


#: ``[model] absorbing``: the paper's graded damping zone, or a perfectly matched layer (`fem.damping`).
ABSORBING_KINDS = ("graded", "pml")
#: ``[model] pml_design_frequency``: where in the band a PML's stretch is designed
#: (`fem.damping.pml_design_frequency_hz`): the band's lowest frequency, or its geometric centre.
PML_DESIGN_FREQUENCIES = ("lowest", "centre")
#: Its default, measured (docs/fem.md, "Absorbing zone: measured").
PML_DESIGN_FREQUENCY = "centre"


@dataclass(frozen=True)
class ModelExtent:
    """Extent of the propagation model (site file ``[model]``, paper §3.2, Fig. 2).

    Parameters
    ----------
    study_radial_m : float, default: 5.0
        Soil study area beyond the lining, radially, m.
    study_length_m : float, default: 10.0
        Study area along the axis from the transverse symmetry plane, m.
    absorbing_thickness_m : float or "auto", default: "auto"
        Thickness of the absorbing zone around the study area, m. ``"auto"``, for either kind:
        one P wavelength of the fastest layer at the lowest frequency the mesh serves, capped at
        ``absorbing_thickness_cap_m`` (5 m for each of Turin's bands).
    absorbing_thickness_cap_m : float, default: 5.0
        Upper limit of the ``"auto"`` thickness, m.
    absorbing : {"graded", "pml"}, default: "pml"
        What absorbs the outgoing waves (``docs/fem.md``, "Absorbing zone: measured"): ``"pml"``, a
        perfectly matched layer (complex stretch of the radius and the axial coordinate, fixed
        per band), the default by measurement (against the 2.5D model over 1-150 Hz it is 3-10x
        closer far along the invert than the graded zone of the same thickness); ``"graded"``,
        the paper's zone of damping rising with depth.
    pml_design_frequency : {"lowest", "centre"}, default: `PML_DESIGN_FREQUENCY`
        With ``absorbing = "pml"``: the frequency whose P wave the stretch is designed to absorb
        (``fem.damping.pml_design_frequency_hz``): the band's lowest, or its geometric centre
        ``sqrt(f_low f_high)``, which a wide band's highest frequency still resolves.
    """

    study_radial_m: float = 5.0
    study_length_m: float = 10.0
    absorbing_thickness_m: float | str = "auto"
    absorbing_thickness_cap_m: float = 5.0
    absorbing: str = "pml"
    pml_design_frequency: str = PML_DESIGN_FREQUENCY

    def __post_init__(self):
        object.__setattr__(self, "study_radial_m",
                           v.positive("model.study_radial_m", self.study_radial_m, "m"))
        object.__setattr__(self, "study_length_m",
                           v.positive("model.study_length_m", self.study_length_m, "m"))
        v.choice("model.absorbing", self.absorbing, ABSORBING_KINDS)
        v.choice("model.pml_design_frequency", self.pml_design_frequency, PML_DESIGN_FREQUENCIES)
        object.__setattr__(self, "absorbing_thickness_m", _absorbing(
            "model.absorbing_thickness_m", self.absorbing_thickness_m))
        object.__setattr__(self, "absorbing_thickness_cap_m", v.positive(
            "model.absorbing_thickness_cap_m", self.absorbing_thickness_cap_m, "m"))

    @classmethod
    def from_site(cls, site: dict) -> "ModelExtent":
        """Read ``[model]``."""
        section = site.get("model", {})
        v.reject_unknown("model", section, _known(cls))
        return cls(**section)


ALGORITHMS_3D = {"hxt": 10, "delaunay": 1, "frontal": 4}
#: ``[mesh] soil_mesh``: Gmsh with the structured lining, or the polar grid of `mesh.structured`.
SOIL_MESHES = ("unstructured", "structured")


@dataclass(frozen=True)
class MeshSettings:
    """How the mesh is sized and generated (site file ``[mesh]``).

    Parameters
    ----------
    elements_per_wavelength : float, default: 8.0
        ``n`` in the rule ``d <= p Vs_min / (n f_max)`` (paper eq. 7 for ``p = 1``); counts node
        spacings per shortest shear wavelength.
    element_order : int, default: 1
        ``p``, the order of the FEM basis the mesh is meant for (1 or 2). The mesh itself is
        always built with corner nodes (P1); a P2 basis has node spacing ``d / 2``.
    size_factor : float, default: 0.57
        Gmsh target size as a fraction of the bound, in (0, 1]: Gmsh edges overshoot the size
        asked for (measured mean 1.29 h, 95th percentile 1.73 h).
    algorithm_3d : {"hxt", "delaunay", "frontal"}, default: "hxt"
        Gmsh 3D algorithm.
    lining_elements_through_thickness : int, default: 2
        Minimum number of node spacings through the lining thickness: elements for P1; a P2
        element has two, so with ``element_order = 2`` one element through the thickness meets
        the default (measured on Turin: within 0.3 % of two P2 elements at the driving point).
    lining_refined_radius_m : float, default: 1.0
        Distance from the pad footprint within which the lining's near cell is meshed
        isotropically with ``lining_elements_through_thickness`` elements through the thickness
        (beyond it the size grows to the structured blocks' spacing): P1 tetrahedra are too
        stiff in bending, and the lining bends under the load over about its elastic length
        ``(4 D / k)^(1/4)``, 1.1 m for Turin (``docs/mesh.md``).
    footprint_elements : int, default: 2
        Minimum number of elements along each half-side of the quarter pad footprint.
    growth_rate : float, default: 0.15
        Slope of the size field ``dh/ds`` away from fine regions (lining, footprint, study area
        into the absorbing zone), in (0, 1]: neighbouring elements differ by about this fraction.
    absorbing_elements_per_wavelength : float, default: 3.0
        Upper limit of the element size in the absorbing zone, ``p Vs_min / (n_a f_max)``, so
        that waves are still carried (and damped) there rather than reflected by a coarse mesh.
    soil_mesh : {"unstructured", "structured"}, default: "unstructured"
        ``"unstructured"``: Gmsh, asked for ``size_factor`` of the bound, with the structured
        lining of `mesh.lining`. ``"structured"``: the polar grid of `mesh.structured`, whose grid
        spacings meet the bound itself (one soil layer in the model only; ``size_factor`` and
        ``algorithm_3d`` do not apply to it: refine it with ``elements_per_wavelength``).
    """

    elements_per_wavelength: float = 8.0
    element_order: int = 1
    size_factor: float = 0.57
    algorithm_3d: str = "hxt"
    lining_elements_through_thickness: int = 2
    lining_refined_radius_m: float = 1.0
    footprint_elements: int = 2
    growth_rate: float = 0.15
    absorbing_elements_per_wavelength: float = 3.0
    soil_mesh: str = "unstructured"

    def __post_init__(self):
        object.__setattr__(self, "elements_per_wavelength", v.positive(
            "mesh.elements_per_wavelength", self.elements_per_wavelength, "-"))
        object.__setattr__(self, "element_order", v.integer(
            "mesh.element_order", self.element_order, allowed=(1, 2)))
        object.__setattr__(self, "size_factor", v.in_range(
            "mesh.size_factor", self.size_factor, "-", 0.0, 1.0, low_open=True))
        v.choice("mesh.algorithm_3d", self.algorithm_3d, tuple(ALGORITHMS_3D))
        object.__setattr__(self, "lining_elements_through_thickness", v.integer(
            "mesh.lining_elements_through_thickness", self.lining_elements_through_thickness,
            minimum=1))
        object.__setattr__(self, "lining_refined_radius_m", v.non_negative(
            "mesh.lining_refined_radius_m", self.lining_refined_radius_m, "m"))
        object.__setattr__(self, "footprint_elements", v.integer(
            "mesh.footprint_elements", self.footprint_elements, minimum=1))
        object.__setattr__(self, "growth_rate", v.in_range(
            "mesh.growth_rate", self.growth_rate, "-", 0.0, 1.0, low_open=True))
        object.__setattr__(self, "absorbing_elements_per_wavelength", v.positive(
            "mesh.absorbing_elements_per_wavelength", self.absorbing_elements_per_wavelength, "-"))
        v.choice("mesh.soil_mesh", self.soil_mesh, SOIL_MESHES)
        if self.absorbing_elements_per_wavelength > self.elements_per_wavelength:
            raise ValueError(
                f"mesh.absorbing_elements_per_wavelength = {self.absorbing_elements_per_wavelength}"
                f" is invalid: must be <= mesh.elements_per_wavelength = "
                f"{self.elements_per_wavelength} (the absorbing zone is never finer)")

    @classmethod
    def from_site(cls, site: dict) -> "MeshSettings":
        """Read ``[mesh]``."""
        section = site.get("mesh", {})
        v.reject_unknown("mesh", section, _known(cls))
        return cls(**section)


@dataclass(frozen=True)
class Receiver:
    """A cross-section point observed at every longitudinal distance (FEM axes), m."""

    name: str
    x_m: float
    y_m: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"receiver name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "x_m", v.non_negative(f"receivers[{self.name}].x_m",
                                                       self.x_m, "m (quarter model: x >= 0)"))
        object.__setattr__(self, "y_m", v.real(f"receivers[{self.name}].y_m", self.y_m, "m"))


def receivers_from_site(site: dict) -> tuple[Receiver, ...]:
    """Read the cross-section points of ``[[receivers]]`` (other keys belong to ``coupling``)."""
    rows = site.get("receivers", [])
    if not isinstance(rows, list):
        raise TypeError("site key [[receivers]] must be an array of tables")
    return tuple(Receiver(row.get("name", ""), row.get("x_m"), row.get("y_m")) for row in rows)


@dataclass(frozen=True)
class TunnelDomain:
    """Everything the tunnel geometry needs: tunnel, soil, model extent and pad footprint."""

    tunnel: Tunnel
    soil: Soil
    extent: ModelExtent = field(default_factory=ModelExtent)
    footprint: Footprint = field(default_factory=Footprint)

    def __post_init__(self):
        half_width = 0.5 * self.footprint.width_m
        if half_width >= 0.25 * math.pi * self.tunnel.inner_radius_m:
            raise ValueError(
                f"pad_footprint_width_m = {self.footprint.width_m} m is invalid: its half must be "
                f"< a quarter of the inner circumference "
                f"({0.25 * math.pi * self.tunnel.inner_radius_m:.3f} m)")
        if 0.5 * self.footprint.length_m >= self.extent.study_length_m:
            raise ValueError(
                f"pad_footprint_length_m = {self.footprint.length_m} m is invalid: its half must "
                f"be < model.study_length_m = {self.extent.study_length_m} m")
        surface = self.tunnel.axis_depth_m
        for i, y in enumerate(self.soil.interfaces_y_m):
            if surface is not None and y >= surface:
                raise ValueError(
                    f"soil.layers[{i}] ends at bottom_y_m = {y} m, at or above the ground surface "
                    f"(y = tunnel.axis_depth_m = {surface} m): layers must end below the surface "
                    "(or give thickness_m per layer, from the surface down)")
        for y in self.soil.interfaces_y_m:
            for radius in (self.tunnel.inner_radius_m, self.tunnel.outer_radius_m):
                if abs(abs(y) - radius) < 1e-3 * radius:
                    raise ValueError(
                        f"soil interface bottom_y_m = {y} m is invalid: it touches a lining "
                        f"surface (|y| = {radius} m), which makes a degenerate geometry; move it "
                        "by at least a few millimetres")

    @property
    def materials(self) -> tuple[Material, ...]:
        """Lining first, then the soil layers from the top down (material index order)."""
        return (self.tunnel.lining_material,) + tuple(l.material for l in self.soil.layers)

    @classmethod
    def from_site(cls, site: dict) -> "TunnelDomain":
        """Read ``[tunnel]``, ``[soil]``, ``[model]`` and the footprint keys of ``[rail]``."""
        return cls(Tunnel.from_site(site), Soil.from_site(site), ModelExtent.from_site(site),
                   Footprint.from_site(site))


@dataclass(frozen=True)
class FullSpaceDomain:
    """Homogeneous full space without a tunnel, for the Stokes check.

    The quarter cylinder ``x >= 0, z >= 0`` of radius ``study_radius_m`` and length
    ``study_length_m`` about the z axis, surrounded by the same kind of absorbing zone as the
    tunnel model; the origin is the load point.
    """

    material: Material
    study_radius_m: float = 5.0
    study_length_m: float | None = None
    absorbing_thickness_m: float | str = "auto"
    absorbing_thickness_cap_m: float = 5.0
    absorbing: str = "graded"
    pml_design_frequency: str = PML_DESIGN_FREQUENCY

    def __post_init__(self):
        if not isinstance(self.material, Material):
            raise TypeError(f"material must be a Material, got {type(self.material).__name__}")
        object.__setattr__(self, "study_radius_m",
                           v.positive("study_radius_m", self.study_radius_m, "m"))
        length = self.study_radius_m if self.study_length_m is None else self.study_length_m
        object.__setattr__(self, "study_length_m", v.positive("study_length_m", length, "m"))
        v.choice("absorbing", self.absorbing, ABSORBING_KINDS)
        v.choice("pml_design_frequency", self.pml_design_frequency, PML_DESIGN_FREQUENCIES)
        object.__setattr__(self, "absorbing_thickness_m", _absorbing(
            "absorbing_thickness_m", self.absorbing_thickness_m))
        object.__setattr__(self, "absorbing_thickness_cap_m", v.positive(
            "absorbing_thickness_cap_m", self.absorbing_thickness_cap_m, "m"))

    @property
    def materials(self) -> tuple[Material, ...]:
        """The one material."""
        return (self.material,)
