"""Parameter uncertainty: site keys with distributions, Latin hypercube, bands, sensitivity.

A study file (TOML, docs/calibration.md) names site keys with distributions::

    samples = 50                       # Latin hypercube samples
    seed = 2026                        # of the Latin hypercube
    [[parameters]]
    key = "soil.layers[0].shear_wave_speed_m_s"
    distribution = "normal"            # normal | lognormal | uniform
    mean = 400.0
    std = 40.0
    lower = 320.0                      # optional truncation (required for uniform)
    upper = 480.0

``normal``: ``mean``, ``std`` (> 0); ``lognormal``: ``median`` (> 0) and ``log_std`` (> 0, the
standard deviation of ``ln x``); ``uniform``: ``lower`` < ``upper``. ``lower`` and ``upper``
truncate a normal or lognormal distribution: the sample is ``F^-1(F(l) + u (F(u) - F(l)))``
with ``u`` the Latin hypercube coordinate, so each stratum of the hypercube keeps its
probability. Keys are the site's dotted keys, as in `coupling.sweep` (arrays of tables indexed).
Every key is positive (speeds, masses, stiffnesses, moduli, densities, damping, lengths, ``A``)
except coordinates (``x_m``, ``y_m``, ``bottom_y_m``, ``receiver_distance_m``): a distribution of
a positive key whose support reaches 0 or below is an error, as is a support with no
probability, an integer or non-numeric key, and a key given twice.

Sampling: ``scipy.stats.qmc.LatinHypercube(d, seed=seed)`` (one stratum per sample in each
dimension, randomly paired), so a study is reproducible from its seed. The samples are site
variants (`coupling.sweep.apply`), predicted through `coupling.sweep.predict_variants`, in this
process or as Dask tasks, with the site's roughness seed for all of them: the spread is that of
the parameters alone (`coupling.ensemble` gives the realisation spread at fixed parameters).

Outputs: per metric the mean, standard deviation and 5/50/95 % over samples, with the bootstrap
standard error of each percentile (the error a small study carries), the 5/50/95 % of every band
level, and the sensitivity ranking by **Spearman's rank correlation** between each input and each
output (monotone effects, robust to the scale of the inputs): the input with the largest
``|rho|`` drives that output's spread most.

Cost: a key of ``[tunnel] [soil] [model] [mesh] [fem] [[receivers]]`` changes the soil FRFs, which
are recomputed for every sample (``soil_for``); with the analytic soil that takes seconds, with the
2.5D FEM minutes per sample (docs/calibration.md states the measured cost and the remedies).
"""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.stats
from scipy.stats import qmc

from . import _checks
from . import sweep as _sweep
from ._atomic import atomic_path
from .ensemble import write_csv, write_statistics_csv

logger = logging.getLogger(__name__)

DISTRIBUTIONS = ("normal", "lognormal", "uniform")
_KEYS = {"normal": ("mean", "std"), "lognormal": ("median", "log_std"), "uniform": ()}
#: Key names that may be negative (coordinates); every other numeric key must stay > 0.
SIGNED_KEY_ENDINGS = ("x_m", "y_m", "receiver_distance_m")
#: Smallest probability mass a truncated support must keep.
MIN_MASS = 1e-9
PERCENTILES = (5.0, 50.0, 95.0)
#: Bootstrap resamples for the standard error of the percentiles (fixed seed 0).
BOOTSTRAP = 500


