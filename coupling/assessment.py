"""Assessment of a prediction where people live: weighted metrics, building transfer, criteria.

Reads only a `coupling.prediction.PredictionResult` (each receiver's passage), so it works on any
receiver: the invert, the ground surface, a building foundation. For each assessed receiver:

1. **Building transfer** (optional): the free-field velocity at the foundation is carried to the
   floor by per-band factors in dB (`BuildingTransfer`): by default the FTA 2018 general-assessment
   factors (foundation coupling loss, floor-to-floor attenuation, floor amplification), or a
   user's one-third-octave CSV. They are applied to the record's spectrum, band by band.
2. **Metrics** (`ReceiverMetrics`), every name with its unit and reference:
   - ISO 2631-2:2003 W_m and ISO 2631-1:1997 W_k weighted running RMS acceleration, slow (1 s) and
     fast (0.125 s) (ISO 2631-1:1997 §6.3.1, exponential form), and their maxima (MTVV, ``a_w,max``);
   - VDV = (int a_w^4 dt)^(1/4), W_b weighted (BS 6472-1:2008 eq. 1), per passage and over the day
     and night from N passages, VDV_total = (sum VDV_i^4)^(1/4) = N^(1/4) VDV (BS 6472-1 eq. 2);
   - DIN 4150-2:1999: KB_F(t) (KB-weighted velocity, running RMS with tau = 0.125 s), KB_Fmax,
     KB_FTm (RMS of the maxima of each 30 s cycle, maxima <= 0.1 set to zero; 6.3.2) and
     KB_FTr = KB_FTm sqrt(T_e / T_r) (6.3.3, no rest-period surcharge) with T_e the cycles that
     hold a passage and T_r = 16 h day, 8 h night;
   - FTA 2018 L_v: the maximum slow (1 s) running RMS velocity in VdB re 1 micro-in/s, overall and
     per one-third-octave band (`coupling.metrics.band_levels` with ``averaging="max_slow"``);
   - UNI 9614:2017: a_w,max per event (maximum W_m slow running RMS) and the statistic
     a_w,95 = mean + 1.8 sigma over the events, here V_sor (the source alone: a prediction has no
     residual vibration to subtract);
   - ground-borne noise: L_A = 10 log10 sum_i 10^((L_v,i + K_rad + A_i)/10), L_v,i the band
     velocity levels of the floor (VdB re 1 micro-in/s), K_rad the radiation factor (default 0 dB,
     FTA 2018 6.5 for a typical room; docs/assessment.md gives the reason) and A_i the IEC 61672-1
     A-weighting at the band centre.
3. **Checks** (`Check`): each metric against the criteria the site's ``[assessment]`` names
   (`coupling.criteria`), with the margin in dB (positive: below the limit).

The acceleration is the passage's own (``Passage.acceleration_m_s2``, with the convective term)
when it has one, else the time derivative of its velocity, taken in one place
(`_acceleration_m_s2`).
"""

from __future__ import annotations

import csv
import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import scipy.fft

from . import _checks, criteria
from . import metrics as _metrics
from . import weighting as _w
from ._atomic import atomic_path

logger = logging.getLogger(__name__)

__all__ = ["AssessmentSettings", "BuildingTransfer", "ReceiverMetrics", "Check", "Assessment",
           "assess", "assess_passages", "receiver_metrics", "vdv", "vdv_total", "kb_f", "kb_ftm", "kb_ftr",
           "uni9614_statistic", "a_weighting_db", "ground_borne_noise_dba",
           "checks_table", "write_assessment", "report_section", "band_limit_curves_db",
           "velocity_limit_lines_db", "overall_limits"]

#: DIN 4150-2:1999 6.3.2: cycle length ("Takt") of KB_FTm, s.
KB_CYCLE_S = 30.0
#: DIN 4150-2:1999 6.3.2: cycle maxima at or below this KB (mm/s) count as zero.
KB_CYCLE_THRESHOLD_MM_S = 0.1
#: Up to this many receivers the report lists every check and metric; beyond, the decisive ones.
REPORT_FULL_RECEIVERS = 3
#: UNI 9614:2017: a_w,95 = mean + 1.8 sigma of the events' a_w,max.
UNI9614_SIGMA_FACTOR = 1.8

#: FTA 2018 6.4, adjustment factors for generalized predictions: coupling loss to the building
#: foundation, dB (frequency independent; the manual gives the per-band curves of the detailed
#: method only as a figure). "none": the receiver is assessed as predicted (no building).
FTA_FOUNDATION_COUPLING_DB = {
    "none": 0.0,
    "wood_frame": -5.0,
    "commercial_1_2_storey": -7.0,
    "masonry_2_4_storey": -10.0,
    "large_masonry_on_piles": -10.0,
    "large_masonry_on_spread_footings": -13.0,
    "foundation_in_rock": 0.0,
}
#: FTA 2018 6.4: floor-to-floor attenuation, dB per floor: -2 for floors 1-5 above grade, -1 for
#: floors 5-10; FTA gives no factor above 10 floors.
FTA_FLOOR_ATTENUATION_DB = (-2.0, -1.0)
FTA_MAX_FLOORS = 10
#: FTA 2018 6.4: amplification due to resonances of floors, walls and ceilings, dB.
FTA_FLOOR_RESONANCE_DB = 6.0


