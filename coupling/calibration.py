"""Calibration of the roughness against a measurement, with its confidence interval.

The paper fixes the SNCF level ``A`` of eq. 6 by comparing runs by eye (§4, Fig. 3). Here the
fit is made in one-third-octave bands, in dB, against a measured record (its bands by
`coupling.metrics.band_levels`, the same function as the prediction's) or a measured band
spectrum (CSV ``band_nominal_hz,level_db_re_1e-9_m_s``, dB re 1e-9 m/s, averaged over a
record of the prediction's duration).

The model: every harmonic of the synthesised velocity is proportional to ``sqrt(G_D)`` (eq. 4-5,
`coupling.timehistory`), so with the phases fixed a roughness scaled by ``c`` in a band scales
that band's mean square by ``c``: ``L_b(A) = L_b(A_0) + 10 log10(A / A_0)`` exactly, and a
correction of ``Delta_b`` dB of the roughness in band ``b`` (at the temporal frequency of the
band, wavelength ``V / f_b``) moves the velocity level of band ``b`` by ``Delta_b``. The
prediction is random (one roughness realisation), so the reference is an ensemble of ``N``
passages (`coupling.ensemble`) at the site's roughness: ``m_b``, the mean over passages of the
band level in dB, and ``L_{b,s}`` the level of passage ``s``.

Fits
----
``fit="sncf_a"``
    ``d = sum_b w_b (L_meas,b - m_b)`` with weights ``w_b = 1 / var_s(L_{b,s})`` normalised to
    1 (weighted least squares in dB: the bands whose level scatters less from one realisation to
    the next count more); ``A = A_0 10^(d / 10)``.
``fit="spectrum"``
    A correction per band, ``Delta_b = L_meas,b - m_b``: the effective roughness (ISO 3095 form,
    dB re 1 um per one-third-octave band of wavelength) is the site's roughness level plus
    ``Delta_b``; outside the fitted bands the correction is 0 dB (the measurement says nothing
    there).

Uncertainty (``method``)
------------------------
``"passages"`` (default)
    The measurement is one realisation too. If the model is right, ``L_meas,b - m_b - d_true``
    is distributed as ``L_{b,s} - m_b^(-s)`` for a passage ``s`` left out of the mean ``m^(-s)``
    of the others (``= N/(N-1) (L_{b,s} - m_b)``). The fitted statistic of each passage against
    the others gives the distribution of the estimator's error, correlations between bands
    included; its percentiles ``(1 -+ confidence) / 2`` set the interval. This assumes that the
    measurement's only randomness is its roughness realisation: measurement noise and model error
    widen the true interval (then use ``"residual"``).
``"residual"`` (``fit="sncf_a"`` only)
    Weighted least squares with the residual scale: ``s^2 = sum_b w_b r_b^2 / (n_b - 1)`` with
    ``r_b = L_meas,b - m_b - d`` and unnormalised weights; ``var(d) = s^2 / sum w_b``; a Student-t
    interval with ``n_b - 1`` degrees of freedom. It takes the bands as independent and lets the
    misfit of the measurement (noise, model error) set the width.

Default band range: every band complete in the prediction (inside its frequency range) and
resolved and finite in the measurement.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.stats

from . import metrics as _metrics
from .ensemble import Ensemble, write_csv
from .measured import VelocityRecord
from .roughness import Roughness

logger = logging.getLogger(__name__)

FITS = ("sncf_a", "spectrum")
METHODS = ("passages", "residual")
#: Header of a measured one-third-octave spectrum CSV.
SPECTRUM_HEADER = ("band_nominal_hz", "level_db_re_1e-9_m_s")


@dataclass(frozen=True)
class BandSpectrum:
    """Measured one-third-octave velocity levels.

    Attributes
    ----------
    nominal_hz : ndarray
        Nominal band centres (IEC 61260-1), Hz.
    level_db : ndarray
        Band levels, dB re 1e-9 m/s (NaN where the measurement has none).
    source : str
    """

    nominal_hz: np.ndarray
    level_db: np.ndarray
    source: str


def spectrum_of_record(record: VelocityRecord) -> BandSpectrum:
    """The band levels of a measured record (`metrics.band_levels`, NaN where unresolved)."""
    if not isinstance(record, VelocityRecord):
        raise TypeError(f"record must be a VelocityRecord, got {type(record).__name__}")
    bands = _metrics.band_levels(record.velocity_m_s, record.sample_rate_hz)
    return BandSpectrum(bands.nominal_hz, np.where(bands.resolved, bands.level_db, np.nan),
                        record.source)


def read_band_spectrum(path) -> BandSpectrum:
    """Read a CSV ``band_nominal_hz,level_db_re_1e-9_m_s`` (one row per band, any subset).

    Raises
    ------
    ValueError
        A missing or non-text file, another header (the units are never guessed), a non-numeric
        value, a band centre that is not a nominal IEC 61260-1 one-third-octave centre, a band given
        twice (`coupling.metrics.read_band_table`: the message names the file, line and column).
    """
    nominal, level = _metrics.read_band_table(path, SPECTRUM_HEADER[1], "dB re 1e-9 m/s",
                                              what="measured band spectrum")
    return BandSpectrum(nominal, level, str(path))


@dataclass(frozen=True, eq=False)
class Calibration:
    """A fitted roughness with its confidence interval.

    Attributes
    ----------
    fit : str
        ``"sncf_a"`` or ``"spectrum"``.
    method : str
        ``"passages"`` or ``"residual"`` (module docstring).
    confidence : float
        Two-sided level of the intervals, e.g. 0.9.
    passages : int
        Passages of the reference ensemble.
    nominal_hz : ndarray, shape (nb,)
        Every band of the prediction.
    fitted : ndarray of bool, shape (nb,)
        The bands used by the fit.
    measured_db, before_db, after_db : ndarray, shape (nb,)
        Measured levels, predicted (mean over passages, dB) before and after the fit, dB re
        1e-9 m/s.
    spread_db : ndarray, shape (2, nb)
        The ``(1 -+ confidence) / 2`` percentiles of the predicted band levels over passages
        after the fit, dB re 1e-9 m/s.
    correction_db : ndarray, shape (nb,)
        Fitted change of the roughness level per band, dB (uniform for ``"sncf_a"``, zero
        outside the fitted bands).
    correction_interval_db : ndarray, shape (2, nb)
        Its confidence interval, dB (NaN outside the fitted bands).
    offset_db, offset_interval_db : float, (float, float)
        ``"sncf_a"``: ``10 log10(A / A_0)`` and its interval, dB; NaN for ``"spectrum"``.
    sncf_a, sncf_a_interval : float, (float, float)
        ``"sncf_a"``: the fitted ``A`` and its interval; NaN otherwise.
    source : str
        The measurement.
    """

    fit: str
    method: str
    confidence: float
    passages: int
    nominal_hz: np.ndarray
    fitted: np.ndarray
    measured_db: np.ndarray
    before_db: np.ndarray
    after_db: np.ndarray
    spread_db: np.ndarray
    correction_db: np.ndarray
    correction_interval_db: np.ndarray
    offset_db: float
    offset_interval_db: tuple[float, float]
    sncf_a: float
    sncf_a_interval: tuple[float, float]
    source: str

    @property
    def residual_db(self) -> np.ndarray:
        """Measured minus predicted after the fit, dB (NaN where nothing was measured)."""
        return self.measured_db - self.after_db

    def summary(self) -> str:
        """One sentence with the fitted value, its interval and the method."""
        pct = f"{100 * self.confidence:g} %"
        bands = self.nominal_hz[self.fitted]
        where = f"{bands[0]:g}-{bands[-1]:g} Hz ({bands.size} bands)"
        if self.fit == "sncf_a":
            lo, hi = self.sncf_a_interval
            return (f"A = {self.sncf_a:.4g} ({pct} interval {lo:.4g} to {hi:.4g}; "
                    f"{self.offset_db:+.2f} dB, {self.offset_interval_db[0]:+.2f} to "
                    f"{self.offset_interval_db[1]:+.2f} dB) from {where}, method "
                    f"{self.method!r}, {self.passages} passages")
        return (f"correction spectrum over {where}: {self.correction_db[self.fitted].min():+.2f} "
                f"to {self.correction_db[self.fitted].max():+.2f} dB, {pct} intervals by "
                f"method {self.method!r}, {self.passages} passages")


def _band_selection(reference: Ensemble, measured: np.ndarray, band_range_hz) -> np.ndarray:
    nominal = reference.bands.nominal_hz
    complete = reference.bands.complete
    have = np.isfinite(measured)
    if band_range_hz is None:
        use = complete & have
        if use.sum() < 1:
            raise ValueError("no band is both inside the predicted frequency range and in the "
                             "measurement: check the measurement's bands and sampling rate")
        return use
    try:
        low, high = (float(v) for v in band_range_hz)
    except (TypeError, ValueError):
        raise TypeError(f"band_range_hz must be (low, high) nominal band centres in Hz, got "
                        f"{band_range_hz!r}") from None
    for name, value in (("low", low), ("high", high)):
        if value not in _metrics.NOMINAL_BAND_CENTRES_HZ:
            raise ValueError(f"band_range_hz {name} = {value:g} Hz must be a nominal "
                             f"one-third-octave centre {_metrics.NOMINAL_BAND_CENTRES_HZ}")
    if high < low:
        raise ValueError(f"band_range_hz must be (low, high) with low <= high, got "
                         f"({low:g}, {high:g}) Hz")
    use = (nominal >= low) & (nominal <= high)
    predicted = nominal[complete]
    missing_p = nominal[use & ~complete]
    if missing_p.size:
        raise ValueError(f"calibration band(s) {missing_p.tolist()} Hz reach beyond the "
                         f"predicted frequency range (complete bands {predicted[0]:g}-"
                         f"{predicted[-1]:g} Hz): narrow band_range_hz")
    missing_m = nominal[use & ~have]
    if missing_m.size:
        measured_bands = nominal[have]
        span = (f"{measured_bands[0]:g}-{measured_bands[-1]:g} Hz" if measured_bands.size
                else "none")
        raise ValueError(f"calibration band(s) {missing_m.tolist()} Hz are not in the "
                         f"measurement (its bands: {span}; a record resolves bands below "
                         f"half its sampling rate and above about 1/duration): narrow "
                         f"band_range_hz")
    return use


def calibrate(reference: Ensemble, measured: BandSpectrum, roughness: Roughness, *,
              fit: str = "sncf_a", method: str = "passages", confidence: float = 0.9,
              band_range_hz: tuple[float, float] | None = None) -> Calibration:
    """Fit the roughness so that the predicted band levels match a measurement.

    Parameters
    ----------
    reference : Ensemble
        Passages at the site's roughness (`coupling.ensemble.run_ensemble`), of the same
        record duration as the measurement.
    measured : BandSpectrum
        `spectrum_of_record` or `read_band_spectrum`.
    roughness : Roughness
        The site's roughness (for ``fit="sncf_a"`` an `SNCFRoughness`: its ``A`` is ``A_0``).
    fit : {"sncf_a", "spectrum"}, default: "sncf_a"
    method : {"passages", "residual"}, default: "passages"
    confidence : float, default: 0.9
        Two-sided level of the intervals, in (0, 1).
    band_range_hz : (float, float), optional
        Nominal centres of the first and last band fitted, Hz; default every band complete in
        the prediction and present in the measurement.

    Returns
    -------
    Calibration
    """
    from .roughness import SNCFRoughness

    if fit not in FITS:
        raise ValueError(f"fit must be one of {FITS}, got {fit!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method == "residual" and fit != "sncf_a":
        raise ValueError("method 'residual' needs several bands per fitted value: it applies to "
                         "fit='sncf_a' only; use method='passages' for a correction spectrum")
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) \
            or not 0 < confidence < 1:
        raise ValueError(f"confidence must be a fraction in (0, 1), e.g. 0.9, got {confidence!r}")
    if fit == "sncf_a" and not isinstance(roughness, SNCFRoughness):
        raise ValueError(f"fit='sncf_a' needs the SNCF roughness (model = 'sncf'), the site has "
                         f"{type(roughness).__name__}: use fit='spectrum'")
    if not isinstance(reference, Ensemble):
        raise TypeError(f"reference must be a coupling.ensemble.Ensemble, got "
                        f"{type(reference).__name__}")
    nominal = reference.bands.nominal_hz
    level = np.full(nominal.shape, np.nan)
    index = {c: i for i, c in enumerate(nominal)}
    for centre, value in zip(measured.nominal_hz, measured.level_db):
        if centre in index:
            level[index[centre]] = value
    use = _band_selection(reference, level, band_range_hz)
    passages = reference.band_level_db  # (N, nb)
    n = passages.shape[0]
    if not np.all(np.isfinite(passages[:, use])):
        raise ValueError("a fitted band has no predicted level in some passage (zero response): "
                         "narrow band_range_hz")
    mean = passages.mean(axis=0)
    left_out = n / (n - 1) * (passages - mean)  # L_{b,s} - mean of the others
    tails = 100 * np.array([(1 - confidence) / 2, (1 + confidence) / 2])
    correction = np.zeros(nominal.shape)
    interval = np.full((2, nominal.size), np.nan)
    offset, offset_interval = float("nan"), (float("nan"), float("nan"))
    a_fit, a_interval = float("nan"), (float("nan"), float("nan"))
    if fit == "sncf_a":
        variance = passages[:, use].var(axis=0, ddof=1)
        if np.any(variance <= 0):
            raise ValueError("a fitted band does not vary over passages: the ensemble is "
                             "degenerate (one passage repeated?)")
        weights = (1 / variance) / np.sum(1 / variance)
        offset = float(weights @ (level[use] - mean[use]))
        if method == "passages":
            errors = left_out[:, use] @ weights
            low_err, high_err = np.percentile(errors, tails)
            offset_interval = (offset - high_err, offset - low_err)
        else:
            residual = level[use] - mean[use] - offset
            raw = 1 / variance
            dof = int(use.sum()) - 1
            if dof < 1:
                raise ValueError("method 'residual' needs at least 2 fitted bands")
            scale2 = float(raw @ residual ** 2) / dof
            half = scipy.stats.t.ppf((1 + confidence) / 2, dof) * math.sqrt(scale2 / raw.sum())
            offset_interval = (offset - half, offset + half)
        correction[:] = offset
        interval[:, use] = np.array(offset_interval)[:, None]
        a0 = roughness.sncf_a
        a_fit = a0 * 10 ** (offset / 10)
        a_interval = (a0 * 10 ** (offset_interval[0] / 10), a0 * 10 ** (offset_interval[1] / 10))
        after = mean + offset
        shift = np.full(nominal.shape, offset)
    else:
        correction[use] = level[use] - mean[use]
        low_err, high_err = np.percentile(left_out[:, use], tails, axis=0)
        interval[0, use] = correction[use] - high_err
        interval[1, use] = correction[use] - low_err
        after = mean + correction
        shift = correction
    spread = np.percentile(passages + shift[None, :], tails, axis=0)
    result = Calibration(
        fit=fit, method=method, confidence=float(confidence), passages=n, nominal_hz=nominal,
        fitted=use, measured_db=level, before_db=mean, after_db=after, spread_db=spread,
        correction_db=correction, correction_interval_db=interval, offset_db=offset,
        offset_interval_db=offset_interval, sncf_a=a_fit, sncf_a_interval=a_interval,
        source=measured.source)
    logger.info("calibration: %s", result.summary())
    return result


def effective_roughness_table(calibration: Calibration, roughness: Roughness,
                              speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The calibrated roughness as an ISO 3095 one-third-octave table.

    Wavelengths ``V / f_b`` of the exact band centres ``f_b`` of every predicted band, levels
    (dB re 1 um) of the site's roughness there (`Roughness.band_level_db_re_1um`) plus the
    fitted correction (0 dB outside the fitted bands).

    Returns
    -------
    wavelength_m, level_db_re_1um : ndarray
        For `coupling.roughness.TableRoughness` (``model = "table"``).
    """
    exact = 1000.0 * 10.0 ** (np.round(10 * np.log10(calibration.nominal_hz / 1000.0)) / 10)
    wavelength = speed_m_s / exact
    return wavelength, roughness.band_level_db_re_1um(wavelength) + calibration.correction_db


