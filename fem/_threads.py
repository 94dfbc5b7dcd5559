"""Thread limits for small dense products beside (or instead of) threaded sparse factorisations.

The 2.5D section systems have 10-25k unknowns and the reduced-basis products of both sweeps are
matrix-vector sized; threaded BLAS gains nothing there and, on a busy machine, loses a great deal
(measured on the shared 2-core machine: a 40 x 8000 complex matrix-vector product took 35 ms with
two OpenBLAS threads and 0.65 ms with one). Worse, idle OpenBLAS threads spin for a while after
each call and take the cores from the MKL threads of the PARDISO solves that follow: in the 3D
reduced sweep (`fem.fem3d.reduced`) limiting OpenBLAS alone to one thread took the Turin 60 Hz P1
sweep's factorisations and solves from 12.2 s to 8.0 s. Parallelism comes instead from MKL inside
PARDISO, and from Dask worker processes.

``threadpoolctl`` does this when it is installed; without it, the OpenBLAS libraries loaded in
the process are found in ``/proc/self/maps`` and limited through their own
``*_set_num_threads`` entry points, and MKL (PARDISO) through ``MKL_Set_Num_Threads_Local``.
Where neither is possible the limit is skipped with a log message: results do not change, only
speed.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging

__all__ = ["limited_threads"]

logger = logging.getLogger(__name__)

_OPENBLAS_ENTRY_POINTS = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _openblas_controls() -> list[tuple]:
    try:
        with open("/proc/self/maps") as handle:
            paths = {line.split()[-1] for line in handle if "openblas" in line.lower()}
    except OSError:
        return []
    controls = []
    for path in sorted(p for p in paths if p.startswith("/")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _OPENBLAS_ENTRY_POINTS:
            if hasattr(lib, get) and hasattr(lib, put):
                getter, setter = getattr(lib, get), getattr(lib, put)
                getter.restype = ctypes.c_int
                setter.argtypes = [ctypes.c_int]
                controls.append((getter, setter))
                break
    return controls


@contextlib.contextmanager
def limited_threads(count: int | None, *, mkl: bool = True):
    """Run the body with at most ``count`` BLAS threads, and MKL threads if ``mkl`` (``None``: no change)."""
    if count is None:
        yield
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        threadpool_limits = None
    if threadpool_limits is not None:
        with threadpool_limits(limits=count if mkl else {"openblas": count}):
            yield
        return
    controls = _openblas_controls()
    previous = [getter() for getter, _ in controls]
    for _, setter in controls:
        setter(count)
    library = None
    try:
        if mkl:
            from fem.pardiso import load_mkl_rt

            library = load_mkl_rt()
            library.MKL_Set_Num_Threads_Local.restype = ctypes.c_int
            mkl_previous = library.MKL_Set_Num_Threads_Local(ctypes.c_int(count))
    except Exception:  # MKL absent or without the entry point: PARDISO keeps its threads
        library = None
    if not controls:
        logger.info("no OpenBLAS found to limit to %d thread(s); continuing unlimited", count)
    try:
        yield
    finally:
        for (_, setter), value in zip(controls, previous):
            setter(value)
        if library is not None:
            library.MKL_Set_Num_Threads_Local(ctypes.c_int(mkl_previous))