# --------------------------------------------------------------------------- settings

@dataclass(frozen=True)
class AssessmentSettings:
    """``[assessment]`` of a site file: which criteria apply, traffic, building.

    Parameters
    ----------
    standards : tuple of str, default: all of `criteria.STANDARDS`
    fta_category : {"category_1", "category_2", "category_3"}, default: "category_2"
        FTA 2018 Table 6-3 land use (2: residences and buildings where people sleep).
    fta_detailed_use : str, default: "residential"
        Row of the FTA detailed-analysis criteria (band levels).
    din4150_area : str, default: "residential"
        Row of DIN 4150-2 Table 1: industrial | commercial | mixed | residential | special.
    uni9614_use : str, default: "residential"
        Use of UNI 9614:2017: residential | residential_holiday | workplace | hospital |
        nursery_care_home | school.
    bs6472_use : str, default: "residential"
    passages_day, passages_night : int, default: 0
        Train passages at the receiver in the day (06-22 h) and night (22-06 h) periods.
    building : str, default: "none"
        Foundation type of `FTA_FOUNDATION_COUPLING_DB`, or "user" with ``transfer_file``.
    floors_above_grade : int, default: 0
        Floor of the assessed room (0: ground floor), 0-10.
    floor_resonance_db : float, default: 6.0
        Floor amplification applied when ``building`` is not "none", dB (FTA: +6 dB).
    transfer_file : str, default: ""
        CSV ``band_nominal_hz,transfer_db`` (foundation to floor), for ``building = "user"``.
    radiation_factor_db : float, default: 0.0
        K_rad of the ground-borne noise relation, dB.
    receivers : tuple of str, default: () (every receiver of the prediction)
    """

    standards: tuple = criteria.STANDARDS
    fta_category: str = "category_2"
    fta_detailed_use: str = "residential"
    din4150_area: str = "residential"
    uni9614_use: str = "residential"
    bs6472_use: str = "residential"
    passages_day: int = 0
    passages_night: int = 0
    building: str = "none"
    floors_above_grade: int = 0
    floor_resonance_db: float = FTA_FLOOR_RESONANCE_DB
    transfer_file: str = ""
    radiation_factor_db: float = 0.0
    receivers: tuple = ()

    def __post_init__(self) -> None:
        for name in ("standards", "receivers"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(v, str) for v in value):
                raise TypeError(f"{name} must be a list of strings, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        for s in self.standards:
            _checks.choice("standards entry", s, criteria.STANDARDS)
        for name, standard, quantity in (("fta_category", "fta", "gbv_vdb"),
                                         ("fta_detailed_use", "fta", "band_lv_vdb"),
                                         ("din4150_area", "din4150", None),
                                         ("uni9614_use", "uni9614", None),
                                         ("bs6472_use", "bs6472", None)):
            _checks.choice(name, getattr(self, name), criteria.uses(standard, quantity))
        for name in ("passages_day", "passages_night"):
            _checks.positive_int(name, getattr(self, name), minimum=0)
        _checks.choice("building", self.building, (*FTA_FOUNDATION_COUPLING_DB, "user"))
        _checks.positive_int("floors_above_grade", self.floors_above_grade, minimum=0)
        if self.floors_above_grade > FTA_MAX_FLOORS:
            raise ValueError(f"floors_above_grade must be <= {FTA_MAX_FLOORS} (the FTA floor-to-floor "
                             f"factors stop there), got {self.floors_above_grade}; give the "
                             f"transfer as building = \"user\" with a transfer_file instead")
        for name in ("floor_resonance_db", "radiation_factor_db"):
            value = getattr(self, name)
            if not _checks._is_real(value) or not math.isfinite(value) or abs(value) > 40:
                raise ValueError(f"{name} must be a finite number of dB within +-40 dB, got {value!r}")
        if not isinstance(self.transfer_file, str):
            raise TypeError(f"transfer_file must be a path string, got {self.transfer_file!r}")
        if (self.building == "user") != bool(self.transfer_file):
            raise ValueError(f"building = \"user\" needs transfer_file (a CSV band_nominal_hz,"
                             f"transfer_db) and transfer_file needs building = \"user\"; got "
                             f"building = {self.building!r}, transfer_file = {self.transfer_file!r}")

    @classmethod
    def from_site(cls, site: Mapping) -> AssessmentSettings:
        """Parse ``[assessment]`` (absent: every default)."""
        table = _checks.section(site, "assessment", [cls])
        return _checks.from_table(cls, table, "assessment")

    def transfer(self, *, base_dir=".") -> BuildingTransfer | None:
        """The building transfer these settings describe (None for ``building = "none"``)."""
        if self.building == "none":
            return None
        if self.building == "user":
            path = Path(self.transfer_file)
            return BuildingTransfer.from_csv(path if path.is_absolute() else Path(base_dir) / path)
        return BuildingTransfer.fta(self.building, floors_above_grade=self.floors_above_grade,
                                    floor_resonance_db=self.floor_resonance_db)


# --------------------------------------------------------------------------- building transfer

@dataclass(frozen=True)
class BuildingTransfer:
    """Foundation-to-floor transfer per one-third-octave band, dB (velocity level change).

    Attributes
    ----------
    nominal_hz : tuple of float
        Nominal band centres, Hz (bands of `coupling.metrics.third_octave_bands`).
    transfer_db : tuple of float
        Level change in each band, dB (negative: loss).
    source : str
    """

    nominal_hz: tuple
    transfer_db: tuple
    source: str

    def __post_init__(self) -> None:
        nominal, values = np.asarray(self.nominal_hz, float), np.asarray(self.transfer_db, float)
        if nominal.ndim != 1 or nominal.shape != values.shape or nominal.size == 0:
            raise ValueError(f"nominal_hz and transfer_db must be 1-D of equal length, got "
                             f"{nominal.shape} and {values.shape}")
        unknown = [f for f in nominal if f not in _metrics.NOMINAL_BAND_CENTRES_HZ]
        if unknown:
            raise ValueError(f"band_nominal_hz {unknown[0]!r} is not a nominal one-third-octave centre "
                             f"in Hz; allowed: {_metrics.NOMINAL_BAND_CENTRES_HZ}")
        if np.any(np.diff(nominal) <= 0):
            raise ValueError("band_nominal_hz must increase, one row per band")
        if not np.all(np.isfinite(values)) or np.any(np.abs(values) > 60):
            raise ValueError(f"transfer_db must be finite and within +-60 dB, got {values.tolist()}")
        all_bands = _metrics.NOMINAL_BAND_CENTRES_HZ
        if nominal[0] > all_bands[0] or nominal[-1] < all_bands[-1]:
            warnings.warn(f"building transfer ({self.source}) covers {nominal[0]:g}-{nominal[-1]:g} Hz: "
                          f"bands outside it take the value of the nearest end band "
                          f"({values[0]:+g} dB below, {values[-1]:+g} dB above); give rows from "
                          f"{all_bands[0]:g} to {all_bands[-1]:g} Hz to set them", stacklevel=3)

    @classmethod
    def fta(cls, building: str, *, floors_above_grade: int = 0,
            floor_resonance_db: float = FTA_FLOOR_RESONANCE_DB) -> BuildingTransfer:
        """The FTA 2018 general-assessment factors, the same in every band (see the module)."""
        _checks.choice("building", building, FTA_FOUNDATION_COUPLING_DB)
        n = _checks.positive_int("floors_above_grade", floors_above_grade, minimum=0)
        if n > FTA_MAX_FLOORS:
            raise ValueError(f"floors_above_grade must be <= {FTA_MAX_FLOORS}, got {n}")
        first, second = FTA_FLOOR_ATTENUATION_DB
        total = (FTA_FOUNDATION_COUPLING_DB[building] + first * min(n, 5) + second * max(0, n - 5)
                 + floor_resonance_db)
        bands = _metrics.NOMINAL_BAND_CENTRES_HZ
        return cls(bands, (total,) * len(bands),
                   f"FTA 2018 6.4 general-assessment factors: {building} "
                   f"{FTA_FOUNDATION_COUPLING_DB[building]:+g} dB, {n} floor(s) above grade, "
                   f"floor resonance {floor_resonance_db:+g} dB; total {total:+g} dB in every band")

    @classmethod
    def from_csv(cls, path) -> BuildingTransfer:
        """Read ``band_nominal_hz,transfer_db`` (exact header, dB), one row per band
        (`coupling.metrics.read_band_table`)."""
        path = Path(path)
        nominal, values = _metrics.read_band_table(path, "transfer_db", "dB", what="[assessment] transfer_file")
        nominal, values = nominal.tolist(), values.tolist()
        try:
            return cls(tuple(nominal), tuple(values), f"user file {path.name}")
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    def db_at(self, nominal_hz) -> np.ndarray:
        """The transfer in the bands ``nominal_hz``; bands outside the table take the nearest
        end band's value (a warning says so when the table is built)."""
        nominal = np.asarray(self.nominal_hz, float)
        idx = np.abs(np.log(np.asarray(nominal_hz, float)[:, None] / nominal[None, :])).argmin(axis=1)
        return np.asarray(self.transfer_db, float)[idx]

    def apply(self, signal, sample_rate_hz: float) -> np.ndarray:
        """The record with each Fourier bin scaled by its band's factor ``10^(dB/20)``."""
        x = np.asarray(signal, float)
        spectrum = scipy.fft.rfft(x)
        f = np.fft.rfftfreq(x.size, d=1.0 / sample_rate_hz)
        nominal, exact, lower, upper = _metrics.third_octave_bands()
        band = np.clip(np.searchsorted(upper, f, side="right"), 0, nominal.size - 1)
        gain = 10.0 ** (self.db_at(nominal)[band] / 20.0)
        return scipy.fft.irfft(spectrum * gain, x.size)


# --------------------------------------------------------------------------- metrics (closed forms)

def _check(signal, sample_rate_hz, name="signal") -> np.ndarray:
    x = np.asarray(signal, float)
    if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be a finite 1-D record of at least 2 samples, got shape {x.shape}")
    _checks.positive("sample_rate_hz", sample_rate_hz, "Hz")
    return x


def vdv(weighted_acceleration_m_s2, sample_rate_hz: float) -> float:
    """Vibration dose value ``(int a_w^4 dt)^(1/4)``, m/s^1.75 (BS 6472-1:2008 eq. 1)."""
    a = _check(weighted_acceleration_m_s2, sample_rate_hz, "weighted_acceleration_m_s2")
    return float((np.sum(a ** 4) / sample_rate_hz) ** 0.25)


def vdv_total(vdv_per_event_m_s1_75: float, events: int) -> float:
    """VDV of ``events`` identical events, ``(events VDV^4)^(1/4)`` (BS 6472-1:2008 eq. 2)."""
    _checks.positive_int("events", events, minimum=0)
    _checks.non_negative("vdv_per_event_m_s1_75", vdv_per_event_m_s1_75, "m/s^1.75")
    return float(events ** 0.25 * vdv_per_event_m_s1_75)


def kb_f(velocity_m_s, sample_rate_hz: float) -> np.ndarray:
    """KB_F(t): KB-weighted velocity, running RMS with tau = 0.125 s, m/s (DIN 4150-2 6.2)."""
    v = _check(velocity_m_s, sample_rate_hz, "velocity_m_s")
    return _metrics.running_rms(_w.KB.apply(v, sample_rate_hz), sample_rate_hz,
                                time_constant_s=_metrics.FAST_TIME_CONSTANT_S)


def kb_ftm(kb_f_m_s, sample_rate_hz: float, *, cycle_s: float = KB_CYCLE_S) -> tuple[float, int]:
    """KB_FTm, m/s, and the number of cycles: RMS of the cycle maxima (DIN 4150-2 6.3.2).

    The record is cut into cycles of ``cycle_s`` (the last one may be shorter); a cycle maximum
    at or below 0.1 mm/s counts as zero.
    """
    k = _check(kb_f_m_s, sample_rate_hz, "kb_f_m_s")
    _checks.positive("cycle_s", cycle_s, "s")
    per = max(1, int(round(cycle_s * sample_rate_hz)))
    maxima = np.array([k[i:i + per].max() for i in range(0, k.size, per)])
    maxima[maxima <= KB_CYCLE_THRESHOLD_MM_S * 1e-3] = 0.0
    return float(np.sqrt(np.mean(maxima ** 2))), int(maxima.size)


def kb_ftr(kb_ftm_m_s: float, exposed_cycles: int, period: str, *,
           cycle_s: float = KB_CYCLE_S) -> float:
    """KB_FTr = KB_FTm sqrt(T_e / T_r), m/s (DIN 4150-2 6.3.3), T_e = cycles x ``cycle_s``."""
    _checks.choice("period", period, criteria.PERIODS)
    _checks.positive_int("exposed_cycles", exposed_cycles, minimum=0)
    _checks.positive("cycle_s", cycle_s, "s")
    _checks.non_negative("kb_ftm_m_s", kb_ftm_m_s, "m/s")
    t_r = criteria.PERIOD_HOURS[period] * 3600.0
    if exposed_cycles * cycle_s > t_r:
        raise ValueError(f"{exposed_cycles} cycles of {cycle_s:g} s exceed the {period} period "
                         f"({t_r:g} s): fewer passages per period")
    return float(kb_ftm_m_s * math.sqrt(exposed_cycles * cycle_s / t_r))


def uni9614_statistic(a_w_max_m_s2) -> float:
    """a_w,95 = mean + 1.8 sigma of the events' a_w,max, m/s^2 (UNI 9614:2017); sigma with N - 1
    (zero for one event)."""
    values = np.atleast_1d(np.asarray(a_w_max_m_s2, float))
    if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f"a_w_max_m_s2 must be one or more finite values >= 0 m/s^2, got {values!r}")
    sigma = float(np.std(values, ddof=1)) if values.size > 1 else 0.0
    return float(values.mean() + UNI9614_SIGMA_FACTOR * sigma)


