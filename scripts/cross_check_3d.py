"""Cross-check the 2.5D soil model against the paper's 3D model, frequency by frequency.

Both models of a site (`fem.soil_model`: ``"fem3d"`` and ``"fem2.5d"``) with the same damping
(hysteretic, the 2.5D model's; the site's ``[fem] damping`` is overridden for the 3D run) give
the footprint-averaged invert receptance and the receivers' receptances versus distance. Within
the 3D study area (distances ``0 .. [model] study_length_m``) they should agree; this script
computes both on a frequency list and writes, per frequency,

* ``ratio_driving``: ``|H_3D(0)| / |H_2.5D(0)|``, the driving-point receptance ratio;
* ``diff_invert_max``: ``max_d |H_3D(d) - H_2.5D(d)| / max_d |H_2.5D(d)|`` over the study area;
* the same two for every receiver, and the relative difference at 2.5, 5 and 7.5 m,

to ``cross_check.csv`` and a picture ``cross_check.png`` (magnitudes at three distances and the
differences against frequency). ``--set SECTION.KEY=VALUE`` changes the site for the 3D run only
(e.g. a larger domain, ``--set model.absorbing_thickness_cap_m=20``), to show where a difference
comes from. The 3D results are cached (``results/cache/frf``), so a rerun only plots.

Examples
--------
python scripts/cross_check_3d.py --frequencies-hz 1:60:1 --out results/turin_full_space/cross_check
python scripts/cross_check_3d.py --frequencies-hz 5,10,20 --set model.absorbing_thickness_cap_m=20 \\
    --out /tmp/cross_check_big
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from coupling._console import configure_logging
from coupling.site import load_site_or_exit

REPO = Path(__file__).resolve().parents[1]
#: Distances (m) at which the relative difference is also reported.
PROBE_DISTANCES_M = (2.5, 5.0, 7.5)


def parse_frequencies(text: str) -> np.ndarray:
    """``"a:b:step"`` (inclusive) or a comma list, Hz."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            return np.round(np.arange(start, stop + 0.5 * step, step), 9)
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--frequencies-hz {text!r} is invalid: give start:stop:step (stop >= start, step > 0) "
            "or a comma-separated list, in Hz") from None


def parse_setting(text: str) -> tuple[str, str, object]:
    """``SECTION.KEY=VALUE`` with a TOML/JSON value."""
    try:
        path, value = text.split("=", 1)
        section, key = path.split(".")
        return section, key, json.loads(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--set {text!r} is invalid: give SECTION.KEY=VALUE with a JSON value, e.g. "
            "model.absorbing_thickness_cap_m=20") from None


def relative_differences(d_m: np.ndarray, h3: np.ndarray, h25: np.ndarray, study_length_m: float) -> dict:
    """The comparison figures of one frequency (``h3`` and ``h25`` on the distances ``d_m``)."""
    inside = d_m <= study_length_m + 1e-9
    scale = np.max(np.abs(h25[inside]))
    out = {"ratio_driving": abs(h3[0]) / abs(h25[0]),
           "diff_max": float(np.max(np.abs(h3[inside] - h25[inside])) / scale)}
    for probe in PROBE_DISTANCES_M:
        i = int(np.argmin(np.abs(d_m - probe)))
        out[f"diff_at_{probe:g}m"] = float(abs(h3[i] - h25[i]) / abs(h25[i]))
    return out


def _soil_frf_25d(site: dict, path: Path | None):
    from coupling.soil_frf import SoilFRF
    from fem.soil_model import compute_site_soil_frf, request_key

    site25 = copy.deepcopy(site)
    site25.setdefault("fem", {})["model"] = "fem2.5d"
    if path is not None and path.exists():
        frf = SoilFRF.from_netcdf(path)
        if frf.attrs.get("site_hash") == request_key(site25):
            return frf
        logging.warning("%s was made for another site or model version: computing the 2.5D FRFs", path)
    return compute_site_soil_frf(site25)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin_full_space.toml",
                        help="site file (default: sites/turin_full_space.toml)")
    parser.add_argument("--frequencies-hz", type=parse_frequencies, default=parse_frequencies("5:60:5"),
                        help="frequencies, Hz: start:stop:step or a list (default 5:60:5); on the "
                             "site's [fem] grid")
    parser.add_argument("--frf-25d", type=Path, default=None,
                        help="2.5D dataset to use if it was made for this site (default: "
                             "results/<site>/soil_frf.nc, else computed)")
    parser.add_argument("--set", dest="settings", type=parse_setting, action="append", default=[],
                        metavar="SECTION.KEY=VALUE", help="change the site for the 3D run only")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    configure_logging(logging.INFO if args.verbose else logging.WARNING, dask_info=args.verbose,
                      fmt="%(levelname)s %(name)s: %(message)s")

    site = load_site_or_exit(args.site, "cross_check_3d.py")
    site3 = copy.deepcopy(site)
    site3.setdefault("fem", {}).update(model="fem3d", damping="hysteretic")
    for section, key, value in args.settings:
        site3.setdefault(section, {})[key] = value
    name = site.get("name", args.site.stem)
    frf25 = _soil_frf_25d(site, args.frf_25d or REPO / "results" / name / "soil_frf.nc")

    from fem.fem3d.sweep import compute_soil_frf

    t0 = time.perf_counter()
    frf3 = compute_soil_frf(site3, frequencies_hz=args.frequencies_hz)
    seconds = time.perf_counter() - t0
    study_length = float(site3["model"]["study_length_m"])
    d = frf3.distance_m
    rows = []
    f25 = frf25.frequency_hz
    for i, f in enumerate(frf3.frequency_hz):
        if np.min(np.abs(f25 - f)) > 1e-9:
            raise ValueError(f"the 2.5D dataset has no {f:g} Hz: choose frequencies on its grid")
        row = {"frequency_hz": f}
        h25 = frf25.invert_at(f, d)
        pairs = [("invert", frf3.invert_m_per_n[i], h25)] + [
            (n, frf3.receiver_m_per_n[i, k], frf25.receiver_at(n, f, d))
            for k, n in enumerate(frf3.receiver_names)]
        for label, a, b in pairs:
            for key, value in relative_differences(d, a, b, study_length).items():
                row[f"{label}_{key}"] = value
        row["invert_3d_abs_at_0m_m_per_n"] = abs(frf3.invert_m_per_n[i, 0])
        row["invert_25d_abs_at_0m_m_per_n"] = abs(h25[0])
        rows.append(row)

    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "cross_check.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    from fem.plots import plot_cross_check

    plot_cross_check(frf3, frf25, study_length, args.out / "cross_check.png")
    print(f"3D: {frf3.frequency_hz.size} frequencies in {seconds:.0f} s (0 s if cached); "
          f"overrides {args.settings or 'none'}")
    print(f"{'f (Hz)':>7} {'|H3|/|H25| at 0':>16} {'max diff':>9} " +
          " ".join(f"{'at ' + format(p, 'g') + ' m':>8}" for p in PROBE_DISTANCES_M))
    for row in rows:
        print(f"{row['frequency_hz']:7.1f} {row['invert_ratio_driving']:16.3f} {row['invert_diff_max']:9.3f} " +
              " ".join(f"{row[f'invert_diff_at_{p:g}m']:8.3f}" for p in PROBE_DISTANCES_M))
    print(f"wrote {args.out / 'cross_check.csv'} and {args.out / 'cross_check.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
