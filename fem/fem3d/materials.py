"""Isotropic linear elastic materials of the tunnel domain.

A material is fixed by its density, shear-wave speed and Poisson ratio (the quantities a site
investigation gives for soils); the Lame constants follow as ``mu = rho Vs**2`` and
``lambda = 2 mu nu / (1 - 2 nu)``, the P-wave speed as ``Vp = Vs sqrt(2 (1 - nu) / (1 - 2 nu))``.
The damping ratio ``xi`` is the material's target; how it enters the operator (Rayleigh or
hysteretic) is decided in `fem.damping`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validation import check_positive, check_range

__all__ = ["ElasticMaterial", "as_elastic_material"]


@dataclass(frozen=True)
class ElasticMaterial:
    """Isotropic elastic material.

    Parameters
    ----------
    density_kg_m3 : float
        Mass density, > 0 kg/m^3.
    shear_wave_speed_m_s : float
        Shear-wave speed ``Vs``, > 0 m/s.
    poisson_ratio : float
        Poisson ratio in (-1, 0.5).
    damping_ratio : float, default: 0.0
        Target material damping ratio ``xi`` in [0, 1).
    name : str, default: ""
        Label used in logs and reports.
    """

    density_kg_m3: float
    shear_wave_speed_m_s: float
    poisson_ratio: float
    damping_ratio: float = 0.0
    name: str = ""

    def __post_init__(self):
        check_positive("density_kg_m3", self.density_kg_m3, unit="kg/m^3")
        check_positive("shear_wave_speed_m_s", self.shear_wave_speed_m_s, unit="m/s")
        check_range("poisson_ratio", self.poisson_ratio, low=-1.0, high=0.5, low_open=True, high_open=True)
        check_range("damping_ratio", self.damping_ratio, low=0.0, high=1.0, high_open=True)

    @classmethod
    def from_youngs_modulus(cls, *, youngs_modulus_pa: float, poisson_ratio: float, density_kg_m3: float,
                            damping_ratio: float = 0.0, name: str = "") -> "ElasticMaterial":
        """Build from Young's modulus (Pa), Poisson ratio and density (kg/m^3)."""
        check_positive("youngs_modulus_pa", youngs_modulus_pa, unit="Pa")
        check_range("poisson_ratio", poisson_ratio, low=-1.0, high=0.5, low_open=True, high_open=True)
        check_positive("density_kg_m3", density_kg_m3, unit="kg/m^3")
        shear_modulus = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
        return cls(density_kg_m3=density_kg_m3, shear_wave_speed_m_s=math.sqrt(shear_modulus / density_kg_m3),
                   poisson_ratio=poisson_ratio, damping_ratio=damping_ratio, name=name)

    @property
    def shear_modulus_pa(self) -> float:
        """Shear modulus ``mu = rho Vs**2`` (Pa)."""
        return self.density_kg_m3 * self.shear_wave_speed_m_s**2

    @property
    def lame_lambda_pa(self) -> float:
        """First Lame constant ``lambda = 2 mu nu / (1 - 2 nu)`` (Pa)."""
        return 2.0 * self.shear_modulus_pa * self.poisson_ratio / (1.0 - 2.0 * self.poisson_ratio)

    @property
    def youngs_modulus_pa(self) -> float:
        """Young's modulus ``E = 2 mu (1 + nu)`` (Pa)."""
        return 2.0 * self.shear_modulus_pa * (1.0 + self.poisson_ratio)

    @property
    def pressure_wave_speed_m_s(self) -> float:
        """P-wave speed ``Vp = sqrt((lambda + 2 mu) / rho)`` (m/s)."""
        return math.sqrt((self.lame_lambda_pa + 2.0 * self.shear_modulus_pa) / self.density_kg_m3)


def as_elastic_material(material) -> ElasticMaterial:
    """Convert a material description to `ElasticMaterial`.

    Accepts an `ElasticMaterial`, or any object (such as the mesh package's material records)
    with ``density_kg_m3``, ``poisson_ratio``, ``damping_ratio`` and either
    ``shear_wave_speed_m_s`` or ``youngs_modulus_pa``.

    Raises
    ------
    TypeError
        If the object has neither a shear-wave speed nor a Young's modulus.
    """
    if isinstance(material, ElasticMaterial):
        return material
    get = (lambda key: material.get(key)) if isinstance(material, dict) else (lambda key: getattr(material, key, None))
    common = dict(poisson_ratio=get("poisson_ratio"), density_kg_m3=get("density_kg_m3"),
                  damping_ratio=get("damping_ratio") or 0.0, name=str(get("name") or ""))
    if get("shear_wave_speed_m_s") is not None:
        return ElasticMaterial(shear_wave_speed_m_s=get("shear_wave_speed_m_s"), **common)
    if get("youngs_modulus_pa") is not None:
        return ElasticMaterial.from_youngs_modulus(youngs_modulus_pa=get("youngs_modulus_pa"), **common)
    raise TypeError(
        f"material {material!r} needs density_kg_m3, poisson_ratio and shear_wave_speed_m_s or youngs_modulus_pa"
    )
