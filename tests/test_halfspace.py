"""The layered half-space reference (coupling.halfspace) against closed forms and itself."""

import math

import numpy as np
import pytest
from scipy import integrate, sparse, special
from scipy.sparse import linalg as sparse_linalg

from coupling.greens import stokes_green, stokes_soil_frf
from coupling.halfspace import Layer, layered_halfspace_receptance, layered_soil_frf, rayleigh_wave_speed_m_s
from coupling.halfspace import _layered_response, _profile

SAND = dict(shear_wave_speed_m_s=300.0, poisson_ratio=0.3, density_kg_m3=2000.0, damping_ratio=0.02)
HALF = Layer(None, **SAND)
SOFT = Layer(6.0, 150.0, 0.35, 1800.0, 0.03)
STIFF = Layer(None, 800.0, 0.25, 2200.0, 0.02)


def _receptance(layers, **kwargs):
    return layered_halfspace_receptance(layers, **kwargs)


def _lamb_parts(layer, omega, k):
    """Surface load on a half-space: w(k) = -k_s^2 nu_p / (mu F(k)), F the Rayleigh function.

    (Derived by hand from the P and SV potentials; the denominator is the Rayleigh function.)
    Returns the numerator, F and dF/dk.
    """
    mu = layer.shear_modulus_pa
    ks2 = layer.density_kg_m3 * omega**2 / mu
    kp2 = layer.density_kg_m3 * omega**2 / layer.p_wave_modulus_pa
    nu_p, nu_s = np.sqrt(k**2 - kp2), np.sqrt(k**2 - ks2)
    f = (2 * k**2 - ks2) ** 2 - 4 * k**2 * nu_p * nu_s
    df = 8 * k * (2 * k**2 - ks2) - 8 * k * nu_p * nu_s - 4 * k**3 * (nu_s / nu_p + nu_p / nu_s)
    return -ks2 * nu_p / mu, f, df


def test_stiffness_kernel_is_the_closed_form_of_lambs_problem():
    omega = 2 * math.pi * 20.0
    k = np.linspace(0.01, 8.0, 50)
    kernel = _layered_response(_profile([HALF]), omega, k, 0.0, np.array([0.0]))[:, 0]
    numerator, f, _ = _lamb_parts(HALF, omega, k)
    np.testing.assert_allclose(kernel, numerator / f, rtol=1e-10)
    # and it tends to Boussinesq's (1 - nu) / (mu k)
    big = np.array([2000.0])
    static = (1 - 0.3) / (HALF.shear_modulus_pa * big)
    kernel = _layered_response(_profile([HALF]), omega, big, 0.0, np.array([0.0]))[:, 0]
    assert abs(kernel[0] / static[0] - 1) < 1e-5


@pytest.mark.parametrize("frequency", [50.0, 300.0])
def test_deep_point_source_is_the_full_space_stokes_solution(frequency):
    # 300 m below the surface the reflection has travelled 600 m: exp(-xi k_s 600) < 2e-5 at 50 Hz.
    distance = np.array([0.0, 1.0, 3.0, 8.0])
    xz = [(0.0, 303.0), (2.0, 300.0), (1.0, 298.0)]
    h = _receptance([HALF], source_depth_m=300.0, frequency_hz=[frequency],
                    receiver_offset_m=[x for x, _ in xz], receiver_depth_m=[z for _, z in xz],
                    distance_m=distance)
    position = np.array([[[x, 300.0 - z, d] for d in distance] for x, z in xz])
    stokes = stokes_green([frequency], position, HALF.full_space())[..., 1, 1]
    np.testing.assert_allclose(h, stokes, rtol=2e-5)


def test_deep_source_by_the_wavenumber_integral_alone_is_stokes():
    # The receivers lie in a second layer of the same material: the integral then carries the
    # whole field (no closed-form part), so this checks its normalisation and the J0 transform.
    two = [Layer(299.0, **SAND), Layer(None, **SAND)]
    distance = np.array([0.0, 1.0, 3.0, 10.0])
    xz = [(0.0, 303.0), (2.0, 301.0), (1.0, 299.5)]
    h = _receptance(two, source_depth_m=297.0, frequency_hz=[80.0],
                    receiver_offset_m=[x for x, _ in xz], receiver_depth_m=[z for _, z in xz],
                    distance_m=distance)
    position = np.array([[[x, 297.0 - z, d] for d in distance] for x, z in xz])
    stokes = stokes_green([80.0], position, HALF.full_space())[..., 1, 1]
    np.testing.assert_allclose(h, stokes, rtol=2e-6)


