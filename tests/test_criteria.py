"""Every criterion entry against the values typed from its source (named beside each block)."""

import pytest

from coupling import criteria

# FTA 2018 Table 6-3: (category, events) -> (GBV VdB re 1 micro-in/s, GBN dBA); None: N/A.
# Frequent and infrequent columns equal the FTA table as reproduced in public environmental impact
# statements (1995/2006 manual); the occasional column has no second copy (docs/assessment.md).
FTA_2018_TABLE_6_3 = {
    ("category_1", "frequent"): (65, None), ("category_1", "occasional"): (65, None),
    ("category_1", "infrequent"): (65, None),
    ("category_2", "frequent"): (72, 35), ("category_2", "occasional"): (75, 38),
    ("category_2", "infrequent"): (80, 43),
    ("category_3", "frequent"): (75, 40), ("category_3", "occasional"): (78, 43),
    ("category_3", "infrequent"): (83, 48),
}
# FTA 2018 6.2 Option B, detailed-analysis band criteria (VdB re 1 micro-in/s, 8-80 Hz); no second
# copy found (docs/assessment.md)
FTA_2018_DETAILED = {("workshop", "day"): 90, ("workshop", "night"): 90, ("office", "day"): 84,
                     ("residential", "day"): 78, ("residential", "night"): 72,
                     ("operating_rooms", "night"): 72}
# DIN 4150-2:1999 Table 1: area -> day (A_u, A_o, A_r), night (A_u, A_o, A_r); cross-checked, all
# 30 cells, with the transcription GUIDE_VALUES (edition 1999) of jmrplens/phonometry,
# src/phonometry/vibration/immission/people.py
DIN_4150_2_TABLE_1 = {
    "industrial": ((0.4, 6, 0.2), (0.3, 0.6, 0.15)),
    "commercial": ((0.3, 6, 0.15), (0.2, 0.4, 0.1)),
    "mixed": ((0.2, 5, 0.1), (0.15, 0.3, 0.07)),
    "residential": ((0.15, 3, 0.07), (0.1, 0.2, 0.05)),
    "special": ((0.1, 3, 0.05), (0.1, 0.15, 0.05)),
}
# UNI 9614:2017 clause 9: V_sor limits, mm/s^2; no second copy found (docs/assessment.md)
UNI_9614_2017 = {("residential", "day"): 7.2, ("residential", "night"): 3.6,
                 ("residential_holiday", "day"): 5.4, ("workplace", "day"): 14.0,
                 ("hospital", "night"): 2.0, ("nursery_care_home", "day"): 3.6,
                 ("school", "day"): 5.4}
# BS 6472-1:2008 Table 1, residential, upper end of "low probability of adverse comment", m/s^1.75
BS_6472_1_TABLE_1 = {"day": 0.4, "night": 0.2}


@pytest.mark.parametrize("key", sorted(FTA_2018_TABLE_6_3))
def test_fta_general(key):
    use, events = key
    gbv, gbn = FTA_2018_TABLE_6_3[key]
    assert criteria.lookup("fta", "gbv_vdb", use, events=events).limit == gbv
    if gbn is None:
        with pytest.raises(ValueError, match="no fta criterion"):
            criteria.lookup("fta", "gbn_dba", use, events=events)
    else:
        assert criteria.lookup("fta", "gbn_dba", use, events=events).limit == gbn


@pytest.mark.parametrize("key", sorted(FTA_2018_DETAILED))
def test_fta_detailed(key):
    assert criteria.lookup("fta", "band_lv_vdb", *key).limit == FTA_2018_DETAILED[key]


@pytest.mark.parametrize("area", sorted(DIN_4150_2_TABLE_1))
def test_din4150(area):
    for period, values in zip(("day", "night"), DIN_4150_2_TABLE_1[area]):
        got = [criteria.lookup("din4150", q, area, period).limit for q in ("kb_a_u", "kb_a_o", "kb_a_r")]
        assert got == list(values)


@pytest.mark.parametrize("key", sorted(UNI_9614_2017))
def test_uni9614(key):
    assert criteria.lookup("uni9614", "v_sor_mm_s2", *key).limit == UNI_9614_2017[key]


def test_bs6472_and_every_entry_is_covered():
    for period, value in BS_6472_1_TABLE_1.items():
        assert criteria.lookup("bs6472", "vdv_m_s1_75", "residential", period).limit == value
    expected = (sum(1 + (v[1] is not None) for v in FTA_2018_TABLE_6_3.values()) + 5
                + 6 * len(DIN_4150_2_TABLE_1) + len(UNI_9614_2017) + len(BS_6472_1_TABLE_1))
    assert len(criteria.CRITERIA) == expected
    assert all(c.source for c in criteria.CRITERIA)


def test_event_classes_and_bad_lookups():
    assert [criteria.fta_event_frequency(n) for n in (0, 29, 30, 70, 71)] == [
        "infrequent", "infrequent", "occasional", "occasional", "frequent"]
    with pytest.raises(ValueError, match="uses of din4150"):
        criteria.lookup("din4150", "kb_a_u", "housing", "day")
    with pytest.raises(ValueError, match="standard must be one of"):
        criteria.uses("iso")
