#!/usr/bin/env python
"""Benchmark the moving-observer composition at the size of the Turin passage.

A synthetic incoherent response table of the Turin size (offsets every 0.05 m over 200 m,
3 559 harmonics, 12 186 samples at 1 024 Hz and 10 m/s) is composed three ways in one run:

- ``table``: building the amplitude callable (frequency interpolation, square root, the spline
  moments);
- ``frozen``: displacement and velocity with the amplitudes held fixed at each position
  (``offset_rate_m_s = 0``: the velocity without the convective term, as before issue 12);
- ``convective``: displacement, velocity and acceleration as exact time derivatives of the
  composed displacement (``offset_rate_m_s = -V``, what `synthesise_passage` does);
- with ``--receivers N`` (default 11, the surface site): N receivers' tables (`amplitudes`)
  composed in one call (``batched``, what `synthesise_passages` does) and one call per receiver
  (``separate``);
- with ``--seeds S`` (default 50, `coupling.ensemble.CHUNK_SEEDS`): S realisations of one
  receiver in one call (``ensemble``, what an ensemble chunk does).

It prints the wall and CPU seconds of each and the ratios convective / frozen and separate /
batched. The machine is shared: quote the ratios, not the seconds.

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
    parser.add_argument("--receivers", type=int, default=11,
                        help="receivers composed together (0: skip; default: 11)")
    parser.add_argument("--seeds", type=int, default=50,
                        help="realisations composed together (0: skip; default: 50)")
    args = parser.parse_args(argv)
    for name in ("repeat", "receivers", "seeds"):
        if getattr(args, name) < (1 if name == "repeat" else 0):
            parser.error(f"--{name} must be >= {1 if name == 'repeat' else 0}, got "
                         f"{getattr(args, name)}")
    speed, fs, harmonics, samples = 10.0, 1024.0, 3559, 12186
    offsets = np.arange(-100.0, 100.0, 0.05)
    rng = np.random.default_rng(0)
    solve_f = np.linspace(1.0, 300.0, 300)
    envelope = np.exp(-(offsets / 20.0) ** 2)
    spectra = [th.ResponseSpectra(solve_f, offsets, "incoherent",
                                  (1.0 + rng.random((solve_f.size, offsets.size))) * envelope)
               for _ in range(max(1, args.receivers))]
    f = np.linspace(1.0, 300.0, harmonics)
    phases = th.random_phases(f.size, 1)
    t = (np.arange(samples) - samples / 2) / fs
    psd = lambda x: np.full_like(x, 1e-9)  # noqa: E731
    timings = {}

    def timed(name, work):
        best = (np.inf, np.inf)
        for _ in range(args.repeat):
            start, cpu = time.perf_counter(), time.process_time()
            work()
            best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
        timings[name] = best

    timed("table", lambda: spectra[0].amplitude(psd, f, f[1] - f[0]))
    amplitude = spectra[0].amplitude(psd, f, f[1] - f[0])
    timed("frozen", lambda: th.compose(t, -speed * t, f, amplitude, phases, derivatives=(0, 1)))
    convective = dict(derivatives=(0, 1, 2), offset_rate_m_s=-speed)
    timed("convective", lambda: th.compose(t, -speed * t, f, amplitude, phases, **convective))
    if args.receivers:
        tables = th.amplitudes(spectra, psd, f, f[1] - f[0])
        timed("batched", lambda: th.compose(t, -speed * t, f, tables, phases, **convective))
        timed("separate", lambda: [th.compose(t, -speed * t, f, a, phases, **convective)
                                   for a in tables])
        del tables
    if args.seeds:
        seeds = np.array([th.random_phases(f.size, s) for s in range(args.seeds)])
        timed("ensemble", lambda: th.compose(t, -speed * t, f, amplitude, seeds,
                                             derivatives=(1, 2), offset_rate_m_s=-speed))
    print(f"size,{samples} samples x {harmonics} harmonics x {offsets.size} offsets, "
          f"{args.receivers} receivers, {args.seeds} seeds")
    for name, (wall, cpu) in timings.items():
        print(f"{name}_wall_s,{wall:.3f}")
        print(f"{name}_cpu_s,{cpu:.3f}")
    print(f"ratio_convective_over_frozen,{timings['convective'][1] / timings['frozen'][1]:.2f}")
    if args.receivers:
        print(f"ratio_separate_over_batched,{timings['separate'][1] / timings['batched'][1]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
