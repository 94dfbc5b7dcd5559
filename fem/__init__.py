"""The soil models of the tunnel and what they share.

Two models produce the soil FRF dataset ``coupling.soil_frf.SoilFRF``: the paper's 3D quarter
model, `fem.fem3d` (``docs/fem.md``), and the 2.5D cross-section model, `fem.fem25d`
(``docs/fem25d.md``). The site file's ``[fem] model`` chooses; `fem.soil_model` dispatches,
hashes the request and caches. The modules at this level serve both: ``settings`` (the ``[fem]``
section), ``soil_model``, ``site_check`` (the whole site checked before any work), ``memory``
(the memory guard), ``damping``, ``pardiso`` (MKL PARDISO through ctypes), ``_threads`` (BLAS
thread limits), ``plots`` (figures that compare the models) and ``_validation``.

Public API
----------
FemSettings           the site file's ``[fem]`` section
DampingModel          Rayleigh or hysteretic damping, graded into the absorbing zone
and the public names of `fem.fem3d` (``compute_soil_frf``, ``HarmonicModel``, ...), re-exported.
"""

from .damping import DampingModel
from .fem3d import (ElasticMaterial, HarmonicModel, HarmonicProblem, StokesCase, assemble_operators,
                    compute_soil_frf, footprint_load, invert_operator, make_solver, point_load, point_operator,
                    receiver_operator, run_stokes)
from .settings import FemSettings

__all__ = [
    "compute_soil_frf", "HarmonicModel", "FemSettings", "DampingModel", "ElasticMaterial",
    "assemble_operators", "HarmonicProblem", "make_solver", "footprint_load", "point_load",
    "invert_operator", "receiver_operator", "point_operator", "run_stokes", "StokesCase",
]
