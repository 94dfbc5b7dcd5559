"""Moving-observer time histories: Parseval, and a load moving on a Winkler beam.

The reference for the composition is the steady-state response of an infinite Euler-Bernoulli
beam on a viscously damped Winkler foundation to a harmonic load moving at V. In the frame of
the load, xi = x - V t, the response is W(xi) exp(i omega t) with

    W(xi) = F/(2 pi) int exp(-i kappa xi) / D(kappa) dkappa,
    D(kappa) = EI kappa^4 - m (omega + V kappa)^2 + i c (omega + V kappa) + k,

evaluated in closed form by residues (two roots of the quartic on each side of the real
axis). At V = 0 it is the textbook receptance beta/(2 k_eff) exp(-beta|x|)(cos + sin) of a
fixed load; the reciprocity composition samples that fixed-load field at the observer position
-V t, so it must agree with the moving load up to the Doppler terms, of order V kappa / omega.
At the fixed point x = 0 the exact velocity is d/dt [W(-V t) e^(i w t)] = (i w W - V W') e^(i w t),
W' = F/(2 pi) int (-i kappa) exp(-i kappa xi) / D dkappa: the same residues times -i kappa.
"""

import numpy as np
import pytest

from coupling import timehistory as th

# Table 1 rail on its continuous support: EI, mass per length, stiffness and damping per length
EI = 2.1e11 * 2.035e-5
MU = 63.134
K = 150e6
C = 1.3e4


def winkler_receptance(frequency_hz, distance_m):
    """Fixed harmonic point load on a Winkler beam, m/N, shape f.shape + x.shape."""
    f = np.asarray(frequency_hz, float)
    x = np.abs(np.asarray(distance_m, float))
    w = 2 * np.pi * f[(...,) + (None,) * x.ndim]
    k_eff = K + 1j * w * C - MU * w ** 2
    beta = (k_eff / (4 * EI)) ** 0.25  # principal root: Re(beta (1 +- i)) > 0 for c > 0
    return beta / (2 * k_eff) * np.exp(-beta * x) * (np.cos(beta * x) + np.sin(beta * x))


def moving_load_shapes(frequency_hz, speed_m_s, xi_m, orders=(0,)):
    """Steady response W(xi) to a unit harmonic load moving at V, by residues, m/N, and its
    derivatives along xi of the given orders (m/N per m^order): a list, one per order."""
    w, v = 2 * np.pi * frequency_hz, speed_m_s
    roots = np.roots([EI, 0.0, -MU * v ** 2, -2 * MU * w * v + 1j * C * v,
                      K - MU * w ** 2 + 1j * C * w])
    d_prime = lambda k: 4 * EI * k ** 3 - 2 * MU * v ** 2 * k - 2 * MU * w * v + 1j * C * v
    xi = np.asarray(xi_m, float)
    ahead, behind = xi >= 0, xi < 0
    shapes = [np.zeros(xi.shape, complex) for _ in orders]
    for k in roots:
        side = ahead if k.imag < 0 else behind  # decaying away from the load on its side
        e = (-1j if k.imag < 0 else 1j) * np.exp(-1j * k * xi[side]) / d_prime(k)
        for shape, order in zip(shapes, orders):
            shape[side] += (-1j * k) ** order * e
    return shapes


def moving_load_receptance(frequency_hz, speed_m_s, xi_m, order=0):
    """W(xi) (or its derivative of the given order) of `moving_load_shapes`."""
    return moving_load_shapes(frequency_hz, speed_m_s, xi_m, (order,))[0]


@pytest.mark.parametrize("frequency_hz", [0.5, 20.0, 150.0, 245.0, 400.0])
def test_residue_reference_at_rest_is_the_winkler_receptance(frequency_hz):
    x = np.linspace(-15.0, 15.0, 31)
    exact = winkler_receptance(frequency_hz, x)
    np.testing.assert_allclose(moving_load_receptance(frequency_hz, 0.0, x), exact,
                               rtol=0, atol=1e-9 * np.abs(exact).max())


@pytest.mark.parametrize("frequency_hz,bound_at_10_m_s", [(20.0, 0.002), (150.0, 0.01),
                                                          (245.0, 0.06)])
