"""Tests of the pipe-in-pipe solution (coupling.lined_tunnel) and of the 2.5D FE model against it."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import special

from coupling import lined_tunnel as lt
from coupling.lined_tunnel import ElasticSolid, LinedTunnel, lined_tunnel_soil_frf, section_response

SITE = Path(__file__).resolve().parents[1] / "sites" / "turin_full_space.toml"  # homogeneous full space
SOIL = ElasticSolid(400.0, 0.3, 2000.0, 0.03)
LINING = ElasticSolid.from_youngs(youngs_modulus_pa=30e9, poisson_ratio=0.2, density_kg_m3=2500.0, damping_ratio=0.03)
TURIN = LinedTunnel(3.4, 0.3, LINING, SOIL, footprint_width_m=0.3, footprint_length_m=0.2)


def test_cylinder_function_ratios_match_scipy_where_it_is_finite():
    z = np.array([0.05 - 0.001j, 1.3 - 0.05j, 20 - 0.5j, 0.2 - 30j, 300 - 3j])
    n = np.arange(61)[:, None]
    checks = [
        (lt._ratios_j(z, 60), special.jv(n + 1, z) / special.jv(n, z)),
        (lt._ratios_h(z, 60), special.hankel2(n + 1, z) / special.hankel2(n, z)),
        (lt._across_j(z, 1.09 * z, lt._ratios_j(z, 60), lt._ratios_j(1.09 * z, 60)),
         special.jv(n, z) / special.jv(n, 1.09 * z)),
        (lt._across_h(z, 1.09 * z, lt._ratios_h(z, 60), lt._ratios_h(1.09 * z, 60)),
         special.hankel2(n, z) / special.hankel2(n, 1.09 * z)),
    ]
    for ours, reference in checks:
        finite = np.isfinite(reference) & (np.abs(reference) > 1e-250)
        assert finite.sum() > 200
        np.testing.assert_allclose(ours[finite], reference[finite], rtol=1e-11)
    # where scipy under/overflows (order 900 at small argument) the ratios stay finite
    assert np.all(np.isfinite(lt._across_j(z[:1], 1.09 * z[:1], lt._ratios_j(z[:1], 900), lt._ratios_j(1.09 * z[:1], 900))))


def test_static_limit_is_the_compound_lame_cylinder():
    # uniform pressure p on the inner surface, plane strain (k = 0, omega -> 0): the lining carries
    # u = A r + B / r, the soil u = C / r (Lame); continuity of u and sigma_rr at b
    elastic_lining = ElasticSolid.from_youngs(youngs_modulus_pa=30e9, poisson_ratio=0.2, density_kg_m3=2500.0,
                                              damping_ratio=0.0)
    tunnel = LinedTunnel(3.4, 0.3, elastic_lining, ElasticSolid(400.0, 0.3, 2000.0, 0.0), 0.3, 0.2)
    a, b, p = 3.4, 3.7, 1.0
    (l1, m1), (_, m2) = [tuple(x.real for x in s.lame_pa) for s in (tunnel.lining, tunnel.soil)]
    matrix = np.array([[2 * (l1 + m1), -2 * m1 / a**2, 0], [b, 1 / b, -1 / b], [2 * (l1 + m1), -2 * m1 / b**2, 2 * m2 / b**2]])
    big_a, big_b, big_c = np.linalg.solve(matrix, [-p, 0, 0])
    fields = lt._modal_fields(tunnel, 1e-2, np.array([0.0]), 2, np.array([p, 0.0, 0.0]), np.zeros(3))
    assert fields(a)[0, 0, 0] == pytest.approx(big_a * a + big_b / a, rel=1e-6)
    assert fields(3.55)[0, 0, 0] == pytest.approx(big_a * 3.55 + big_b / 3.55, rel=1e-6)
    assert fields(6.0)[0, 0, 0] == pytest.approx(big_c / 6.0, rel=1e-6)


def test_a_lining_of_soil_is_invisible():
    # lining = soil: the field must not depend on where the (fictitious) interface lies
    k = np.array([0.0, 0.5, 2.0, 3.1, 5.0, 20.0, 80.0])
    omega = 2 * math.pi * 50
    rng = np.random.default_rng(1)
    t_r, t_t = rng.random(41), rng.random(41)
    thin = lt._modal_fields(LinedTunnel(3.4, 0.3, SOIL, SOIL, 0.3, 0.2), omega, k, 40, t_r, t_t)
    thick = lt._modal_fields(LinedTunnel(3.4, 1.1, SOIL, SOIL, 0.3, 0.2), omega, k, 40, t_r, t_t)
    for r in (3.4, 3.6, 4.0, 6.0):
        assert np.abs(thin(r) - thick(r)).max() < 1e-9 * np.abs(thin(r)).max()


def test_boundary_tractions_and_equilibrium():
    t_r, t_t, _, _ = lt._footprint_tractions(TURIN, 300)
    for f in (2.0, 300.0):
        omega = 2 * math.pi * f
        k = np.array([0.0, 0.5 * omega / 400, omega / 400, 3 * omega / 400, 50.0])
        fields = lt._modal_fields(TURIN, omega, k, 300, t_r, t_t)(3.4)
        scale = np.abs(t_r).max()
        assert np.abs(fields[3] + t_r[:, None]).max() < 1e-6 * scale  # -sigma_rr = t_r on r = a
        assert np.abs(fields[4] + t_t[:, None]).max() < 1e-6 * scale
        assert np.abs(fields[5]).max() < 1e-6 * scale
    # static: the vertical resultant of the soil's tractions on any circle balances the unit load
    fields = lt._modal_fields(TURIN, 1e-2, np.array([0.0]), 300, t_r, t_t)
    for radius in (3.7, 5.0, 10.0):
        f = fields(radius)
        resultant = math.pi * radius * (-f[3, 1, 0] + f[4, 1, 0])  # int sigma.e_r . e_y r dtheta, order 1
        assert resultant == pytest.approx(-1.0, abs=1e-3)
    # the load's own resultant is exactly 1 N/m
    assert math.pi * 3.4 * (-t_r[1] + t_t[1]) == pytest.approx(1.0, rel=1e-12)


def test_footprint_average_converges_with_the_orders():
    for f in (2.0, 300.0):
        omega = 2 * math.pi * f
        k = np.array([0.0, omega / 400, 20.0])
        default, _ = section_response(TURIN, omega, k)
        fine, _ = section_response(TURIN, omega, k, orders=1200)
        coarse, _ = section_response(TURIN, omega, k, orders=60)
        error = np.abs(default - fine) / np.abs(fine)
        assert error.max() < 5e-3 and error[:2].max() < 1e-3  # k = 0 and k_S: 1e-5 to 5e-4
        assert np.abs(coarse - fine)[0] > 10 * np.abs(default - fine)[0]


def test_site_and_bad_inputs():
    site = tomllib.load(open(SITE, "rb"))
    tunnel = LinedTunnel.from_site(site)
    assert tunnel.outer_radius_m == pytest.approx(3.7) and tunnel.lining.shear_wave_speed_m_s == pytest.approx(
        LINING.shear_wave_speed_m_s)
    with pytest.raises(ValueError, match="poisson_ratio"):
        ElasticSolid(400.0, 0.5, 2000.0, 0.03)
    with pytest.raises(ValueError, match="footprint_width_m"):
        LinedTunnel(0.1, 0.3, LINING, SOIL, 0.5, 0.2)
    with pytest.raises(ValueError, match="points_m"):
        section_response(TURIN, 100.0, [0.0], points_m=[(0.0, 0.0)])
    with pytest.raises(ValueError, match="orders"):
        section_response(TURIN, 100.0, [0.0], orders=0)
    layered = dict(site, soil={"layers": [site["soil"]["layers"][0]] * 2})
    with pytest.raises(ValueError, match="homogeneous"):
        LinedTunnel.from_site(layered)


# ---------------------------------------------------------------- the 2.5D FE model against it

fem25d = pytest.importorskip("fem.fem25d", reason="the 2.5D model needs scikit-fem and gmsh")


def _fe_section(frequency_hz: float, lower_hz: float):
    from fem.fem25d import Fem25dSettings, SectionModel
    from fem.fem25d.frf import _materials, element_size_function, section_geometry
    from fem.fem25d.operators import assemble_operators
    from fem.fem25d.pml import PerfectlyMatchedLayer
    from fem.fem25d.solvers import make_solver
    from mesh.section import build_section

    pytest.importorskip("skfem")
    pytest.importorskip("gmsh")
    model = SectionModel.from_site(tomllib.load(open(SITE, "rb")))
    settings = Fem25dSettings()
    geometry = section_geometry(model, settings)
    section = build_section(geometry, element_size_function(model, settings, frequency_hz))
    pml = fem25d.frf.band_pml(model, settings, geometry, lower_hz)
    assert isinstance(pml, PerfectlyMatchedLayer)
    operators = assemble_operators(section, _materials(model, geometry), model, pml, order=2)
    return operators, make_solver(operators.pattern, "auto")


def test_fe_section_response_matches_pipe_in_pipe():
    f = 50.0
    omega = 2 * math.pi * f
    operators, solver = _fe_section(f, 33.0)
    k = np.array([0.0, 0.3, 0.7, 0.785, 0.94, 2.4])  # k_S = 0.785 rad/m
    exact, exact_receiver = section_response(TURIN, omega, k, points_m=[(0.6, -3.3467)])
    try:
        for j, kj in enumerate(k):
            solver.factor(operators.values(kj, omega, upper=solver.takes_upper))
            u = solver.solve(operators.load)
            assert complex(operators.footprint_average @ u) == pytest.approx(exact[j], rel=3e-3)
            assert complex((operators.receivers @ u)[0]) == pytest.approx(exact_receiver[0, j], rel=3e-3)
    finally:
        solver.release()


def _levels(ours, reference, driving_point):
    """Median, 90th percentile and worst (where |reference| > 1e-5 of the driving point) of
    |20 log10(|ours| / |reference|)| over distance, dB: the issue-12 criteria are 0.5 / 1 / 2 dB."""
    level = np.abs(20 * np.log10(np.abs(ours) / np.abs(reference)))
    big = np.abs(reference) > 1e-5 * abs(driving_point)
    return np.median(level), np.percentile(level, 90), level[big].max()


@pytest.fixture(scope="module")
def exact_32hz():
    """The pipe-in-pipe FRFs at 32 Hz, 0-40 m every 0.25 m (the 2.5D default distances)."""
    from fem.fem25d import Fem25dSettings

    tunnel = LinedTunnel.from_site(tomllib.load(open(SITE, "rb")))
    return lined_tunnel_soil_frf(tunnel, [32.0], Fem25dSettings().distance_m, receivers={"sensor": (0.6, -3.3467)},
                                 progress=False)


def _top_of_the_17_32_hz_band(exact, **overrides):
    """The criteria at 32 Hz in the sweep's band 17-32 Hz (mesh for 32 Hz, PML stretched for 17 Hz),
    per output: (median, p90, worst) in dB."""
    from fem.fem25d import Fem25dSettings, SectionModel
    from fem.fem25d.frf import _solve_band

    pytest.importorskip("skfem")
    pytest.importorskip("gmsh")
    settings = Fem25dSettings(**overrides)
    assert [(lo, up) for lo, up, _ in settings.bands(np.arange(1.0, 301.0)) if lo <= 32 <= up] == [(17.0, 32.0)]
    model = SectionModel.from_site(tomllib.load(open(SITE, "rb")))
    invert, receivers, *_ = _solve_band(model, settings, 17.0, 32.0, np.array([32.0]))
    driving = exact.invert_m_per_n[0, 0]
    return [_levels(invert[0], exact.invert_m_per_n[0], driving),
            _levels(receivers[0, 0], exact.receiver_m_per_n[0, 0], driving)]


@pytest.mark.slow
def test_fe_frfs_match_pipe_in_pipe_at_the_top_of_the_17_32_hz_band(exact_32hz):
    # the point that failed in the full sweep (3.4 dB at 35.25 m), with the default settings: the
    # PML check refines the band's PML there (docs/fem25d.md); without the check it fails
    for median, p90, worst in _top_of_the_17_32_hz_band(exact_32hz):
        assert median < 0.5 and p90 < 1.0 and worst < 2.0, (median, p90, worst)
    unchecked = _top_of_the_17_32_hz_band(exact_32hz, pml_max_refinements=0)
    assert max(worst for _, _, worst in unchecked) > 2.0, unchecked


@pytest.mark.slow
def test_a_pml_of_twice_the_elements_meets_the_criteria_at_the_top_of_the_band(exact_32hz):
    # the cause of the failure above: the same stretch through 16 elements instead of 8
    for median, p90, worst in _top_of_the_17_32_hz_band(exact_32hz, pml_elements=16):
        assert median < 0.5 and p90 < 0.1 and worst < 1.0, (median, p90, worst)


@pytest.mark.slow
def test_fe_frfs_match_pipe_in_pipe_at_every_distance():
    # the issue-12 criteria on the low and the high end: median 0.5 dB, 90th percentile 1 dB, worst
    # 2 dB where the receptance is above 1e-5 of the driving point, 0-40 m
    pytest.importorskip("skfem")
    pytest.importorskip("gmsh")
    from fem.fem25d import Fem25dSettings, SectionModel, compute_section_frf

    site = tomllib.load(open(SITE, "rb"))
    frequency = np.array([2.0, 300.0])
    settings = Fem25dSettings()
    fe = compute_section_frf(SectionModel.from_site(site), frequency, settings=settings, progress=False)
    exact = lined_tunnel_soil_frf(TURIN, frequency, settings.distance_m, receivers={"sensor": (0.6, -3.3467)},
                                  progress=False)
    for i in range(frequency.size):
        for ours, reference in ((fe.invert_m_per_n[i], exact.invert_m_per_n[i]),
                                (fe.receiver_m_per_n[i, 0], exact.receiver_m_per_n[i, 0])):
            median, p90, worst = _levels(ours, reference, exact.invert_m_per_n[i, 0])
            assert median < 0.5 and p90 < 1.0 and worst < 2.0, (frequency[i], median, p90, worst)