def test_deep_footprint_source_is_the_footprint_averaged_stokes_solution():
    distance = np.array([0.0, 0.5, 2.0, 6.0])
    h = _receptance([HALF], source_depth_m=300.0, frequency_hz=[60.0, 150.0],
                    receiver_offset_m=[0.0, 2.0, 1.0], receiver_depth_m=[300.0, 300.0, 298.0],
                    distance_m=distance, footprint_width_m=0.3, footprint_length_m=0.2)
    stokes = stokes_soil_frf([60.0, 150.0], distance, shear_wave_speed_m_s=300.0, poisson_ratio=0.3,
                             density_kg_m3=2000.0, loss_factor=0.04, footprint_length_m=0.2,
                             footprint_width_m=0.3, receivers={"a": (2.0, 0.0), "b": (1.0, 2.0)},
                             load_xy_m=(0.0, 0.0), progress=False)
    np.testing.assert_allclose(h[:, 0], stokes.invert_m_per_n, rtol=2e-5)
    np.testing.assert_allclose(h[:, 1:], stokes.receiver_m_per_n, rtol=2e-5)


def _mindlin(radius, depth, source_depth, layer):
    """Mindlin (Physics 7, 1936): vertical displacement of a half-space, vertical force at depth c."""
    mu, nu, c, z = layer.shear_modulus_pa, layer.poisson_ratio, source_depth, depth
    r1, r2 = np.hypot(radius, z - c), np.hypot(radius, z + c)
    return ((3 - 4 * nu) / r1 + (8 * (1 - nu) ** 2 - (3 - 4 * nu)) / r2 + (z - c) ** 2 / r1**3
            + ((3 - 4 * nu) * (z + c) ** 2 - 2 * c * z) / r2**3 + 6 * c * z * (z + c) ** 2 / r2**5) \
        / (16 * math.pi * mu * (1 - nu))


def test_static_limit_is_mindlin_and_boussinesq():
    # f -> 0: G = G_0 + O(f) with an O(f) term the Richardson step 2 G(f/2) - G(f) removes;
    # what is left is O(f^2): a factor 4 per halving, and below 1e-5 at 0.01 Hz.
    layer = Layer(None, 200.0, 0.3, 2000.0, 0.01)
    radius = np.array([0.0, 2.0, 5.0, 10.0, 20.0])
    depth = np.array([0.0, 4.0, 14.0])        # the surface (Boussinesq-like) and buried
    exact = _mindlin(radius[None, :], depth[:, None], 10.0, layer)
    errors = []
    for f in (0.04, 0.02):
        h = _receptance([layer], source_depth_m=10.0, frequency_hz=[f, f / 2],
                        receiver_offset_m=np.zeros(3), receiver_depth_m=depth, distance_m=radius)
        errors.append(np.abs((2 * h[1] - h[0]) / exact - 1).max())
    assert errors[1] < 5e-5
    assert 3.0 < errors[0] / errors[1] < 6.0
    # Boussinesq on the surface for a surface load: (1 - nu) / (2 pi mu R)
    h = _receptance([layer], source_depth_m=0.0, frequency_hz=[0.02, 0.01], receiver_offset_m=[0.0],
                    receiver_depth_m=[0.0], distance_m=[2.0, 5.0, 10.0])
    boussinesq = (1 - 0.3) / (2 * math.pi * layer.shear_modulus_pa * np.array([2.0, 5.0, 10.0]))
    np.testing.assert_allclose(2 * h[1, 0] - h[0, 0], boussinesq, rtol=1e-4)


