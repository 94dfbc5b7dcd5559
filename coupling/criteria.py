"""Limits of human-response vibration and ground-borne noise, by building use and time of day.

Every entry is typed from its source, named beside it (document, table). docs/assessment.md
says which entries were cross-checked against a second public copy and which could not be.
A `Criterion` holds one limit; `lookup` finds it; `limits_for` returns the ones a site names.

Sources:

- FTA 2018: *Transit Noise and Vibration Impact Assessment Manual*, FTA Report No. 0123,
  September 2018. Table 6-3 (indoor ground-borne vibration GBV, VdB re 1 micro-in/s, and
  ground-borne noise GBN, dBA re 20 micro-Pa, for the general assessment; by land-use category
  and event frequency: frequent > 70 events/day, occasional 30-70, infrequent < 30) and
  section 6.2 Option B (detailed analysis: one-third-octave band velocity levels, flat from 8 to
  80 Hz).
- DIN 4150-2:1999-06, *Erschuetterungen im Bauwesen, Teil 2: Einwirkungen auf Menschen in
  Gebaeuden*, Table 1: A_u, A_o, A_r (KB values, dimensionless: KB is a velocity in mm/s) by
  area (rows 1-5) for day (06-22 h) and night (22-06 h).
- UNI 9614:2017, *Misura delle vibrazioni negli edifici e criteri di valutazione del disturbo*,
  clause 9 (limits of the source's statistic V_sor = a_w,95 in mm/s^2, W_m weighted).
- BS 6472-1:2008, *Guide to evaluation of human exposure to vibration in buildings, Part 1*,
  Table 1: VDV ranges for residential buildings, m/s^1.75, 16 h day (07-23 h) and 8 h night
  (23-07 h); the upper end of "low probability of adverse comment" is taken as the limit.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

logger = logging.getLogger(__name__)

__all__ = ["Criterion", "CRITERIA", "STANDARDS", "PERIODS", "lookup", "fta_event_frequency"]

#: Standards with criteria, as named in the site's ``[assessment] standards``.
STANDARDS = ("fta", "din4150", "uni9614", "bs6472")
#: Assessment periods: day 16 h, night 8 h. DIN 4150-2 and UNI 9614 put the day at 06-22 h;
#: BS 6472-1:2008 at 07-23 h (night 23-07 h); FTA counts events per day and has no period.
PERIODS = ("day", "night")
PERIOD_HOURS = {"day": 16.0, "night": 8.0}


@dataclass(frozen=True)
class Criterion:
    """One limit.

    Attributes
    ----------
    standard : str
        One of `STANDARDS`.
    quantity : str
        What is limited, with its unit: ``"gbv_vdb"`` (FTA overall L_v, VdB re 2.54e-8 m/s),
        ``"gbn_dba"`` (FTA ground-borne noise, dBA re 2e-5 Pa), ``"band_lv_vdb"`` (FTA detailed
        band level), ``"kb_a_u"``, ``"kb_a_o"``, ``"kb_a_r"`` (DIN 4150-2, KB in mm/s),
        ``"v_sor_mm_s2"`` (UNI 9614), ``"vdv_m_s1_75"`` (BS 6472-1).
    use : str
        Building use or category in the source's own terms.
    period : str
        ``"day"``, ``"night"`` or ``"any"``.
    limit : float
        The limit, in the unit of ``unit``.
    unit : str
    level : bool
        True for a level in dB (margin = limit - value), False for an amplitude
        (margin = 20 log10(limit / value)).
    source : str
        Document and table.
    events : str, default: "any"
        FTA event frequency (``"frequent"``, ``"occasional"``, ``"infrequent"``).
    """

    standard: str
    quantity: str
    use: str
    period: str
    limit: float
    unit: str
    level: bool
    source: str
    events: str = "any"


_FTA_T63 = "FTA 2018, Table 6-3"
_FTA_DET = "FTA 2018, 6.2 Option B (detailed-analysis criteria)"
_DIN_T1 = "DIN 4150-2:1999, Table 1"
_UNI = "UNI 9614:2017, clause 9"
_BS_T1 = "BS 6472-1:2008, Table 1"


def _fta_general() -> list[Criterion]:
    # FTA 2018 Table 6-3: GBV (VdB) and GBN (dBA) for frequent / occasional / infrequent events.
    # Category 1: buildings where vibration would interfere with interior operations (GBN: N/A).
    # Category 2: residences and buildings where people normally sleep.
    # Category 3: institutional land uses with primarily daytime use.
    table = {
        "category_1": ((65.0, 65.0, 65.0), None),
        "category_2": ((72.0, 75.0, 80.0), (35.0, 38.0, 43.0)),
        "category_3": ((75.0, 78.0, 83.0), (40.0, 43.0, 48.0)),
    }
    out = []
    for use, (gbv, gbn) in table.items():
        for k, events in enumerate(("frequent", "occasional", "infrequent")):
            out.append(Criterion("fta", "gbv_vdb", use, "any", gbv[k], "VdB re 2.54e-8 m/s",
                                 True, _FTA_T63, events))
            if gbn is not None:
                out.append(Criterion("fta", "gbn_dba", use, "any", gbn[k], "dBA re 2e-5 Pa",
                                     True, _FTA_T63, events))
    return out


def _fta_detailed() -> list[Criterion]:
    # FTA 2018 section 6.2, Option B (detailed analysis): maximum one-third-octave band velocity
    # level, VdB re 1 micro-in/s; the criterion curves are flat from 8 to 80 Hz.
    table = [("workshop", "any", 90.0), ("office", "any", 84.0), ("residential", "day", 78.0),
             ("residential", "night", 72.0), ("operating_rooms", "any", 72.0)]
    return [Criterion("fta", "band_lv_vdb", use, period, limit, "VdB re 2.54e-8 m/s", True, _FTA_DET)
            for use, period, limit in table]


def _din4150() -> list[Criterion]:
    # DIN 4150-2:1999 Table 1, rows 1-5: (A_u, A_o, A_r) by day and by night.
    table = {
        "industrial": ((0.4, 6.0, 0.2), (0.3, 0.6, 0.15)),     # row 1: Industriegebiete
        "commercial": ((0.3, 6.0, 0.15), (0.2, 0.4, 0.1)),     # row 2: Gewerbegebiete
        "mixed": ((0.2, 5.0, 0.1), (0.15, 0.3, 0.07)),         # row 3: Kern-, Misch-, Dorfgebiete
        "residential": ((0.15, 3.0, 0.07), (0.1, 0.2, 0.05)),  # row 4: Wohngebiete
        "special": ((0.1, 3.0, 0.05), (0.1, 0.15, 0.05)),      # row 5: Kurgebiete, Krankenhaeuser
    }
    out = []
    for use, rows in table.items():
        for period, values in zip(PERIODS, rows):
            for name, value in zip(("kb_a_u", "kb_a_o", "kb_a_r"), values):
                out.append(Criterion("din4150", name, use, period, value, "KB (mm/s)", False, _DIN_T1))
    return out


def _uni9614() -> list[Criterion]:
    # UNI 9614:2017 clause 9: limits of V_sor, mm/s^2 (W_m weighted acceleration statistic).
    table = [("residential", "day", 7.2), ("residential", "night", 3.6),
             ("residential_holiday", "day", 5.4), ("workplace", "any", 14.0),
             ("hospital", "any", 2.0), ("nursery_care_home", "any", 3.6), ("school", "any", 5.4)]
    return [Criterion("uni9614", "v_sor_mm_s2", use, period, limit, "mm/s^2", False, _UNI)
            for use, period, limit in table]


def _bs6472() -> list[Criterion]:
    # BS 6472-1:2008 Table 1, residential: low probability of adverse comment 0.2-0.4 (day),
    # 0.1-0.2 (night) m/s^1.75; the upper ends are the limits here.
    return [Criterion("bs6472", "vdv_m_s1_75", "residential", "day", 0.4, "m/s^1.75", False, _BS_T1),
            Criterion("bs6472", "vdv_m_s1_75", "residential", "night", 0.2, "m/s^1.75", False, _BS_T1)]


CRITERIA: tuple[Criterion, ...] = tuple(_fta_general() + _fta_detailed() + _din4150() + _uni9614()
                                        + _bs6472())


def uses(standard: str, quantity: str | None = None) -> tuple[str, ...]:
    """The building uses (or categories) a standard's table has (for ``quantity``, if given)."""
    if standard not in STANDARDS:
        raise ValueError(f"standard must be one of {STANDARDS}, got {standard!r}")
    return tuple(dict.fromkeys(c.use for c in CRITERIA if c.standard == standard
                               and quantity in (None, c.quantity)))


def fta_event_frequency(events_per_day: float) -> str:
    """FTA 2018 Table 6-3 event class: > 70 events/day frequent, 30-70 occasional, < 30 infrequent."""
    if not (events_per_day >= 0):
        raise ValueError(f"events_per_day must be >= 0 events/day, got {events_per_day!r}")
    if events_per_day > 70:
        return "frequent"
    return "occasional" if events_per_day >= 30 else "infrequent"


def lookup(standard: str, quantity: str, use: str, period: str = "any", events: str = "any") -> Criterion:
    """The criterion of ``standard`` for ``quantity``, ``use``, ``period`` and ``events``.

    An entry whose period (or events) is ``"any"`` matches every period (or event class).

    Raises
    ------
    ValueError
        No such entry; the message lists the uses the standard has.
    """
    for c in CRITERIA:
        if (c.standard, c.quantity, c.use) == (standard, quantity, use) \
                and c.period in (period, "any") and c.events in (events, "any"):
            return c
    raise ValueError(f"no {standard} criterion for {quantity} with use {use!r}, period {period!r}, "
                     f"events {events!r}; uses of {standard}: {list(uses(standard))}")
