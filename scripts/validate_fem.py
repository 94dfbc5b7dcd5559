"""Validate the 3D FEM against closed forms.

``stokes``: a homogeneous full space without a tunnel (rho 2000 kg/m^3, Vs 400 m/s, nu 0.3,
hysteretic damping ratio 0.02), a unit vertical point load at the origin, at 31.5, 63 and 125 Hz,
each frequency on a mesh sized for it. Writes ``DIR/stokes.csv`` with header
``frequency_hz,x_m,y_m,z_m,fem_re,fem_im,exact_re,exact_im`` (vertical receptance, m/N, exact =
Stokes' G_yy of ``coupling.greens``) at points from 1 m to the edge of the study area along
+y, -y, +z and +x, and prints per frequency the max and RMS relative error, an upper bound of
the absorbing zone's reflection (largest error / incident amplitude at the study-area edge) and
the cost.

Example
-------
python scripts/validate_fem.py stokes --out results/validation
python scripts/validate_fem.py stokes --out /tmp/v --order 1 --elements-per-wavelength 16
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from coupling._console import configure_logging

from fem.fem3d.validation import StokesCase, run_stokes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="case", required=True)
    stokes = sub.add_parser("stokes", help="full space vs the Stokes Green's function")
    stokes.add_argument("--out", type=Path, required=True, help="output directory (stokes.csv)")
    stokes.add_argument("--frequencies-hz", type=float, nargs="+", default=[31.5, 63.0, 125.0],
                        help="frequencies, Hz (default: %(default)s)")
    stokes.add_argument("--order", type=int, choices=(1, 2), default=2,
                        help="element order (default: %(default)s)")
    stokes.add_argument("--elements-per-wavelength", type=float, default=8.0,
                        help="n in d <= p Vs / (n f) (default: %(default)s)")
    stokes.add_argument("--study-radius-m", type=float, default=5.0,
                        help="radius and length of the study area, m (default: %(default)s)")
    stokes.add_argument("--absorbing-damping-ratio", type=float, default=1.0,
                        help="damping ratio at the outer face of the absorbing zone (default: %(default)s)")
    stokes.add_argument("--solver", choices=("auto", "pardiso", "amg", "superlu"), default="auto",
                        help="sparse solver, as [fem] solver (default: auto)")
    stokes.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    configure_logging(logging.INFO if args.verbose else logging.WARNING, dask_info=args.verbose,
                      fmt="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        case = StokesCase(frequencies_hz=tuple(args.frequencies_hz), study_radius_m=args.study_radius_m,
                          elements_per_wavelength=args.elements_per_wavelength, element_order=args.order,
                          solver=args.solver, absorbing_damping_ratio=args.absorbing_damping_ratio)
        result = run_stokes(case)
    except (ValueError, TypeError) as err:
        sys.exit(f"validate_fem.py: {err}")
    args.out.mkdir(parents=True, exist_ok=True)
    result.write_csv(args.out / "stokes.csv")
    print(f"P{args.order}, {args.elements_per_wavelength:g} elements per shear wavelength, study radius "
          f"{args.study_radius_m:g} m, points from {case.min_distance_m:g} m")
    print("frequency_hz  max_rel_error  rms_rel_error  reflection_bound  tetrahedra    dofs  seconds  solver")
    for row in result.summary():
        print(f"{row['frequency_hz']:12.1f}  {row['max_relative_error']:13.3f}  {row['rms_relative_error']:13.3f}  "
              f"{row['reflection_bound']:16.3f}  {row['tetrahedra']:10d}  {row['dofs']:6d}  {row['seconds']:7.1f}  "
              f"{row['solver']}")
    print(f"wrote {args.out / 'stokes.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