def test_lamb_far_field_is_the_rayleigh_wave():
    # Surface load, surface receiver: far out the field is the Rayleigh pole's,
    # -i/2 k_R Res H0^(2)(k_R R), with k_R = omega / (c_R sqrt(1 + 2 i xi)), c_R from the Rayleigh
    # equation; the body waves along the surface decay like R^-2 (times their own damping).
    layer = Layer(None, 200.0, 0.3, 2000.0, 0.01)
    c_r = rayleigh_wave_speed_m_s(200.0, 0.3)
    assert c_r == pytest.approx(0.9274 * 200.0, rel=1e-4)      # the known c_R / V_s at nu = 0.3
    f = 200.0
    omega = 2 * math.pi * f
    k_r = omega / (c_r * np.sqrt(1 + 0.02j))
    numerator, _, df = _lamb_parts(layer, omega, k_r)
    radius = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    rayleigh = -0.5j * k_r * numerator / df * special.hankel2(0, k_r * radius)
    h = _receptance([layer], source_depth_m=0.0, frequency_hz=[f], receiver_offset_m=[0.0],
                    receiver_depth_m=[0.0], distance_m=radius)[0, 0]
    relative = np.abs(h / rayleigh - 1)
    assert relative.max() < 0.03 and relative[-1] < 0.01
    # decay: sqrt(R) |w| exp(xi_R k_R R) is constant to the body-wave remainder
    envelope = np.sqrt(radius) * np.abs(h) * np.exp(-k_r.imag * radius)
    np.testing.assert_allclose(envelope / envelope[-1], 1.0, atol=0.04)
    body = np.abs(h - rayleigh) * radius**2 * np.exp(0.01 * omega / layer.compressional_wave_speed_m_s
                                                    * radius)
    assert body.max() / body.min() < 3.0


def test_a_layer_of_the_half_space_material_changes_nothing():
    kwargs = dict(source_depth_m=12.0, frequency_hz=[8.0, 40.0, 150.0],
                  receiver_offset_m=[0.0, 0.0, 15.0, 3.0], receiver_depth_m=[12.0, 0.0, 0.0, 20.0],
                  distance_m=[0.0, 2.0, 10.0, 30.0], footprint_width_m=0.3, footprint_length_m=0.2)
    one = _receptance([HALF], **kwargs)
    split = _receptance([Layer(5.0, **SAND), Layer(11.0, **SAND), Layer(None, **SAND)], **kwargs)
    np.testing.assert_allclose(split, one, rtol=1e-6, atol=1e-6 * np.abs(one).max())


def test_reciprocity_in_a_two_layer_half_space():
    soil = [SOFT, STIFF]
    offset, distance = 4.0, np.array([0.0, 3.0, 12.0])
    for z_source, z_receiver in ((9.0, 0.0), (3.0, 10.0), (2.0, 5.0)):
        forward = _receptance(soil, source_depth_m=z_source, frequency_hz=[5.0, 30.0, 90.0],
                              receiver_offset_m=[offset], receiver_depth_m=[z_receiver],
                              distance_m=distance)
        backward = _receptance(soil, source_depth_m=z_receiver, frequency_hz=[5.0, 30.0, 90.0],
                               receiver_offset_m=[offset], receiver_depth_m=[z_source],
                               distance_m=distance)
        np.testing.assert_allclose(forward, backward, rtol=1e-6)


def test_two_layer_result_converges_with_the_quadrature_tolerance():
    kwargs = dict(source_depth_m=10.0, frequency_hz=[2.0, 60.0, 300.0],
                  receiver_offset_m=[0.0, 0.0, 20.0, 50.0], receiver_depth_m=[10.0, 0.0, 0.0, 0.0],
                  distance_m=[0.0, 5.0, 25.0, 50.0], footprint_width_m=0.3, footprint_length_m=0.2)
    loose = _receptance([SOFT, STIFF], rtol=1e-4, **kwargs)
    tight = _receptance([SOFT, STIFF], rtol=1e-10, **kwargs)
    scale = np.abs(tight).max(axis=(1, 2), keepdims=True)
    assert np.abs(loose - tight).max() > 0   # the tolerance is used
    assert np.all(np.abs(loose - tight) < 3e-4 * scale)
    default = _receptance([SOFT, STIFF], **kwargs)
    assert np.all(np.abs(default - tight) < 1e-7 * scale)
    # in dB at every point above -60 dB of the driving point, far below the FE's 0.5 dB
    level = np.abs(tight) > 1e-3 * scale
    db = 20 * np.log10(np.abs(default[level] / tight[level]))
    assert np.abs(db).max() < 1e-4