def write_calibration(calibration: Calibration, out_dir, *, figures: bool = True
                      ) -> list[tuple[str, str]]:
    """``calibration.csv`` (per band: measured, before, after, residual, correction and its
    interval, whether fitted) and ``calibration.png``; return ``(description, name)`` pairs."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    c = calibration
    ref = "db_re_1e-9_m_s"
    pct = f"{100 * c.confidence:g}"
    header = ["band_nominal_hz", f"measured_{ref}", f"predicted_before_{ref}",
              f"predicted_after_{ref}", "residual_after_db", "roughness_correction_db",
              f"roughness_correction_low_{pct}pct_db", f"roughness_correction_high_{pct}pct_db",
              "fitted"]
    columns = [c.nominal_hz, c.measured_db, c.before_db, c.after_db, c.residual_db,
               c.correction_db, *c.correction_interval_db, c.fitted]
    write_csv(out / "calibration.csv", header, columns)
    files = [("per band: measured level, predicted before/after the fit (mean over passages), "
              "residual, roughness correction and its interval (dB)", "calibration.csv")]
    if figures:
        from . import plots

        tails = f"{50 * (1 - c.confidence):g} %", "mean", f"{50 * (1 + c.confidence):g} %"
        spread = np.array([c.spread_db[0], c.after_db, c.spread_db[1]])
        plots.plot_band_spread(
            out / "calibration.png", c.nominal_hz, spread, labels=tails,
            lines={"measured": c.measured_db, "predicted before the fit": c.before_db},
            title=f"Calibration ({c.fit}, {c.method}): predicted after the fit over "
                  f"{c.passages} passages")
        plots.plot_band_levels(out / "calibration_residual.png", c.nominal_hz[c.fitted],
                               {"measured - predicted after the fit":
                                c.residual_db[c.fitted]},
                               title="Residual per fitted band", ylabel="residual (dB)")
        files += [("measured band levels against the prediction before and after the fit "
                   "(shaded: the spread over passages)", "calibration.png"),
                  ("residual per fitted band after the fit (dB)", "calibration_residual.png")]
    return files


def calibrated_site_text(site_text: str, calibration: Calibration, *,
                         table_file: str | None = None) -> str:
    """The site file's text with the fitted roughness, comments and layout kept (tomlkit).

    ``fit="sncf_a"``: ``[roughness] sncf_a`` is replaced by the fitted value, with the interval
    in a comment. ``fit="spectrum"``: ``model = "table"`` and ``table_file`` (the CSV of
    `effective_roughness_table`, relative to the written site file), the other model's keys
    removed (`coupling.roughness.roughness_from_site` refuses keys of another model).
    """
    import tomlkit

    document = tomlkit.parse(site_text)
    if "roughness" not in document:
        document["roughness"] = tomlkit.table()
    table = document["roughness"]
    note = f"calibrated against {Path(calibration.source).name}: {calibration.summary()}"
    if calibration.fit == "sncf_a":
        item = tomlkit.item(float(f"{calibration.sncf_a:.6g}"))
        item.comment(note)
        table["sncf_a"] = item
    else:
        if table_file is None:
            raise ValueError("a correction spectrum needs table_file, the CSV written from "
                             "effective_roughness_table")
        for key in ("sncf_a", "sncf_b_rad_m", "fra_class"):
            if key in table:
                del table[key]
        model = tomlkit.item("table")
        model.comment(note)
        table["model"] = model
        table["table_file"] = str(table_file)
    return tomlkit.dumps(document)
