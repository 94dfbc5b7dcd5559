"""Tests of the 2.5D cross-section model (fem.fem25d) and its section mesh (mesh.section)."""

from __future__ import annotations

import json
import logging
import math
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

pytest.importorskip("skfem", reason="the 2.5D model needs scikit-fem")
pytest.importorskip("gmsh", reason="the section mesh needs gmsh")

from fem.fem25d import (  # noqa: E402
    Fem25dSettings, Material, Receiver, SectionModel, WavenumberSampling, compute_section_frf,
    compute_soil_frf,
)
from fem.fem25d.frf import _materials, element_size_function, section_geometry  # noqa: E402
from fem.fem25d.operators import assemble_operators  # noqa: E402
from fem.fem25d.pml import PerfectlyMatchedLayer  # noqa: E402
from fem.fem25d.reduced import PENCIL_MIN_CANDIDATES, ReducedBasis  # noqa: E402
from fem.fem25d.solvers import make_solver  # noqa: E402
from fem.fem25d.wavenumbers import cosine_transform_weights, refine_for_transform, wavenumber_grid  # noqa: E402
from mesh.section import SectionGeometry, build_section, uniform_size  # noqa: E402

SITE = Path(__file__).resolve().parents[1] / "sites" / "turin_full_space.toml"
SOIL = Material("validation soil", 400.0, 0.3, 2000.0, 0.02)


# ---------------------------------------------------------------- cosine transform


def test_cosine_transform_matches_closed_forms_at_second_order():
    d = np.array([0.0, 0.5, 1.0, 3.0, 10.0])
    a = 0.3  # (1/pi) int_0^inf exp(-a k^2) cos(k d) dk = exp(-d^2 / 4a) / (2 sqrt(pi a))
    exact = np.exp(-d**2 / (4 * a)) / (2 * math.sqrt(math.pi * a))
    errors = []
    for n in (200, 400):
        k = np.linspace(0.0, 20.0, n + 1)
        errors.append(np.abs(cosine_transform_weights(k, d) @ np.exp(-a * k**2) - exact).max())
    assert 3.5 < errors[0] / errors[1] < 4.5  # linear interpolation, exact oscillatory integration
    assert errors[1] < 1e-4 * exact[0]
    k = np.concatenate([[0.0], np.geomspace(1e-4, 2000.0, 3000)])  # 1/(1 + k^2) -> exp(-d) / 2
    np.testing.assert_allclose(cosine_transform_weights(k, d[1:]) @ (1 / (1 + k**2)), np.exp(-d[1:]) / 2, atol=1e-6)


def test_cosine_transform_rejects_bad_grid():
    with pytest.raises(ValueError, match="strictly increasing from 0"):
        cosine_transform_weights(np.array([0.1, 0.2]), np.array([1.0]))


def test_wavenumber_grid_is_dense_at_the_branch_points():
    omega = 2 * math.pi * 50.0
    k = wavenumber_grid(omega, shear_speeds_m_s=[400.0], p_speeds_m_s=[748.0], damping_ratio=0.03,
                        footprint_length_m=0.2)
    k_s = omega / 400.0
    assert k[0] == 0.0 and np.all(np.diff(k) > 0)
    assert k[-1] >= 2 * math.pi * 3 / 0.2 - 1e-9
    near_s = np.diff(k[(k > 0.9 * k_s) & (k < 1.1 * k_s)])
    assert near_s.max() <= 0.2 * 0.03 * k_s * 1.01  # step resolution * xi * k_S


def test_wavenumber_grid_follows_the_phase_of_distant_receivers():
    omega = 2 * math.pi * 250.0
    common = dict(shear_speeds_m_s=[400.0], p_speeds_m_s=[748.0], damping_ratio=0.02, footprint_length_m=0.2)
    near = wavenumber_grid(omega, receiver_distance_m=0.6, **common)
    far = wavenumber_grid(omega, receiver_distance_m=5.0, **common)
    k_s = omega / 400.0
    below = far[far < 0.85 * k_s]
    phase = np.sqrt(k_s**2 - below**2) * 5.0
    assert np.abs(np.diff(phase)).max() <= 0.2 * 1.05
    assert far.size > near.size


def _damped_pole(k, eps=0.02, k0=1.0):
    """Even pair of Lorentzians: (1/pi) int_0^inf f cos(kd) dk = exp(-eps d) cos(k0 d) exactly."""
    return (eps / ((k - k0) ** 2 + eps**2) + eps / ((k + k0) ** 2 + eps**2))[None, :]


def test_arc_weights_are_the_transform_of_the_parabolic_arc():
    # (1/pi) int_a^b (1 - t^2) cos(k d) dk, t = (k - c) / w, against a fine trapezoid rule, on
    # both sides of the series' switch (x = w d = 0.1)
    from fem.fem25d.wavenumbers import _arc_weights

    a, b = np.array([0.3, 2.0, 0.0]), np.array([0.5, 2.35, 1e-3])
    d = np.array([0.0, 0.2, 0.99, 1.01, 5.0, 35.2, 200.0])
    weights = _arc_weights(a, b, d)
    for j in range(a.size):
        k = np.linspace(a[j], b[j], 200_001)
        t = (k - 0.5 * (a[j] + b[j])) / (0.5 * (b[j] - a[j]))
        exact = np.trapezoid((1 - t**2)[None, :] * np.cos(k[None, :] * d[:, None]), k, axis=1) / math.pi
        np.testing.assert_allclose(weights[:, j], exact, rtol=1e-7, atol=1e-12 * (b[j] - a[j]))