@pytest.mark.parametrize("change, match", [
    (dict(layers=[]), "layers must be a non-empty"),
    (dict(layers=[Layer(3.0, **SAND)]), "must be the half-space"),
    (dict(layers=[HALF, HALF]), "only the last layer"),
    (dict(layers=[SOFT, "clay"]), r"layers\[1\] must be a Layer"),
    (dict(source_depth_m=-1.0), "source_depth_m must be a finite number >= 0 m"),
    (dict(source_depth_m=6.0), "lies on a layer interface"),
    (dict(frequency_hz=[0.0, 10.0]), "frequency_hz must be finite and > 0 Hz"),
    (dict(receiver_depth_m=[-2.0]), "receiver_depth_m must be finite and >= 0 m"),
    (dict(receiver_offset_m=[1.0, 2.0]), "must have one value per receiver, got shapes"),
    (dict(receiver_offset_m=[np.inf]), "receiver_offset_m must be finite, got inf m"),
    (dict(receiver_offset_m=["east"]), "receiver_offset_m must be numbers in m"),
    (dict(distance_m=[np.nan]), "distance_m must be finite"),
    (dict(footprint_width_m=0.3), "must both be 0 .point force. or both > 0"),
    (dict(footprint_length_m=-0.2), "footprint_length_m must be a finite number >= 0 m"),
    (dict(rtol=0.5), r"rtol must be in \[1e-13, 1e-2\]"),
    (dict(quadrature_order=1), "quadrature_order must be an integer >= 2"),
    (dict(radial_step=2.0), r"radial_step must be in \[0, 1\] rad"),
    (dict(receiver_offset_m=[0.0], receiver_depth_m=[10.0]), "displacement is infinite"),
    (dict(receiver_offset_m=[0.1], receiver_depth_m=[10.0], footprint_width_m=0.3,
          footprint_length_m=0.2), "lies on the footprint's strip"),
])
def test_bad_inputs_are_named(change, match):
    kwargs = dict(layers=[SOFT, STIFF], source_depth_m=10.0, frequency_hz=[10.0],
                  receiver_offset_m=[5.0], receiver_depth_m=[0.0], distance_m=[0.0, 1.0])
    kwargs.update(change)
    layers = kwargs.pop("layers")
    with pytest.raises((ValueError, TypeError), match=match):
        layered_halfspace_receptance(layers, **kwargs)


@pytest.mark.parametrize("field, value, match", [
    ("thickness_m", 0.0, "thickness_m must be > 0 m, or None"),
    ("shear_wave_speed_m_s", -1.0, "shear_wave_speed_m_s must be > 0 m/s"),
    ("poisson_ratio", 0.5, r"poisson_ratio must be in \(-1, 0.5\)"),
    ("density_kg_m3", float("inf"), "density_kg_m3 must be > 0 kg/m"),
    ("damping_ratio", 0.0, r"damping_ratio must be in \(0, 0.5\)"),
])
def test_bad_layers_are_named(field, value, match):
    values = dict(thickness_m=2.0, **SAND)
    values[field] = value
    with pytest.raises(ValueError, match=match):
        Layer(**values)


def test_lamb_near_field_is_an_independent_quadpack_integral():
    # The same Hankel integral of Lamb's closed-form kernel, minus Boussinesq's (1 - nu)/(mu k),
    # by QUADPACK to 400 k_s (breakpoints at k_p, k_s, k_R), plus Boussinesq in closed form.
    layer = Layer(None, 200.0, 0.3, 2000.0, 0.02)
    f = 20.0
    omega = 2 * math.pi * f
    c = (1 - 0.3) / layer.shear_modulus_pa
    k_s = omega / 200.0
    points = [omega / layer.compressional_wave_speed_m_s, k_s, omega / rayleigh_wave_speed_m_s(200.0, 0.3)]

    def part(k, radius, component):
        numerator, f_k, _ = _lamb_parts(layer, omega, k)
        value = (numerator / f_k - c / k) * k * special.j0(k * radius) / (2 * math.pi)
        return value.real if component == 0 else value.imag

    radius = np.array([0.5, 2.0, 6.0])
    expected = []
    for r in radius:
        parts = [integrate.quad(part, 0, 2 * points[-1], args=(r, i), points=points, limit=2000,
                                epsabs=0, epsrel=1e-10)[0]
                 + integrate.quad(part, 2 * points[-1], 400 * k_s, args=(r, i), limit=5000,
                                  epsabs=0, epsrel=1e-8)[0] for i in (0, 1)]
        expected.append(parts[0] + 1j * parts[1] + c / (2 * math.pi * r))
    h = _receptance([layer], source_depth_m=0.0, frequency_hz=[f], receiver_offset_m=[0.0],
                    receiver_depth_m=[0.0], distance_m=radius)[0, 0]
    np.testing.assert_allclose(h, expected, rtol=1e-6)


