"""Measured vertical velocity records supplied by a user, for comparison with a prediction.

Two formats:

- CSV with the header ``time_s,velocity_m_s`` (exactly these names, so that the unit is never
  guessed) and one sample per row, uniformly sampled.
- WAV (any format scipy reads), with a mandatory scale factor in m/s per stored unit: the
  velocity is ``sample_value * scale_m_s_per_unit`` where ``sample_value`` is the value as
  stored (integer counts or float), so a recorder's calibration applies unchanged.

A record must be uniformly sampled: gaps (a time step more than 1 % away from the median step)
and non-increasing times are errors naming the first bad row, never silently resampled.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)

CSV_HEADER = ("time_s", "velocity_m_s")
#: Largest relative deviation of one time step from the median step.
STEP_TOLERANCE = 0.01


@dataclass(frozen=True)
class VelocityRecord:
    """A uniformly sampled vertical velocity record.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Sample times, s, starting where the file starts.
    velocity_m_s : ndarray, shape (n,)
        Vertical velocity, m/s.
    sample_rate_hz : float
        Sampling rate, Hz.
    source : str
        Where the record comes from (file name or "prediction").
    """

    time_s: np.ndarray
    velocity_m_s: np.ndarray
    sample_rate_hz: float
    source: str


def _uniform_rate(time_s: np.ndarray, source: str) -> float:
    if time_s.size < 2:
        raise ValueError(f"{source}: a record needs at least 2 samples, got {time_s.size}")
    if not np.all(np.isfinite(time_s)):
        row = int(np.flatnonzero(~np.isfinite(time_s))[0])
        raise ValueError(f"{source}: time_s is not finite at data row {row + 1}")
    step = np.diff(time_s)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{source}: time_s must increase strictly; data row {i + 2} has time_s = "
            f"{time_s[i + 1]!r} s after {time_s[i]!r} s")
    median = float(np.median(step))
    bad = np.flatnonzero(np.abs(step - median) > STEP_TOLERANCE * median)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{source}: the record must be uniformly sampled (step {median:.6g} s within "
            f"{100 * STEP_TOLERANCE:g} %); gap or jitter of {step[i]:.6g} s between data rows "
            f"{i + 1} and {i + 2} (time_s = {time_s[i]!r} s); resample it before comparison")
    return 1.0 / median


def read_csv(path) -> VelocityRecord:
    """Read a ``time_s,velocity_m_s`` CSV record.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    VelocityRecord

    Raises
    ------
    ValueError
        Wrong header (other names or units), a non-numeric or missing value, non-increasing
        times or a gap.
    """
    path = Path(path)
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    rows = [r for r in rows if r and any(cell.strip() for cell in r)]
    if not rows:
        raise ValueError(f"{path}: empty file; expected the header {','.join(CSV_HEADER)}")
    header = tuple(cell.strip() for cell in rows[0])
    if header != CSV_HEADER:
        raise ValueError(
            f"{path}: header must be {','.join(CSV_HEADER)} (time in s, velocity in m/s), got "
            f"{','.join(header)}; convert the units and rename the columns")
    data = np.empty((len(rows) - 1, 2))
    for i, row in enumerate(rows[1:]):
        if len(row) != 2:
            raise ValueError(f"{path}: data row {i + 1} has {len(row)} values, expected 2")
        try:
            data[i] = [float(cell) for cell in row]
        except ValueError:
            raise ValueError(f"{path}: data row {i + 1} is not numeric: {','.join(row)}") \
                from None
    if not np.all(np.isfinite(data[:, 1])):
        row = int(np.flatnonzero(~np.isfinite(data[:, 1]))[0])
        raise ValueError(f"{path}: velocity_m_s is not finite at data row {row + 1}")
    rate = _uniform_rate(data[:, 0], str(path))
    logger.info("read %d samples at %.6g Hz from %s", data.shape[0], rate, path)
    return VelocityRecord(data[:, 0].copy(), data[:, 1].copy(), rate, str(path))


def read_wav(path, *, scale_m_s_per_unit: float, channel: int | None = None) -> VelocityRecord:
    """Read a WAV record and scale it to m/s.

    Parameters
    ----------
    path : str or Path
    scale_m_s_per_unit : float
        Velocity per stored sample unit, m/s (non-zero, finite).
    channel : int, optional
        Channel to read from a multi-channel file (required then).

    Returns
    -------
    VelocityRecord
    """
    import scipy.io.wavfile

    if not (np.isfinite(scale_m_s_per_unit) and scale_m_s_per_unit != 0):
        raise ValueError(
            f"scale_m_s_per_unit must be finite and non-zero (m/s per unit), "
            f"got {scale_m_s_per_unit!r}")
    path = Path(path)
    rate, data = scipy.io.wavfile.read(path)
    if data.ndim == 2:
        if channel is None:
            raise ValueError(f"{path}: {data.shape[1]} channels; choose one with channel=0.."
                             f"{data.shape[1] - 1}")
        if not 0 <= channel < data.shape[1]:
            raise ValueError(f"channel must be in 0..{data.shape[1] - 1}, got {channel!r}")
        data = data[:, channel]
    elif channel not in (None, 0):
        raise ValueError(f"channel must be 0 or None for a mono file, got {channel!r}")
    velocity = data.astype(float) * scale_m_s_per_unit
    if velocity.size < 2:
        raise ValueError(f"{path}: a record needs at least 2 samples, got {velocity.size}")
    time = np.arange(velocity.size) / float(rate)
    return VelocityRecord(time, velocity, float(rate), str(path))


def read_record(path, *, scale_m_s_per_unit: float | None = None,
                channel: int | None = None) -> VelocityRecord:
    """Read a measured record, CSV or WAV by its extension.

    Parameters
    ----------
    path : str or Path
        ``.csv`` or ``.wav`` file.
    scale_m_s_per_unit : float, optional
        Required for WAV, m/s per stored unit; must be omitted for CSV (already in m/s).
    channel : int, optional
        WAV channel.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        if scale_m_s_per_unit is not None:
            raise ValueError("scale_m_s_per_unit applies to WAV only; a CSV is in m/s")
        return read_csv(path)
    if suffix == ".wav":
        if scale_m_s_per_unit is None:
            raise ValueError(f"{path}: a WAV record needs scale_m_s_per_unit (m/s per unit)")
        return read_wav(path, scale_m_s_per_unit=scale_m_s_per_unit, channel=channel)
    raise ValueError(f"measured record must be .csv or .wav, got {path.name!r}")