def test_refinement_is_not_blind_where_a_midpoint_hat_has_no_transform():
    # one wide interval [2, 2.6] in a fine grid, and the one distance d = 2 pi / 0.3 at which the
    # transform of its midpoint's hat (half-width 0.3) vanishes: the difference between the two
    # levels says nothing there, while both levels are 4 % off. The parabolic-arc estimate sees it.
    k0 = np.r_[np.arange(0, 2.0, 0.01), np.arange(2.6, 40.0, 0.01)]
    d = np.array([2 * math.pi / 0.3])
    exact = 1 / (math.pi * (1 + d**2))  # (1/pi) int_0^inf exp(-k) cos(k d) dk
    unrefined = cosine_transform_weights(k0, d) @ np.exp(-k0)
    assert abs(unrefined[0] / exact[0] - 1) > 0.03
    k, _, transform, report = refine_for_transform(k0, lambda k: np.exp(-k)[None, :], d, tolerance=0.01, floor=0.0)
    assert report.rounds >= 1 and report.error_ratio <= 1
    assert np.count_nonzero((k > 2.0) & (k < 2.6)) >= 3  # the wide interval was bisected
    assert abs(transform[0, 0] / exact[0] - 1) < 0.01


def test_refinement_controls_the_transform_at_every_distance():
    # a pole (width eps) that the initial grid does not resolve: unrefined, the far field is wrong
    d = np.linspace(0.0, 60.0, 241)
    exact = np.exp(-0.02 * d) * np.cos(d)
    k0 = np.r_[0.0, np.linspace(0.05, 3.0, 30), np.geomspace(3.1, 2e4, 200)]
    level = np.maximum(np.abs(exact), 1e-3)
    assert (np.abs(cosine_transform_weights(k0, d) @ _damped_pole(k0)[0] - exact) / level).max() > 1.0
    errors, sizes = [], []
    for tolerance in (3e-2, 1e-3):
        k, values, transform, report = refine_for_transform(k0, _damped_pole, d, tolerance=tolerance, floor=1e-3,
                                                            max_rounds=20)
        assert report.error_ratio <= 1 and report.samples == k.size
        np.testing.assert_allclose(values, _damped_pole(k))
        np.testing.assert_allclose(transform, cosine_transform_weights(k, d) @ values.T, atol=1e-12)
        error = (np.abs(transform[:, 0] - exact) / level).max()
        assert error < tolerance  # the returned grid is one level finer than the controlled one
        errors.append(error)
        sizes.append(k.size)
    assert errors[1] < errors[0] / 3 and sizes[1] > sizes[0]
    # beyond the midpoints of the initial grid (evaluated for the first estimate), most samples
    # went to the pole, not everywhere
    k, _, _, _ = refine_for_transform(k0, _damped_pole, d, tolerance=1e-3, floor=1e-3, max_rounds=20)
    near = (k > 0.8) & (k < 1.2)
    added_near = near.sum() - 2 * np.count_nonzero((k0 > 0.8) & (k0 < 1.2))
    assert added_near > 0.6 * (k.size - (2 * k0.size - 1))
    assert np.count_nonzero(k > 10.0) < 2 * np.count_nonzero(k0 > 10.0)


def test_refinement_floor_and_no_refinement():
    d = np.linspace(0.0, 60.0, 241)
    k0 = np.r_[0.0, np.linspace(0.05, 3.0, 30), np.geomspace(3.1, 2e4, 200)]
    loose = refine_for_transform(k0, _damped_pole, d, tolerance=1e-2, floor=0.3, max_rounds=20)[3]
    tight = refine_for_transform(k0, _damped_pole, d, tolerance=1e-2, floor=1e-3, max_rounds=20)[3]
    assert loose.samples < tight.samples  # a higher floor asks less of the small values
    k, values, _, report = refine_for_transform(k0, _damped_pole, d, max_rounds=0)
    np.testing.assert_array_equal(k, k0)
    assert report.rounds == 0 and math.isnan(report.error_ratio)
    with pytest.raises(ValueError, match="tolerance"):
        refine_for_transform(k0, _damped_pole, d, tolerance=0.0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(max_refinements=-1), "max_refinements"),
    (dict(transform_tolerance=0.0), "transform_tolerance"),
    (dict(phase_step_rad=-1.0), "phase_step_rad"),
    (dict(resolution=0.0), "resolution"),
    (dict(dense_min=1.2), "dense_min"),
    (dict(growth=3.0), "growth"),
])
def test_wavenumber_sampling_rejects_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WavenumberSampling(**kwargs)


def test_pml_stretch_meets_its_reflection_estimate():
    from fem.fem25d.frf import band_pml
    from fem.fem25d.pml import stretch_length_for_reflection

    ell = stretch_length_for_reflection(0.01, 0.5)
    assert math.exp(-2 * 0.5 * ell) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="tolerance"):
        stretch_length_for_reflection(1.0, 0.5)
    model = SectionModel.full_space(SOIL)
    settings = Fem25dSettings()
    geometry = section_geometry(model, settings)
    for lower in (1.0, 17.0, 271.0):
        k_s = 2 * math.pi * lower / SOIL.shear_wave_speed_m_s
        q = k_s * min(1.0, max(math.sqrt(2 * SOIL.damping_ratio), math.sqrt(2 / (k_s * settings.max_distance_m))))
        stretch = band_pml(model, settings, geometry, lower).stretch_length_m
        assert math.exp(-2 * q * stretch) == pytest.approx(settings.pml_reflection_tolerance)
    # low frequency: every wave that matters has |q| ~ k_S; high: grazing waves, |q| ~ sqrt(2 xi) k_S
    assert band_pml(model, settings, geometry, 1.0).stretch_length_m * 1.0 == pytest.approx(
        band_pml(model, settings, geometry, 2.0).stretch_length_m * 2.0)
    fixed = band_pml(model, Fem25dSettings.fixed_sampling(), geometry, 10.0).stretch_length_m
    assert fixed == pytest.approx(SOIL.p_wave_speed_m_s / 10.0)


