"""Soil and tunnel FRFs for a site, by the model its ``[fem] model`` names.

``fem3d`` is the paper's 3D quarter model (seed §3.2; the code's default); ``fem2.5d`` the
cross-section model in the axial wavenumber domain (``fem.fem25d``, docs/fem25d.md), which
``sites/turin.toml`` uses. Either way the result is one ``coupling.soil_frf.SoilFRF`` (invert line
and receivers against longitudinal distance), cached by the content hash of the site's FEM
settings in ``--frf-cache-dir``; the 3D sweep resumes where an interrupted run stopped.

FRF mode (default): ``--out`` is a file stem: the dataset is written as ``STEM.nc`` (netCDF,
with receivers) and ``STEM.csv`` (``frequency_hz,distance_m,receptance_re,receptance_im``,
invert, m/N); a suffix given with the stem is replaced. Default stem:
``results/<site name>/soil_frf`` (the file ``predict_site.py`` finds by itself when its site hash
matches). The site is checked first (``fem.site_check``), each 3D band's memory included: a band
that would not fit in ``--memory-limit-gb`` is refused before anything is meshed. The work runs
on Dask (docs/distributed.md): a local cluster of one worker per core by default,
``--scheduler ADDRESS|FILE`` for an existing one, ``--workers 0`` in this process.

``--mesh-only`` (3D model): ``--out`` is a folder (default ``results/<site name>/mesh``). Each
band of ``[fem] bands_hz`` is meshed for its own f_max (element size ``d <= p Vs_min / (n
f_max)``, docs/physics.md), with an absorbing zone sized for the band's lowest frequency, or
loaded from ``--cache-dir``; per band it prints the mesh report and writes ``mesh_<f>hz.vtu``
(ParaView; cell fields material, absorbing_depth_m, region), ``report_<f>hz.txt`` and
``.json``, with ``--picture`` ``mesh_<f>hz.png``; for all bands ``mesh_summary.csv``.

Realistic times (2 cores): Turin full space 2.5D, 1-300 Hz, 5-6 min; the Turin default with its
surface receivers about 65 min; Turin 3D (P2 at the bound, 5 m PML), band <= 60 Hz, about
2.6 min and 6 GB, band <= 150 Hz about 4.2 min and 8.4 GB; the 300 Hz band needs about 45 GB
(docs/fem.md, "The 3D default, measured to 150 Hz").

Examples
--------
python scripts/soil_frf.py --site sites/turin.toml --out results/turin/soil_frf
python scripts/soil_frf.py --site sites/mysite.toml --out results/mysite/soil_frf --workers 2
python scripts/soil_frf.py --mesh-only
python scripts/soil_frf.py --mesh-only --site sites/turin.toml --f-max-hz 60 --picture
"""

from __future__ import annotations

import argparse
import csv
import logging
import sys
from pathlib import Path

from coupling._console import configure_logging
from coupling.site import load_site_or_exit

import mesh