@dataclass(frozen=True)
class Parameter:
    """One uncertain site key.

    Attributes
    ----------
    key : str
        Dotted site key.
    distribution : str
        ``"normal"``, ``"lognormal"`` or ``"uniform"``.
    lower, upper : float
        Bounds of the support (``-inf``/``inf`` when untruncated), in the key's unit.
    mean, std : float
        Normal: mean and standard deviation (NaN otherwise).
    median, log_std : float
        Lognormal: median and standard deviation of ``ln x`` (NaN otherwise).
    """

    key: str
    distribution: str
    lower: float = -math.inf
    upper: float = math.inf
    mean: float = math.nan
    std: float = math.nan
    median: float = math.nan
    log_std: float = math.nan

    def __post_init__(self) -> None:
        where = f"parameter {self.key!r}"
        _checks.choice(f"{where}: distribution", self.distribution, DISTRIBUTIONS)
        for name in ("lower", "upper", "mean", "std", "median", "log_std"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"{where}: {name} must be a number in the unit of the key, got "
                                f"{value!r}")
        if self.distribution == "normal":
            if not math.isfinite(self.mean):
                raise ValueError(f"{where}: a normal distribution needs a finite mean")
            _checks.positive(f"{where}: std", self.std, "(the unit of the key)")
        elif self.distribution == "lognormal":
            _checks.positive(f"{where}: median", self.median, "(the unit of the key)")
            _checks.positive(f"{where}: log_std", self.log_std, "(standard deviation of ln x)")
        elif not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ValueError(f"{where}: a uniform distribution needs finite lower and upper "
                             f"bounds, got [{self.lower}, {self.upper}]")
        if not self.lower < self.upper:
            raise ValueError(f"{where}: the support [{self.lower}, {self.upper}] is empty: "
                             f"lower must be < upper")
        mass = self._cdf(self.upper) - self._cdf(self.lower)
        if not mass > MIN_MASS:
            raise ValueError(f"{where}: the bounds [{self.lower}, {self.upper}] hold a "
                             f"probability of {mass:.3g} of the {self.distribution} "
                             f"distribution: no support; move the bounds or the centre")
        if not self.key.rpartition(".")[2].endswith(SIGNED_KEY_ENDINGS):
            if self.distribution == "lognormal":
                if math.isfinite(self.lower) and self.lower < 0:
                    raise ValueError(f"{where}: negative bound lower = {self.lower} on a "
                                     f"positive key: drop it (a lognormal is > 0) or make it > 0")
            elif not self.lower > 0:
                raise ValueError(f"{where}: the key is positive but the support reaches "
                                 f"lower = {self.lower} (<= 0): give lower > 0 (a truncated "
                                 f"normal) or use a lognormal distribution")

    def _frozen(self):
        if self.distribution == "normal":
            return scipy.stats.norm(self.mean, self.std)
        if self.distribution == "lognormal":
            return scipy.stats.lognorm(self.log_std, scale=self.median)
        return scipy.stats.uniform(self.lower, self.upper - self.lower)

    def _cdf(self, x: float) -> float:
        return float(self._frozen().cdf(x))

    def ppf(self, u) -> np.ndarray:
        """Values at the probabilities ``u`` in (0, 1) of the (truncated) distribution."""
        frozen = self._frozen()
        lo, hi = frozen.cdf(self.lower), frozen.cdf(self.upper)
        return np.clip(frozen.ppf(lo + np.asarray(u, float) * (hi - lo)), self.lower, self.upper)


@dataclass(frozen=True)
class Study:
    """Parameters, number of samples and seed of an uncertainty study."""

    parameters: tuple[Parameter, ...]
    samples: int = 50
    seed: int = 0

    def __post_init__(self) -> None:
        _checks.positive_int("samples", self.samples, minimum=3)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not self.parameters:
            raise ValueError("an uncertainty study needs at least one [[parameters]] entry")
        keys = [p.key for p in self.parameters]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ValueError(f"parameter key(s) {twice} given more than once")

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.parameters]

    def draw(self) -> np.ndarray:
        """Latin hypercube samples, shape (samples, parameters), in the keys' units."""
        u = qmc.LatinHypercube(d=len(self.parameters), seed=self.seed).random(self.samples)
        return np.column_stack([p.ppf(u[:, j]) for j, p in enumerate(self.parameters)])

    @property
    def needs_soil_frf(self) -> bool:
        return any(_sweep.Sweep(k, ()).needs_soil_frf for k in self.keys)


def read_study(path, site: dict, *, optional_keys: tuple[str, ...] = ()) -> Study:
    """Read a study file (module docstring) and check its keys against ``site``."""
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from None
    return study_from_table(table, site, optional_keys=optional_keys, source=str(path))


