"""The 3D quarter model: harmonic elastodynamics of the tunnel and soil with scikit-fem.

``(K + i omega C - omega**2 M) u = f`` on vector tetrahedra (P1 or P2), assembled once per band
mesh, solved for a chunk of frequencies at a time, observed as the soil FRF dataset
``coupling.soil_frf.SoilFRF`` (``docs/fem.md``). What it shares with the 2.5D model of
`fem.fem25d` (damping, the ``[fem]`` settings, the memory guard, PARDISO, thread limits) is at
`fem`.

Public API
----------
compute_soil_frf      the band-by-band sweep of a site file, cached and resumable (`fem.fem3d.sweep`)
HarmonicModel         one mesh ready to solve: properties, operators, constraints, solver
ElasticMaterial       isotropic material from density, Vs, Poisson ratio, damping ratio
assemble_operators    K, M, K_xi, M_xi on one shared pattern, in chunks of elements
HarmonicProblem       the constrained system A(omega) of one mesh
make_solver           "auto" | "pardiso" | "amg" | "superlu"
footprint_load, point_load                    load vectors
invert_operator, receiver_operator, point_operator   FRF observation matrices
run_stokes, StokesCase                        the full-space check against Stokes' solution

Modules: ``materials``, ``assembly`` (operators), ``harmonic`` (constraints, ``A(omega)``),
``solvers``, ``reduced`` (the reduced frequency sweep), ``loads``, ``frf`` (observation rows),
``model`` (one mesh ready to solve), ``parallel`` (chunks, Dask tasks, checkpoints), ``sweep``
(bands, cache, resumption), ``view`` (the response field for ParaView), ``validation`` (Stokes).
"""

from .assembly import assemble_operators
from .frf import invert_operator, point_operator, receiver_operator
from .harmonic import HarmonicProblem
from .loads import footprint_load, point_load
from .materials import ElasticMaterial
from .model import HarmonicModel
from .solvers import make_solver
from .sweep import compute_soil_frf
from .validation import StokesCase, run_stokes

__all__ = [
    "compute_soil_frf", "HarmonicModel", "ElasticMaterial", "assemble_operators", "HarmonicProblem",
    "make_solver", "footprint_load", "point_load", "invert_operator", "receiver_operator",
    "point_operator", "run_stokes", "StokesCase",
]