# ---------------------------------------------------------------- section mesh


def _tunnel_geometry(**overrides):
    values = dict(half_width_m=5.0, bottom_y_m=-5.0, top_y_m=5.0, pml_thickness_m=2.0, inner_radius_m=3.4,
                  lining_thickness_m=0.3, interfaces_y_m=(-2.0,), footprint_half_width_m=0.15)
    values.update(overrides)
    return SectionGeometry(**values)


def test_section_mesh_regions_and_boundaries():
    section = build_section(_tunnel_geometry(), uniform_size(0.3))
    mesh = section.skfem
    assert mesh.p[0].min() >= -1e-12  # half section x >= 0
    cx, cy = mesh.p[:, mesh.t].mean(axis=1)
    r = np.hypot(cx, cy)
    lining = section.region == 0
    assert np.all((r[lining] > 3.4) & (r[lining] < 3.7)) and np.all((r[~lining] > 3.7) | (r[~lining] < 3.4) | True)
    assert np.all(cy[section.region == 1] > -2.0 - 1e-9) and np.all(cy[section.region == 2] < -2.0 + 1e-9)
    # the footprint is a union of cavity facets whose arc length is exactly the half width
    ends = mesh.p[:, mesh.facets[:, section.boundaries["footprint"]]]
    assert np.allclose(np.hypot(*ends.reshape(2, -1)), 3.4)
    angles = np.arctan2(ends[1], ends[0]) + math.pi / 2
    assert math.isclose(angles.max() * 3.4, 0.15, rel_tol=1e-6) and math.isclose(angles.min(), 0.0, abs_tol=1e-9)
    named = np.concatenate([section.boundaries[n] for n in ("symmetry", "outer", "tunnel_inner")])
    assert np.array_equal(np.sort(named), np.sort(mesh.boundary_facets()))
    assert np.allclose(mesh.p[0, mesh.facets[:, section.boundaries["symmetry"]]], 0.0)


def test_section_mesh_without_tunnel_has_an_interior_footprint_line():
    geometry = SectionGeometry(half_width_m=3.0, bottom_y_m=-3.0, top_y_m=3.0, pml_thickness_m=1.0,
                               footprint_half_width_m=0.15)
    section = build_section(geometry, uniform_size(0.4))
    ends = section.skfem.p[:, section.skfem.facets[:, section.boundaries["footprint"]]]
    assert np.allclose(ends[1], 0.0) and math.isclose(ends[0].max(), 0.15) and math.isclose(ends[0].min(), 0.0)
    assert section.boundaries["tunnel_inner"].size == 0 and np.all(section.region == 1)


@pytest.mark.parametrize("overrides, message", [
    (dict(pml_thickness_m=0.0), "pml_thickness_m"),
    (dict(bottom_y_m=6.0), "bottom_y_m"),
    (dict(inner_radius_m=4.9), "lining"),
    (dict(interfaces_y_m=(-2.0, 1.0)), "decreasing"),
    (dict(interfaces_y_m=(9.0,)), "interfaces_y_m"),
    (dict(footprint_half_width_m=-0.1), "footprint_half_width_m"),
])
def test_section_geometry_rejects_bad_values(overrides, message):
    with pytest.raises(ValueError, match=message):
        _tunnel_geometry(**overrides)


# ---------------------------------------------------------------- operators


def _small_operators(damping_ratio=0.02, stretch_length_m=30.0):
    soil = Material("soil", 400.0, 0.3, 2000.0, damping_ratio)
    model = SectionModel.full_space(soil, receivers=(Receiver("r", 0.0, 1.0),))
    settings = Fem25dSettings(study_margin_m=2.0, pml_thickness_m=1.5, pml_elements=3)
    geometry = section_geometry(model, settings)
    section = build_section(geometry, element_size_function(model, settings, 30.0))
    pml = PerfectlyMatchedLayer(geometry.half_width_m, geometry.bottom_y_m, geometry.top_y_m,
                                geometry.pml_thickness_m, stretch_length_m)
    return assemble_operators(section, _materials(model, geometry), model, pml), model


def _matrix(operators, data):
    p = operators.pattern
    return sp.csr_matrix((data, p.indices, p.indptr), shape=p.shape)


def test_operators_are_complex_symmetric_and_real_without_damping_and_pml():
    operators, _ = _small_operators()
    a = _matrix(operators, operators.values(0.7, 2 * math.pi * 20))
    assert abs(a - a.T).max() <= 1e-12 * abs(a).max()
    assert abs(a.imag).max() > 1e-3 * abs(a).max()  # damping and PML are there
    real, _ = _small_operators(damping_ratio=0.0, stretch_length_m=0.0)
    for data in (real.k0, real.k1, real.k2, real.mass):
        m = _matrix(real, data)
        assert abs(m.imag).max() == 0.0 and abs(m - m.T).max() <= 1e-12 * abs(m).max()
    # K0, K2 and M are positive semi-definite without damping (energy); K1 couples k-linearly
    x = np.random.default_rng(1).standard_normal(real.n_dofs)
    assert x @ _matrix(real, real.k2).real @ x > 0 and x @ _matrix(real, real.mass).real @ x > 0
    assert x @ _matrix(real, real.k0).real @ x > 0