def test_composition_matches_harmonic_load_moving_on_winkler_beam(frequency_hz,
                                                                  bound_at_10_m_s):
    fs = 2048.0
    t = np.arange(-4 * 2048, 4 * 2048) / fs
    phase = 0.7
    errors = []
    for v in (10.0, 20.0):
        exact = np.real(moving_load_receptance(frequency_hz, v, -v * t)
                        * np.exp(1j * (2 * np.pi * frequency_hz * t + phase)))
        composed = th.compose(t, -v * t, [frequency_hz],
                              lambda f, x: winkler_receptance(f, x).T, [phase])[0]
        errors.append(np.max(np.abs(composed - exact)) / np.max(np.abs(exact)))
    # small at the Turin speed, and first order in V: the missing physics is the Doppler term
    assert errors[0] < bound_at_10_m_s
    assert errors[1] / errors[0] == pytest.approx(2.0, rel=0.1)


def test_residue_derivative_is_the_slope_of_the_residue_solution():
    xi = np.linspace(-6.0, 6.0, 25) + 0.013  # off the load, where W is smooth
    h = 1e-4
    for v in (10.0, 30.0):
        slope = (moving_load_receptance(30.0, v, xi + h)
                 - moving_load_receptance(30.0, v, xi - h)) / (2 * h)
        exact = moving_load_receptance(30.0, v, xi, order=1)
        np.testing.assert_allclose(slope, exact, rtol=0, atol=1e-6 * np.abs(exact).max())


def _exact_moving_histories(frequency_hz, speed, t, phase):
    """Displacement, velocity, acceleration at x = 0 under the moving harmonic load."""
    w, xi = 2 * np.pi * frequency_hz, -speed * t
    shape = moving_load_shapes(frequency_hz, speed, xi, (0, 1, 2))
    e = np.exp(1j * (w * t + phase))
    return (np.real(shape[0] * e), np.real((1j * w * shape[0] - speed * shape[1]) * e),
            np.real(((1j * w) ** 2 * shape[0] - 2j * w * speed * shape[1]
                     + speed ** 2 * shape[2]) * e))


@pytest.mark.parametrize("speed,frequency_hz", [(10.0, 10.0), (10.0, 20.0), (10.0, 50.0),
                                                (10.0, 100.0), (30.0, 10.0), (30.0, 50.0)])
def test_velocity_and_acceleration_include_the_convective_term(speed, frequency_hz):
    """Through the project's table (0.05 m, cubic spline along the offset): the velocity and
    acceleration are the time derivatives of the composed displacement, within 1 % of their
    peaks of the exact moving load at 10-100 Hz (10 m/s) and at 10, 50 Hz (30 m/s)."""
    fs, phase = 4096.0, 0.7
    offsets = np.arange(-15.0, 15.0 + 1e-9, 0.05)
    grid = np.array([frequency_hz - 1.0, frequency_hz, frequency_hz + 1.0])
    spectra = th.pad_response_spectra(grid, [0.0], np.ones((3, 1)), winkler_receptance,
                                      offsets, response_sum="coherent")
    # G_D = 1/(2 df): unit amplitude of the one harmonic
    amplitude = spectra.amplitude(lambda f: np.full_like(f, 0.5), np.array([frequency_hz]), 1.0)
    half = int(14.0 / speed * fs)
    t = np.arange(-half, half) / fs
    composed = th.compose(t, -speed * t, [frequency_hz], amplitude, [phase],
                          derivatives=(0, 1, 2), offset_rate_m_s=-speed)
    exact = _exact_moving_histories(frequency_hz, speed, t, phase)
    errors = [np.max(np.abs(c - e)) / np.max(np.abs(e)) for c, e in zip(composed, exact)]
    assert errors[1] < 0.01 and errors[2] < 0.01
    # the derivatives add nothing to the composition's own (Doppler) error of the displacement
    assert errors[1] < 1.2 * errors[0] + 1e-4 and errors[2] < 1.6 * errors[0] + 1e-4
    # without the convective term the velocity is off by far more (17.5 % of peak at 10 Hz)
    frozen = th.compose(t, -speed * t, [frequency_hz], amplitude, [phase], derivatives=(1,))[0]
    assert np.max(np.abs(frozen - exact[1])) / np.max(np.abs(exact[1])) > 4 * errors[1]