def a_weighting_db(frequency_hz) -> np.ndarray:
    """IEC 61672-1:2013 A-weighting, dB: 20 log10 R_A(f) + 2.00 (its eq. E.6, E.7 constants
    f1 = 20.6, f2 = 107.7, f3 = 737.9, f4 = 12194 Hz)."""
    f2 = _checks.frequencies(frequency_hz) ** 2
    r = (12194.0 ** 2 * f2 ** 2) / ((f2 + 20.6 ** 2) * np.sqrt((f2 + 107.7 ** 2) * (f2 + 737.9 ** 2))
                                    * (f2 + 12194.0 ** 2))
    return 20 * np.log10(r) + 2.00


def ground_borne_noise_dba(band_level_vdb, exact_hz, *, radiation_factor_db: float = 0.0):
    """A-weighted room level from floor band velocity levels (see the module).

    Returns
    -------
    total_dba : float
        ``10 log10 sum 10^(L_A,i / 10)`` over the finite bands, dBA re 2e-5 Pa.
    band_dba : ndarray
        ``L_v,i + K_rad + A(f_i)``, dBA re 2e-5 Pa.
    """
    levels, centres = np.asarray(band_level_vdb, float), np.asarray(exact_hz, float)
    if levels.ndim != 1 or levels.shape != centres.shape:
        raise ValueError(f"band_level_vdb and exact_hz must be 1-D of equal length, got "
                         f"{levels.shape} and {centres.shape}")
    if not (_checks._is_real(radiation_factor_db) and math.isfinite(radiation_factor_db)):
        raise ValueError(f"radiation_factor_db must be a finite number of dB, got {radiation_factor_db!r}")
    band = levels + radiation_factor_db + a_weighting_db(centres)
    finite = np.isfinite(band)
    total = 10 * np.log10(np.sum(10 ** (band[finite] / 10))) if finite.any() else -np.inf
    return float(total), band