def test_radial_spline_matches_direct_evaluation():
    # Many receivers and distances go through the quintic spline on a radial grid;
    # radial_step=0 sums J0 at every radius.
    kwargs = dict(source_depth_m=9.0, frequency_hz=[3.0, 120.0, 300.0],
                  receiver_offset_m=[0.0, 0.0, 25.0, 4.0], receiver_depth_m=[9.0, 0.0, 0.0, 9.0],
                  distance_m=np.linspace(0.0, 50.0, 11), footprint_width_m=0.3, footprint_length_m=0.2)
    spline = _receptance([SOFT, STIFF], **kwargs)
    direct = _receptance([SOFT, STIFF], radial_step=0.0, **kwargs)
    np.testing.assert_allclose(spline, direct, rtol=2e-7)


def test_a_thin_top_layer_is_a_first_order_perturbation():
    # A soft surface layer of thickness h changes the half-space's field by O(h): a factor 2 per
    # halving (about 0.6 % per cm here).
    kwargs = dict(source_depth_m=8.0, frequency_hz=[20.0, 60.0], receiver_offset_m=[0.0, 10.0],
                  receiver_depth_m=[0.0, 0.0], distance_m=[0.0, 6.0])
    base = _receptance([HALF], **kwargs)
    changes = [np.abs(_receptance([Layer(h, 150.0, 0.35, 1800.0, 0.03), HALF], **kwargs) - base)
               for h in (0.02, 0.01, 0.005)]
    assert np.all(changes[2] < 4e-3 * np.abs(base))
    np.testing.assert_allclose(changes[0] / changes[1], 2.0, rtol=0.05)
    np.testing.assert_allclose(changes[1] / changes[2], 2.0, rtol=0.025)


def test_driving_point_absorbs_power():
    # exp(+i omega t): the power put in by the load, -omega |F|^2 Im(H) / 2, is positive.
    frequency = np.array([2.0, 10.0, 40.0, 100.0, 300.0])
    h = _receptance([SOFT, STIFF], source_depth_m=10.0, frequency_hz=frequency,
                    receiver_offset_m=[0.0], receiver_depth_m=[10.0], distance_m=[0.0],
                    footprint_width_m=0.3, footprint_length_m=0.2)
    assert np.all(h.imag < 0)


def test_footprint_results_tend_to_the_point_results_away_from_the_load():
    # A footprint of side a seen from 3-12 m: the average differs from the point value by
    # O((k a)^2 + (a / R)^2), a factor 4 per halving of a.
    for source, depth in ((10.0, [10.0, 0.0, 10.0]), (0.0, [0.0, 0.0, 4.0])):
        kwargs = dict(source_depth_m=source, frequency_hz=[30.0], receiver_offset_m=[0.0, 6.0, 2.0],
                      receiver_depth_m=depth, distance_m=[3.0, 12.0])
        point = _receptance([SOFT, STIFF], **kwargs)
        change = [np.abs(_receptance([SOFT, STIFF], footprint_width_m=a, footprint_length_m=a,
                                     **kwargs) - point) for a in (0.1, 0.05)]
        assert np.all(change[1] < 1e-3 * np.abs(point))
        np.testing.assert_allclose(change[0] / change[1], 4.0, rtol=0.05)