REPO = Path(__file__).resolve().parent.parent
logger = logging.getLogger("soil_frf")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__,
        epilog="The 3D band limits come from the site's [fem] section: bands_hz (upper edges) "
               "and frequency_min_hz (lower edge of the first band). Every site setting, with its "
               "unit, is documented in sites/turin.toml.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=REPO / "sites" / "turin.toml",
                        help="site file (TOML), default: sites/turin.toml")
    parser.add_argument("--out", type=Path, default=None,
                        help="FRF mode: file stem, writes STEM.nc and STEM.csv (default: "
                             "results/<site name>/soil_frf); --mesh-only: output folder (default: "
                             "results/<site name>/mesh)")
    parser.add_argument("--mesh-only", action="store_true",
                        help="3D model: build the band meshes and write their reports; no FEM solve")
    parser.add_argument("--f-max-hz", type=float, nargs="+", default=None,
                        help="mesh for these f_max instead of the site's bands (Hz); each one's "
                             "band starts at the next lower band edge of the site")
    parser.add_argument("--picture", action="store_true",
                        help="save an off-screen picture of each mesh (pyvista)")
    parser.add_argument("--format", choices=("vtu", "msh", "xdmf"), default="vtu",
                        help="mesh file format written next to the report, default: %(default)s")
    parser.add_argument("--cache-dir", type=Path, default=REPO / "results" / "cache" / "mesh",
                        help="3D mesh cache, default: results/cache/mesh")
    parser.add_argument("--threads", type=int, default=1, help="Gmsh threads, default: 1")
    parser.add_argument("--frf-cache-dir", type=Path, default=REPO / "results" / "cache" / "frf",
                        help="FRF cache (content hash of the site's FEM settings; resumes an "
                             "interrupted 3D sweep), default: results/cache/frf (the cache "
                             "predict_site.py reads)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|FILE",
                        help="FRF mode: the sweep on this Dask cluster: scheduler address (tcp://host:8786) or "
                             "scheduler file; default: a local cluster of one worker per core")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the local cluster (default: one per core); 0: no Dask")
    parser.add_argument("--memory-limit-gb", type=float, default=None,
                        help="3D model: memory a band's solve may use per worker, GB (default: the Dask "
                             "worker's limit, else $METROVIB_MEMORY_LIMIT_GB, else 80 %% of the "
                             "available memory)")
    parser.add_argument("--strict", action="store_true", help="site-check warnings are errors")
    parser.add_argument("--single-precision", action="store_true",
                        help="store the netCDF receptances as compressed float32 (relative rounding 6e-8): "
                             "a shipped dataset with many receivers, e.g. results/turin/soil_frf.nc")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    return parser.parse_args(argv)


def bands(site: dict, f_max_hz: list[float] | None) -> list[tuple[float | None, float]]:
    """``(band_min_hz, f_max_hz)`` of each mesh: the site's bands, or the given f_max values.

    A given f_max's band starts at the highest site band edge below it (or at
    ``frequency_min_hz``); without a ``[fem]`` section the lower edge is unknown (``None``: the
    absorbing zone takes its capped thickness).
    """
    fem = site.get("fem", {})
    edges = sorted(float(f) for f in fem.get("bands_hz", []))
    f_min = fem.get("frequency_min_hz")
    lower_edges = ([float(f_min)] if f_min is not None else []) + edges
    uppers = edges if f_max_hz is None else sorted(f_max_hz)
    if not uppers:
        raise SystemExit("no f_max: the site has no [fem] bands_hz; pass --f-max-hz")
    out = []
    for f_max in uppers:
        below = [f for f in lower_edges if f < f_max]
        out.append((max(below) if below else None, f_max))
    return out


def run_mesh_only(site: dict, out_dir: Path, args: argparse.Namespace) -> list:
    """Build (or load) each band's mesh; write its report, the mesh file and the summary."""
    domain = mesh.TunnelDomain.from_site(site)
    settings = mesh.MeshSettings.from_site(site)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, meshes = [], []
    for band_min, f_max in bands(site, args.f_max_hz):
        tm = mesh.build(domain, f_max, settings=settings, band_min_hz=band_min,
                        cache_dir=args.cache_dir, threads=args.threads)
        report = tm.report
        print(report, flush=True)
        stem = f"{f_max:g}hz"
        (out_dir / f"report_{stem}.txt").write_text(str(report) + "\n")
        report.write_json(out_dir / f"report_{stem}.json")
        mesh.write(tm, out_dir / f"mesh_{stem}.{args.format}")
        if args.picture:
            from mesh.view import save_picture

            save_picture(tm, out_dir / f"mesh_{stem}.png")
        rows.append({"band_min_hz": "" if band_min is None else band_min, "f_max_hz": f_max,
                     "bound_m": report.bound_m, "nodes": report.node_count,
                     "tetrahedra": report.element_count, "mesh_time_s": report.mesh_time_s,
                     "total_time_s": report.total_time_s,
                     "study_fraction_within_bound": report.study_fraction_within,
                     "absorbing_thickness_m": tm.absorbing_thickness_m,
                     "quality_min": report.quality_min, "cached": report.cached})
        meshes.append(tm)
    with open(out_dir / "mesh_summary.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {out_dir}", flush=True)
    return meshes


