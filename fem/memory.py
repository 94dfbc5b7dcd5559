"""Memory of a band's solve, estimated before it starts, and the guard that refuses what won't fit.

A 3D frequency solve that runs out of memory dies in the middle of a factorisation, after the
meshing and assembly were paid for. The guard estimates the peak first and refuses, naming the
estimate, the limit and the settings that change them.

**Model** (measured here on the Turin 60 Hz band: 766,841 P1 tetrahedra, 412,135 free dofs):

* everything but the factor -- mesh, operators ``K M C``, constraints, observation rows, the
  Python heap -- peaked at 5.86 GB resident after assembly and the PARDISO analysis:
  `BYTES_PER_DOF` = 14 kB per free dof, linear in the dofs (all of it is sparse and local);
* PARDISO's own peak estimate after the analysis (``iparm[15..17]``) was 6.35 GB; the factor of
  a 3D nested-dissection ordering grows as ``n^(4/3)``, so `pardiso_bytes` scales that
  measurement by ``(n / 412135)^(4/3)``, and halves it in single precision (docs/fem.md, Solvers);
* AMG-GMRES keeps the complex matrix and a smoothed-aggregation hierarchy: ``AMG_BYTES_PER_DOF``
  (2 kB per dof: about 43 nonzeros per row at 20 bytes, times the hierarchy's 1.5 and GMRES's
  restart vectors);
* P2, measured on Turin's 61-150 Hz band (P2, 5 m PML, reduced sweep, 210,413 free dofs): the
  process peaked at 8.54 GB (``/usr/bin/time -v``), of which PARDISO's own estimate after the
  analysis was 3.90 GB, 1.5 times the P1 formula's ``n^(4/3)`` at those dofs
  (`P2_FACTOR_RATIO`); the rest, 22 kB per dof with the PML and the reduced basis, gives
  everything but the factor per dof as `P2_BYTES_PER_DOF_RATIO` = 0.8 of P1's with the PML's ratio
  below (a P2 dof has fewer elements and mesh nodes behind it than a P1 dof). The model then
  says 10.4 GB for that band, 1.2x the measured peak; on the 1-60 Hz band at Gmsh's 0.57 of the
  bound (192k dofs) it says 9.3 GB against 6.9 GB measured;
* a PML (``[model] absorbing = "pml"``) makes ``K, M, K_xi, M_xi`` complex (`fem.fem3d.assembly`), where
  the graded zone's are real; the factor is complex either way (``A(omega)`` is). Everything but
  the factor is taken as `PML_BYTES_PER_DOF_RATIO` = 2 times the graded zone's, an upper bound,
  not a band's measured peak: the four matrices' data are exactly twice the bytes, and the mesh,
  the index arrays and the constraints do not grow. On one small mesh (354 P1 dofs, Python-side
  peak of assembly and one solve under ``tracemalloc``) the PML's peak was 1.87x the graded
  zone's and its matrix data 2.00x; a band's ``/usr/bin/time -v`` peak, PML against graded on the
  same dofs, is not measured yet;
* the reduced sweep (``[fem] sweep = "reduced"``, the default) adds its basis and temporaries,
  `fem.fem3d.reduced.memory_bytes_per_dof` (an upper bound: 8.4 kB per dof with the defaults, for a
  basis of 220 vectors; the Turin 60 Hz P1 band, 77 vectors, peaked at 1.29 GiB with it against
  1.04 GiB per frequency).

The memory limit is, in order: the ``memory_limit_bytes`` argument, the environment variable
``METROVIB_MEMORY_LIMIT_GB``, or 80 % of the memory available now (``MemAvailable``).
"""

from __future__ import annotations

import math
import os

from mesh.params import ABSORBING_KINDS

from ._validation import check_choice, check_positive
from .fem3d.solvers import SOLVERS, available_memory_bytes

__all__ = ["BYTES_PER_DOF", "AMG_BYTES_PER_DOF", "PML_BYTES_PER_DOF_RATIO", "P2_BYTES_PER_DOF_RATIO", "P2_FACTOR_RATIO", "InsufficientMemoryError", "memory_limit_bytes",
           "dofs_from_nodes", "pardiso_bytes", "solve_memory_bytes", "check_memory", "band_fix_advice"]

BYTES_PER_DOF = 14e3
AMG_BYTES_PER_DOF = 2e3
#: `BYTES_PER_DOF` with a PML over the graded zone's (module docstring: measured).
PML_BYTES_PER_DOF_RATIO = 2.0
#: P2's `BYTES_PER_DOF` over P1's, and its PARDISO factor over the P1 formula at the same dofs
#: (module docstring: measured). `AMG_BYTES_PER_DOF` takes the same P2 ratio, not measured for AMG.
P2_BYTES_PER_DOF_RATIO = 0.8
P2_FACTOR_RATIO = 1.5
_PARDISO_DOFS, _PARDISO_BYTES = 412_135, 6.35e9
#: P2 nodes per corner node of a tetrahedral mesh (corner nodes plus edges; E ~ V + T ~ 6.4 V).
P2_NODES_PER_VERTEX = 7.4
ENVIRONMENT_VARIABLE = "METROVIB_MEMORY_LIMIT_GB"


