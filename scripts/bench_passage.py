#!/usr/bin/env python
"""Benchmark the moving-observer composition at the size of the Turin passage.

A synthetic incoherent response table of the Turin size (offsets every 0.05 m over 200 m,
3 559 harmonics, 12 186 samples at 1 024 Hz and 10 m/s) is composed three ways in one run:

- ``table``: building the amplitude callable (frequency interpolation, square root, the spline
  moments);
- ``frozen``: displacement and velocity with the amplitudes held fixed at each position
  (``offset_rate_m_s = 0``: the velocity without the convective term, as before issue 12);
- ``convective``: displacement, velocity and acceleration as exact time derivatives of the
  composed displacement (``offset_rate_m_s = -V``, what `synthesise_passage` does).

It prints the seconds of each and the ratio convective / frozen. The machine is shared: quote
the ratio, not the seconds.

Example
-------
    python scripts/bench_passage.py --repeat 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from coupling import timehistory as th


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=1,
                        help="runs of each composition; the fastest counts (default: 1)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    speed, fs, harmonics, samples = 10.0, 1024.0, 3559, 12186
    offsets = np.arange(-100.0, 100.0, 0.05)
    rng = np.random.default_rng(0)
    solve_f = np.linspace(1.0, 300.0, 300)
    envelope = np.exp(-(offsets / 20.0) ** 2)
    values = (1.0 + rng.random((solve_f.size, offsets.size))) * envelope
    spectra = th.ResponseSpectra(solve_f, offsets, "incoherent", values)
    f = np.linspace(1.0, 300.0, harmonics)
    phases = th.random_phases(f.size, 1)
    t = (np.arange(samples) - samples / 2) / fs
    start = time.perf_counter()
    amplitude = spectra.amplitude(lambda x: np.full_like(x, 1e-9), f, f[1] - f[0])
    table_s = time.perf_counter() - start
    timings = {}
    for name, kwargs in (("frozen", dict(derivatives=(0, 1))),
                         ("convective", dict(derivatives=(0, 1, 2), offset_rate_m_s=-speed))):
        best = np.inf
        for _ in range(args.repeat):
            start = time.perf_counter()
            th.compose(t, -speed * t, f, amplitude, phases, **kwargs)
            best = min(best, time.perf_counter() - start)
        timings[name] = best
    print(f"table_s,{table_s:.3f}")
    for name, seconds in timings.items():
        print(f"{name}_s,{seconds:.3f}")
    print(f"ratio_convective_over_frozen,{timings['convective'] / timings['frozen']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