def study_from_table(table: dict, site: dict, *, optional_keys: tuple[str, ...] = (),
                     source: str = "study") -> Study:
    """A `Study` from a parsed study table, keys checked against the site."""
    unknown = sorted(set(table) - {"samples", "seed", "parameters"})
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; allowed: samples, seed, "
                         f"[[parameters]]")
    entries = table.get("parameters", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise TypeError(f"{source}: parameters must be an array of tables [[parameters]]")
    valid = _sweep.site_keys(site)
    valid += [k for k in optional_keys if k not in valid]
    parameters = []
    for k, entry in enumerate(entries):
        entry = dict(entry)
        key = entry.pop("key", None)
        if not isinstance(key, str):
            raise ValueError(f"{source}: [[parameters]] entry {k} needs key = \"section.name\"")
        if key not in valid:
            near = _sweep.nearest_key(key, valid)
            raise ValueError(f"{source}: {key!r} is not a setting of this site"
                             + (f"; nearest valid key: {near}" if near else ""))
        located = _sweep._locate(site, key, create=False)
        current = located[0].get(located[1]) if located else None
        if isinstance(current, bool) or (current is not None
                                         and not isinstance(current, (int, float))):
            raise TypeError(f"{source}: {key} is {current!r}, not a number: only numeric keys "
                            f"take a distribution")
        if isinstance(current, int):
            raise TypeError(f"{source}: {key} is an integer ({current}); a distribution draws "
                            f"real numbers: use a sweep (--sweep {key}=...)")
        distribution = entry.pop("distribution", None)
        if distribution not in DISTRIBUTIONS:
            raise ValueError(f"{source}: {key}: distribution must be one of {DISTRIBUTIONS}, "
                             f"got {distribution!r}")
        allowed = set(_KEYS[distribution]) | {"lower", "upper"}
        extra = sorted(set(entry) - allowed)
        if extra:
            raise ValueError(f"{source}: {key}: key(s) {extra} do not apply to a {distribution} "
                             f"distribution (it takes {sorted(allowed)})")
        missing = [name for name in _KEYS[distribution] if name not in entry]
        if missing:
            raise ValueError(f"{source}: {key}: a {distribution} distribution needs {missing}")
        parameters.append(Parameter(key, distribution, **{k: float(v) if isinstance(v, int)
                                                          and not isinstance(v, bool) else v
                                                          for k, v in entry.items()}))
    return Study(tuple(parameters), samples=table.get("samples", 50), seed=table.get("seed", 0))


@dataclass(frozen=True, eq=False)
class UncertaintyResult:
    """Samples and what they gave.

    Attributes
    ----------
    study : Study
    inputs : ndarray, shape (samples, parameters)
        The drawn values, in the keys' units.
    outputs : dict of metric name (with unit) to ndarray, shape (samples,)
    bands_nominal_hz : ndarray, shape (nb,)
    band_level_db : ndarray, shape (samples, nb)
        dB re 1e-9 m/s.
    receiver : str
    """

    study: Study
    inputs: np.ndarray
    outputs: dict
    bands_nominal_hz: np.ndarray
    band_level_db: np.ndarray
    receiver: str

    def statistics(self) -> dict[str, dict[str, float]]:
        """Per output: mean, std, 5/50/95 % and the bootstrap standard error of each percentile."""
        rng = np.random.default_rng(0)
        n = self.inputs.shape[0]
        resample = rng.integers(0, n, size=(BOOTSTRAP, n))
        out = {}
        for name, values in self.outputs.items():
            entry = {"mean": float(values.mean()), "std": float(values.std(ddof=1))}
            boot = np.percentile(values[resample], PERCENTILES, axis=1)
            for q, value, spread in zip(PERCENTILES, np.percentile(values, PERCENTILES),
                                        boot.std(axis=1, ddof=1)):
                entry[f"p{q:g}"] = float(value)
                entry[f"p{q:g}_standard_error"] = float(spread)
            out[name] = entry
        return out

    def sensitivity(self) -> list[tuple[str, str, float, float]]:
        """``(output, input key, Spearman rho, p-value)``, each output's inputs by ``|rho|``."""
        rows = []
        for name, values in self.outputs.items():
            ranked = []
            for j, key in enumerate(self.study.keys):
                rho, p = scipy.stats.spearmanr(self.inputs[:, j], values)
                ranked.append((name, key, float(rho), float(p)))
            rows += sorted(ranked, key=lambda r: -abs(r[2]) if np.isfinite(r[2]) else 0.0)
        return rows


def run_study(site: dict, study: Study, soil, *, soil_for=None, base_dir=".",
              duration_s: float | None = None, client=None, progress: bool = False,
              check=None) -> UncertaintyResult:
    """Draw the samples, predict each variant, collect the metrics.

    Parameters
    ----------
    site : dict
    study : Study
    soil : SoilFRF
        Shared by every sample when no key changes the soil.
    soil_for : callable, optional
        ``soil_for(site) -> SoilFRF``; required when a key changes the soil FRFs.
    base_dir, duration_s, client, progress
        As for `coupling.sweep.predict_variants`.
    check : callable, optional
        ``check(variant)`` run on every variant before any work (e.g.
        `fem.site_check.check_site`); its error names the sample.
    """
    if study.needs_soil_frf and soil_for is None:
        raise ValueError(f"keys {[k for k in study.keys if _sweep.Sweep(k, ()).needs_soil_frf]}"
                         f" change the soil FRFs: give a soil model that can be recomputed "
                         f"(the analytic or FEM soil), not a fixed FRF file")
    inputs = study.draw()
    variants = []
    for i, row in enumerate(inputs):
        variant = site
        for key, value in zip(study.keys, row):
            variant = _sweep.apply(variant, key, float(value))
        if check is not None:
            try:
                check(variant)
            except ValueError as error:
                raise ValueError(f"sample {i} ({dict(zip(study.keys, row.tolist()))}): "
                                 f"{error}") from None
        variants.append(variant)
    labels = [f"sample {i}" for i in range(len(variants))]
    results = _sweep.predict_variants(variants, soil,
                                      soil_for if study.needs_soil_frf else None, labels=labels,
                                      base_dir=base_dir, duration_s=duration_s,
                                      progress=progress, client=client)
    receiver = results[0].receivers[0]
    metrics = [r.metrics[receiver] for r in results]
    names = list(metrics[0].summary())
    outputs = {name: np.array([m.summary()[name] for m in metrics]) for name in names}
    return UncertaintyResult(study, inputs, outputs, metrics[0].bands.nominal_hz,
                             np.array([m.bands.level_db for m in metrics]), receiver)


def write_study(result: UncertaintyResult, out_dir, *, figures: bool = True
                ) -> list[tuple[str, str]]:
    """``uncertainty_samples.csv``, ``uncertainty_statistics.csv``,
    ``uncertainty_sensitivity.csv``, ``uncertainty_band_levels.csv`` (and a figure)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    r = result
    names = list(r.outputs)
    with atomic_path(out / "uncertainty_samples.csv") as temporary, \
            temporary.open("w") as handle:
        handle.write(",".join(["sample", *r.study.keys, *names]) + "\n")
        for i, row in enumerate(r.inputs):
            values = [*row, *(r.outputs[n][i] for n in names)]
            handle.write(f"{i}," + ",".join(f"{v:.9g}" for v in values) + "\n")
    write_statistics_csv(out / "uncertainty_statistics.csv", r.statistics())
    with atomic_path(out / "uncertainty_sensitivity.csv") as temporary, \
            temporary.open("w") as handle:
        handle.write("metric,rank,input_key,spearman_rho,p_value\n")
        rank = {}
        for name, key, rho, p in r.sensitivity():
            rank[name] = rank.get(name, 0) + 1
            handle.write(f"{name},{rank[name]},{key},{rho:.6g},{p:.6g}\n")
    pct = np.percentile(r.band_level_db, PERCENTILES, axis=0)
    ref = "db_re_1e-9_m_s"
    write_csv(out / "uncertainty_band_levels.csv",
              ["band_nominal_hz", *(f"p{q:g}_{ref}" for q in PERCENTILES)],
              [r.bands_nominal_hz, *pct])
    files = [("each sample: drawn inputs (keys' units) and metrics", "uncertainty_samples.csv"),
             ("per metric over samples: mean, std, 5/50/95 % with bootstrap standard errors",
              "uncertainty_statistics.csv"),
             ("sensitivity: Spearman rank correlation of each input with each metric, ranked",
              "uncertainty_sensitivity.csv"),
             ("5/50/95 % of each band level over samples", "uncertainty_band_levels.csv")]
    if figures:
        from . import plots

        plots.plot_band_spread(out / "uncertainty_band_levels.png", r.bands_nominal_hz, pct,
                               labels=[f"{q:g} %" for q in PERCENTILES],
                               title=f"{r.receiver}: band levels over {r.inputs.shape[0]} "
                                     f"Latin hypercube samples")
        files.append(("band levels over the samples: median and 5-95 % band",
                      "uncertainty_band_levels.png"))
    return files
