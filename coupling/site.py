"""The coupling sections of a site file: ``[operation] [vehicle] [train] [rail] [roughness]
[prediction]`` and the receiver names of ``[[receivers]]``, as frozen dataclasses.

Sections owned by other packages (``[tunnel] [soil] [model] [mesh] [fem]``) are left alone;
within the coupling sections unknown keys and bad values are errors that name the section, the
key, the value, the allowed range and the unit. A missing key takes the default of its
dataclass (paper Table 1 and ``physics.md``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from . import _checks
from .psd import RESPONSE_SUMS
from .rail import Pads, Rail
from .roughness import Roughness, SNCFRoughness, roughness_from_site
from .vehicle import Train

__all__ = ["Operation", "Prediction", "Receiver", "CouplingSite", "load_site", "SiteDefaultWarning",
           "defaulted_sections", "load_site_or_exit", "expand_receivers", "line_receiver_name", "RECEIVER_KEYS"]


class SiteDefaultWarning(UserWarning):
    """A section missing from a site file, replaced by its documented defaults."""


#: What a missing coupling section falls back to (the paper's values, docs/prediction.md).
_DEFAULTS = {
    "operation": "the train runs at 10 m/s (paper §3.1)",
    "vehicle": "the paper's Table 1 vehicle (masses, suspension and tyre) is used",
    "train": "the paper's train (Table 1 axle and car spacing) is used",
    "rail": "the paper's rail and pads (Table 1: UIC 60 rail, pads every 1 m) are used",
    "roughness": "the SNCF roughness spectrum with the paper's constants is used",
    "prediction": "incoherent pad sum (eq. 5), 1024 Hz sampling, seed 1, receiver section at 0 m",
    "receivers": "no receiver: the response is predicted along the invert (the load line) only",
}


def load_site(path: str | Path) -> dict:
    """Read a TOML site file into a dict (``tomllib``).

    Every way a file can fail to be a site is a ``ValueError`` naming the file and the fix: a
    missing file or a folder, a binary (non-UTF-8) file, a TOML syntax error (with its line and
    column), a file with no settings at all.
    """
    path = Path(path)
    hint = "copy sites/turin.toml and edit it (every key is documented there)"
    if not path.exists():
        raise ValueError(f"site file {path} does not exist: give an existing TOML file with --site, or {hint}")
    if path.is_dir():
        raise ValueError(f"site file {path} is a folder, not a TOML file: give the .toml file in it")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"site file {path} is not a text (UTF-8) TOML file: byte {error.start} is "
                         f"{path.read_bytes()[error.start:error.start + 1]!r}; is it a binary file? "
                         f"{hint}") from None
    except OSError as error:
        raise ValueError(f"site file {path} cannot be read: {error.strerror or error}") from None
    try:
        site = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not a valid TOML site file: {error}") from None
    if not site:
        raise ValueError(f"site file {path} holds no settings (it is empty or all comments): "
                         f"a site needs at least [tunnel] and [soil]; {hint}")
    return site


def _header(name: str) -> str:
    return f"[[{name}]]" if name == "receivers" else f"[{name}]"


def defaulted_sections(site: Mapping) -> list[str]:
    """One message per coupling section missing from ``site``, saying what replaces it.

    A missing section takes the defaults of its dataclass (the paper's values); the scripts log
    these messages as warnings (shown under ``--quiet`` too) and the report lists them, so that
    a section forgotten in a site file is never used silently.
    """
    return [f"site section {_header(name)} is missing: {what}; add {_header(name)} to the site file to choose"
            for name, what in _DEFAULTS.items() if name not in site]


def load_site_or_exit(path: str | Path, program: str) -> dict:
    """`load_site` for a script: a file that is no site ends the script with one line naming the
    file and the fix (``SystemExit``, rc 1), never a traceback."""
    try:
        return load_site(path)
    except ValueError as error:
        raise SystemExit(f"{program}: {error}") from None


@dataclass(frozen=True)
class Operation:
    """``[operation]``: ``speed_m_s`` (m/s, > 0; paper §3.1: 10 m/s)."""

    speed_m_s: float = 10.0

    def __post_init__(self) -> None:
        _checks.positive("speed_m_s", self.speed_m_s, "m/s")

    @classmethod
    def from_site(cls, site: Mapping) -> Operation:
        return _checks.from_table(cls, _checks.section(site, "operation", [cls]), "operation")


@dataclass(frozen=True)
class Prediction:
    """``[prediction]``: how responses are summed and synthesised.

    Parameters
    ----------
    response_sum : {"incoherent", "coherent"}, default: "incoherent"
        The paper's eq. 5 or the coherent sum over pads.
    sample_rate_hz : float, default: 1024
        Sample rate of the synthesised time histories, Hz, > 0.
    seed : int, default: 1
        Seed of the random phases (one roughness realisation).
    receiver_distance_m : float, default: 0
        Longitudinal position of the receiver section along the track, m.
    """

    response_sum: str = "incoherent"
    sample_rate_hz: float = 1024.0
    seed: int = 1
    receiver_distance_m: float = 0.0

    def __post_init__(self) -> None:
        _checks.choice("response_sum", self.response_sum, RESPONSE_SUMS)
        _checks.positive("sample_rate_hz", self.sample_rate_hz, "Hz")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if isinstance(self.receiver_distance_m, bool) or not isinstance(self.receiver_distance_m, (int, float)) \
                or not math.isfinite(self.receiver_distance_m):
            raise ValueError(f"receiver_distance_m must be a finite number of m, got {self.receiver_distance_m!r}")

    @classmethod
    def from_site(cls, site: Mapping) -> Prediction:
        return _checks.from_table(cls, _checks.section(site, "prediction", [cls]), "prediction")


@dataclass(frozen=True)
class Receiver:
    """One ``[[receivers]]`` entry: a name and its cross-section point (FEM axes, m)."""

    name: str
    x_m: float
    y_m: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"[[receivers]] name must be a non-empty string, got {self.name!r}")
        for key in ("x_m", "y_m"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"[[receivers]] {self.name!r}: {key} must be a finite number of m, got {value!r}")


#: Keys of a ``[[receivers]]`` entry. A point: ``name``, ``x_m`` and either ``y_m`` (height above the
#: tunnel axis) or ``depth_m`` (below the ground surface, needs ``[tunnel] axis_depth_m``). A line
#: of points: ``x_from_m``, ``x_to_m``, ``x_step_m`` instead of ``x_m`` (see `expand_receivers`).
RECEIVER_KEYS = ("name", "x_m", "y_m", "depth_m", "x_from_m", "x_to_m", "x_step_m")
_LINE_KEYS = ("x_from_m", "x_to_m", "x_step_m")


def _finite(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: {key} must be a finite number of m, got {value!r}")
    return float(value)


def line_receiver_name(name: str, x_m: float) -> str:
    """Name of the point of receiver line ``name`` at offset ``x_m``: ``"surface_12.5m"``."""
    return f"{name}_{x_m:g}m"


def expand_receivers(site: Mapping) -> tuple[dict, ...]:
    """The ``[[receivers]]`` of a site as points ``{"name", "x_m", "y_m"}`` (FEM axes, m).

    The one place that reads the receiver forms of a site file:

    * ``x_m`` with ``y_m``: a point of the cross-section, ``y`` up from the tunnel axis (the
      lining sensor, as in the paper);
    * ``x_m`` with ``depth_m``: a point ``depth_m`` below the ground surface (0: on the surface; a
      building foundation at its depth), ``y_m = tunnel.axis_depth_m - depth_m``;
    * ``x_from_m``, ``x_to_m``, ``x_step_m`` (with ``y_m`` or ``depth_m``): a line of points at
      ``x_from_m, x_from_m + x_step_m, ..., x_to_m``, named ``<name>_<x>m``
      (`line_receiver_name`), e.g. the surface every 2.5 m out to 50 m.

    Raises ``ValueError``/``TypeError`` naming the entry and the key for unknown keys, missing or
    conflicting keys, a depth without ``tunnel.axis_depth_m``, a negative depth, a bad line and
    duplicate names. Whether a point lies inside the model is checked by the soil model.
    """
    entries = site.get("receivers", [])
    if not isinstance(entries, list):
        raise TypeError(f"[[receivers]] must be an array of tables, got {type(entries).__name__}")
    tunnel = site.get("tunnel", {})
    depth_axis = tunnel.get("axis_depth_m") if isinstance(tunnel, Mapping) else None
    points: list[dict] = []
    for k, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise TypeError(f"[[receivers]] entry {k} must be a table, got {type(entry).__name__}")
        unknown = sorted(set(entry) - set(RECEIVER_KEYS))
        if unknown:
            raise ValueError(f"[[receivers]] entry {k} has unknown key(s) {unknown}"
                             f"{_checks.nearest_hint(unknown, RECEIVER_KEYS)}; allowed: {list(RECEIVER_KEYS)}")
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise ValueError(f"[[receivers]] entry {k} needs a non-empty string name, got {name!r}")
        where = f"[[receivers]] {name!r}"
        line = [key for key in _LINE_KEYS if key in entry]
        if line and "x_m" in entry:
            raise ValueError(f"{where}: give either x_m (one point) or x_from_m, x_to_m, x_step_m (a line), not both")
        if line and len(line) != len(_LINE_KEYS):
            raise ValueError(f"{where}: a receiver line needs all of {list(_LINE_KEYS)} (m), got only {line}")
        if not line and "x_m" not in entry:
            raise ValueError(f"[[receivers]] entry {k} lacks ['x_m'] (or x_from_m, x_to_m, x_step_m for a line)")
        if ("y_m" in entry) == ("depth_m" in entry):
            raise ValueError(f"{where}: give exactly one of y_m (m above the tunnel axis) or depth_m "
                             "(m below the ground surface)")
        if "depth_m" in entry:
            depth = _finite(where, "depth_m", entry["depth_m"])
            if depth < 0:
                raise ValueError(f"{where}: depth_m = {depth} m is above the ground surface: it must be >= 0 m "
                                 "(0 on the surface)")
            if depth_axis is None:
                raise ValueError(f"{where}: depth_m needs the ground surface: set [tunnel] axis_depth_m "
                                 "(m below the surface), or give y_m (m above the tunnel axis) instead")
            y = _finite("[tunnel]", "axis_depth_m", depth_axis) - depth
        else:
            y = _finite(where, "y_m", entry["y_m"])
        if not line:
            points.append({"name": name, "x_m": _finite(where, "x_m", entry["x_m"]), "y_m": y})
            continue
        start, stop, step = (_finite(where, key, entry[key]) for key in _LINE_KEYS)
        if step <= 0 or stop < start:
            raise ValueError(f"{where}: a receiver line needs x_step_m > 0 m and x_to_m >= x_from_m, got "
                             f"x_from_m = {start}, x_to_m = {stop}, x_step_m = {step} m")
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if count > 200:
            raise ValueError(f"{where}: the line has {count} points, at most 200 are allowed: raise x_step_m")
        for i in range(count):
            x = round(start + i * step, 9)
            points.append({"name": line_receiver_name(name, x), "x_m": x, "y_m": y})
    names = [p["name"] for p in points]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"[[receivers]] names must be unique, got duplicates {duplicates}")
    return tuple(points)


def _receivers(site: Mapping) -> tuple[Receiver, ...]:
    return tuple(Receiver(p["name"], p["x_m"], p["y_m"]) for p in expand_receivers(site))


@dataclass(frozen=True)
class CouplingSite:
    """Everything the generation model reads from a site file."""

    name: str = "site"
    operation: Operation = field(default_factory=Operation)
    train: Train = field(default_factory=Train)
    rail: Rail = field(default_factory=Rail)
    pads: Pads = field(default_factory=Pads)
    roughness: Roughness = field(default_factory=SNCFRoughness)
    prediction: Prediction = field(default_factory=Prediction)
    receivers: tuple[Receiver, ...] = ()

    @classmethod
    def from_site(cls, site: Mapping, *, base_dir: str | Path = ".") -> CouplingSite:
        """Parse the coupling sections of a site dict (``base_dir``: for a roughness table file)."""
        return cls(
            name=str(site.get("name", "site")),
            operation=Operation.from_site(site),
            train=Train.from_site(site),
            rail=Rail.from_site(site),
            pads=Pads.from_site(site),
            roughness=roughness_from_site(site, base_dir=base_dir),
            prediction=Prediction.from_site(site),
            receivers=_receivers(site),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> CouplingSite:
        """Read and parse a TOML site file."""
        path = Path(path)
        return cls.from_site(load_site(path), base_dir=path.parent)
