"""The soil FRF dataset: the one contract between a soil model and the generation model.

Whatever models the ground -- the 3D FEM of the tunnel, a 2.5D code, the analytic Stokes full
space (:mod:`coupling.greens`) or measured transfer functions -- it enters the coupled solver as a
:class:`SoilFRF`: the vertical receptance (m/N, displacement per force, time dependence
``exp(+i omega t)``) of the tunnel invert at longitudinal distance ``d`` from a unit vertical load
spread over the pad footprint, per frequency, plus the same for each receiver of the
cross-section.

Because the tunnel is invariant along its axis, the receptance between two invert points depends
only on ``|x_i - x_j|``, so one load case per frequency fills the whole pad-to-pad matrix of eq. 3
of the paper: ``H_s[f, i, j] = frf.invert_at(f, x[:, None] - x[None, :])``.

Interpolation (``invert_at``, ``receiver_at``) is linear in distance and in frequency on the real
and imaginary parts; ``|distance|`` is used; beyond ``max_distance_m`` the receptance is zero (the
soil model says nothing there: extend the modelled length to change that); a frequency outside
``[frequency_hz[0], frequency_hz[-1]]`` is an error rather than an extrapolation.

On disk: netCDF4/HDF5 through xarray (``to_netcdf``/``from_netcdf``, real and imaginary parts as
separate variables, attrs kept) and the plain CSV ``frequency_hz,distance_m,receptance_re,
receptance_im`` of the invert receptance only (``to_csv``/``from_csv``), rows sorted by frequency
then distance, every frequency on the same distance grid, which starts at 0.

Both writers are atomic (temporary file, then ``os.replace``) and checksummed: the netCDF file
carries the SHA-256 of its arrays in the attribute ``sha256``, the CSV a sidecar ``<file>.sha256``
(``sha256sum -c`` format). A reader recomputes it and raises `CorruptFileError` (a ``ValueError``)
for a file that does not open or whose data do not match, so a damaged file is never read as data;
a file without a checksum (written by hand or elsewhere) is read as it is.
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._atomic import CorruptFileError, array_digest, atomic_path, file_digest, write_netcdf_bytes

__all__ = ["SoilFRF", "CSV_HEADER", "CorruptFileError"]

logger = logging.getLogger(__name__)

#: The header of the plain CSV of invert receptances (m/N).
CSV_HEADER = ("frequency_hz", "distance_m", "receptance_re", "receptance_im")

# Frequencies within this relative tolerance of the data range count as inside it (round-off of
# a frequency grid computed elsewhere, e.g. np.arange against np.linspace).
_FREQUENCY_RTOL = 1e-9


def _finite(array: np.ndarray, name: str) -> np.ndarray:
    if not np.all(np.isfinite(array)):
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise ValueError(f"{name} must be finite, got {array[index]} at index {index}")
    return array


def _float_array(value, name: str, ndim: int) -> np.ndarray:
    array = np.array(value, dtype=float, copy=True)
    if array.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    return _finite(array, name)


def _complex_array(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    array = np.array(value, dtype=complex, copy=True)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return _finite(array, name)


def _strictly_increasing(array: np.ndarray, name: str, unit: str) -> None:
    steps = np.diff(array)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise ValueError(
            f"{name} must be strictly increasing, got {array[i]} {unit} at index {i} "
            f"followed by {array[i + 1]} {unit}"
        )


def _bracket(grid: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower index and weight of the upper neighbour for linear interpolation on ``grid``.

    ``query`` must lie in ``[grid[0], grid[-1]]``. A single-point grid gives index 0, weight 0.
    """
    if grid.size == 1:
        return np.zeros(query.shape, dtype=int), np.zeros(query.shape)
    lower = np.clip(np.searchsorted(grid, query, side="right") - 1, 0, grid.size - 2)
    weight = (query - grid[lower]) / (grid[lower + 1] - grid[lower])
    return lower, np.clip(weight, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class SoilFRF:
    """Vertical receptances of the soil/tunnel versus longitudinal distance, per frequency.

    Arrays are copied and made read-only on construction.

    Parameters
    ----------
    frequency_hz : array_like, shape (nf,)
        Frequencies in Hz, strictly increasing, > 0.
    distance_m : array_like, shape (nd,)
        Longitudinal distances in m between load and response, strictly increasing, starting at 0.
    invert_m_per_n : array_like of complex, shape (nf, nd)
        Footprint-averaged vertical receptance of the invert (m/N) at distance ``d`` from a unit
        vertical load spread uniformly over the pad footprint.
    receiver_names : sequence of str, default: ()
        Names of the receivers (from the site file), unique.
    receiver_xy_m : array_like, shape (nr, 2), default: empty
        Cross-section position of each receiver in m, FEM axes (x transverse, y vertical up).
    receiver_m_per_n : array_like of complex, shape (nf, nr, nd), default: empty
        Vertical receptance (m/N) at each receiver with the load at longitudinal distance ``d``.
    attrs : mapping of str to str, default: {}
        Provenance: ``model`` (``fem3d``, ``fem2.5d``, ``stokes``, ``csv``, and the references
        ``layered-halfspace`` and ``pipe-in-pipe``), site hash, mesh, solver; a 2.5D dataset with
        a ground surface adds ``surface_y_m``, ``interfaces_y_m``, ``tunnel_inner_radius_m``,
        ``lining_thickness_m`` (docs/interfaces.md).
    """

    frequency_hz: np.ndarray
    distance_m: np.ndarray
    invert_m_per_n: np.ndarray
    receiver_names: tuple[str, ...] = ()
    receiver_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    receiver_m_per_n: np.ndarray | None = None
    attrs: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        frequency = _float_array(self.frequency_hz, "frequency_hz", 1)
        if frequency.size == 0:
            raise ValueError("frequency_hz must hold at least one frequency, got none")
        if frequency[0] <= 0:
            raise ValueError(f"frequency_hz must be > 0 Hz, got {frequency[0]} Hz at index 0")
        _strictly_increasing(frequency, "frequency_hz", "Hz")

        distance = _float_array(self.distance_m, "distance_m", 1)
        if distance.size == 0:
            raise ValueError("distance_m must hold at least one distance, got none")
        if distance[0] != 0.0:
            raise ValueError(f"distance_m must start at 0 m (the load point), got {distance[0]} m")
        _strictly_increasing(distance, "distance_m", "m")

        nf, nd = frequency.size, distance.size
        invert = _complex_array(self.invert_m_per_n, "invert_m_per_n", (nf, nd))

        if isinstance(self.receiver_names, str):
            raise TypeError(
                f"receiver_names must be a sequence of str, got the str {self.receiver_names!r}"
            )
        names = tuple(self.receiver_names)
        for name in names:
            if not isinstance(name, str):
                raise TypeError(f"receiver_names must hold str, got {name!r} ({type(name).__name__})")
        if len(set(names)) != len(names):
            duplicates = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"receiver_names must be unique, got duplicates {duplicates}")
        nr = len(names)
        xy = np.array(self.receiver_xy_m, dtype=float, copy=True)
        if xy.size == 0:
            xy = xy.reshape(0, 2)
        if xy.shape != (nr, 2):
            raise ValueError(f"receiver_xy_m must have shape ({nr}, 2), got {xy.shape}")
        if not np.all(np.isfinite(xy)):
            raise ValueError(f"receiver_xy_m must be finite, got {xy[~np.isfinite(xy)][0]}")
        if self.receiver_m_per_n is None:
            if nr:
                raise ValueError(
                    f"receiver_m_per_n is required with {nr} receiver(s) {list(names)}, got None"
                )
            receivers = np.zeros((nf, 0, nd), dtype=complex)
        else:
            receivers = _complex_array(self.receiver_m_per_n, "receiver_m_per_n", (nf, nr, nd))

        if not isinstance(self.attrs, Mapping):
            raise TypeError(f"attrs must be a mapping of str to str, got {type(self.attrs).__name__}")
        attrs = dict(self.attrs)
        for key, value in attrs.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise TypeError(f"attrs must map str to str, got {key!r}: {value!r}")

        for array in (frequency, distance, invert, xy, receivers):
            array.setflags(write=False)
        for name, value in (
            ("frequency_hz", frequency),
            ("distance_m", distance),
            ("invert_m_per_n", invert),
            ("receiver_names", names),
            ("receiver_xy_m", xy),
            ("receiver_m_per_n", receivers),
            ("attrs", attrs),
        ):
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ interpolation

    @property
    def max_distance_m(self) -> float:
        """Largest distance in the data (m); beyond it the receptances are zero."""
        return float(self.distance_m[-1])

    def invert_at(self, frequency_hz, distance_m) -> np.ndarray:
        """Invert receptance (m/N), interpolated linearly in frequency and distance.

        Parameters
        ----------
        frequency_hz : float or array_like
            Frequencies in Hz, inside ``[frequency_hz[0], frequency_hz[-1]]`` of the data.
        distance_m : float or array_like
            Longitudinal distances in m (``|distance_m|`` is used); zero beyond
            ``max_distance_m``.

        Returns
        -------
        numpy.ndarray of complex
            Shape ``np.shape(frequency_hz) + np.shape(distance_m)`` (an outer product), so that
            ``frf.invert_at(f, x[:, None] - x[None, :])`` is the ``(nf, n, n)`` pad-to-pad matrix.

        Raises
        ------
        ValueError
            If a frequency lies outside the data.
        """
        return self._interpolate(self.invert_m_per_n, frequency_hz, distance_m)

    def receiver_at(self, name: str, frequency_hz, distance_m) -> np.ndarray:
        """Receptance (m/N) at receiver ``name``, load at longitudinal distance ``distance_m``.

        Same interpolation, shapes and errors as :meth:`invert_at`.
        """
        if name not in self.receiver_names:
            raise ValueError(
                f"receiver {name!r} is not in this dataset; available: {list(self.receiver_names)}"
            )
        index = self.receiver_names.index(name)
        return self._interpolate(self.receiver_m_per_n[:, index, :], frequency_hz, distance_m)

    def _interpolate(self, table: np.ndarray, frequency_hz, distance_m) -> np.ndarray:
        frequency = np.asarray(frequency_hz, dtype=float)
        distance = np.abs(np.asarray(distance_m, dtype=float))
        if not np.all(np.isfinite(frequency)):
            raise ValueError(f"frequency_hz must be finite, got {frequency[~np.isfinite(frequency)][0]}")
        if not np.all(np.isfinite(distance)):
            raise ValueError(f"distance_m must be finite, got {distance[~np.isfinite(distance)][0]}")
        f_lo, f_hi = self.frequency_hz[0], self.frequency_hz[-1]
        outside = (frequency < f_lo * (1 - _FREQUENCY_RTOL)) | (frequency > f_hi * (1 + _FREQUENCY_RTOL))
        if np.any(outside):
            raise ValueError(
                f"frequency {frequency[outside].flat[0]} Hz is outside the soil FRF data "
                f"[{f_lo}, {f_hi}] Hz; the dataset is not extrapolated in frequency"
            )
        fi, fw = _bracket(self.frequency_hz, np.clip(frequency, f_lo, f_hi).ravel())
        inside = distance <= self.max_distance_m
        di, dw = _bracket(self.distance_m, np.where(inside, distance, 0.0).ravel())
        # Interpolate in frequency first (nq_f, nd), then in distance (nq_f, nq_d).
        fi1 = np.minimum(fi + 1, self.frequency_hz.size - 1)
        rows = (1 - fw)[:, None] * table[fi] + fw[:, None] * table[fi1]
        di1 = np.minimum(di + 1, self.distance_m.size - 1)
        values = (1 - dw) * rows[:, di] + dw * rows[:, di1]
        values = values * inside.ravel()
        return values.reshape(frequency.shape + distance.shape)

    # ------------------------------------------------------------------ netCDF

    def to_netcdf(self, path: str | Path, *, single_precision: bool = False) -> None:
        """Write the dataset to netCDF4/HDF5 (xarray, h5netcdf engine), attrs kept.

        ``single_precision=True`` stores the receptances as float32, compressed (zlib): half the
        size or less, at a relative rounding of 6e-8, far below the FEM's own error (a shipped
        dataset with many receivers); the checksum is that of the rounded values, which is what a
        reader gets back.
        """
        if single_precision:
            import dataclasses

            rounded = dataclasses.replace(
                self, invert_m_per_n=self.invert_m_per_n.astype(np.complex64).astype(complex),
                receiver_m_per_n=self.receiver_m_per_n.astype(np.complex64).astype(complex))
            return rounded._to_netcdf(path, single_precision=True)
        return self._to_netcdf(path, single_precision=False)

    def _to_netcdf(self, path, *, single_precision: bool) -> None:
        import xarray as xr

        dataset = xr.Dataset(
            {
                "invert_re": (("frequency_hz", "distance_m"), self.invert_m_per_n.real),
                "invert_im": (("frequency_hz", "distance_m"), self.invert_m_per_n.imag),
                "receiver_re": (("frequency_hz", "receiver", "distance_m"), self.receiver_m_per_n.real),
                "receiver_im": (("frequency_hz", "receiver", "distance_m"), self.receiver_m_per_n.imag),
                "receiver_x_m": (("receiver",), self.receiver_xy_m[:, 0]),
                "receiver_y_m": (("receiver",), self.receiver_xy_m[:, 1]),
            },
            coords={
                "frequency_hz": self.frequency_hz,
                "distance_m": self.distance_m,
                "receiver": np.array(self.receiver_names, dtype=object),
            },
            attrs={**self.attrs, _CHECKSUM_ATTR: self._digest()},
        )
        for name in ("invert_re", "invert_im", "receiver_re", "receiver_im"):
            dataset[name].attrs["units"] = "m/N"
        encoding = ({name: {"dtype": "float32", "zlib": True, "complevel": 4, "shuffle": True}
                     for name in ("invert_re", "invert_im", "receiver_re", "receiver_im")}
                    if single_precision else None)
        write_netcdf_bytes(path, dataset, engine="h5netcdf", encoding=encoding)
        logger.info("wrote soil FRF dataset %s (%d frequencies, %d distances, %d receivers)",
                    path, self.frequency_hz.size, self.distance_m.size, len(self.receiver_names))

    @classmethod
    def from_netcdf(cls, path: str | Path) -> SoilFRF:
        """Read a dataset written by :meth:`to_netcdf`.

        Raises
        ------
        CorruptFileError
            If the file does not open as such a dataset, or its arrays do not match the checksum
            stored with them.
        """
        import xarray as xr

        try:
            with xr.open_dataset(path, engine="h5netcdf") as dataset:
                dataset = dataset.load()
            names = tuple(str(n) for n in dataset["receiver"].values)
        except FileNotFoundError:
            raise
        except (OSError, ValueError, KeyError) as error:  # truncated or not an HDF5/netCDF file
            raise CorruptFileError(f"{path}: not a readable SoilFRF netCDF file ({error})") from None
        attrs = {str(k): str(v) for k, v in dataset.attrs.items()}
        expected = attrs.pop(_CHECKSUM_ATTR, None)
        frf = cls(
            frequency_hz=dataset["frequency_hz"].values,
            distance_m=dataset["distance_m"].values,
            invert_m_per_n=dataset["invert_re"].values + 1j * dataset["invert_im"].values,
            receiver_names=names,
            receiver_xy_m=np.stack(
                [dataset["receiver_x_m"].values, dataset["receiver_y_m"].values], axis=-1
            ).reshape(len(names), 2),
            receiver_m_per_n=(
                dataset["receiver_re"].transpose("frequency_hz", "receiver", "distance_m").values
                + 1j * dataset["receiver_im"].transpose("frequency_hz", "receiver", "distance_m").values
            ),
            attrs=attrs,
        )
        if expected is not None and frf._digest() != expected:
            raise CorruptFileError(f"{path}: the data do not match their SHA-256 checksum "
                                   f"({expected[:12]}...): the file is damaged")
        return frf

    def _digest(self) -> str:
        """SHA-256 of the arrays and receiver names (not of the attrs)."""
        return array_digest(self.frequency_hz, self.distance_m, self.invert_m_per_n,
                            np.array(self.receiver_names, dtype=str), self.receiver_xy_m,
                            self.receiver_m_per_n)

    # ------------------------------------------------------------------ CSV

    def to_csv(self, path: str | Path) -> None:
        """Write the invert receptances as the plain CSV (receivers and attrs are not kept), and
        its checksum as ``<path>.sha256``."""
        nf, nd = self.invert_m_per_n.shape
        table = np.column_stack(
            [
                np.repeat(self.frequency_hz, nd),
                np.tile(self.distance_m, nf),
                self.invert_m_per_n.real.ravel(),
                self.invert_m_per_n.imag.ravel(),
            ]
        )
        path = Path(path)
        with atomic_path(path) as temporary:
            np.savetxt(temporary, table, delimiter=",", header=",".join(CSV_HEADER), comments="", fmt="%.17g")
            digest = file_digest(temporary)
        sidecar = _sidecar(path)
        with atomic_path(sidecar) as temporary:
            temporary.write_text(f"{digest}  {path.name}\n")

    @classmethod
    def from_csv(cls, path: str | Path) -> SoilFRF:
        """Read the plain CSV ``frequency_hz,distance_m,receptance_re,receptance_im`` (m/N).

        Rows must be sorted by frequency, then by distance, without duplicates; distances
        must be >= 0, start at 0 and be the same for every frequency; no value may be NaN or
        infinite. Every violation raises ``ValueError`` naming the file, the line and the value;
        a file whose sidecar ``<path>.sha256`` does not match raises `CorruptFileError`.
        """
        path = Path(path)
        sidecar = _sidecar(path)
        if sidecar.exists():
            if file_digest(path) not in sidecar.read_text().split()[:1]:
                raise CorruptFileError(f"{path}: does not match its checksum {sidecar.name}: the file is "
                                       "damaged (or was edited: then delete the .sha256 file)")
        rows: list[tuple[float, float, float, float]] = []
        lines: list[int] = []
        with path.open(newline="") as stream:
            reader = csv.reader(stream)
            header = next(reader, None)
            if header is None or tuple(h.strip() for h in header) != CSV_HEADER:
                raise ValueError(
                    f"{path}: line 1 must be the header {','.join(CSV_HEADER)!r}, got "
                    f"{','.join(header) if header is not None else 'an empty file'!r}"
                )
            for record in reader:
                line = reader.line_num
                if not record or all(not cell.strip() for cell in record):
                    continue
                rows.append(_parse_csv_row(path, line, record))
                lines.append(line)
        if not rows:
            raise ValueError(f"{path}: no data rows after the header")
        _check_csv_order(path, rows, lines)

        table = np.array(rows)
        frequencies, starts = np.unique(table[:, 0], return_index=True)
        bounds = list(starts) + [len(rows)]
        distance = table[bounds[0]:bounds[1], 1]
        for k in range(frequencies.size):
            block = table[bounds[k]:bounds[k + 1], 1]
            if block.shape != distance.shape or np.any(block != distance):
                raise ValueError(
                    f"{path}: line {lines[bounds[k]]}: frequency {frequencies[k]} Hz has distances "
                    f"{_abbreviate(block)} m, but frequency {frequencies[0]} Hz has "
                    f"{_abbreviate(distance)} m; every frequency needs the same distance grid"
                )
        if distance[0] != 0.0:
            raise ValueError(
                f"{path}: line {lines[0]}: the distances must start at 0 m (the load point), "
                f"got {distance[0]} m"
            )
        receptance = (table[:, 2] + 1j * table[:, 3]).reshape(frequencies.size, distance.size)
        logger.info("read %s: %d frequencies x %d distances", path, frequencies.size, distance.size)
        return cls(frequency_hz=frequencies, distance_m=distance, invert_m_per_n=receptance,
                   attrs={"model": "csv", "source": str(path)})