def _vdb(rms_m_s) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.asarray(rms_m_s, float) / _metrics.REFERENCE_VELOCITY_VDB_M_S)


def _acceleration_m_s2(velocity_m_s, sample_rate_hz: float) -> np.ndarray:
    """The acceleration as the spectral derivative of a velocity record without its own.

    The only place the assessment differentiates; a passage that carries
    ``acceleration_m_s2`` (with the convective term, `coupling.timehistory`) is used as it is.
    The synthesised record starts and ends quiet, so the periodic derivative ``i 2 pi f V(f)`` is
    exact on its harmonics.
    """
    v = np.asarray(velocity_m_s, float)
    f = np.fft.rfftfreq(v.size, d=1.0 / sample_rate_hz)
    return scipy.fft.irfft(2j * np.pi * f * scipy.fft.rfft(v), v.size)


# --------------------------------------------------------------------------- results

@dataclass(frozen=True)
class ReceiverMetrics:
    """Every assessment metric of one receiver (after the building transfer, if any).

    Arrays are over the record's samples (``*_t``) or the one-third-octave bands (``band_*``).
    """

    receiver: str
    sample_rate_hz: float
    wm_running_slow_m_s2_t: np.ndarray
    wm_mtvv_slow_m_s2: float
    wm_mtvv_fast_m_s2: float
    wk_mtvv_slow_m_s2: float
    wk_mtvv_fast_m_s2: float
    wb_vdv_passage_m_s1_75: float
    wb_vdv_day_m_s1_75: float
    wb_vdv_night_m_s1_75: float
    kb_f_m_s_t: np.ndarray
    kb_fmax_mm_s: float
    kb_ftm_mm_s: float
    kb_cycles_per_passage: int
    kb_ftr_day_mm_s: float
    kb_ftr_night_mm_s: float
    lv_max_slow_vdb: float
    band_nominal_hz: np.ndarray
    band_exact_hz: np.ndarray
    band_lv_max_slow_vdb: np.ndarray
    gbn_dba: float
    band_gbn_dba: np.ndarray
    uni9614_a_w_max_mm_s2: float
    uni9614_v_sor_mm_s2: float

    def summary(self) -> dict[str, float]:
        """Scalar metrics keyed by name with unit and reference (CSV, report, sweep)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("receiver", "sample_rate_hz") or isinstance(value, np.ndarray):
                continue
            out[f.name] = float(value)
        return out


@dataclass(frozen=True)
class Check:
    """One metric against one limit; ``key`` is a short name (``"din4150_a_u"``) for columns."""

    receiver: str
    key: str
    standard: str
    quantity: str
    period: str
    value: float
    limit: float
    unit: str
    margin_db: float
    passed: bool
    source: str


@dataclass(frozen=True)
class Assessment:
    """The assessment of a prediction: settings, metrics per receiver, checks, notes."""

    settings: AssessmentSettings
    metrics: dict
    checks: tuple
    transfer: BuildingTransfer | None = None
    notes: tuple = field(default_factory=tuple)


def _margin(value: float, limit: float, level: bool) -> float:
    if level:
        return float(limit - value)
    with np.errstate(divide="ignore"):
        return float(20 * np.log10(limit / value)) if value > 0 else math.inf


def receiver_metrics(name: str, velocity_m_s, sample_rate_hz: float, settings: AssessmentSettings,
                     *, transfer: BuildingTransfer | None = None, acceleration_m_s2=None,
                     content_range_hz: tuple[float, float] | None = None) -> ReceiverMetrics:
    """All metrics of one velocity record (and its acceleration, if known).

    ``content_range_hz``: the frequency range the record contains (a synthesised passage's
    harmonics); bands wholly outside it have no band level (`coupling.metrics.band_levels`).
    """
    fs = float(sample_rate_hz)
    v = _check(velocity_m_s, fs, "velocity_m_s")
    a = _acceleration_m_s2(v, fs) if acceleration_m_s2 is None else _check(acceleration_m_s2, fs)
    if transfer is not None:
        v, a = transfer.apply(v, fs), transfer.apply(a, fs)
    slow, fast = _metrics.SLOW_TIME_CONSTANT_S, _metrics.FAST_TIME_CONSTANT_S
    a_wm = _w.W_M.apply(a, fs)
    wm_slow = _metrics.running_rms(a_wm, fs, time_constant_s=slow)
    a_wk = _w.W_K.apply(a, fs)
    vdv_passage = vdv(_w.W_B.apply(a, fs), fs)
    kb = kb_f(v, fs)
    kb_m, cycles = kb_ftm(kb, fs)
    bands = _metrics.band_levels(v, fs, averaging="max_slow", content_range_hz=content_range_hz)
    nominal, exact, band_vdb = bands.nominal_hz, bands.exact_hz, bands.level_vdb
    gbn, band_gbn = ground_borne_noise_dba(band_vdb, exact, radiation_factor_db=settings.radiation_factor_db)
    a_w_max = float(wm_slow.max())
    return ReceiverMetrics(
        receiver=name, sample_rate_hz=fs,
        wm_running_slow_m_s2_t=wm_slow, wm_mtvv_slow_m_s2=a_w_max,
        wm_mtvv_fast_m_s2=float(_metrics.running_rms(a_wm, fs, time_constant_s=fast).max()),
        wk_mtvv_slow_m_s2=float(_metrics.running_rms(a_wk, fs, time_constant_s=slow).max()),
        wk_mtvv_fast_m_s2=float(_metrics.running_rms(a_wk, fs, time_constant_s=fast).max()),
        wb_vdv_passage_m_s1_75=vdv_passage,
        wb_vdv_day_m_s1_75=vdv_total(vdv_passage, settings.passages_day),
        wb_vdv_night_m_s1_75=vdv_total(vdv_passage, settings.passages_night),
        kb_f_m_s_t=kb, kb_fmax_mm_s=1e3 * float(kb.max()), kb_ftm_mm_s=1e3 * kb_m,
        kb_cycles_per_passage=cycles,
        kb_ftr_day_mm_s=1e3 * kb_ftr(kb_m, cycles * settings.passages_day, "day"),
        kb_ftr_night_mm_s=1e3 * kb_ftr(kb_m, cycles * settings.passages_night, "night"),
        lv_max_slow_vdb=float(_vdb(_metrics.running_rms(v, fs, time_constant_s=slow).max())),
        band_nominal_hz=nominal, band_exact_hz=exact, band_lv_max_slow_vdb=band_vdb,
        gbn_dba=gbn, band_gbn_dba=band_gbn,
        uni9614_a_w_max_mm_s2=1e3 * a_w_max,
        uni9614_v_sor_mm_s2=1e3 * uni9614_statistic([a_w_max]))


def _checks_of(m: ReceiverMetrics, s: AssessmentSettings) -> list[Check]:
    out: list[Check] = []

    def add(key: str, c: criteria.Criterion, quantity: str, period: str, value: float) -> Check:
        check = Check(m.receiver, key, c.standard, quantity, period, float(value), c.limit, c.unit,
                      _margin(value, c.limit, c.level), bool(value <= c.limit), c.source)
        out.append(check)
        return check

    if "fta" in s.standards:
        events = criteria.fta_event_frequency(s.passages_day + s.passages_night)
        c = criteria.lookup("fta", "gbv_vdb", s.fta_category, events=events)
        add("fta_gbv", c, f"GBV L_v max 1 s ({events} events)", "any", m.lv_max_slow_vdb)
        if s.fta_category != "category_1":
            c = criteria.lookup("fta", "gbn_dba", s.fta_category, events=events)
            add("fta_gbn", c, f"GBN L_A, K_rad {s.radiation_factor_db:+g} dB ({events} events)", "any", m.gbn_dba)
        in_range = (m.band_nominal_hz >= 8.0) & (m.band_nominal_hz <= 80.0) & np.isfinite(m.band_lv_max_slow_vdb)
        if in_range.any():
            worst = float(np.max(m.band_lv_max_slow_vdb[in_range]))
            band = m.band_nominal_hz[in_range][np.argmax(m.band_lv_max_slow_vdb[in_range])]
            for period in criteria.PERIODS:
                c = criteria.lookup("fta", "band_lv_vdb", s.fta_detailed_use, period)
                add("fta_band_lv", c, f"max band L_v 8-80 Hz ({band:g} Hz band)", period, worst)
    if "din4150" in s.standards:
        for period in criteria.PERIODS:
            a_u = criteria.lookup("din4150", "kb_a_u", s.din4150_area, period)
            a_o = criteria.lookup("din4150", "kb_a_o", s.din4150_area, period)
            a_r = criteria.lookup("din4150", "kb_a_r", s.din4150_area, period)
            ftr = m.kb_ftr_day_mm_s if period == "day" else m.kb_ftr_night_mm_s
            below_u = add("din4150_a_u", a_u, "KB_Fmax <= A_u", period, m.kb_fmax_mm_s)
            below_o = add("din4150_a_o", a_o, "KB_Fmax <= A_o", period, m.kb_fmax_mm_s)
            below_r = add("din4150_a_r", a_r, "KB_FTr <= A_r", period, ftr)
            # DIN 4150-2 6.5: met if KB_Fmax <= A_u, or if KB_Fmax <= A_o and KB_FTr <= A_r
            met = below_u.passed or (below_o.passed and below_r.passed)
            margin = max(below_u.margin_db, min(below_o.margin_db, below_r.margin_db))
            out.append(Check(m.receiver, "din4150_verdict", "din4150", "verdict: KB_Fmax <= A_u, or KB_Fmax <= A_o "
                             "and KB_FTr <= A_r", period, math.nan, math.nan, "KB (mm/s)", margin,
                             bool(met), a_u.source))
    if "uni9614" in s.standards:
        periods = [c.period for c in criteria.CRITERIA
                   if c.standard == "uni9614" and c.use == s.uni9614_use]
        for period in periods:
            c = criteria.lookup("uni9614", "v_sor_mm_s2", s.uni9614_use, period)
            add("uni9614_v_sor", c, "V_sor = a_w,95 (W_m, slow)", period, m.uni9614_v_sor_mm_s2)
    if "bs6472" in s.standards:
        for period in criteria.PERIODS:
            c = criteria.lookup("bs6472", "vdv_m_s1_75", s.bs6472_use, period)
            value = m.wb_vdv_day_m_s1_75 if period == "day" else m.wb_vdv_night_m_s1_75
            n = s.passages_day if period == "day" else s.passages_night
            add("bs6472_vdv", c, f"VDV_b,{period} ({n} passages)", period, value)
    return out


def assess(prediction, settings: AssessmentSettings | None = None, *, base_dir=".") -> Assessment:
    """Assess every receiver of a `PredictionResult` (or those ``settings.receivers`` names).

    Parameters
    ----------
    prediction : coupling.prediction.PredictionResult
        Read: ``site``, ``passages`` and ``settings.sample_rate_hz``.
    settings : AssessmentSettings, optional
        Default: parsed from ``prediction.site`` (``[assessment]``).
    base_dir : str or Path, default: "."
        Folder of the site file (for ``transfer_file``).
    """
    return assess_passages(prediction.site, prediction.passages,
                           prediction.settings.sample_rate_hz, settings, base_dir=base_dir)


def assess_passages(site: Mapping, passages: Mapping, sample_rate_hz: float,
                    settings: AssessmentSettings | None = None, *, base_dir=".") -> Assessment:
    """Assess passages (receiver name -> `coupling.timehistory.Passage`) of a site; see `assess`."""
    s = AssessmentSettings.from_site(site) if settings is None else settings
    if not isinstance(s, AssessmentSettings):
        raise TypeError(f"settings must be AssessmentSettings, got {type(s).__name__}")
    names = s.receivers or tuple(passages)
    missing = [n for n in names if n not in passages]
    if missing:
        raise ValueError(f"[assessment] receivers {missing} are not receivers of this prediction; "
                         f"predicted: {list(passages)}")
    transfer = s.transfer(base_dir=base_dir)
    results, checks = {}, []
    for name in names:
        passage = passages[name]
        acceleration = getattr(passage, "acceleration_m_s2", None)
        harmonics = getattr(passage, "frequency_hz", None)
        content = None if harmonics is None else (float(harmonics[0]), float(harmonics[-1]))
        results[name] = receiver_metrics(name, passage.velocity_m_s, sample_rate_hz, s,
                                         transfer=transfer, acceleration_m_s2=acceleration,
                                         content_range_hz=content)
        checks += _checks_of(results[name], s)
    notes = ["One predicted passage per receiver: the UNI 9614 statistic over events has no spread "
             "(sigma = 0), and VDV and KB_FTr over a period take the passage N times.",
             "Vertical vibration only (the predicted component): where a standard combines axes "
             "(UNI 9614, ISO 2631-2), the horizontal contributions are missing."]
    if "assessment" not in site:
        notes.append("The site has no [assessment] section: default criteria (residential, "
                     "FTA category 2) and no passages per period.")
    if transfer is not None:
        notes.append(f"Building transfer: {transfer.source}.")
    return Assessment(settings=s, metrics=results, checks=tuple(checks), transfer=transfer,
                      notes=tuple(notes))


# --------------------------------------------------------------------------- output

def checks_table(assessment: Assessment) -> tuple[list[str], list[list]]:
    """Header and rows of the pass/fail table (report and CSV)."""
    header = ["receiver", "standard", "quantity", "period", "value", "limit", "unit",
              "margin_db", "verdict", "source"]
    rows = [[c.receiver, c.standard, c.quantity, c.period, c.value, c.limit, c.unit, c.margin_db,
             "pass" if c.passed else "FAIL", c.source] for c in assessment.checks]
    return header, rows


def write_assessment(assessment: Assessment, out_dir) -> list[tuple[str, Path]]:
    """``assessment.csv`` (the checks) and ``assessment_<receiver>.csv`` (every metric).

    Returns ``(description, path)`` pairs.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    header, rows = checks_table(assessment)
    with atomic_path(out / "assessment.csv") as temporary, temporary.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([[f"{v:.6g}" if isinstance(v, float) else v for v in row] for row in rows])
    files.append(("assessment checks: value, limit, margin in dB (positive: below the limit)",
                  out / "assessment.csv"))
    for name, m in assessment.metrics.items():
        path = out / f"assessment_{name}.csv"
        with atomic_path(path) as temporary, temporary.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["metric", "value"])
            for key, value in m.summary().items():
                writer.writerow([key, f"{value:.6g}"])
            for f, lv, la in zip(m.band_nominal_hz, m.band_lv_max_slow_vdb, m.band_gbn_dba):
                writer.writerow([f"band_{f:g}_hz_lv_max_slow_vdb", f"{lv:.6g}"])
                writer.writerow([f"band_{f:g}_hz_gbn_dba", f"{la:.6g}"])
        files.append((f"{name}: every assessment metric (units in the names)", path))
    return files