def test_compose_basis_path_equals_the_plain_callable():
    """compose() uses the spline's basis form when it has one; a plain callable of the same
    amplitudes (order= a tuple) gives the same samples."""
    f = np.array([4.0, 9.5, 31.0])
    offsets = np.arange(-6.0, 6.0 + 1e-9, 0.05)
    spectra = th.pad_response_spectra(np.array([2.0, 40.0]), [-0.5, 0.5], np.ones((2, 2)),
                                      winkler_receptance, offsets, response_sum="coherent")
    amplitude = spectra.amplitude(lambda f: np.full_like(f, 1e-8), f, 0.25)
    plain = lambda freq, x, order=0: amplitude(freq, x, order=order)
    t = np.arange(-500, 500) / 512.0
    kwargs = dict(derivatives=(0, 1, 2), offset_rate_m_s=-12.0)
    fast = th.compose(t, -12.0 * t + 0.3, f, amplitude, [0.1, 2.0, 4.0], **kwargs)
    slow = th.compose(t, -12.0 * t + 0.3, f, plain, [0.1, 2.0, 4.0], **kwargs)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12 * np.abs(slow).max())


@pytest.mark.parametrize("response_sum", ["incoherent", "coherent"])
def test_receivers_and_realisations_composed_together_equal_the_direct_sum(response_sum):
    """The batched paths of compose() are rearrangements of the same sum: receivers composed
    together (one product per offset interval), realisations composed together (one product
    over the harmonics), samples in any order, all equal the plain block-by-block evaluation
    of each receiver and seed."""
    f = np.array([3.0, 7.5, 19.0, 33.0])
    offsets = np.arange(-6.0, 6.0 + 1e-9, 0.05)
    forces = np.array([[1.0, 0.5], [0.8, 1.2], [1.0, 1.0], [0.3, 0.9]]) * np.exp(0.4j)
    spectra = [th.pad_response_spectra(np.array([2.0, 12.0, 25.0, 40.0]), [-0.5, 0.5],
                                       forces * scale, winkler_receptance, offsets,
                                       response_sum=response_sum) for scale in (1.0, 0.3j + 0.2)]
    tables = th.amplitudes(spectra, lambda x: np.full_like(x, 1e-8), f, 0.25)
    plain = [lambda freq, x, order=0, a=a: a(freq, x, order=order) for a in tables]
    t = np.arange(-400, 400) / 256.0
    x = -12.0 * t + 0.3
    kwargs = dict(derivatives=(0, 1, 2), offset_rate_m_s=-12.0)
    phases = np.array([[0.1, 2.0, 4.0, 5.5], [1.0, 0.2, 3.3, 0.7], [2.2, 1.1, 0.0, 6.0]])
    together = th.compose(t, x, f, tables, phases[0], **kwargs)  # (receivers, nd, nt)
    seeds = th.compose(t, x, f, tables[1], phases, **kwargs)  # (seeds, nd, nt)
    shuffled = np.random.default_rng(3).permutation(t.size)
    out_of_order = th.compose(t[shuffled], x[shuffled], f, tables, phases[0], **kwargs)
    for r in range(2):
        direct = th.compose(t, x, f, plain[r], phases, **kwargs)
        scale = np.abs(direct).max()
        np.testing.assert_allclose(together[r], direct[0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(out_of_order[r], direct[0][:, shuffled], rtol=0,
                                   atol=1e-12 * scale)
        if r == 1:
            np.testing.assert_allclose(seeds, direct, rtol=0, atol=1e-12 * scale)
    settings = th.PassageSettings(speed_m_s=12.0, sample_rate_hz=256.0, seed=2,
                                  response_sum=response_sum)
    time_s, _ = th.passage_window([-0.5, 0.5], 5.0, settings)
    psd = lambda x: np.full_like(x, 1e-9)  # noqa: E731
    passages = th.synthesise_passages(spectra, psd, settings, time_s)
    for s, p in zip(spectra, passages):
        alone = th.synthesise_passage(s, psd, settings, time_s)
        for name in ("displacement_m", "velocity_m_s", "acceleration_m_s2"):
            a, b = getattr(p, name), getattr(alone, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
    with pytest.raises(ValueError, match="share offset_m"):
        th.amplitudes([spectra[0], th.ResponseSpectra(spectra[0].frequency_hz, offsets[:-1],
                                                      response_sum, spectra[0].values[:, :-1])],
                      psd, f, 0.25)


def test_incoherent_passage_velocity_is_the_derivative_of_its_displacement():
    """Incoherent sum (A = sqrt(P), no phase across positions), two pads: the velocity and
    acceleration of a passage equal the fourth-order central differences of its displacement and
    velocity sampled finely (difference error (w dt)^4 / 30 < 1e-8 at 60 Hz and 16 kHz; the
    spline's curvature is only continuous, so the difference of the velocity is first order
    where it crosses a node: 3e-5 of the peak)."""
    solve_f = np.arange(5.0, 61.0, 1.0)
    offsets = np.arange(-16.0, 16.0 + 1e-9, 0.05)
    spectra = th.pad_response_spectra(solve_f, [-0.5, 0.5], np.ones((solve_f.size, 2)),
                                      winkler_receptance, offsets)
    settings = th.PassageSettings(speed_m_s=20.0, sample_rate_hz=16384.0, seed=4)
    t, _ = th.passage_window([-0.5, 0.5], 15.0, settings)
    p = th.synthesise_passage(spectra, lambda f: np.full_like(f, 1e-9), settings, t)
    dt = 1.0 / settings.sample_rate_hz
    inner = slice(2, -2)
    for value, derivative, bound in ((p.displacement_m, p.velocity_m_s, 1e-6),
                                     (p.velocity_m_s, p.acceleration_m_s2, 1e-4)):
        difference = (8 * (value[3:-1] - value[1:-3]) - (value[4:] - value[:-4])) / (12 * dt)
        scale = np.max(np.abs(derivative))
        assert np.max(np.abs(difference - derivative[inner])) < bound * scale
    # and the convective part is a real share of it: the frozen velocity differs
    frozen = th.compose(t, p.offset_m, p.frequency_hz,
                        spectra.amplitude(lambda f: np.full_like(f, 1e-9), p.frequency_hz,
                                          p.frequency_hz[1] - p.frequency_hz[0]),
                        th.random_phases(p.frequency_hz.size, 4), derivatives=(1,))[0]
    assert np.max(np.abs(frozen - p.velocity_m_s)) > 0.03 * np.max(np.abs(p.velocity_m_s))


def test_offset_spline_converges_at_its_rates():
    """Values, slope and curvature of the offset spline: errors fall as h^4, h^3, h^2."""
    shape = lambda x: np.exp(-(x / 2.0) ** 2) * np.cos(1.3 * x)
    slope = lambda x: np.exp(-(x / 2.0) ** 2) * (-x / 2.0 * np.cos(1.3 * x)
                                                 - 1.3 * np.sin(1.3 * x))
    curvature = lambda x: np.gradient(slope(x), x)  # reference only on a very fine grid
    fine = np.linspace(-8.0, 8.0, 160001)
    references = [shape(fine), slope(fine), curvature(fine)]
    test_at = (np.abs(fine) < 6.0) & (np.arange(fine.size) % 7 == 3)
    errors = []
    for h in (0.2, 0.1):
        offsets = np.arange(-12.0, 12.0 + 1e-9, h)
        spectra = th.ResponseSpectra(np.array([1.0, 2.0]), offsets, "coherent",
                                     np.vstack([shape(offsets)] * 2).astype(complex))
        amplitude = spectra.amplitude(lambda f: np.full_like(f, 0.5), np.array([1.5]), 1.0)
        errors.append([np.max(np.abs(amplitude(np.array([1.5]), fine[test_at], order=m)[:, 0]
                                     - references[m][test_at])) for m in range(3)])
    rates = np.log2(np.array(errors[0]) / np.array(errors[1]))
    assert rates[0] > 3.7 and rates[1] > 2.7 and rates[2] > 1.8
    assert errors[1][1] < 1e-4


def test_random_passage_matches_moving_load_on_winkler_beam():
    """Full pipeline (tabulated spectra, shared random phases) against the exact moving load."""
    speed = 5.0
    settings = th.PassageSettings(speed_m_s=speed, sample_rate_hz=512.0, seed=7,
                                  response_sum="coherent", position_step_m=0.05)
    solve_f = np.arange(2.0, 201.0, 1.0)
    reach = 12.0
    offsets = np.arange(-reach, reach + 1e-9, settings.position_step_m)
    spectra = th.pad_response_spectra(solve_f, [0.0], np.ones((solve_f.size, 1)),
                                      winkler_receptance, offsets, response_sum="coherent")
    roughness = lambda f: 1e-8 / (1.0 + (f / 20.0) ** 2)
    t, _ = th.passage_window([0.0], 11.5, settings)
    passage = th.synthesise_passage(spectra, roughness, settings, t)
    f = passage.frequency_hz
    phases = th.random_phases(f.size, settings.seed)
    df = f[1] - f[0]
    exact = np.zeros((3, t.size))
    for fk, pk in zip(f, phases):
        exact += np.sqrt(2 * roughness(fk) * df) * np.array(
            _exact_moving_histories(fk, speed, t, pk))
    for k, composed in enumerate((passage.displacement_m, passage.velocity_m_s,
                                  passage.acceleration_m_s2)):
        error = np.sqrt(np.mean((composed - exact[k]) ** 2) / np.mean(exact[k] ** 2))
        assert error < 0.01
    # the harmonics are shared: a different seed is a different realisation
    other = th.synthesise_passage(spectra, roughness,
                                  th.PassageSettings(speed_m_s=speed, sample_rate_hz=512.0,
                                                     seed=8, response_sum="coherent"), t)
    assert np.corrcoef(other.displacement_m, exact)[0, 1] < 0.3


def _flat_spectra(frequency_hz, offsets, shape=lambda x: np.ones_like(x)):
    values = np.outer(np.ones_like(frequency_hz), shape(offsets))
    return th.ResponseSpectra(frequency_hz, offsets, "incoherent", values)


@pytest.mark.filterwarnings("ignore:the velocity at the ends")  # stationary: cut on purpose
def test_parseval_stationary_history_and_direct_sample_equals_inverse_fft():
    settings = th.PassageSettings(speed_m_s=10.0, sample_rate_hz=1024.0, seed=3,
                                  duration_s=4.0)
    solve_f = np.linspace(1.0, 300.0, 300)
    offsets = np.linspace(-40.0, 40.0, 161)
    psd = lambda f: 1e-9 * (1 + f / 10.0) ** -3
    t, _ = th.passage_window([0.0], 10.0, settings)
    passage = th.synthesise_passage(_flat_spectra(solve_f, offsets), psd, settings, t)
    f = passage.frequency_hz
    df = 1 / settings.duration_s
    # one period of the synthesised process: variance equals the line sum exactly ...
    line_sum = np.sum(psd(f)) * df
    assert np.mean(passage.displacement_m ** 2) == pytest.approx(line_sum, rel=1e-10)
    assert np.mean(passage.velocity_m_s ** 2) == pytest.approx(
        np.sum((2 * np.pi * f) ** 2 * psd(f)) * df, rel=1e-10)
    # ... and the PSD integral to the accuracy of the rectangle rule on df = 0.25 Hz
    fine = np.linspace(f[0] - df / 2, f[-1] + df / 2, 200001)
    assert np.mean(passage.displacement_m ** 2) == pytest.approx(
        np.trapezoid(psd(fine), fine), rel=1e-3)
    # the directly evaluated samples are those of an inverse FFT with the same phases
    n = t.size
    spectrum = np.zeros(n // 2 + 1, complex)
    k = np.rint(f / df).astype(int)
    phases = th.random_phases(f.size, settings.seed)
    spectrum[k] = n / 2 * np.sqrt(2 * psd(f) * df) * np.exp(1j * (phases + 2 * np.pi * f * t[0]))
    np.testing.assert_allclose(passage.displacement_m, np.fft.irfft(spectrum, n),
                               atol=1e-10 * np.abs(passage.displacement_m).max())


def test_moving_observer_variance_follows_local_psd_integral():
    """Ensemble over seeds: E[u^2](t) = sum_k G_D P(f_k, -V t) df, window by window."""
    solve_f = np.linspace(5.0, 100.0, 96)
    offsets = np.linspace(-30.0, 30.0, 601)
    envelope = lambda x: np.exp(-(x / 8.0) ** 2)
    spectra = _flat_spectra(solve_f, offsets, envelope)
    psd = lambda f: np.full_like(f, 1e-10)
    measured, expected = [], []
    for seed in range(24):
        settings = th.PassageSettings(speed_m_s=10.0, sample_rate_hz=256.0, seed=seed)
        t, x = th.passage_window([0.0], 25.0, settings)
        p = th.synthesise_passage(spectra, psd, settings, t)
        measured.append(p.displacement_m ** 2)
    df = 1 / (t.size / 256.0)
    local = envelope(x) * np.sum(psd(p.frequency_hz)) * df
    windows = np.array_split(np.arange(t.size), 20)
    mean = np.mean(measured, axis=0)
    for w in windows:
        if local[w].mean() > 0.3 * local.max():
            assert mean[w].mean() == pytest.approx(local[w].mean(), rel=0.12)
    # far from the source the history is quiet
    assert mean[windows[0]].mean() < 1e-3 * local.max()


def test_pad_sum_forms():
    """Coherent |sum H F|^2 versus incoherent sum |H F|^2 for two pads, exactly."""
    f = np.array([10.0, 50.0])
    pads = np.array([-0.5, 0.5])
    forces = np.array([[1.0, 1.0j], [2.0, -1.0]])
    x = np.linspace(-3.0, 3.0, 7)
    coh = th.pad_response_spectra(f, pads, forces, winkler_receptance, x,
                                  response_sum="coherent")
    inc = th.pad_response_spectra(f, pads, forces, winkler_receptance, x)
    h = winkler_receptance(f, x[:, None] - pads[None, :])
    np.testing.assert_allclose(coh.values, np.einsum("fxp,fp->fx", h, forces))
    np.testing.assert_allclose(inc.power(), np.einsum("fxp,fp->fx", abs(h) ** 2,
                                                      abs(forces) ** 2))
    assert np.max(np.abs(coh.power() / inc.power() - 1)) > 0.1  # the interference is real


def test_truncated_record_warns():
    solve_f = np.linspace(5.0, 50.0, 10)
    offsets = np.linspace(-5.0, 5.0, 101)
    spectra = _flat_spectra(solve_f, offsets)
    settings = th.PassageSettings(speed_m_s=10.0, sample_rate_hz=128.0)
    t, _ = th.passage_window([0.0], 5.0, settings)
    with pytest.warns(UserWarning, match="ends of the passage"):
        th.synthesise_passage(spectra, lambda f: np.ones_like(f), settings, t)


@pytest.mark.parametrize("kwargs,match", [
    (dict(speed_m_s=-1.0), "speed_m_s must be finite and > 0 m/s"),
    (dict(speed_m_s="fast"), "speed_m_s must be a number"),
    (dict(speed_m_s=10.0, sample_rate_hz=0.0), "sample_rate_hz"),
    (dict(speed_m_s=10.0, seed=-2), "seed"),
    (dict(speed_m_s=10.0, response_sum="both"), "response_sum must be one of"),
    (dict(speed_m_s=10.0, duration_s=float("nan")), "duration_s"),
    (dict(speed_m_s=10.0, position_step_m=0.0), "position_step_m"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        th.PassageSettings(**kwargs)


def test_bad_synthesis_inputs():
    solve_f = np.linspace(5.0, 300.0, 10)
    offsets = np.linspace(-5.0, 5.0, 11)
    spectra = _flat_spectra(solve_f, offsets)
    low_rate = th.PassageSettings(speed_m_s=10.0, sample_rate_hz=500.0)
    t, _ = th.passage_window([0.0], 4.0, low_rate)
    with pytest.raises(ValueError, match="exceed twice the highest frequency"):
        th.synthesise_passage(spectra, lambda f: f, low_rate, t)
    settings = th.PassageSettings(speed_m_s=10.0, sample_rate_hz=1024.0)
    t, _ = th.passage_window([0.0], 20.0, settings)
    with pytest.raises(ValueError, match="leave the tabulated range"):
        th.synthesise_passage(spectra, lambda f: f, settings, t)
    with pytest.raises(ValueError, match="1-D of equal"):
        th.compose([0.0, 1.0], [0.0], [1.0], lambda f, x: np.ones((1, 1)), [0.0])
    with pytest.raises(ValueError, match="derivatives"):
        th.compose([0.0], [0.0], [1.0], lambda f, x: np.ones((1, 1)), [0.0], derivatives=(3,))
    with pytest.raises(ValueError, match="uniformly spaced"):
        th.ResponseSpectra(solve_f, np.array([0.0, 1.0, 3.0]), "incoherent",
                           np.ones((10, 3)))
    with pytest.raises(ValueError, match=r"shape \(nf, npad\)"):
        th.pad_response_spectra(solve_f, [0.0, 1.0], np.ones((10, 3)), winkler_receptance,
                                offsets)
