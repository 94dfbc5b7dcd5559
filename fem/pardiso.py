"""Intel MKL PARDISO for complex symmetric sparse systems, through ctypes.

Why a wrapper of our own: the harmonic elastodynamic operator
``A(omega) = K + i omega C - omega**2 M`` is complex *symmetric* (``A == A.T``, not Hermitian).
PARDISO factors it as ``L D L^T`` (matrix type 6) from the upper triangle alone, which halves the
memory of a general LU. The Python bindings on PyPI do not cover this case here: ``pypardiso``
is real-only and ``pydiso`` needs Python >= 3.12. The `mkl` wheel ships ``libmkl_rt`` with the
plain C entry point ``pardiso``, so a hundred lines of ctypes are the smallest dependable path.

Usage follows PARDISO's phases: the symbolic analysis (ordering, phase 11) depends only on the
sparsity pattern, so it is done once per mesh; the numerical factorisation (phase 22) and the
solve (phase 33) run per frequency with new values on the same pattern::

    solver = PardisoComplexSymmetric(upper_triangle_csr)  # phase 11
    solver.factor(values_at_frequency)                     # phase 22
    x = solver.solve(rhs)                                  # phase 33
    solver.release()                                       # phase -1
"""

from __future__ import annotations

import ctypes
import glob
import logging
import os
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

__all__ = ["PardisoComplexSymmetric", "PardisoError", "load_mkl_rt", "pardiso_available"]

logger = logging.getLogger(__name__)

_MTYPE_COMPLEX_SYMMETRIC = 6

_ERRORS = {
    -1: "input inconsistent",
    -2: "not enough memory",
    -3: "reordering problem",
    -4: "zero pivot, numerical factorization or iterative refinement problem",
    -5: "unclassified (internal) error",
    -6: "reordering failed",
    -7: "diagonal matrix is singular",
    -8: "32-bit integer overflow problem",
    -9: "not enough memory for out-of-core",
    -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files",
}


class PardisoError(RuntimeError):
    """PARDISO returned a non-zero error code."""


_LIB: ctypes.CDLL | None = None
_LIB_ERROR: str | None = None


def load_mkl_rt() -> ctypes.CDLL:
    """Load ``libmkl_rt`` from the `mkl` wheel (``sys.prefix/lib``) or the loader path.

    Returns
    -------
    ctypes.CDLL
        The loaded library, with the ``pardiso`` prototype set.

    Raises
    ------
    OSError
        If no ``libmkl_rt`` can be loaded.
    """
    global _LIB, _LIB_ERROR
    if _LIB is not None:
        return _LIB
    if _LIB_ERROR is not None:
        raise OSError(_LIB_ERROR)
    candidates = []
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix, os.environ.get("CONDA_PREFIX", ""))):
        if prefix:
            candidates += sorted(glob.glob(str(Path(prefix) / "lib" / "libmkl_rt.so*")), reverse=True)
    candidates += ["libmkl_rt.so.3", "libmkl_rt.so.2", "libmkl_rt.so"]
    errors = []
    for name in candidates:
        try:
            lib = ctypes.CDLL(name)
        except OSError as exc:
            errors.append(f"{name}: {exc}")
            continue
        # MKL_INT is 32-bit: libmkl_rt defaults to the LP64 interface.
        p_int = ctypes.POINTER(ctypes.c_int32)
        lib.pardiso.restype = None
        lib.pardiso.argtypes = [
            ctypes.c_void_p,  # pt[64]
            p_int, p_int, p_int, p_int, p_int,  # maxfct, mnum, mtype, phase, n
            ctypes.c_void_p, p_int, p_int,  # a, ia, ja
            p_int, p_int, p_int, p_int,  # perm, nrhs, iparm, msglvl
            ctypes.c_void_p, ctypes.c_void_p, p_int,  # b, x, error
        ]
        logger.debug("loaded MKL from %s", name)
        _LIB = lib
        return lib
    _LIB_ERROR = "libmkl_rt could not be loaded (install the `mkl` wheel): " + "; ".join(errors)
    raise OSError(_LIB_ERROR)