def run_frf(site: dict, out: Path, args: argparse.Namespace):
    """FEM sweep of the site's ``[fem] model`` (cached; the 3D sweep resumable) -> ``out``
    (netCDF SoilFRF) and ``out`` with ``.csv``."""
    from coupling.distributed import dask_client
    from fem.site_check import check_site
    from coupling.soil_frf import SoilFRF
    from fem.soil_model import cached_soil_frf, compute_site_soil_frf, soil_model

    limit = None if args.memory_limit_gb is None else 1e9 * args.memory_limit_gb
    check = check_site(site, base_dir=args.site.parent, fem=True, memory_limit_bytes=limit, strict=args.strict,
                       source=str(args.site))
    for band in check.bands:  # the 3D bands' estimate, before a long run (the 2.5D sweep logs its own)
        print(f"estimate: 3D band <= {band.f_max_hz:g} Hz: about {band.dofs:,} dofs, "
              f"{band.memory_bytes / 1e9:.1f} GB ({band.solver})", flush=True)
    options = dict(cache_dir=args.frf_cache_dir, memory_limit_bytes=limit)
    if soil_model(site) == "fem3d":  # the 2.5D model has no mesh cache
        options.update(mesh_cache_dir=args.cache_dir)
    cached = None if args.frf_cache_dir is None else cached_soil_frf(site, cache_dir=args.frf_cache_dir)
    if cached is not None:  # a hit starts no Dask cluster
        print(f"cache hit: {cached} (the FRFs of this site were computed before)", flush=True)
        frf = SoilFRF.from_netcdf(cached)
    elif args.workers == 0 and args.scheduler is None:
        frf = compute_site_soil_frf(site, **options)
    else:
        with dask_client(args.scheduler, workers=args.workers) as client:
            frf = compute_site_soil_frf(site, client=client, **options)
    out.parent.mkdir(parents=True, exist_ok=True)
    frf.to_netcdf(out.with_suffix(".nc"), single_precision=args.single_precision)
    frf.to_csv(out.with_suffix(".csv"))
    print(f"wrote {out.with_suffix('.nc')} and {out.with_suffix('.csv')} "
          f"({frf.attrs['model']}: {frf.frequency_hz.size} frequencies, {frf.distance_m.size} distances; "
          f"{frf.attrs.get('mesh', '')})",
          flush=True)
    return frf


def _check_arguments(args: argparse.Namespace) -> None:
    """Refuse bad options before the site is read or any work starts (one line, rc 2)."""
    import math

    problems = []
    if args.memory_limit_gb is not None and not (math.isfinite(args.memory_limit_gb) and args.memory_limit_gb > 0):
        problems.append(f"--memory-limit-gb must be a finite number > 0 GB, got {args.memory_limit_gb}")
    if args.workers is not None and args.workers < 0:
        problems.append(f"--workers must be >= 0 (0: no Dask), got {args.workers}")
    if args.threads < 1:
        problems.append(f"--threads must be >= 1, got {args.threads}")
    for f in args.f_max_hz or ():
        if not (math.isfinite(f) and f > 0):
            problems.append(f"--f-max-hz values must be finite numbers > 0 Hz, got {f}")
    if problems:
        print(f"soil_frf.py: error: {'; '.join(problems)}", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> int:
    args = parse_args(argv)
    _check_arguments(args)
    configure_logging(logging.INFO if args.verbose else logging.WARNING, dask_info=args.verbose,
                      fmt="%(asctime)s %(name)s %(levelname)s %(message)s")
    site = load_site_or_exit(args.site, "soil_frf.py")
    name = site.get("name", args.site.stem)
    if args.mesh_only:
        try:
            from fem.site_check import check_site

            check_site(site, base_dir=args.site.parent, source=str(args.site))
            run_mesh_only(site, args.out or REPO / "results" / name / "mesh", args)
        except (ValueError, TypeError) as err:  # a bad site file: say which key, no traceback
            sys.exit(f"soil_frf.py: {args.site}: {err}")
        return 0
    try:
        run_frf(site, args.out or REPO / "results" / name / "soil_frf", args)
    except (ValueError, TypeError) as err:
        sys.exit(f"soil_frf.py: {args.site}: {err}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