def test_soil_frf_wraps_the_receptances_in_fem_axes():
    # FEM axes: y up, the load at (0, -3) m, 10 m deep: the surface is at y = 7 m.
    frequency, distance = np.array([5.0, 40.0]), np.array([0.0, 2.0, 8.0])
    frf = layered_soil_frf(frequency, distance, layers=[SOFT, STIFF], source_depth_m=10.0,
                           footprint_length_m=0.2, footprint_width_m=0.3,
                           receivers={"building": (20.0, 7.0), "deep": (1.0, -6.0)},
                           load_xy_m=(0.0, -3.0), progress=False)
    direct = _receptance([SOFT, STIFF], source_depth_m=10.0, frequency_hz=frequency,
                         receiver_offset_m=[0.0, 20.0, 1.0], receiver_depth_m=[10.0, 0.0, 13.0],
                         distance_m=distance, footprint_width_m=0.3, footprint_length_m=0.2)
    np.testing.assert_allclose(frf.invert_m_per_n, direct[:, 0], rtol=1e-12)
    np.testing.assert_allclose(frf.receiver_m_per_n, direct[:, 1:], rtol=1e-12)
    assert frf.attrs["model"] == "layered-halfspace" and frf.receiver_names == ("building", "deep")
    with pytest.raises(ValueError, match="'roof' at .* lies above the ground surface y = 7.0 m"):
        layered_soil_frf(frequency, distance, layers=[SOFT, STIFF], source_depth_m=10.0,
                         footprint_length_m=0.2, footprint_width_m=0.3, receivers={"roof": (0.0, 8.0)},
                         load_xy_m=(0.0, -3.0), progress=False)
    with pytest.raises(ValueError, match="'pad' at .* lies on the loaded footprint's strip"):
        layered_soil_frf(frequency, distance, layers=[SOFT, STIFF], source_depth_m=10.0,
                         footprint_length_m=0.2, footprint_width_m=0.3, receivers={"pad": (0.1, -3.0)},
                         load_xy_m=(0.0, -3.0), progress=False)


def _finite_element_kernel(layers, omega, k, source_depth, depths, base_depth, per_wavelength):
    """w(k) at ``depths`` by linear finite elements in z (free surface, fixed base far below).

    An independent discretisation of the same plane-strain problem (``u, w ~ exp(-i k x)``, z
    down): per element the weak form gives ``(lambda+2mu) k^2 M + mu S - rho w^2 M`` (u-u),
    ``(lambda+2mu) S + mu k^2 M - rho w^2 M`` (w-w), ``i k (lambda C - mu C^T)`` (u-w) and
    ``i k (mu C - lambda C^T)`` (w-u), with ``M = int N N``, ``S = int N' N'``, ``C = int N N'``.
    """
    tops = np.concatenate([[0.0], np.cumsum([layer.thickness_m for layer in layers[:-1]])])
    bounds = [*tops, base_depth]
    z = [0.0]
    for i, layer in enumerate(layers):
        step = 2 * math.pi * min(layer.shear_wave_speed_m_s / omega, 1 / k) / per_wavelength
        cuts = sorted({bounds[i], bounds[i + 1]}
                      | {d for d in (source_depth, *depths) if bounds[i] < d < bounds[i + 1]})
        for a, b in zip(cuts[:-1], cuts[1:]):
            z.extend(np.linspace(a, b, max(1, math.ceil((b - a) / step)) + 1)[1:])
    z = np.array(z)
    m0, s0 = np.array([[2, 1], [1, 2]]) / 6, np.array([[1, -1], [-1, 1]])
    c0 = np.array([[-0.5, 0.5], [-0.5, 0.5]])
    h = np.diff(z)
    index = np.searchsorted(tops, 0.5 * (z[1:] + z[:-1]), side="right") - 1
    mu = np.array([layers[i].shear_modulus_pa for i in index])
    p = np.array([layers[i].p_wave_modulus_pa for i in index])
    rho_w2 = np.array([layers[i].density_kg_m3 for i in index]) * omega**2
    lam = p - 2 * mu

    def e(a):            # one coefficient per element, broadcast over its 2x2 block
        return a[:, None, None]

    blocks = {(0, 0): e(p * k**2 * h - rho_w2 * h) * m0 + e(mu / h) * s0,
              (1, 1): e(p / h) * s0 + e(mu * k**2 * h - rho_w2 * h) * m0,
              (0, 1): 1j * k * (e(lam) * c0 - e(mu) * c0.T),
              (1, 0): 1j * k * (e(mu) * c0 - e(lam) * c0.T)}
    rows, cols, values = [], [], []
    first = np.arange(h.size)
    for (i, j), block in blocks.items():
        for a in range(2):
            for b in range(2):
                rows.append(2 * (first + a) + i)
                cols.append(2 * (first + b) + j)
                values.append(block[:, a, b])
    rows, cols, values = np.concatenate(rows), np.concatenate(cols), np.concatenate(values)
    n = 2 * z.size - 2                                   # the base node is fixed
    matrix = sparse.csc_matrix((values, (rows, cols)), shape=(n + 2, n + 2))[:n, :n]
    force = np.zeros(n, dtype=complex)
    force[2 * int(np.argmin(np.abs(z - source_depth))) + 1] = 1.0
    u = sparse_linalg.spsolve(matrix, force)
    return np.array([u[2 * int(np.argmin(np.abs(z - d))) + 1] for d in depths])


