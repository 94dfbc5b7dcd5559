"""2.5D soil and tunnel FRFs: a cross-section FEM in the axial wavenumber domain.

For a tunnel whose geometry does not change along its axis ``z``, the Fourier transform along
``z`` turns the 3D harmonic problem into one 2D cross-section problem per axial wavenumber
``k``; an inverse cosine transform gives the response at every longitudinal distance. The
physics, the choices and the measured accuracy and cost are in ``docs/fem25d.md``.

Public API
----------
compute_soil_frf
    The FRF dataset (:class:`coupling.soil_frf.SoilFRF`) of a site file, 2.5D.
compute_section_frf, SectionFRF
    The same for a :class:`SectionModel` built in code (e.g. the no-tunnel full space).
SectionModel, Material, Receiver
    The physical model of the section.
Fem25dSettings, WavenumberSampling
    Numerical settings: mesh, PML, bands, wavenumbers, solver, distances.

Modules: ``model`` (materials and geometry from the site), ``settings``, ``pml`` (coordinate
stretching), ``operators`` (assembly of ``K0 + k K1 + k^2 K2 - w^2 M``), ``wavenumbers``
(sampling and the Filon cosine transform), ``solvers`` (PARDISO / SuperLU with the analysis
reused), ``frf`` (the sweep), ``field`` (the response over the section for ParaView:
``section_field``, ``write_section_field``).
"""

from .frf import SectionFRF, compute_section_frf, compute_soil_frf
from .model import Material, Receiver, SectionModel
from .settings import Fem25dSettings
from .wavenumbers import WavenumberSampling

__all__ = [
    "Fem25dSettings",
    "Material",
    "Receiver",
    "SectionFRF",
    "SectionModel",
    "WavenumberSampling",
    "compute_section_frf",
    "compute_soil_frf",
]
