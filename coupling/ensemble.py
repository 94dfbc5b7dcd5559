"""Prediction bands over roughness realisations: many passages, one coupled solve.

A prediction is one sample of a random quantity: its roughness realisation (the random phases
of `coupling.timehistory`, drawn from ``[prediction] seed``) changes the PPV by several dB.
An ensemble repeats only what depends on the realisation: the coupled solve, the response
spectra over observer offsets and the harmonic amplitudes are computed once
(`coupling.prediction.passage_table`), and the passages of all seeds are composed together
(`timehistory.compose` with one row of phases per seed: one matrix product per block of samples
instead of one matrix-vector product per seed), then each gets the metrics of
`coupling.metrics.vibration_metrics`, exactly as a single prediction does.

Seeds: passage ``j`` uses seed ``[prediction] seed + j``, so member 0 is the single prediction
of the same site. numpy's ``default_rng`` hashes each seed through ``SeedSequence``: consecutive
integers give independent streams. Seeds are processed in chunks of `CHUNK_SEEDS`, the same on
one process and on a Dask cluster, so both give the same numbers, bit for bit.

Statistics reported (docs/calibration.md):

- the 5/50/95 % percentiles over passages (linear interpolation between order statistics,
  ``numpy.percentile`` default) of every scalar metric and of every band level;
- the **statistical value of UNI 9614:2017** (§9, the value compared with its limits): the
  mean over events of the per-event maxima plus 1.8 standard deviations, an estimate of their
  95th percentile; applied to every scalar metric. For ``uni9614_a_w_max_mm_s2``, the maximum
  weighted acceleration of each passage (`coupling.assessment`, present when the prediction has
  an assessment), it is the standard's own statistic over events;
- the **expected band levels from the PSDs**, no sampling: over random phases the expected
  square of the synthesised velocity at sample ``n`` is
  ``sum_k |i omega_k A_k(xi_n) - V A_k'(xi_n)|^2 / 2`` (`timehistory` module docstring), so the expected record mean square in a band is the time
  average of that sum over the harmonics inside the band edges. An ensemble's mean band mean
  square converges to it at the Monte-Carlo rate ``std / sqrt(N)`` (tests/test_ensemble.py).
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _checks
from . import assessment as _assessment
from . import metrics as _metrics
from . import timehistory
from ._atomic import atomic_path
from .prediction import _write_csv as write_csv

logger = logging.getLogger(__name__)

#: Seeds composed together in one task (same chunks serially and on Dask: same numbers); the
#: spline evaluation is shared by the chunk and its seeds are one matrix product (Turin,
#: `scripts/bench_passage.py`: 50 seeds with velocity and acceleration 7.5 s, one passage 1.2 s).
CHUNK_SEEDS = 50
#: Percentiles reported over passages, %.
PERCENTILES = (5.0, 50.0, 95.0)
#: Scalar metrics of each passage, with units (as in `metrics.VibrationMetrics.summary`); the
#: assessment's metrics (`coupling.assessment.ReceiverMetrics.summary`) follow when the
#: prediction has an assessment.
SCALARS = ("ppv_mm_s", "rms_mm_s", "max_rms_slow_mm_s", "max_rms_fast_mm_s")


@dataclass(frozen=True, eq=False)
class EnsembleSetup:
    """What every passage of an ensemble shares.

    Attributes
    ----------
    receiver : str
    time_s : ndarray, shape (nt,)
        Sample times of the passage, s.
    spectra : timehistory.ResponseSpectra
        Response per unit roughness over the observer offsets of the passage.
    roughness_psd : callable
        ``G_D(frequency_hz)`` at the train speed, m^2/Hz (picklable for Dask).
    settings : timehistory.PassageSettings
        Settings of the first passage (its seed is the ensemble's first seed).
    assessment : coupling.assessment.Assessment or None, default: None
        The prediction's assessment: its settings and building transfer give every passage the
        assessment metrics (ISO 2631 / DIN 4150-2 / UNI 9614 / FTA) too.
    """

    receiver: str
    time_s: np.ndarray
    spectra: timehistory.ResponseSpectra
    roughness_psd: Callable
    settings: timehistory.PassageSettings
    assessment: object = None

    @property
    def harmonics_hz(self) -> np.ndarray:
        """Synthesis harmonics ``k / T_record``, Hz (as `timehistory.synthesise_passage`)."""
        duration = self.time_s.size / self.settings.sample_rate_hz
        return timehistory.synthesis_frequencies(duration, self.spectra.frequency_hz[0],
                                                 self.spectra.frequency_hz[-1])

    @property
    def content_range_hz(self) -> tuple[float, float]:
        f = self.harmonics_hz
        return float(f[0]), float(f[-1])


def ensemble_setup(prediction, receiver: str | None = None, *,
                   settings: timehistory.PassageSettings | None = None) -> EnsembleSetup:
    """The shared part of an ensemble from a single prediction (its coupled solve reused).

    Parameters
    ----------
    prediction : coupling.prediction.PredictionResult
    receiver : str, optional
        One of ``prediction.receivers``; default the first.
    settings : timehistory.PassageSettings, optional
        Passage settings (e.g. another ``duration_s`` to match a measured record); default the
        prediction's. Speed and response sum must be the prediction's (its coupled solve).
    """
    from .prediction import passage_table

    receiver = prediction.receivers[0] if receiver is None else receiver
    if receiver not in prediction.receivers:
        raise ValueError(f"receiver {receiver!r} is not predicted; choose one of "
                         f"{list(prediction.receivers)}")
    settings = prediction.settings if settings is None else settings
    for name in ("speed_m_s", "response_sum"):
        if getattr(settings, name) != getattr(prediction.settings, name):
            raise ValueError(f"settings.{name} = {getattr(settings, name)!r} differs from the "
                             f"prediction's {getattr(prediction.settings, name)!r}: rerun the "
                             f"prediction with it instead")
    t, spectra = passage_table(prediction.coupled, settings, receiver)
    if settings != prediction.settings:  # new passage settings: the single path's checks and
        timehistory.synthesise_passage(  # warnings (sampling rate, a record cut short)
            spectra, functools.partial(prediction.roughness.psd_m2_hz,
                                       speed_m_s=settings.speed_m_s), settings, t)
    psd = functools.partial(prediction.roughness.psd_m2_hz, speed_m_s=settings.speed_m_s)
    assessed = prediction.assessment
    if assessed is not None and receiver not in assessed.metrics:
        assessed = None  # [assessment] receivers leaves this one out
    return EnsembleSetup(receiver, t, spectra, psd, settings, assessed)


def compose_passages(setup: EnsembleSetup, seeds: Sequence[int], *,
                     derivatives: tuple[int, ...] = (1,)) -> np.ndarray:
    """Velocity (and other derivatives) of the passages with these seeds.

    The same harmonics, amplitudes and phases as `timehistory.synthesise_passage` with each
    seed (tests/test_ensemble.py compares them), composed together. Returns shape
    ``(len(seeds), nt)`` for the default velocity only (m/s), else
    ``(len(seeds), len(derivatives), nt)`` (0 displacement m, 1 velocity m/s, 2 acceleration
    m/s^2).
    """
    s = setup.settings
    duration = setup.time_s.size / s.sample_rate_hz
    f = setup.harmonics_hz
    phases = np.array([timehistory.random_phases(f.size, int(seed)) for seed in seeds])
    amplitude = setup.spectra.amplitude(setup.roughness_psd, f, 1.0 / duration)
    out = timehistory.compose(setup.time_s, -s.speed_m_s * setup.time_s, f, amplitude, phases,
                              derivatives=derivatives, offset_rate_m_s=-s.speed_m_s)
    return out[:, 0] if tuple(derivatives) == (1,) else out


def _chunk(setup: EnsembleSetup, seeds: Sequence[int], assess: bool = True) -> dict:
    """One task: passages and metrics of a chunk of seeds (and their assessment metrics).

    The composition runs with one BLAS thread (threadpoolctl), as in a Dask worker: a
    multi-threaded matrix product sums in another order, which would change the last bits.
    """
    from threadpoolctl import threadpool_limits

    assessed = setup.assessment if assess else None
    with threadpool_limits(limits=1, user_api="blas"):
        if assessed is None:
            velocity = compose_passages(setup, seeds)
            acceleration = [None] * len(velocity)
        else:
            velocity, acceleration = compose_passages(setup, seeds,
                                                      derivatives=(1, 2)).transpose(1, 0, 2)
    fs = setup.settings.sample_rate_hz
    content = setup.content_range_hz
    # the metrics of `metrics.vibration_metrics` that the ensemble reports, for all passages of
    # the chunk at once (without its spectra and running band maxima: an inverse FFT per band)
    slow = _metrics._running_mean_square(velocity, fs, _metrics.SLOW_TIME_CONSTANT_S)
    fast = _metrics._running_mean_square(velocity, fs, _metrics.FAST_TIME_CONSTANT_S)
    columns = [1e3 * np.max(np.abs(velocity), axis=-1),
               1e3 * np.sqrt(np.mean(velocity * velocity, axis=-1)),
               1e3 * np.sqrt(slow.max(axis=-1)), 1e3 * np.sqrt(fast.max(axis=-1))]
    table = _metrics.band_levels(velocity[0], fs, content_range_hz=content)
    n = velocity.shape[-1]
    cells = _metrics.band_cell_weights(np.fft.rfftfreq(n, d=1.0 / fs), fs / n, table.lower_hz,
                                       table.upper_hz)
    bands = np.where(table.resolved,
                     _metrics.record_band_mean_square(np.fft.rfft(velocity, axis=-1), n, cells),
                     np.nan)
    names = list(SCALARS)
    rows = np.column_stack(columns)
    if assessed is not None:
        extra = []
        for v, a in zip(velocity, acceleration):
            summary = _assessment.receiver_metrics(
                setup.receiver, v, fs, assessed.settings, transfer=assessed.transfer,
                acceleration_m_s2=a, content_range_hz=content).summary()
            extra.append(list(summary.values()))
        names += list(summary)
        rows = np.column_stack([rows, np.array(extra)])
    return {"velocity_m_s": velocity, "names": names, "scalars": rows,
            "band_mean_square_m2_s2": bands}


def expected_band_mean_square(setup: EnsembleSetup, lower_hz, upper_hz) -> np.ndarray:
    """Expected record mean square of the velocity in each band, from the PSDs, m^2/s^2.

    ``(1/N) sum_n sum_{k in band} |i omega_k A_k(xi_n) - V A_k'(xi_n)|^2 / 2`` with the
    amplitudes of the synthesis (`timehistory.ResponseSpectra.amplitude`, ``|A_k|^2 =
    2 G_D(f_k) df`` times the response power per unit roughness at the observer's offset) and
    their slope along the offset (the convective term of the velocity, `timehistory.compose`):
    the expectation over random
    phases of the record's time-average square, harmonic ``k`` counted in each band with the
    fraction of its cell ``[f_k - df/2, f_k + df/2]`` inside the band edges (``df = 1/T_record``:
    the harmonics are the record's DFT bins; the band filter of an untapered band estimate).
    """
    s = setup.settings
    nt = setup.time_s.size
    duration = nt / s.sample_rate_hz
    f = setup.harmonics_hz
    amplitude = setup.spectra.amplitude(setup.roughness_psd, f, 1.0 / duration)
    offsets = -s.speed_m_s * setup.time_s
    omega = 2 * np.pi * f
    power = np.zeros(f.size)
    block = max(1, (1 << 22) // f.size)
    for start in range(0, nt, block):
        a, slope = amplitude(f, offsets[start:start + block], order=(0, 1))
        # the velocity's harmonic k: (i omega_k A_k - V dA_k/dxi) exp(i(omega_k t + phi_k))
        power += np.sum(np.abs(1j * omega * a - s.speed_m_s * slope) ** 2, axis=0)
    power /= 2 * nt
    lower, upper = np.asarray(lower_hz, float), np.asarray(upper_hz, float)
    df = 1.0 / duration
    left = np.maximum(f[None, :] - df / 2, lower[:, None])
    right = np.minimum(f[None, :] + df / 2, upper[:, None])
    return np.clip((right - left) / df, 0.0, 1.0) @ power


@dataclass(frozen=True, eq=False)
class Ensemble:
    """Passages of one receiver over roughness realisations.

    Attributes
    ----------
    receiver : str
    seeds : ndarray of int, shape (N,)
    time_s : ndarray, shape (nt,)
    velocity_m_s : ndarray, shape (N, nt)
        Vertical velocity of each passage.
    scalars : dict of name (with unit, `SCALARS` then the assessment's) to ndarray, shape (N,)
    bands : metrics.BandLevels
        The band table (its levels are those of the first passage).
    band_mean_square_m2_s2 : ndarray, shape (N, nb)
        Band mean square of each passage.
    expected_band_mean_square_m2_s2 : ndarray, shape (nb,)
        From the PSDs, no sampling (`expected_band_mean_square`).
    settings : timehistory.PassageSettings
        Of the first passage.
    """

    receiver: str
    seeds: np.ndarray
    time_s: np.ndarray
    velocity_m_s: np.ndarray
    scalars: dict
    bands: _metrics.BandLevels
    band_mean_square_m2_s2: np.ndarray
    expected_band_mean_square_m2_s2: np.ndarray
    settings: timehistory.PassageSettings

    @property
    def size(self) -> int:
        return int(self.seeds.size)

    @property
    def band_level_db(self) -> np.ndarray:
        """Band levels of each passage, dB re 1e-9 m/s, shape (N, nb)."""
        with np.errstate(divide="ignore"):
            return 10 * np.log10(self.band_mean_square_m2_s2
                                 / _metrics.REFERENCE_VELOCITY_DB_M_S ** 2)

    @property
    def expected_band_level_db(self) -> np.ndarray:
        """Expected band levels from the PSDs, ``10 log10(E[v_band^2] / (1e-9 m/s)^2)``, dB."""
        with np.errstate(divide="ignore"):
            return 10 * np.log10(self.expected_band_mean_square_m2_s2
                                 / _metrics.REFERENCE_VELOCITY_DB_M_S ** 2)

    def band_percentiles_db(self, q=PERCENTILES) -> np.ndarray:
        """Percentiles over passages of each band level, dB re 1e-9 m/s, shape (len(q), nb)."""
        return np.percentile(self.band_level_db, q, axis=0)

    def scalar_statistics(self, q=PERCENTILES) -> dict[str, dict[str, float]]:
        """Per scalar metric: mean, standard deviation, the percentiles and UNI 9614's value.

        Keys of each entry: ``mean``, ``std`` (sample, ``ddof=1``), ``p5``, ``p50``, ``p95``
        (for the default ``q``) and ``uni9614_mean_plus_1.8std``.
        """
        out = {}
        for name, values in self.scalars.items():
            entry = {"mean": float(values.mean()),
                     "std": float(values.std(ddof=1)) if values.size > 1 else float("nan")}
            entry.update({f"p{p:g}": float(v) for p, v in zip(q, np.percentile(values, q))})
            entry["uni9614_mean_plus_1.8std"] = (entry["mean"]
                                                 + _assessment.UNI9614_SIGMA_FACTOR * entry["std"])
            out[name] = entry
        return out

    def envelope_m_s(self, q=PERCENTILES) -> np.ndarray:
        """Percentiles over passages of ``|v(t)|`` at each sample, m/s, shape (len(q), nt)."""
        return np.percentile(np.abs(self.velocity_m_s), q, axis=0)


def run_ensemble(setup: EnsembleSetup, passages: int, *, client=None,
                 assessment: bool = True) -> Ensemble:
    """Synthesise ``passages`` passages with seeds ``seed, seed + 1, ...`` and their metrics.

    Parameters
    ----------
    setup : EnsembleSetup
        From `ensemble_setup`.
    passages : int
        Number of roughness realisations, >= 2.
    client : distributed.Client, optional
        Run the chunks of `CHUNK_SEEDS` seeds as Dask tasks (the setup scattered once);
        default: in this process, one thread per core. Same numbers either way.
    assessment : bool, default: True
        Also the assessment metrics of every passage, when the setup has an assessment (about
        as costly as the composition: weightings and running band maxima per passage).

    Returns
    -------
    Ensemble
    """
    count = _checks.positive_int("passages", passages, minimum=2)
    first = setup.settings.seed
    seeds = first + np.arange(count)
    chunks = [seeds[i:i + CHUNK_SEEDS] for i in range(0, count, CHUNK_SEEDS)]
    if client is None:
        # chunks side by side on this machine's cores (numpy releases the GIL in its kernels);
        # BLAS single-threaded throughout, so that each chunk sums exactly as on a Dask worker
        from concurrent.futures import ThreadPoolExecutor

        from threadpoolctl import threadpool_limits

        from .distributed import local_workers

        with threadpool_limits(limits=1, user_api="blas"), \
                ThreadPoolExecutor(max_workers=min(len(chunks), local_workers())) as pool:
            parts = list(pool.map(lambda chunk: _chunk(setup, chunk, assessment), chunks))
    else:
        shared = client.scatter(setup, broadcast=True)
        parts = client.gather([client.submit(_chunk, shared, chunk, assessment, pure=False)
                               for chunk in chunks])
        logger.info("ensemble: %d chunks as Dask tasks", len(chunks))
    fs = setup.settings.sample_rate_hz
    bands = _metrics.band_levels(parts[0]["velocity_m_s"][0], fs,
                                 content_range_hz=setup.content_range_hz)
    scalars = np.concatenate([p["scalars"] for p in parts])
    logger.info("ensemble of %d passages at %s (seeds %d-%d)", count, setup.receiver,
                seeds[0], seeds[-1])
    return Ensemble(
        receiver=setup.receiver, seeds=seeds, time_s=setup.time_s,
        velocity_m_s=np.concatenate([p["velocity_m_s"] for p in parts]),
        scalars={name: scalars[:, i] for i, name in enumerate(parts[0]["names"])},
        bands=bands,
        band_mean_square_m2_s2=np.concatenate([p["band_mean_square_m2_s2"] for p in parts]),
        expected_band_mean_square_m2_s2=expected_band_mean_square(setup, bands.lower_hz,
                                                                  bands.upper_hz),
        settings=setup.settings)



def write_statistics_csv(path, statistics: dict[str, dict[str, float]]) -> None:
    """``metric,<statistic>,...`` with one row per metric (`Ensemble.scalar_statistics`)."""
    keys = list(next(iter(statistics.values())))
    with atomic_path(path) as temporary, temporary.open("w") as handle:
        handle.write("metric," + ",".join(keys) + "\n")
        for name, entry in statistics.items():
            handle.write(name + "," + ",".join(f"{entry[k]:.9g}" for k in keys) + "\n")


def write_ensemble(ensemble: Ensemble, out_dir, *, figures: bool = True) -> list[tuple[str, str]]:
    """Write the ensemble's CSVs (and figures); return ``(description, file name)`` pairs.

    Files: ``ensemble_passages.csv`` (one row per seed), ``ensemble_statistics.csv`` (one row
    per scalar metric: mean, std, 5/50/95 %, UNI 9614 value), ``ensemble_band_levels.csv``
    (5/50/95 % of each band level, the level of the mean band mean square and the expected
    level from the PSDs), ``ensemble_envelope.csv`` (5/50/95 % of ``|v(t)|``), and the figures
    ``ensemble_envelope.png`` and ``ensemble_band_levels.png``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    e = ensemble
    files = []
    names = list(e.scalars)
    write_csv(out / "ensemble_passages.csv", ["seed", *names],
               [e.seeds, *(e.scalars[n] for n in names)])
    files.append((f"scalar metrics of each of the {e.size} passages (seed per row)",
                  "ensemble_passages.csv"))
    write_statistics_csv(out / "ensemble_statistics.csv", e.scalar_statistics())
    files.append(("per metric over passages: mean, std, 5/50/95 % and the UNI 9614:2017 "
                  "statistical value (mean + 1.8 std); units in the metric names",
                  "ensemble_statistics.csv"))
    b = e.bands
    pct = e.band_percentiles_db()
    with np.errstate(divide="ignore"):
        mean_level = 10 * np.log10(e.band_mean_square_m2_s2.mean(axis=0)
                                   / _metrics.REFERENCE_VELOCITY_DB_M_S ** 2)
    ref = "db_re_1e-9_m_s"
    write_csv(out / "ensemble_band_levels.csv",
               ["band_nominal_hz", "band_exact_hz", *(f"p{q:g}_{ref}" for q in PERCENTILES),
                f"mean_square_mean_{ref}", f"expected_from_psd_{ref}", "complete"],
               [b.nominal_hz, b.exact_hz, *pct, mean_level, e.expected_band_level_db,
                b.complete])
    files.append(("one-third-octave levels over passages: 5/50/95 %, the level of the mean "
                  "band mean square, and the expected level from the PSDs (no sampling)",
                  "ensemble_band_levels.csv"))
    envelope = e.envelope_m_s()
    write_csv(out / "ensemble_envelope.csv",
               ["time_s", *(f"abs_velocity_p{q:g}_m_s" for q in PERCENTILES)],
               [e.time_s, *envelope])
    files.append(("5/50/95 % of |v(t)| over passages at each sample", "ensemble_envelope.csv"))
    if figures:
        from . import plots

        labels = [f"{q:g} %" for q in PERCENTILES]
        plots.plot_envelope(out / "ensemble_envelope.png", e.time_s, envelope, labels=labels,
                            example=(f"passage, seed {e.seeds[0]}", e.velocity_m_s[0]),
                            title=f"{e.receiver}: |v| over {e.size} roughness realisations")
        files.append(("time-history envelope: median |v| and 5-95 % band over passages",
                      "ensemble_envelope.png"))
        plots.plot_band_spread(out / "ensemble_band_levels.png", b.nominal_hz, pct,
                               labels=labels, lines={"expected from the PSDs":
                                                     e.expected_band_level_db},
                               title=f"{e.receiver}: band levels over {e.size} passages")
        files.append(("band levels: median and 5-95 % band over passages, expected level",
                      "ensemble_band_levels.png"))
    return files