class InsufficientMemoryError(ValueError):
    """A solve whose estimated memory exceeds the limit (raised before it starts)."""


def memory_limit_bytes(memory_limit_bytes: float | None = None) -> float:
    """The limit in force, bytes (see the module docstring)."""
    if memory_limit_bytes is not None:
        return check_positive("memory_limit_bytes", memory_limit_bytes, unit="bytes")
    text = os.environ.get(ENVIRONMENT_VARIABLE)
    if text:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{ENVIRONMENT_VARIABLE} must be a number of GB, got {text!r}") from None
        return 1e9 * check_positive(ENVIRONMENT_VARIABLE, value, unit="GB")
    return 0.8 * available_memory_bytes()


def dofs_from_nodes(nodes: float, *, order: int = 1) -> int:
    """Displacement dofs (3 per node) of a P1 or P2 basis on a mesh of ``nodes`` corner nodes."""
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    return int(3 * nodes * (1 if order == 1 else P2_NODES_PER_VERTEX))


def pardiso_bytes(dofs: float, *, precision: str = "double", order: int = 1) -> float:
    """Estimated PARDISO peak for ``dofs`` unknowns, bytes."""
    check_choice("precision", precision, ("double", "single"))
    scale = (dofs / _PARDISO_DOFS) ** (4.0 / 3.0) * (P2_FACTOR_RATIO if order == 2 else 1.0)
    return _PARDISO_BYTES * scale * (0.5 if precision == "single" else 1.0)


def solve_memory_bytes(dofs: float, *, solver: str = "auto", precision: str = "double", order: int = 1,
                       limit_bytes: float | None = None, sweep: str = "per_frequency",
                       absorbing: str = "graded") -> tuple[str, float]:
    """``(solver that would run, estimated peak bytes)`` of one band's solve.

    ``"auto"`` follows `fem.fem3d.solvers.make_solver`: PARDISO if it fits within the limit, else AMG.
    SuperLU is given PARDISO's estimate (its fill with a minimum-degree ordering is no smaller).
    ``sweep = "reduced"`` adds the reduced basis (`fem.fem3d.reduced.memory_bytes_per_dof`).
    ``absorbing = "pml"`` (``[model] absorbing``) scales the part outside the factor by
    `PML_BYTES_PER_DOF_RATIO` (complex operators).
    """
    from .fem3d.reduced import SWEEPS, memory_bytes_per_dof

    check_choice("solver", solver, SOLVERS)
    check_choice("sweep", sweep, SWEEPS)
    check_choice("absorbing", absorbing, ABSORBING_KINDS)
    p2 = P2_BYTES_PER_DOF_RATIO if order == 2 else 1.0
    per_dof = (BYTES_PER_DOF * p2 * (PML_BYTES_PER_DOF_RATIO if absorbing == "pml" else 1.0)
               + (memory_bytes_per_dof() if sweep == "reduced" else 0.0))
    base = per_dof * dofs
    direct = base + pardiso_bytes(dofs, precision=precision, order=order)
    iterative = base + AMG_BYTES_PER_DOF * p2 * dofs
    if solver == "auto":
        limit = memory_limit_bytes(limit_bytes)
        return ("pardiso", direct) if direct <= limit else ("amg", iterative)
    return solver, iterative if solver == "amg" else direct


def check_memory(what: str, required_bytes: float, *, limit_bytes: float | None = None,
                 change: str = "") -> None:
    """Raise `InsufficientMemoryError` if ``required_bytes`` exceeds the limit.

    Parameters
    ----------
    what : str
        What would run, for the message (e.g. ``"band <= 300 Hz: 2,737,215 dofs, PARDISO"``).
    required_bytes : float
        Its estimated peak, bytes.
    limit_bytes : float, optional
        The limit (default `memory_limit_bytes`).
    change : str
        The settings that would make it fit, for the message.
    """
    limit = memory_limit_bytes(limit_bytes)
    if not math.isfinite(required_bytes) or required_bytes > limit:
        raise InsufficientMemoryError(
            f"{what} needs about {required_bytes / 1e9:.1f} GB, more than the memory limit of "
            f"{limit / 1e9:.1f} GB (--memory-limit-gb in the scripts, {ENVIRONMENT_VARIABLE}; default 80 % "
            "of the memory available now)" + (f"; {change}" if change else ""))


def band_fix_advice(required_bytes: float) -> str:
    """The three ways out for a 3D band that does not fit, for a refusal message.

    A worker whose memory is at least the estimate (rounded up to whole GB) and that declares it to
    the scheduler (`fem.fem3d.parallel` routes each band by its ``MEMORY`` resource), the 2.5D section
    model, which needs a fraction of the 3D model's memory, or a lower top frequency.
    """
    gigabytes = max(1, math.ceil(required_bytes / 1e9))
    return (f"run it on a Dask worker with at least {gigabytes} GB that declares it "
            f"(dask worker SCHEDULER --nthreads 1 --memory-limit {gigabytes}GB --resources MEMORY={gigabytes}e9), "
            "or set [fem] model = \"fem2.5d\" (the 2.5D section model), or lower fem.frequency_max_hz "
            "and fem.bands_hz")