def report_section(assessment: Assessment) -> str:
    """The "Assessment" section of ``report.md`` (Markdown)."""
    from .report import markdown_table

    s = assessment.settings
    header, rows = checks_table(assessment)
    lines = [f"Criteria: standards {', '.join(s.standards)}; FTA {s.fta_category} (detailed: "
             f"{s.fta_detailed_use}), DIN 4150-2 {s.din4150_area}, UNI 9614 {s.uni9614_use}, "
             f"BS 6472-1 {s.bs6472_use}; {s.passages_day} passages by day (06-22 h), "
             f"{s.passages_night} by night (22-06 h). Margin: limit minus value in dB "
             f"(20 log10 of the ratio for amplitudes); positive passes; '-' where the value is "
             f"zero (no exposure in the period). Quantities, formulas and sources: "
             f"docs/assessment.md.", ""]
    lines += [f"- {n}" for n in assessment.notes] + [""]
    names = list(assessment.metrics)
    if len(names) <= REPORT_FULL_RECEIVERS:
        lines += [markdown_table(header, rows), ""]
    else:
        lines += [f"{len(names)} receivers: for each receiver and standard the decisive check with "
                  f"the smallest margin (DIN 4150-2: its verdict); every check is in "
                  f"assessment.csv, every metric in assessment_<receiver>.csv.", ""]
        worst: dict = {}
        for c, row in zip(assessment.checks, rows):
            if c.standard == "din4150" and c.key != "din4150_verdict":
                continue
            key = (c.receiver, c.standard)
            if key not in worst or c.margin_db < worst[key][0]:
                worst[key] = (c.margin_db, row)
        lines += [markdown_table(header, [row for _, row in worst.values()]), ""]
    if 0 < len(names) <= REPORT_FULL_RECEIVERS:
        keys = list(assessment.metrics[names[0]].summary())
        lines += ["Assessment metrics:", "",
                  markdown_table(["metric", *names],
                                 [[k, *(assessment.metrics[n].summary()[k] for n in names)]
                                  for k in keys]), ""]
    return "\n".join(lines)