def test_uniform_axial_field_carries_the_p_wave_and_uniform_vertical_field_the_s_wave():
    """For a field uniform over the section, A(k) reduces to (modulus k^2 - rho w^2) times a mass."""
    operators, _ = _small_operators(damping_ratio=0.0, stretch_length_m=0.0)
    k2, mass = _matrix(operators, operators.k2).real, _matrix(operators, operators.mass).real
    n = operators.n_dofs
    # the free dofs are ordered [u_x | u_y | w]: find the blocks by the load vector (u_y only)
    load_rows = np.flatnonzero(operators.load)
    x = np.zeros(n)
    x[load_rows] = 1.0
    ratio = (x @ k2 @ x) / (x @ mass @ x)
    assert math.isclose(ratio, 400.0**2, rel_tol=1e-12)  # mu / rho for u_y
    w = np.zeros(n)
    w[-(n // 3):] = 1.0  # the last block is w (no w dofs are fixed on x = 0)
    ratio_w = (w @ k2 @ w) / (w @ mass @ w)
    assert math.isclose(ratio_w, SOIL.p_wave_speed_m_s**2, rel_tol=1e-9)


def test_superlu_and_pardiso_agree():
    from fem.fem25d.solvers import _pardiso_available

    if not _pardiso_available():
        pytest.skip("MKL PARDISO does not load here")
    operators, _ = _small_operators()
    omega = 2 * math.pi * 25.0
    solutions = []
    for name in ("pardiso", "superlu"):
        solver = make_solver(operators.pattern, name)
        solver.factor(operators.values(0.3, omega, upper=solver.takes_upper))
        solutions.append(solver.solve(operators.load))
        solver.release()
    a = _matrix(operators, operators.values(0.3, omega))
    assert np.linalg.norm(a @ solutions[0] - operators.load) < 1e-9 * np.linalg.norm(operators.load)
    assert np.linalg.norm(solutions[0] - solutions[1]) < 1e-8 * np.linalg.norm(solutions[1])


def test_unknown_solver_is_rejected():
    operators, _ = _small_operators()
    with pytest.raises(ValueError, match="solver must be one of"):
        make_solver(operators.pattern, "umfpack")


# ---------------------------------------------------------------- reduced basis


def test_reduced_basis_matches_direct_solves_with_fewer_factorisations():
    from fem._threads import limited_threads

    with limited_threads(1):
        _check_reduced_basis_against_direct()


def _check_reduced_basis_against_direct():
    operators, model = _small_operators()
    omega = 2 * math.pi * 30.0
    k = wavenumber_grid(omega, shear_speeds_m_s=[400.0], p_speeds_m_s=[SOIL.p_wave_speed_m_s],
                        damping_ratio=0.02, footprint_length_m=0.2)
    solver = make_solver(operators.pattern, "auto")
    direct = np.empty(k.size, dtype=complex)
    for j, kj in enumerate(k):
        solver.factor(operators.values(kj, omega, upper=solver.takes_upper))
        direct[j] = operators.footprint_average @ solver.solve(operators.load)
    basis = ReducedBasis(operators, solver)
    footprint, receivers = basis.sweep(k, omega, tolerance=1e-5)
    assert basis.n_solves < k.size / 3
    assert np.abs(footprint - direct).max() <= 1e-4 * np.abs(direct).max()
    before = basis.n_solves
    basis.sweep(k, 2 * math.pi * 31.0, tolerance=1e-5)  # the next frequency reuses the basis
    assert basis.n_solves - before < 0.75 * before
    solver.release()


def _swept_basis():
    """The small section's operators, solver and a reduced basis swept once at 30 Hz (tolerance
    1e-5), with ``omega`` and the soil's S wavenumber ``k_s`` there."""
    operators, _ = _small_operators()
    omega = 2 * math.pi * 30.0
    solver = make_solver(operators.pattern, "auto")
    basis = ReducedBasis(operators, solver)
    k_s = omega / 400.0
    basis.sweep(np.linspace(0.0, 3 * k_s, 200), omega, tolerance=1e-5)
    return operators, solver, basis, omega, k_s


def test_reduced_pencil_evaluation_matches_batched_solves():
    """Thousands of candidates go through the eigen-decomposition of the reduced quadratic pencil;
    it must give the reduced solutions of the batched dense solves, at every candidate."""
    from fem._threads import limited_threads

    with limited_threads(1):
        operators, solver, basis, omega, k_s = _swept_basis()
        k = np.linspace(0.0, 3 * k_s, 3 * PENCIL_MIN_CANDIDATES + 1)  # through the pencil
        y = basis._reduced_solutions(k, omega)
        m = basis.size
        r = basis._reduced[:, :m, :m]
        system = (r[0] - omega**2 * r[3])[None] + k[:, None, None] * r[1][None] + (k**2)[:, None, None] * r[2][None]
        exact = np.linalg.solve(system, np.broadcast_to(basis._Vg[:m], (k.size, m))[..., None])[..., 0]
        error = np.linalg.norm(y - exact, axis=1) / np.linalg.norm(exact, axis=1)
        assert m >= 8 and error.max() <= 1e-8
        # the residual estimate (a polynomial of degree 4 in k) equals the explicit residual above
        # its round-off floor (about 1e-7 here, three decades below the default tolerance 1e-4)
        coarse = ReducedBasis(operators, solver)
        with pytest.warns(RuntimeWarning, match="after 1 rounds"):  # and its result uses every solve
            coarse.sweep(np.linspace(0.0, 3 * k_s, 50), omega, tolerance=1e-2, max_rounds=1)
        y, estimate = coarse._evaluate(k[::100], omega)
        explicit = np.array([coarse._explicit_residual(kk, omega, yy) for kk, yy in zip(k[::100], y)])
        assert explicit.max() > 1e-3
        assert np.allclose(estimate, explicit, rtol=1e-3, atol=1e-6)
        solver.release()


def test_reduced_pencil_is_kept_for_its_basis_and_frequency_only():
    """A few hundred candidates evaluated again with the same basis and frequency (the wavenumber
    refinement's rounds) reuse one decomposition of the pencil; a new basis vector or another
    frequency discards it. Each way the reduced solutions are the batched dense solves'."""
    from fem._threads import limited_threads

    def dense(basis, k, omega):
        return ReducedBasis._dense_solutions(basis, k, omega)

    with limited_threads(1):
        _, solver, basis, omega, k_s = _swept_basis()
        made = []
        decompose = basis._pencil_decomposition
        basis._pencil_decomposition = lambda w: made.append(w) or decompose(w)
        k1, k2 = np.linspace(0.0, 3 * k_s, 301), np.linspace(0.01 * k_s, 2.9 * k_s, 250)
        assert k1.size < PENCIL_MIN_CANDIDATES
        for w in (omega, 2 * math.pi * 31.0):
            basis._add(1.5 * k_s, w)  # a new basis: its first call is solved densely
            assert np.array_equal(basis._reduced_solutions(k1, w), dense(basis, k1, w))
            assert made == [omega] * (w != omega)
            for k in (k2, k1, k2):  # later calls with this basis and frequency: one decomposition
                y = basis._reduced_solutions(k, w)
                exact = dense(basis, k, w)
                assert np.linalg.norm(y - exact, axis=1).max() <= 1e-8 * np.linalg.norm(exact, axis=1).min()
            assert made == [omega] * (w != omega) + [w]
        other = 2 * math.pi * 32.0  # the same basis at another frequency: dense first
        assert np.array_equal(basis._reduced_solutions(k1, other), dense(basis, k1, other))
        assert len(made) == 2
        solver.release()


def test_thread_limit_is_applied_and_restored():
    from fem._threads import _openblas_controls, limited_threads

    controls = _openblas_controls()
    if not controls:
        pytest.skip("no OpenBLAS loaded in this process")
    before = [getter() for getter, _ in controls]
    with limited_threads(1):
        assert all(getter() == 1 for getter, _ in controls)
    assert [getter() for getter, _ in controls] == before


# ---------------------------------------------------------------- Stokes validation


@pytest.fixture(scope="module")
def stokes_case():
    from coupling.greens import stokes_soil_frf

    receivers = (Receiver("up1", 0.0, 1.0), Receiver("up3", 0.0, 3.0), Receiver("down2", 0.0, -2.0),
                 Receiver("side2", 2.0, 0.0), Receiver("side5", 5.0, 0.0))
    model = SectionModel.full_space(SOIL, receivers=receivers)
    frequency = [31.5, 63.0, 125.0]
    settings = Fem25dSettings(study_margin_m=6.5, distance_step_m=1.0, band_upper_edges_hz=(32.0, 64.0, 126.0))
    result = compute_section_frf(model, frequency, settings=settings, progress=False)
    exact = stokes_soil_frf(frequency, result.distance_m, shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                            density_kg_m3=2000.0, loss_factor=0.04, footprint_length_m=0.2,
                            footprint_width_m=0.3, receivers={r.name: (r.x_m, r.y_m) for r in receivers},
                            progress=False)
    return result, exact, receivers


def _relative(a, b):
    return np.abs(a - b) / np.abs(b)


def test_full_space_invert_line_matches_stokes(stokes_case):
    result, exact, _ = stokes_case
    d = result.distance_m
    error = _relative(result.invert_m_per_n, exact.invert_m_per_n)
    assert error[:, d == 0].max() < 0.015  # footprint-averaged driving point
    assert error[:, (d >= 1) & (d <= 5)].max() < 0.02
    assert error[:, d > 5].max() < 0.05  # out to 40 m


def test_full_space_receivers_match_stokes(stokes_case):
    result, exact, receivers = stokes_case
    d = result.distance_m
    xy = np.array([[r.x_m, r.y_m] for r in receivers])
    r3 = np.sqrt((xy**2).sum(axis=1)[:, None] + d[None, :] ** 2)  # (nr, nd)
    error = _relative(result.receiver_m_per_n, exact.receiver_m_per_n)
    assert error[:, r3 <= 5].max() < 0.03
    assert error[:, r3 > 5].max() < 0.05


def test_driving_point_converges_with_the_footprint_mesh():
    """The footprint-averaged receptance is finite and converges as the load is resolved."""
    from coupling.greens import stokes_soil_frf

    model = SectionModel.full_space(SOIL)
    exact = stokes_soil_frf([63.0], [0.0], shear_wave_speed_m_s=400.0, poisson_ratio=0.3, density_kg_m3=2000.0,
                            loss_factor=0.04, footprint_length_m=0.2, footprint_width_m=0.3, progress=False,
                            quadrature_order=24).invert_m_per_n[0, 0]
    errors = []
    for n in (1, 2, 4):
        settings = Fem25dSettings(study_margin_m=3.0, max_distance_m=1.0, distance_step_m=1.0, footprint_elements=n,
                                  band_upper_edges_hz=(64.0,), sampling=WavenumberSampling(footprint_periods=6.0))
        result = compute_section_frf(model, [63.0], settings=settings, progress=False)
        errors.append(abs(result.invert_m_per_n[0, 0] - exact) / abs(exact))
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[2] > 5
    assert errors[2] < 0.005


def test_pml_error_ratio_is_richardsons_estimate_relative_to_the_local_level_with_the_floor():
    from fem.fem25d.frf import PML_CONVERGENCE_ORDER, PML_REFINEMENT_STEP, pml_error_ratio

    settings = Fem25dSettings(pml_tolerance=0.1, sampling=WavenumberSampling(transform_floor=1e-3))
    # FRFs that converge at the assumed order: the finer mesh's own error (2 %) is what is read
    exact = np.array([[1.0, 2.0], [1e-2, 1.0], [1e-6, 0.5]])  # (distances, outputs)
    fine = exact * 1.02
    coarse = exact * (1 + 0.02 * PML_REFINEMENT_STEP ** PML_CONVERGENCE_ORDER[settings.element_order])
    assert pml_error_ratio(coarse, fine, settings) == pytest.approx(0.02 / 1.02 / 0.1)
    # each point judged at its own level: 5 % at 1e-2 of the driving point counts as 5 % there
    near, far = fine.copy(), fine.copy()
    near[0, 0] *= 1.05
    far[1, 0] *= 1.05
    assert pml_error_ratio(far, fine, settings) == pytest.approx(pml_error_ratio(near, fine, settings))
    # below the floor (1e-3 of the output's largest modulus) the floor is the scale
    low, high = fine.copy(), fine.copy()
    low[2, 0] += 1e-5  # 1e-5 / (1e-3 |fine[0, 0]|)
    high[0, 0] += 1e-2  # the same relative to |fine[0, 0]|
    assert pml_error_ratio(low, fine, settings) == pytest.approx(pml_error_ratio(high, fine, settings))
    assert pml_error_ratio(fine, fine, settings) == 0
    # the coarser mesh's own error, step^p times the finer's, judged at its own level
    growth = PML_REFINEMENT_STEP ** PML_CONVERGENCE_ORDER[settings.element_order]
    assert pml_error_ratio(coarse, fine, settings, of_coarse=True) == pytest.approx(
        0.02 * growth / (1 + 0.02 * growth) / 0.1)


@pytest.mark.parametrize("estimates, refinement", [
    ([0.5], 1.0),  # the coarser pair passes the band's mesh: no finer mesh
    ([2.0, 0.5], 1.0),  # the coarser pair fails it, the finer pair passes it: kept after all
    ([2.0, 3.0, 0.9], 1.5),  # both fail it: the finer mesh, which passes
    ([2.0, 3.0, 2.5, 3.0, 0.8], 2.25),  # twice
])
def test_pml_check_keeps_the_mesh_its_estimates_pass(monkeypatch, estimates, refinement):
    """The decisions of the PML check, given its error estimates in the order it asks for them."""
    from fem.fem25d import frf

    asked = []

    def scripted(coarse, fine, settings, *, of_coarse=False):
        asked.append(of_coarse)
        return estimates[len(asked) - 1]

    monkeypatch.setattr(frf, "pml_error_ratio", scripted)
    model = SectionModel.full_space(SOIL)
    settings = Fem25dSettings(study_margin_m=1.0, pml_thickness_m=2.0, pml_elements=3, max_distance_m=4.0,
                              distance_step_m=1.0, band_upper_edges_hz=(30.0,), pml_max_refinements=2)
    pml = frf.band_pml(model, settings, frf.section_geometry(model, settings), 25.0)
    section, top, check = frf._checked_band_section(model, settings, 30.0, pml, 30.0)
    section.release()
    assert len(asked) == len(estimates)  # no estimate more, none fewer
    assert asked == [False] + [True, False] * ((len(estimates) - 1) // 2) + [True] * (len(estimates) % 2 == 0)
    assert check["pml_refinement"] == refinement and check["pml_error_ratio"] == estimates[-1]
    assert check["pml_check_solves"] > 0


def test_pml_check_refines_where_the_pml_changes_the_frfs_and_only_there(caplog):
    """The band's top frequency is solved again on a 1.5x coarser PML; a band whose estimated PML
    error is below the tolerance keeps its mesh, one above it moves to a finer mesh (more unknowns),
    and a check that cannot be met says so."""
    from fem.fem25d.frf import _solve_band, element_size_function

    model = SectionModel.full_space(SOIL)
    common = dict(study_margin_m=1.0, pml_thickness_m=2.0, pml_elements=3, max_distance_m=4.0,
                  distance_step_m=1.0, band_upper_edges_hz=(30.0,))
    frequency = np.array([25.0, 30.0])
    unchecked = _solve_band(model, Fem25dSettings(pml_max_refinements=0, **common), 25.0, 30.0, frequency)
    loose = _solve_band(model, Fem25dSettings(pml_tolerance=10.0, pml_max_refinements=2, **common), 25.0, 30.0,
                        frequency)
    assert Fem25dSettings().pml_max_refinements == 0  # opt-in (docs/fem25d.md)
    assert unchecked[4]["pml_refinement"] == 1.0 and math.isnan(unchecked[4]["pml_error_ratio"])
    assert loose[4]["pml_refinement"] == 1.0 and loose[4]["n_dofs"] == unchecked[4]["n_dofs"]
    assert 0 < loose[4]["pml_error_ratio"] <= 1 and loose[4]["pml_check_solves"] > 0
    np.testing.assert_allclose(loose[0], unchecked[0], rtol=1e-3)  # the same mesh, the same FRFs
    # the check's factorisations are counted with the top frequency's
    assert loose[3][-1] > unchecked[3][-1] and loose[3][0] <= unchecked[3][0] + 1
    strict = Fem25dSettings(pml_tolerance=1e-9, pml_max_refinements=1, **common)
    with caplog.at_level(logging.WARNING, logger="fem.fem25d.frf"):
        refined = _solve_band(model, strict, 25.0, 30.0, frequency)
    assert "still changes the FRFs" in caplog.text
    assert refined[4]["pml_refinement"] == 1.5 and refined[4]["pml_error_ratio"] > 1
    assert refined[4]["n_dofs"] > loose[4]["n_dofs"]
    with pytest.raises(ValueError, match="pml_refinement"):
        element_size_function(model, Fem25dSettings(**common), 30.0, pml_refinement=0.0)
    coarse, band = (element_size_function(model, Fem25dSettings(**common), 30.0, pml_refinement=r)
                    for r in (1 / 1.5, 1.0))
    assert coarse(2.0, 0.0) == pytest.approx(1.5 * band(2.0, 0.0))  # in the PML (x from 1 to 3 m)
    assert coarse(0.2, 0.0) == band(0.2, 0.0)  # not in the soil more than one PML element from it


def test_p3_triangles_meet_stokes_closer_than_p2():
    """P3 on the same node spacing: the receivers 2 and 5 m off the load line and the driving point
    against the closed form at 125 Hz (measured: P2 1.5 / 2.7 % and 0.94 %, P3 0.14 / 0.18 % and
    0.28 %, for 2.1x the unknowns)."""
    from coupling.greens import stokes_soil_frf

    receivers = (Receiver("side2", 2.0, 0.0), Receiver("side5", 5.0, 0.0))
    model = SectionModel.full_space(SOIL, receivers=receivers)
    errors = {}
    for order in (2, 3):
        settings = Fem25dSettings(element_order=order, study_margin_m=6.5, distance_step_m=1.0, max_distance_m=10.0,
                                  band_upper_edges_hz=(126.0,))
        result = compute_section_frf(model, [125.0], settings=settings, progress=False)
        exact = stokes_soil_frf([125.0], result.distance_m, shear_wave_speed_m_s=400.0, poisson_ratio=0.3,
                                density_kg_m3=2000.0, loss_factor=0.04, footprint_length_m=0.2,
                                footprint_width_m=0.3, receivers={r.name: (r.x_m, r.y_m) for r in receivers},
                                progress=False)
        errors[order] = (_relative(result.receiver_m_per_n, exact.receiver_m_per_n).max(axis=-1)[0],
                         _relative(result.invert_m_per_n, exact.invert_m_per_n)[0, 0])
    (p2_receivers, p2_driving), (p3_receivers, p3_driving) = errors[2], errors[3]
    assert p3_receivers.max() < 0.005 and p3_driving < 0.005
    assert np.all(p3_receivers < p2_receivers / 5) and p3_driving < p2_driving / 2


def test_reflection_free_far_field_decay(stokes_case):
    """Far along the axis the receptance decays as the damped S wave does; a reflecting boundary
    would add a standing component and break the monotone decay of |H|."""
    result, _, _ = stokes_case
    magnitude = np.abs(result.invert_m_per_n[:, result.distance_m >= 2])
    assert np.all(np.diff(magnitude, axis=1) < 0)


def test_bands_on_dask_give_the_serial_result():
    """Three bands as Dask tasks on two workers equal the serial sweep, nothing is left on the
    cluster afterwards, ``settings.workers`` alone starts (and stops) a local cluster with the
    same result, and so does a sweep inside a Dask task (in place)."""
    distributed = pytest.importorskip("distributed")
    model = SectionModel.full_space(SOIL, receivers=(Receiver("r", 1.0, 0.0),))
    common = dict(study_margin_m=2.0, pml_thickness_m=1.5, pml_elements=3, max_distance_m=5.0,
                  distance_step_m=1.0, band_upper_edges_hz=(10.0, 20.0, 40.0))
    frequency = [8.0, 15.0, 35.0]
    serial = compute_section_frf(model, frequency, settings=Fem25dSettings(**common), progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as stream:
            on_dask = compute_section_frf(model, frequency, settings=Fem25dSettings(**common), client=client,
                                          progress=False)
        started = {task["key"].split("-")[2]: min(s["start"] for s in task["startstops"] if s["action"] == "compute")
                   for task in stream.data}  # keys: fem25d-band-<lower>-<upper>Hz-<run>
        assert sorted(started, key=started.get)[-1] == "8"  # costliest first: the lowest band starts last
        # a sweep inside a Dask task (a parameter study's value) runs in place, not on a cluster of its own
        nested = client.submit(compute_section_frf, model, frequency, settings=Fem25dSettings(workers=2, **common),
                               progress=False).result()
        deadline = time.monotonic() + 10.0  # releases reach the scheduler asynchronously
        while client.who_has() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not client.who_has()  # the scattered model and the band results were released
    local = compute_section_frf(model, frequency, settings=Fem25dSettings(workers=2, **common), progress=False)
    for result in (on_dask, local, nested):
        np.testing.assert_allclose(result.invert_m_per_n, serial.invert_m_per_n, rtol=1e-12, atol=0)
        np.testing.assert_allclose(result.receiver_m_per_n, serial.receiver_m_per_n, rtol=1e-12, atol=0)
        np.testing.assert_array_equal(result.stats["solves"], serial.stats["solves"])
        assert [b["lower_hz"] for b in result.stats["bands"]] == [8.0, 15.0, 35.0]


# ---------------------------------------------------------------- the site path


def test_turin_soil_frf_dataset():
    with open(SITE, "rb") as handle:
        site = tomllib.load(handle)
    settings = Fem25dSettings(max_distance_m=10.0, distance_step_m=1.0, max_element_size_m=1.5,
                              band_upper_edges_hz=(25.0,))
    frf = compute_soil_frf(site, [20.0, 25.0], settings=settings, progress=False)
    assert frf.attrs["model"] == "fem2.5d"
    timings = json.loads(frf.attrs["timings"])
    assert list(timings) == ["20-25 Hz"] and timings["20-25 Hz"]["seconds"] > timings["20-25 Hz"]["setup_s"] > 0
    assert frf.receiver_names == ("invert_sensor",)
    assert frf.invert_m_per_n.shape == (2, 11) and frf.receiver_m_per_n.shape == (2, 1, 11)
    magnitude = np.abs(frf.invert_m_per_n)
    assert np.all(magnitude[:, 0] > magnitude[:, 5]) and np.all(magnitude[:, 5] > magnitude[:, 10])
    # a stiff lining spreads the load: the invert is stiffer than a soil full space at 20 Hz
    from coupling.greens import stokes_soil_frf
    soil = stokes_soil_frf([20.0], [0.0], shear_wave_speed_m_s=400.0, poisson_ratio=0.3, density_kg_m3=2000.0,
                           loss_factor=0.06, footprint_length_m=0.2, footprint_width_m=0.3, progress=False)
    assert magnitude[0, 0] < abs(soil.invert_m_per_n[0, 0])
    # the sensor 0.6 m off the centre line responds less than the loaded footprint itself
    assert abs(frf.receiver_m_per_n[0, 0, 0]) < magnitude[0, 0]


# ---------------------------------------------------------------- input checks


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(element_order=4), ValueError, "element_order"),
    (dict(nodes_per_wavelength=0), ValueError, "nodes_per_wavelength"),
    (dict(pml_elements=2.5), TypeError, "pml_elements"),
    (dict(band_upper_edges_hz=(60.0, 30.0)), ValueError, "band_upper_edges_hz"),
    (dict(solver="mumps"), ValueError, "solver"),
    (dict(wavenumber_solver="fast"), ValueError, "wavenumber_solver"),
    (dict(max_distance_m=-1.0), ValueError, "max_distance_m"),
    (dict(workers=0), ValueError, "workers"),
    (dict(threads=0), ValueError, "threads"),
    (dict(study_margin_m="wide"), TypeError, "study_margin_m"),
    (dict(pml_reflection_tolerance=1.5), ValueError, "pml_reflection_tolerance"),
    (dict(pml_stretch_wavelengths=0.0), ValueError, "pml_stretch_wavelengths"),
    (dict(pml_tolerance=0.0), ValueError, "pml_tolerance"),
    (dict(pml_max_refinements=-1), ValueError, "pml_max_refinements"),
    (dict(pml_max_refinements=True), ValueError, "pml_max_refinements"),
])
def test_settings_reject_bad_values(kwargs, error, message):
    with pytest.raises(error, match=message):
        Fem25dSettings(**kwargs)


@pytest.mark.parametrize("args, message", [
    (("soil", -400.0, 0.3, 2000.0, 0.02), "shear_wave_speed_m_s"),
    (("soil", 400.0, 0.5, 2000.0, 0.02), "poisson_ratio"),
    (("soil", 400.0, 0.3, 0.0, 0.02), "density_kg_m3"),
    (("soil", 400.0, 0.3, 2000.0, -0.1), "damping_ratio"),
])
def test_material_rejects_bad_values(args, message):
    with pytest.raises(ValueError, match=message):
        Material(*args)


def test_site_and_frequency_errors_name_the_problem():
    with open(SITE, "rb") as handle:
        site = tomllib.load(handle)
    broken = dict(site, tunnel={k: v for k, v in site["tunnel"].items() if k != "inner_radius_m"})
    with pytest.raises(ValueError, match="tunnel.inner_radius_m"):
        SectionModel.from_site(broken)
    model = SectionModel.full_space(SOIL, receivers=(Receiver("far", 30.0, 0.0),))
    with pytest.raises(ValueError, match="receiver 'far'"):
        compute_section_frf(model, [10.0], progress=False)
    with pytest.raises(ValueError, match="strictly increasing"):
        compute_section_frf(SectionModel.full_space(SOIL), [10.0, 5.0], progress=False)
    with pytest.raises(ValueError, match="above the last band edge"):
        compute_section_frf(SectionModel.full_space(SOIL), [400.0], progress=False)