def write_csv(path, time_s, velocity_m_s) -> None:
    """Write a record in the format `read_csv` reads."""
    np.savetxt(path, np.column_stack([time_s, velocity_m_s]), delimiter=",",
               header=",".join(CSV_HEADER), comments="", fmt="%.9g")


#: Peak particle velocity a metro passage can plausibly give at a tunnel wall, m/s: Turin's
#: prediction is about 0.01 mm/s, field records near tunnels span about 0.001 to 10 mm/s. A
#: peak outside this range gets a warning naming the likely unit (a record in mm/s labelled
#: m/s is a thousand times too large).
PLAUSIBLE_PPV_M_S = (1e-7, 0.05)


#: Ratio of a record's PPV to the predicted PPV beyond which a warning names the likely unit: a
#: prediction is expected within a factor of a few of the measurement (the paper's Fig. 4), a
#: unit mistake is a factor of 1000.
PLAUSIBLE_PPV_RATIO = 30.0


def record_plausibility(record: VelocityRecord, *, prediction_range_hz: tuple[float, float] | None = None,
                        predicted_ppv_m_s: float | None = None) -> list[str]:
    """Warnings about a measured record before it is compared with a prediction.

    * its peak velocity against `PLAUSIBLE_PPV_M_S`, naming the unit that would bring it in
      range (mm/s, um/s);
    * its peak against the predicted one ``predicted_ppv_m_s``: beyond `PLAUSIBLE_PPV_RATIO`
      either way, a warning naming the unit that would bring the two together;
    * its bandwidth (Nyquist frequency, ``sample_rate_hz / 2``) against the prediction's
      frequency range ``prediction_range_hz``: a record sampled at 64 Hz holds nothing above
      32 Hz, so its levels are compared in the band both cover only.

    Returns
    -------
    list of str
        The warnings (the record may still be right: they are not errors).
    """
    notes = []
    peak = float(np.max(np.abs(record.velocity_m_s)))
    low, high = PLAUSIBLE_PPV_M_S
    if not low <= peak <= high:
        unit = next((f"{name} (multiply by {factor:g} to get m/s)" for name, factor in
                     (("mm/s", 1e-3), ("um/s", 1e-6), ("m/s x 1000", 1e3)) if low <= peak * factor <= high), None)
        notes.append(f"measured record {record.source}: peak velocity {peak:.3g} m/s, outside the {low:g}.."
                     f"{high:g} m/s a metro passage gives near a tunnel" +
                     (f": is it in {unit}?" if unit else ": check the unit (m/s) and the scale"))
    elif predicted_ppv_m_s is not None and predicted_ppv_m_s > 0:
        ratio = peak / predicted_ppv_m_s
        if not 1 / PLAUSIBLE_PPV_RATIO <= ratio <= PLAUSIBLE_PPV_RATIO:
            unit = next((f"{name} (multiply by {factor:g} to get m/s)" for name, factor in
                         (("mm/s", 1e-3), ("um/s", 1e-6), ("m/s x 1000", 1e3))
                         if 1 / PLAUSIBLE_PPV_RATIO <= ratio * factor <= PLAUSIBLE_PPV_RATIO), None)
            notes.append(f"measured record {record.source}: peak velocity {peak:.3g} m/s is {ratio:.3g} times "
                         f"the predicted {predicted_ppv_m_s:.3g} m/s" +
                         (f": is it in {unit}?" if unit else ": check the unit (m/s), the scale and the site"))
    nyquist = 0.5 * record.sample_rate_hz
    if prediction_range_hz is not None and nyquist < prediction_range_hz[1]:
        notes.append(f"measured record {record.source}: sampled at {record.sample_rate_hz:g} Hz, it holds "
                     f"frequencies up to {nyquist:g} Hz only, while the prediction runs to "
                     f"{prediction_range_hz[1]:g} Hz: its band levels are compared from "
                     f"{prediction_range_hz[0]:g} to {nyquist:g} Hz only (bands above are marked incomplete); "
                     "its PPV and RMS miss the prediction's content above that")
    return notes


def comparison_range_hz(record: VelocityRecord, prediction_range_hz: tuple[float, float]) -> tuple[float, float]:
    """The frequency band a record and a prediction both cover, Hz."""
    return (float(prediction_range_hz[0]), float(min(prediction_range_hz[1], 0.5 * record.sample_rate_hz)))