_CHECKSUM_ATTR = "sha256"


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _parse_csv_row(path: Path, line: int, record: Sequence[str]) -> tuple[float, float, float, float]:
    if len(record) != len(CSV_HEADER):
        raise ValueError(
            f"{path}: line {line}: expected {len(CSV_HEADER)} values ({','.join(CSV_HEADER)}), "
            f"got {len(record)}: {','.join(record)!r}"
        )
    values = []
    for column, cell in zip(CSV_HEADER, record):
        try:
            value = float(cell)
        except ValueError:
            raise ValueError(f"{path}: line {line}: {column} is not a number: {cell!r}") from None
        if not math.isfinite(value):
            raise ValueError(f"{path}: line {line}: {column} must be finite, got {cell.strip()!r}")
        values.append(value)
    frequency, distance = values[0], values[1]
    if frequency <= 0:
        raise ValueError(f"{path}: line {line}: frequency_hz must be > 0 Hz, got {frequency} Hz")
    if distance < 0:
        raise ValueError(
            f"{path}: line {line}: distance_m must be >= 0 m (distance along the load line), "
            f"got {distance} m"
        )
    return tuple(values)  # type: ignore[return-value]


def _check_csv_order(path: Path, rows: list, lines: list[int]) -> None:
    for k in range(1, len(rows)):
        previous, current = rows[k - 1][:2], rows[k][:2]
        if current == previous:
            raise ValueError(
                f"{path}: line {lines[k]}: duplicate row, frequency_hz={current[0]} Hz and "
                f"distance_m={current[1]} m already on line {lines[k - 1]}"
            )
        if current < previous:
            raise ValueError(
                f"{path}: line {lines[k]}: rows must be sorted by frequency_hz then distance_m; "
                f"(frequency_hz={current[0]} Hz, distance_m={current[1]} m) follows "
                f"({previous[0]} Hz, {previous[1]} m) on line {lines[k - 1]}"
            )


