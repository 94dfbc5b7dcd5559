"""Element size: the wavelength rule in the study area and its grading outward.

The rule (paper eq. 7, ``docs/physics.md``) bounds the element edge ``d`` by the shortest shear
wavelength at the top of the band, ``lambda_min = Vs_min / f_max``, with ``Vs_min`` the slowest
shear wave speed present in the model::

    d <= p * Vs_min / (n * f_max)

``n`` (default 8) counts node spacings per wavelength and ``p`` is the element order the mesh is
meant for: a P2 tetrahedron of edge ``d`` has nodes ``d / 2`` apart, so for ``p = 2`` the bound
on ``d`` doubles and the node spacing still meets the paper's rule (a P2 mesh at the same node
spacing is also far more accurate: about 6 nodes per wavelength in P2 match 12 in P1).

Gmsh's edges come out longer than the size asked for (box test: mean 1.29 h, 95th percentile
1.73 h), so the size asked for is ``size_factor * bound`` (default 0.57); the mesh report
measures the edges against the bound itself.

Other limits, each a bound in the same sense: in the plane of the lining (along the axis and
around it) ``d <= p min(Vs_min, ...) / (n f_max)`` and ``d <= p lambda_b / n`` with ``lambda_b``
the lining's bending wavelength at ``f_max`` (:func:`mesh.lining.bending_wavelength_m`); through
its thickness the lining (:mod:`mesh.lining`) has at least ``lining_elements_through_thickness``
node spacings (elements in P1); the quarter pad footprint at least
``footprint_elements`` along each half-side. Away from the footprint the size grows linearly with
distance at slope ``growth_rate`` (each element about that fraction larger than its neighbour),
up to the local limit. In the absorbing zone the size grows from the
study-area size with the depth into the zone, up to ``p Vs_min / (n_a f_max)`` (default
``n_a = 3``) so that the damped waves are still carried by the mesh.

The ``"auto"`` absorbing thickness is one P wavelength of the fastest layer (the longest
wavelength) at the lowest frequency the mesh serves, capped: at low frequencies a wavelength is
longer than any affordable model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate as v
from .geometry import Layout
from .params import MeshSettings

__all__ = ["SizeRule", "size_rule", "absorbing_thickness", "SizeField", "arc_spacing_m",
           "ARC_SEGMENTS_PER_CIRCLE"]


@dataclass(frozen=True)
class SizeRule:
    """Bounds and Gmsh targets of the element size, m.

    ``*_bound_m`` are the limits the mesh must satisfy (checked by the report);
    ``*_target_m = size_factor * bound`` is what Gmsh is asked for (and the exact in-plane
    spacing of the structured lining). ``lining_bound_m`` bounds the lining's edges in its plane,
    ``lining_thickness_bound_m = p t / n_t`` through its thickness (everywhere in the structured
    blocks, and isotropically within ``lining_refined_radius_m`` of the footprint).
    """

    f_max_hz: float
    slowest_shear_wave_speed_m_s: float
    element_order: int
    elements_per_wavelength: float
    size_factor: float
    growth_rate: float
    bound_m: float
    lining_bound_m: float | None
    lining_thickness_bound_m: float | None
    lining_refined_radius_m: float | None
    footprint_bound_m: float | None
    absorbing_bound_m: float

    @property
    def target_m(self) -> float:
        """Gmsh size in the study soil, m."""
        return self.size_factor * self.bound_m

    @property
    def lining_target_m(self) -> float | None:
        """In-plane spacing of the structured study lining, m (``None`` without a tunnel)."""
        return None if self.lining_bound_m is None else self.size_factor * self.lining_bound_m

    @property
    def footprint_target_m(self) -> float | None:
        """Gmsh size on the pad footprint, m (``None`` without a tunnel)."""
        return None if self.footprint_bound_m is None else self.size_factor * self.footprint_bound_m

    @property
    def near_lining_target_m(self) -> float | None:
        """Gmsh size near the load, within ``lining_refined_radius_m`` of the footprint, m:
        ``size_factor * min(p t / n_t, lining_bound_m)`` (``None`` without a tunnel)."""
        if self.lining_bound_m is None:
            return None
        return self.size_factor * min(self.lining_thickness_bound_m, self.lining_bound_m)

    @property
    def absorbing_target_m(self) -> float:
        """Largest Gmsh size in the absorbing zone, m."""
        return self.size_factor * self.absorbing_bound_m


def absorbing_thickness(spec: float | str, *, cap_m: float, fastest_wave_speed_m_s: float,
                        band_min_hz: float | None) -> float:
    """Absorbing-zone thickness, m.

    Parameters
    ----------
    spec : float or "auto"
        A thickness in m, or ``"auto"``: ``min(Vp_max / band_min_hz, cap_m)``, one wavelength of
        the fastest (longest) body wave, the P wave, at the lowest frequency; the cap when
        ``band_min_hz`` is ``None``. Sized for the P wave because it is the longest: on the
        Stokes case at 125 Hz a zone one shear wavelength thick left a 25 % error, one P
        wavelength 6.7 % (``docs/fem.md``).
    cap_m : float
        Upper limit of the automatic thickness, m.
    fastest_wave_speed_m_s : float
        Fastest P-wave speed of the soil, m/s.
    band_min_hz : float or None
        Lowest frequency the mesh serves, Hz (> 0).
    """
    if spec != "auto":
        return float(spec)
    if band_min_hz is None:
        return float(cap_m)
    band_min_hz = v.positive("band_min_hz", band_min_hz, "Hz")
    return min(fastest_wave_speed_m_s / band_min_hz, float(cap_m))


def size_rule(f_max_hz: float, *, slowest_shear_wave_speed_m_s: float, settings: MeshSettings,
              lining_thickness_m: float | None = None,
              lining_bending_wavelength_m: float | None = None,
              footprint_half_sides_m: tuple[float, float] | None = None) -> SizeRule:
    """The size bounds for a mesh that serves frequencies up to ``f_max_hz``.

    Parameters
    ----------
    f_max_hz : float
        Highest frequency, Hz (> 0).
    slowest_shear_wave_speed_m_s : float
        Slowest shear wave speed present in the model, m/s.
    settings : MeshSettings
        Ratio, order, size factor, lining and footprint resolution, grading.
    lining_thickness_m : float, optional
        Lining thickness, m; ``None`` without a tunnel.
    lining_bending_wavelength_m : float, optional
        Bending wavelength of the lining at ``f_max_hz``, m; ``None`` without a tunnel.
    footprint_half_sides_m : (float, float), optional
        Half-length and half-width of the pad footprint, m; ``None`` without a tunnel.
    """
    f_max_hz = v.positive("f_max_hz", f_max_hz, "Hz")
    vs = v.positive("slowest_shear_wave_speed_m_s", slowest_shear_wave_speed_m_s, "m/s")
    p, n = settings.element_order, settings.elements_per_wavelength
    bound = p * vs / (n * f_max_hz)
    lining = through = refined = footprint = None
    if (lining_thickness_m is None) != (lining_bending_wavelength_m is None):
        raise ValueError("size_rule needs both lining_thickness_m and lining_bending_wavelength_m "
                         "for a tunnel, or neither")
    if lining_bending_wavelength_m is not None:
        wavelength = v.positive("lining_bending_wavelength_m", lining_bending_wavelength_m, "m")
        lining = min(bound, p * wavelength / n)
        # n_t counts node spacings, as n does: a P2 element through the thickness has two
        through = p * v.positive("lining_thickness_m", lining_thickness_m, "m") / \
            settings.lining_elements_through_thickness
        refined = settings.lining_refined_radius_m
    if footprint_half_sides_m is not None:
        footprint = min(lining if lining is not None else bound,
                        min(footprint_half_sides_m) / settings.footprint_elements)
    absorbing = p * vs / (settings.absorbing_elements_per_wavelength * f_max_hz)
    return SizeRule(f_max_hz, vs, p, n, settings.size_factor, settings.growth_rate, bound,
                    lining, through, refined, footprint, absorbing)


#: Fewest elements per full circle around the lining: faceting a circle into n chords loses
#: ``1 - sin(2 pi / n) / (2 pi / n)`` of its area, 0.16 % for n = 64.
ARC_SEGMENTS_PER_CIRCLE = 64


def arc_spacing_m(radius_m: float) -> float:
    """Largest element size along a circle of ``radius_m`` (its curvature), m."""
    return 2.0 * math.pi * radius_m / ARC_SEGMENTS_PER_CIRCLE


class SizeField:
    """The Gmsh target size as one closed-form function of position.

    The same formula is handed to Gmsh as a ``MathEval`` field (:attr:`expression`) and evaluated
    here with numpy (:meth:`__call__`), so the report can compare each edge with what was asked.

    ``h = min(h_soil, h_footprint, h_near, h_arc)`` with, for ``r = sqrt(x^2 + y^2)``, the
    distance ``e = sqrt(max(x - x_f, 0)^2 + (y + r_inner)^2 + max(z - z_f, 0)^2)`` to the
    footprint and the depth into the absorbing zone ``s = max(r - r_study, z - l_study, 0)``::

        h_soil      = min(h_abs, h_t + g s)
        h_footprint = h_f + g e
        h_near      = h_n + g max(e - R_n, 0),   h_n = size_factor min(p t / n_t, lining bound)
        h_arc       = 2 pi r_o / ARC_SEGMENTS_PER_CIRCLE + g max(r - r_o, 0)

    ``h_near`` keeps ``n_t`` elements through the lining within ``R_n = lining_refined_radius_m``
    of the load, where the lining bends under the footprint.

    ``h_arc`` keeps the lining's curvature resolved where the waves are long (chords of at most
    ``2 pi / 64``: 0.16 % of the area lost to faceting).

    The lining is structured (:mod:`mesh.lining`) except for its near cell around the load,
    where this field grades the lining from the footprint's size to the structured blocks'
    spacing at the cell's edge; elsewhere the field is what the soil bonded to it gets.

    The footprint term uses the distance to the footprint's chord box, which differs from the
    distance to the curved patch by less than its sagitta (3 mm for the Turin default).
    """

    def __init__(self, rule: SizeRule, layout: Layout):
        g = rule.growth_rate
        r = "sqrt(x^2+y^2)"
        depth = (f"max(max({r}-{layout.study_radius_m!r},z-{layout.study_length_m!r}),0)")
        terms = [f"min({rule.absorbing_target_m!r},{rule.target_m!r}+{g!r}*{depth})"]
        if layout.has_tunnel:
            xf = layout.inner_radius_m * math.sin(layout.footprint_half_angle_rad)
            dist = (f"sqrt(max(x-{xf!r},0)^2+(y+{layout.inner_radius_m!r})^2"
                    f"+max(z-{layout.footprint_half_length_m!r},0)^2)")
            terms.append(f"{rule.footprint_target_m!r}+{g!r}*{dist}")
            terms.append(f"{rule.near_lining_target_m!r}+{g!r}*max({dist}-{rule.lining_refined_radius_m!r},0)")
            ro = layout.lining_outer_radius_m
            terms.append(f"{arc_spacing_m(ro)!r}+{g!r}*max({r}-{ro!r},0)")
        expression = terms[0]
        for term in terms[1:]:
            expression = f"min({expression},{term})"
        self.expression = expression

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Target size at ``points`` of shape ``(n, 3)``, m."""
        points = np.asarray(points, dtype=float)
        namespace = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2],
                     "sqrt": np.sqrt, "min": np.minimum, "max": np.maximum,
                     "__builtins__": {}}
        # The expression is generated above from floats only; ^ is Gmsh's power operator.
        return np.broadcast_to(eval(self.expression.replace("^", "**"), namespace),
                               points.shape[:1]).copy()
