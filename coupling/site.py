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
           "defaulted_sections", "load_site_or_exit"]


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


def _receivers(site: Mapping) -> tuple[Receiver, ...]:
    entries = site.get("receivers", [])
    if not isinstance(entries, list):
        raise TypeError(f"[[receivers]] must be an array of tables, got {type(entries).__name__}")
    receivers = []
    for k, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise TypeError(f"[[receivers]] entry {k} must be a table, got {type(entry).__name__}")
        allowed = ("name", "x_m", "y_m")
        unknown = sorted(set(entry) - set(allowed))
        if unknown:
            raise ValueError(f"[[receivers]] entry {k} has unknown key(s) {unknown}"
                             f"{_checks.nearest_hint(unknown, allowed)}; allowed: {list(allowed)}")
        missing = [key for key in allowed if key not in entry]
        if missing:
            raise ValueError(f"[[receivers]] entry {k} lacks {missing}")
        receivers.append(Receiver(entry["name"], entry["x_m"], entry["y_m"]))
    names = [r.name for r in receivers]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"[[receivers]] names must be unique, got duplicates {duplicates}")
    return tuple(receivers)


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
