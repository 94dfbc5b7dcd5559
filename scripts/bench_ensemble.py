#!/usr/bin/env python
"""Benchmark the prediction bands and the parameter study (issue 15), printing its figures.

1. Passages over roughness realisations for a site from cached FRFs (default Turin,
   results/turin/soil_frf.nc): the time of one full prediction (coupled solve, spectra, one
   passage, metrics), of the shared table, and of N passages (``--passages``, default 100) in
   this process and on a local Dask cluster of ``--workers`` processes; the per-passage time
   against one prediction's.
2. A Latin hypercube study of ``--samples`` samples (default 50) over the SNCF level, the pad
   stiffness and the first soil layer's shear-wave speed, with the analytic soil recomputed for
   every sample (the soil key changes the FRFs): its total time and the time per sample.
3. With ``--fem-sample``: one 2.5D FEM FRF set of the site with its shear-wave speed changed
   (no cache; minutes and about 1.5 GB), timed, and the cost of 50 such samples extrapolated.

Timings on a shared machine are noisy: read the ratios.

    python scripts/bench_ensemble.py
    python scripts/bench_ensemble.py --passages 200 --workers 2 --fem-sample
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from coupling import CouplingSite, SoilFRF, ensemble, load_site, prediction, uncertainty
from coupling.distributed import dask_client

REPO = Path(__file__).resolve().parent.parent


def _stokes_for(site: dict):
    from predict_site import stokes_soil_for_site

    return stokes_soil_for_site(site, CouplingSite.from_site(site), np.arange(1.0, 301.0, 1.0),
                                progress=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin.toml",
                        help="site file (default sites/turin.toml)")
    parser.add_argument("--frf", type=Path, default=REPO / "results" / "turin" / "soil_frf.nc",
                        help="cached soil FRFs (SoilFRF netCDF; default the Turin 2.5D FRFs)")
    parser.add_argument("--passages", type=int, default=100, help="passages (default 100)")
    parser.add_argument("--workers", type=int, default=2,
                        help="Dask workers for the distributed run (0: skip it; default 2)")
    parser.add_argument("--samples", type=int, default=50,
                        help="Latin hypercube samples of the study (0: skip it; default 50)")
    parser.add_argument("--fem-sample", action="store_true",
                        help="also time one 2.5D FEM FRF set with another shear-wave speed")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    warnings.simplefilter("ignore")
    sys.path.insert(0, str(Path(__file__).parent))
    site = load_site(args.site)
    soil = SoilFRF.from_netcdf(args.frf)
    start = time.perf_counter()
    single = prediction.predict(site, soil, base_dir=args.site.parent, progress=False)
    t_single = time.perf_counter() - start
    start = time.perf_counter()
    setup = ensemble.ensemble_setup(single)
    t_setup = time.perf_counter() - start
    start = time.perf_counter()
    run = ensemble.run_ensemble(setup, args.passages)
    t_serial = time.perf_counter() - start
    nt, nf = setup.time_s.size, setup.harmonics_hz.size
    print(f"site {site.get('name')}, FRFs {args.frf.name}: {nt} samples x {nf} harmonics")
    print(f"one prediction (coupled solve, spectra, passage, metrics): {t_single:.2f} s")
    print(f"shared table for the ensemble: {t_setup:.2f} s")
    print(f"{args.passages} passages in this process: {t_serial:.2f} s "
          f"({t_serial / args.passages:.3f} s per passage, "
          f"{t_serial / args.passages / t_single:.3f} of one prediction)")
    print(f"  total from cached FRFs: {t_single + t_setup + t_serial:.1f} s "
          f"(target < 60 s for 100 passages)")
    if args.workers:
        with dask_client(workers=args.workers) as client:
            start = time.perf_counter()
            remote = ensemble.run_ensemble(setup, args.passages, client=client)
            t_dask = time.perf_counter() - start
        same = np.array_equal(remote.velocity_m_s, run.velocity_m_s)
        print(f"{args.passages} passages on {args.workers} Dask workers (started): "
              f"{t_dask:.2f} s, identical to the serial run: {same}")
    with np.errstate(divide="ignore"):
        mean_db = 10 * np.log10(run.band_mean_square_m2_s2.mean(axis=0) / 1e-18)
    use = run.bands.complete & np.isfinite(mean_db)
    gap = mean_db[use] - run.expected_band_level_db[use]
    print(f"  level of the mean band mean square minus the expected level from the PSDs, "
          f"complete bands: {gap.min():+.2f} to {gap.max():+.2f} dB (Monte-Carlo error at "
          f"N = {args.passages}: about 10 log10(1 + std/mean/sqrt(N)))")
    stats = run.scalar_statistics()
    for name in ("ppv_mm_s", "max_rms_slow_mm_s"):
        s = stats[name]
        print(f"  {name}: 5/50/95 % = {s['p5']:.4g} / {s['p50']:.4g} / {s['p95']:.4g}, "
              f"UNI 9614 mean + 1.8 std = {s['uni9614_mean_plus_1.8std']:.4g}")
    if args.samples:
        table = {"samples": args.samples, "seed": 1, "parameters": [
            {"key": "roughness.sncf_a", "distribution": "lognormal", "median": 1e-6,
             "log_std": 0.35},
            {"key": "rail.pad_stiffness_per_length_n_m2", "distribution": "uniform",
             "lower": 105e6, "upper": 195e6},
            {"key": "soil.layers[0].shear_wave_speed_m_s", "distribution": "normal",
             "mean": 400.0, "std": 40.0, "lower": 320.0, "upper": 480.0}]}
        study = uncertainty.study_from_table(table, site)
        start = time.perf_counter()
        result = uncertainty.run_study(site, study, soil, soil_for=_stokes_for,
                                       base_dir=args.site.parent)
        t_study = time.perf_counter() - start
        print(f"{args.samples}-sample study with the analytic soil recomputed per sample "
              f"(1-300 Hz): {t_study:.1f} s ({t_study / args.samples:.2f} s per sample)")
        for name in ("max_rms_slow_mm_s",):
            ranked = [r for r in result.sensitivity() if r[0] == name]
            print(f"  {name} ranking (Spearman rho): "
                  + ", ".join(f"{key} {rho:+.2f}" for _, key, rho, _ in ranked))
    if args.fem_sample:
        from fem.soil_model import compute_site_soil_frf
        from coupling.sweep import apply

        variant = apply(site, "soil.layers[0].shear_wave_speed_m_s", 430.0)
        start = time.perf_counter()
        compute_site_soil_frf(variant, cache_dir=None, progress=False)
        t_fem = time.perf_counter() - start
        print(f"one 2.5D FEM FRF set (Vs = 430 m/s, no cache): {t_fem:.0f} s; 50 samples "
              f"would take about {50 * t_fem / 60:.0f} min of this machine")
    return 0


if __name__ == "__main__":
    sys.exit(main())