def test_layered_kernel_is_a_converged_finite_element_solution_in_depth():
    # Two layers at 20 Hz, propagating and evanescent wavenumbers, source in the top layer; the
    # base 400 m down is far enough for the damped waves (round trip below exp(-25)). Linear
    # elements converge as h^2 (a factor 4 per halving) and their Richardson value 4 b - a / 3
    # meets the exact stiffness kernel.
    soil = [Layer(6.0, 150.0, 0.35, 1800.0, 0.05), Layer(None, 400.0, 0.3, 2000.0, 0.1)]
    omega = 2 * math.pi * 20.0
    depths = [0.0, 4.0, 10.0]
    for k in (0.05, 0.2, 0.5, 0.8, 1.2, 2.0):
        exact = _layered_response(_profile(soil), omega, np.array([k]), 4.0, np.array(depths))[0]
        coarse, fine = (_finite_element_kernel(soil, omega, k, 4.0, depths, 400.0, n) for n in (40, 80))
        errors = np.abs(coarse - exact), np.abs(fine - exact)
        np.testing.assert_allclose(errors[0] / errors[1], 4.0, rtol=0.1)
        assert np.all(np.abs((4 * fine - coarse) / 3 - exact) < 3e-4 * np.abs(exact))


@pytest.mark.slow
@pytest.mark.parametrize("soil", [
    [Layer(5.0, 150.0, 0.35, 1800.0, 0.005), Layer(None, 800.0, 0.25, 2200.0, 0.005)],   # low damping
    [Layer(8.0, 800.0, 0.25, 2200.0, 0.02), Layer(None, 150.0, 0.35, 1800.0, 0.03)],     # stiff over soft
    [Layer(4.0, 180.0, 0.35, 1850.0, 0.03), Layer(10.0, 350.0, 0.3, 1950.0, 0.025),
     Layer(None, 600.0, 0.3, 2100.0, 0.02)],
    [Layer(3.0, 150.0, 0.49, 1900.0, 0.03), Layer(None, 400.0, 0.45, 2000.0, 0.02)],     # nu near 0.5
], ids=["low-damping", "stiff-over-soft", "three-layer", "nu-0.49"])
@pytest.mark.parametrize("source_depth", [5.5, 30.0])
def test_the_claimed_range_converges(soil, source_depth):
    # Corners of the range the FE is compared on: 2 and 300 Hz, 0-50 m, sources 5-30 m deep,
    # Vs 150-800 m/s: the default against rtol=1e-11 with J0 summed at every radius.
    kwargs = dict(source_depth_m=source_depth, frequency_hz=[2.0, 60.0, 300.0],
                  receiver_offset_m=[0.0, 0.0, 25.0, 50.0, 3.0],
                  receiver_depth_m=[source_depth, 0.0, 0.0, 0.0, source_depth + 2.0],
                  distance_m=[0.0, 10.0, 50.0], footprint_width_m=0.3, footprint_length_m=0.2)
    default = _receptance(soil, **kwargs)
    tight = _receptance(soil, rtol=1e-11, radial_step=0.0, **kwargs)
    scale = np.abs(tight).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(default - tight) < 1e-8 * scale)
    assert np.all(np.abs(default - tight) < 1e-6 * np.abs(tight))
    assert np.all(default[:, 0, 0].imag < 0)