def _abbreviate(values: np.ndarray) -> str:
    if values.size <= 6:
        return np.array2string(values, separator=", ")
    return f"[{values[0]}, {values[1]}, ..., {values[-1]}] ({values.size} values)"


# --------------------------------------------------------------------------- plausibility

#: Driving-point receptance of a tunnel invert that any soil or rock gives, m/N (largest over
#: frequency). Turin's 2.5D FEM invert: 3e-10 to 6e-10 m/N; the static point receptance of a
#: full space, 1 / (4 pi G a) over a 0.1 m footprint, spans 1e-10 m/N (rock, Vs = 2000 m/s) to
#: 4e-8 m/N (soft clay, Vs = 100 m/s). Outside PLAUSIBLE_WARN_M_PER_N a value is a warning,
#: outside PLAUSIBLE_REFUSE_M_PER_N an error naming the likely unit.
PLAUSIBLE_WARN_M_PER_N = (1e-12, 1e-7)
PLAUSIBLE_REFUSE_M_PER_N = (1e-14, 1e-6)
#: Largest distance of a soil FRF dataset accepted, m: the response of a pad hundreds of metres
#: away is nil, and the passage (and its cost) grows with the distance range. A larger value is
#: refused as a likely millimetre column.
MAX_DISTANCE_M = 1000.0
_UNITS = (("mm/N", 1e-3), ("um/N", 1e-6), ("nm/N", 1e-9), ("m/kN", 1e3), ("m/MN", 1e6))


