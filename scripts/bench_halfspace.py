"""Time and accuracy of the layered half-space reference (``coupling.halfspace``) on a full grid.

The grid of a surface-receiver comparison (issue 13): ``--frequencies`` (default 1-300 Hz at
1 Hz), 25 receivers (the footprint-averaged driving point at the source depth, 20 on the surface
every 2.5 m from 0 to 47.5 m across, 4 buried at the source depth 2, 5, 10 and 20 m across) and
100 axial distances 0-49.5 m at 0.5 m, for a footprint load 0.3 m across by 0.2 m along at
``--source-depth-m``. Soils (``--soil``):

* ``homogeneous``: Vs 300 m/s, nu 0.3, 2000 kg/m^3, xi 0.02;
* ``soft-top`` (default): 6 m of Vs 150 m/s (nu 0.35, 1800 kg/m^3, xi 0.03) over a half-space of
  Vs 400 m/s (nu 0.3, 2000 kg/m^3, xi 0.02);
* ``three-layer``: 4 m Vs 180 m/s, 10 m Vs 350 m/s, half-space Vs 600 m/s.

It prints the wall and CPU time of the whole grid and the peak memory (max RSS of this process).
The accuracy is measured on ``--check-frequencies`` (default 2, 10, 50, 150, 300 Hz): the default
result against one with ``rtol=1e-11`` and ``J0`` summed at every radius (``radial_step=0``, the
quadrature's own reference), as the largest difference relative to the largest receptance of each
receiver, and in dB at every point above ``-60 dB`` of that receiver's largest receptance.

Examples
--------
python scripts/bench_halfspace.py                          # soft top, 300 frequencies, ~ minutes
python scripts/bench_halfspace.py --soil three-layer --frequencies 1:300:10 --out results/halfspace
"""

from __future__ import annotations

import argparse
import csv
import logging
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from coupling.halfspace import Layer, layered_halfspace_receptance  # noqa: E402

SOILS = {
    "homogeneous": [Layer(None, 300.0, 0.3, 2000.0, 0.02)],
    "soft-top": [Layer(6.0, 150.0, 0.35, 1800.0, 0.03), Layer(None, 400.0, 0.3, 2000.0, 0.02)],
    "three-layer": [Layer(4.0, 180.0, 0.35, 1850.0, 0.03), Layer(10.0, 350.0, 0.3, 1950.0, 0.025),
                    Layer(None, 600.0, 0.3, 2100.0, 0.02)],
}


def _frequencies(text: str) -> np.ndarray:
    """``a:b:step`` (inclusive) or a comma-separated list, Hz."""
    try:
        if ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            return np.arange(a, b + step / 2, step)
        return np.array([float(v) for v in text.split(",")])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"frequencies must be 'a:b:step' or 'f1,f2,...' in Hz, "
                                         f"got {text!r}") from exc


def grid(source_depth_m: float) -> dict:
    """The receivers and distances of the comparison grid (see the module docstring)."""
    offset = np.concatenate([[0.0], np.arange(20) * 2.5, [2.0, 5.0, 10.0, 20.0]])
    depth = np.concatenate([[source_depth_m], np.zeros(20), np.full(4, source_depth_m)])
    return dict(source_depth_m=source_depth_m, receiver_offset_m=offset, receiver_depth_m=depth,
                distance_m=np.arange(100) * 0.5, footprint_width_m=0.3, footprint_length_m=0.2)


def accuracy(layers, kwargs: dict, frequency: np.ndarray) -> list[dict]:
    """Default against the tightened quadrature, per check frequency."""
    default = layered_halfspace_receptance(layers, frequency_hz=frequency, **kwargs)
    tight = layered_halfspace_receptance(layers, frequency_hz=frequency, rtol=1e-11,
                                         radial_step=0.0, **kwargs)
    rows = []
    for i, f in enumerate(frequency):
        scale = np.abs(tight[i]).max(axis=1, keepdims=True)
        level = np.abs(tight[i]) > 1e-3 * scale
        db = 20 * np.log10(np.abs(default[i][level] / tight[i][level]))
        rows.append({"frequency_hz": f,
                     "max_relative_to_receiver_max": float((np.abs(default[i] - tight[i]) / scale).max()),
                     "max_db_above_minus60db": float(np.abs(db).max())})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    parser.add_argument("--soil", choices=sorted(SOILS), default="soft-top", help="the soil profile")
    parser.add_argument("--source-depth-m", type=float, default=10.0,
                        help="depth of the load below the surface, m (default: 10)")
    parser.add_argument("--frequencies", type=_frequencies, default=_frequencies("1:300:1"),
                        help="Hz, 'a:b:step' or 'f1,f2,...' (default: 1:300:1)")
    parser.add_argument("--check-frequencies", type=_frequencies, default=_frequencies("2,10,50,150,300"),
                        help="Hz, where the accuracy is measured (default: 2,10,50,150,300)")
    parser.add_argument("--out", type=Path, help="write DIR/bench_halfspace.csv (the figures)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    layers = SOILS[args.soil]
    kwargs = grid(args.source_depth_m)

    wall, cpu = time.perf_counter(), time.process_time()
    result = layered_halfspace_receptance(layers, frequency_hz=args.frequencies, progress=True, **kwargs)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"soil {args.soil}, source {args.source_depth_m} m deep: {result.shape[0]} frequencies x "
          f"{result.shape[1]} receivers x {result.shape[2]} distances")
    print(f"wall {wall:.1f} s, CPU {cpu:.1f} s ({wall / result.shape[0]:.2f} s per frequency), "
          f"peak RSS {peak_mib:.0f} MiB")
    rows = accuracy(layers, kwargs, args.check_frequencies)
    print(f"{'frequency_hz':>12} {'max |default - tight| / receiver max':>38} {'max |dB| above -60 dB':>22}")
    for row in rows:
        print(f"{row['frequency_hz']:12.1f} {row['max_relative_to_receiver_max']:38.2e} "
              f"{row['max_db_above_minus60db']:22.2e}")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "bench_halfspace.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["soil", "source_depth_m", "n_frequencies", "n_receivers", "n_distances",
                             "wall_s", "cpu_s", "peak_rss_mib"])
            writer.writerow([args.soil, args.source_depth_m, *result.shape, f"{wall:.1f}", f"{cpu:.1f}",
                             f"{peak_mib:.0f}"])
            writer.writerow([])
            writer.writerow(list(rows[0]))
            writer.writerows([list(row.values()) for row in rows])
    return 0


if __name__ == "__main__":
    sys.exit(main())