def band_limit_curves_db(settings: AssessmentSettings, nominal_hz) -> dict[str, np.ndarray]:
    """FTA detailed-analysis band limits in dB re 1e-9 m/s over ``nominal_hz`` (NaN outside
    8-80 Hz), for band-level plots; keyed by a legend label."""
    nominal = np.asarray(nominal_hz, float)
    shift = 20 * math.log10(_metrics.REFERENCE_VELOCITY_VDB_M_S / _metrics.REFERENCE_VELOCITY_DB_M_S)
    out = {}
    if "fta" not in settings.standards:
        return out
    for period in criteria.PERIODS:
        c = criteria.lookup("fta", "band_lv_vdb", settings.fta_detailed_use, period)
        label = f"FTA limit, {settings.fta_detailed_use} {c.period if c.period != 'any' else ''}".strip()
        curve = np.where((nominal >= 8.0) & (nominal <= 80.0), c.limit + shift, np.nan)
        out[label] = curve
    return out


def velocity_limit_lines_db(settings: AssessmentSettings) -> dict[str, float]:
    """Limits on the maximum slow (1 s) running RMS velocity, dB re 1e-9 m/s, keyed by a label:
    the FTA GBV limit (its L_v is that quantity in VdB), for level-against-distance plots."""
    if "fta" not in settings.standards:
        return {}
    events = criteria.fta_event_frequency(settings.passages_day + settings.passages_night)
    c = criteria.lookup("fta", "gbv_vdb", settings.fta_category, events=events)
    shift = 20 * math.log10(_metrics.REFERENCE_VELOCITY_VDB_M_S / _metrics.REFERENCE_VELOCITY_DB_M_S)
    return {f"FTA GBV limit, {settings.fta_category}, {events} events ({c.limit:g} VdB)": c.limit + shift}


def overall_limits(settings: AssessmentSettings) -> dict[str, tuple[float, str]]:
    """Scalar limits for attenuation-with-distance plots: label -> (limit, unit)."""
    out = {}
    events = criteria.fta_event_frequency(settings.passages_day + settings.passages_night)
    if "fta" in settings.standards:
        c = criteria.lookup("fta", "gbv_vdb", settings.fta_category, events=events)
        out[f"FTA GBV {settings.fta_category}, {events}"] = (c.limit, c.unit)
    if "din4150" in settings.standards:
        for period in criteria.PERIODS:
            c = criteria.lookup("din4150", "kb_a_u", settings.din4150_area, period)
            out[f"DIN 4150-2 A_u {settings.din4150_area}, {period}"] = (c.limit, c.unit)
    if "uni9614" in settings.standards:
        for c in criteria.CRITERIA:
            if c.standard == "uni9614" and c.use == settings.uni9614_use:
                out[f"UNI 9614 {c.use}, {c.period}"] = (c.limit, c.unit)
    return out