#: Ratio of a tunnel invert's driving-point receptance to that of the analytic full space of
#: the site's first soil layer (same footprint): Turin's 2.5D FEM is 0.16-0.32 of it (the lining
#: stiffens the invert). Outside PLAUSIBLE_RATIO_WARN a warning; outside PLAUSIBLE_RATIO_REFUSE
#: an error naming the likely unit (mm/N gives about 240 for Turin, m/kN 2.4e-4).
PLAUSIBLE_RATIO_WARN = (1 / 30, 5.0)
PLAUSIBLE_RATIO_REFUSE = (1 / 300, 30.0)


def plausibility(soil: SoilFRF, *, source: str = "the soil FRF dataset",
                 reference_m_per_n=None) -> list[str]:
    """Check what physics allows of a user's soil FRFs; return warnings, raise on the implausible.

    * Passivity of the driving point: under ``exp(+i omega t)`` (docs/interfaces.md) the power
      a unit force puts in, ``0.5 Re(i omega H)``, is ``>= 0``, i.e. ``Im H(f, d = 0) <= 0``. A
      positive imaginary part at most frequencies is the other time convention (conjugate the
      FRF) or an active system: refused. At a few frequencies (noise in a measured FRF): a warning.
    * Magnitude of the driving point against `PLAUSIBLE_WARN_M_PER_N` and
      `PLAUSIBLE_REFUSE_M_PER_N`: a refusal names the unit that would bring it in range
      (mm/N, nm/N, ...).
    * With ``reference_m_per_n`` (the driving point of the analytic full space of the site's
      soil at the dataset's frequencies): the median ratio against `PLAUSIBLE_RATIO_WARN` and
      `PLAUSIBLE_RATIO_REFUSE`, which tells a unit mistake from a soft or stiff site.
    * Distances up to `MAX_DISTANCE_M`, else refused (a millimetre column).

    Parameters
    ----------
    soil : SoilFRF
    source : str
        Name of the file, for the messages.
    reference_m_per_n : array_like, shape (nf,), optional
        A reference driving-point receptance at ``soil.frequency_hz``, m/N.

    Returns
    -------
    list of str
        Warnings (the value may be legitimate).

    Raises
    ------
    ValueError
        An FRF no passive tunnel in soil can have, naming the value, the range and the fix.
    """
    notes: list[str] = []
    if soil.max_distance_m > MAX_DISTANCE_M:
        raise ValueError(f"{source}: distances reach {soil.max_distance_m:g} m, beyond the {MAX_DISTANCE_M:g} m "
                         f"a soil FRF may span (the response of a pad that far is nil and the passage would "
                         f"run for hours): is the distance column in mm? Give distance_m in metres "
                         f"(divide by 1000: {soil.max_distance_m / 1e3:g} m)")
    zero = int(np.argmin(np.abs(soil.distance_m)))
    driving = soil.invert_m_per_n[:, zero]
    peak = float(np.max(np.abs(driving)))
    low, high = PLAUSIBLE_REFUSE_M_PER_N
    if peak > 0 and not low <= peak <= high:
        unit = next((f"{name} (multiply by {factor:g} to get m/N)" for name, factor in _UNITS
                     if PLAUSIBLE_WARN_M_PER_N[0] <= peak * factor <= PLAUSIBLE_WARN_M_PER_N[1]), None)
        raise ValueError(f"{source}: the driving-point receptance (d = {soil.distance_m[zero]:g} m) reaches "
                         f"{peak:.3g} m/N, outside the {low:g}..{high:g} m/N a tunnel invert on any soil or rock "
                         "has" + (f": is it in {unit}?" if unit else ": check the unit (m/N)"))
    if peak > 0 and not PLAUSIBLE_WARN_M_PER_N[0] <= peak <= PLAUSIBLE_WARN_M_PER_N[1]:
        notes.append(f"{source}: the driving-point receptance reaches {peak:.3g} m/N, outside the usual "
                     f"{PLAUSIBLE_WARN_M_PER_N[0]:g}..{PLAUSIBLE_WARN_M_PER_N[1]:g} m/N of a tunnel invert: "
                     "check the unit (m/N) if the soil is not exceptional")
    if reference_m_per_n is not None and peak > 0:
        reference = np.abs(np.asarray(reference_m_per_n))
        ratio = float(np.median(np.abs(driving) / reference))
        low, high = PLAUSIBLE_RATIO_REFUSE
        what = (f"{source}: the driving-point receptance is {ratio:.3g} times that of the analytic full "
                f"space of the site's soil (median over frequency; a lined tunnel gives about 0.1-1)")
        if not low <= ratio <= high:
            unit = next((f"{name} (multiply by {factor:g} to get m/N)" for name, factor in _UNITS
                         if PLAUSIBLE_RATIO_WARN[0] <= ratio * factor <= PLAUSIBLE_RATIO_WARN[1]), None)
            raise ValueError(what + (f": is it in {unit}?" if unit else ": check the unit (m/N) and the soil "
                                     "of the site file"))
        if not PLAUSIBLE_RATIO_WARN[0] <= ratio <= PLAUSIBLE_RATIO_WARN[1]:
            notes.append(what + ": check the unit (m/N) unless the site is exceptional")
    tolerance = 1e-3 * np.abs(driving)
    active = driving.imag > tolerance
    if np.any(active):
        listed = _abbreviate(soil.frequency_hz[active])
        if active.mean() > 0.5:
            raise ValueError(f"{source}: the driving-point receptance has a positive imaginary part at "
                             f"{int(active.sum())} of {active.size} frequencies ({listed} Hz): under the "
                             "exp(+i omega t) convention a passive soil has Im H <= 0 there. Is the FRF in "
                             "the exp(-i omega t) convention? Then conjugate it (receptance_im -> "
                             "-receptance_im); otherwise the system is active")
        notes.append(f"{source}: the driving-point receptance is active (Im H > 0, power out of the soil) at "
                     f"{int(active.sum())} of {active.size} frequencies ({listed} Hz): noise in a measured "
                     "FRF, or check those frequencies")
    return notes