def pardiso_available() -> bool:
    """Return True if MKL PARDISO can be loaded on this machine."""
    try:
        load_mkl_rt()
    except OSError:
        return False
    return True


class PardisoComplexSymmetric:
    """PARDISO ``L D L^T`` factorisation of a complex symmetric matrix, pattern fixed.

    Parameters
    ----------
    pattern : scipy.sparse matrix
        The **upper triangle** (diagonal included) of the matrix, any values; only its sparsity
        pattern is used by the symbolic analysis. Every diagonal entry must be stored.
    precision : {"double", "single"}, default: "double"
        ``"single"`` factors in complex64 and recovers double accuracy by iterative refinement,
        with about half the memory.
    refinement_steps : int, optional
        Iterative refinement steps in the solve phase. Default 0 in double precision (the
        residual is already ~1e-13, and a refinement step costs a solve and a product: measured
        4x slower solves; PARDISO still refines on its own when it had to perturb pivots) and 2 in
        single precision.

    Notes
    -----
    The ordering is METIS nested dissection (``iparm[1] = 2``), with the default 2x2 Bunch-
    Kaufman pivoting of symmetric indefinite matrices; the elastodynamic operator above its first
    resonance is indefinite, so pivoting matters. Zero-based indices (``iparm[34] = 1``).
    """

    def __init__(self, pattern: sp.spmatrix, *, precision: str = "double", refinement_steps: int | None = None):
        if precision not in ("double", "single"):
            raise ValueError(f"precision must be 'double' or 'single', got {precision!r}")
        if refinement_steps is None:
            refinement_steps = 0 if precision == "double" else 2
        if not isinstance(refinement_steps, (int, np.integer)) or refinement_steps < 0:
            raise ValueError(f"refinement_steps must be an integer >= 0, got {refinement_steps!r}")
        upper = sp.csr_matrix(pattern)
        n_rows, n_cols = upper.shape
        if n_rows != n_cols:
            raise ValueError(f"pattern must be square, got shape {upper.shape}")
        if sp.tril(upper, k=-1).nnz:
            raise ValueError("pattern must be an upper triangle (entries below the diagonal found)")
        upper.sort_indices()
        if np.any(np.diff(upper.indptr) == 0) or np.any(upper.indices[upper.indptr[:-1]] != np.arange(n_rows)):
            raise ValueError("pattern must store every diagonal entry (first entry of each row)")
        self._lib = load_mkl_rt()
        self.n = n_rows
        self.dtype = np.complex128 if precision == "double" else np.complex64
        self._ia = np.ascontiguousarray(upper.indptr, dtype=np.int32)
        self._ja = np.ascontiguousarray(upper.indices, dtype=np.int32)
        self.nnz = int(self._ja.size)
        self._values = np.zeros(self.nnz, dtype=self.dtype)
        self._pt = np.zeros(64, dtype=np.int64)  # opaque internal pointers
        self._iparm = np.zeros(64, dtype=np.int32)
        iparm = self._iparm
        iparm[0] = 1  # non-default values follow
        iparm[1] = 2  # METIS nested-dissection ordering
        iparm[7] = refinement_steps
        iparm[9] = 8 if precision == "double" else 6  # pivot perturbation 1e-8 / 1e-6
        iparm[10] = 0  # no scaling (symmetric indefinite default)
        iparm[12] = 0  # no weighted matching (default for symmetric)
        iparm[17] = -1  # report nnz in factors
        # Two-level parallel factorisation. With the classic one (0) PARDISO factored the Turin
        # 150 Hz band (411k dofs, P1) on one thread for more than 12 minutes; with this one it
        # took 227 s on both cores (CPU / wall 1.95). On the 60 Hz band (53k dofs) both use the
        # two cores, this one 5-10 % faster.
        iparm[23] = 1
        iparm[26] = 0
        iparm[27] = 0 if precision == "double" else 1
        iparm[34] = 1  # zero-based indices
        self._factored = False
        self._released = False
        self._call(11, self._values, None, None, 0)
        logger.debug(
            "PARDISO analysis: n=%d nnz=%d, factor nnz=%d, peak memory estimate %.0f MB",
            self.n, self.nnz, self.factor_nnz, self.peak_memory_estimate_bytes / 1e6,
        )

    @property
    def factor_nnz(self) -> int:
        """Number of non-zeros in the factor (known after the analysis)."""
        return int(self._iparm[17])

    @property
    def peak_memory_estimate_bytes(self) -> int:
        """PARDISO's estimate of its peak memory over analysis, factorisation and solve."""
        # iparm[14]: peak of the analysis; iparm[15]: permanent memory; iparm[16]: factorisation
        # and solve (all in KiB). The total peak is max(iparm[14], iparm[15] + iparm[16]).
        kib = max(int(self._iparm[14]), int(self._iparm[15]) + int(self._iparm[16]))
        return 1024 * kib

    def factor(self, values: np.ndarray) -> None:
        """Numerical factorisation for new values on the analysed pattern.

        Parameters
        ----------
        values : (nnz,) complex ndarray
            Values of the upper triangle, in the CSR order of the pattern.
        """
        values = np.asarray(values)
        if values.shape != (self.nnz,):
            raise ValueError(f"values must have shape ({self.nnz},), got {values.shape}")
        self._values[:] = values  # PARDISO keeps a pointer to the values: own the buffer
        self._call(22, self._values, None, None, 0)
        self._factored = True

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve with the current factorisation.

        Parameters
        ----------
        rhs : (n,) or (n, k) array
            Right-hand side(s).

        Returns
        -------
        ndarray, complex128
            The solution, same shape as ``rhs``.
        """
        if not self._factored:
            raise RuntimeError("factor() must be called before solve()")
        rhs = np.asarray(rhs)
        if rhs.shape[0] != self.n or rhs.ndim not in (1, 2):
            raise ValueError(f"rhs must have shape ({self.n},) or ({self.n}, k), got {rhs.shape}")
        nrhs = 1 if rhs.ndim == 1 else rhs.shape[1]
        # PARDISO stores several right-hand sides column after column (Fortran order).
        b = np.asfortranarray(rhs, dtype=self.dtype)
        x = np.zeros_like(b, order="F")
        self._call(33, self._values, b, x, nrhs)
        return x.astype(np.complex128, copy=False)

    def release(self) -> None:
        """Free PARDISO's internal memory (phase -1). Idempotent."""
        if not self._released and hasattr(self, "_pt"):
            self._call(-1, self._values, None, None, 0)
            self._released = True
            self._factored = False

    def __enter__(self) -> "PardisoComplexSymmetric":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self):  # pragma: no cover - depends on the garbage collector
        try:
            self.release()
        except Exception:
            pass

    def _call(self, phase: int, a: np.ndarray, b: np.ndarray | None, x: np.ndarray | None, nrhs: int) -> None:
        if self._released:
            raise RuntimeError("the PARDISO handle has been released")
        c_int = ctypes.c_int32
        error = c_int(0)
        dummy = np.zeros(1, dtype=self.dtype)
        b = dummy if b is None else b
        x = dummy if x is None else x
        p_int = ctypes.POINTER(c_int)
        self._lib.pardiso(
            self._pt.ctypes.data,
            ctypes.byref(c_int(1)), ctypes.byref(c_int(1)),
            ctypes.byref(c_int(_MTYPE_COMPLEX_SYMMETRIC)), ctypes.byref(c_int(phase)),
            ctypes.byref(c_int(self.n)),
            a.ctypes.data, self._ia.ctypes.data_as(p_int), self._ja.ctypes.data_as(p_int),
            None, ctypes.byref(c_int(max(nrhs, 1))), self._iparm.ctypes.data_as(p_int),
            ctypes.byref(c_int(0)),
            b.ctypes.data, x.ctypes.data, ctypes.byref(error),
        )
        if error.value != 0:
            message = _ERRORS.get(error.value, "unknown error")
            raise PardisoError(f"PARDISO phase {phase} failed with error {error.value}: {message}")
