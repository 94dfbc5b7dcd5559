"""The 2.5D sweep's estimate and memory guard (issue 17): the unknowns of a band are predicted
from its size function without meshing, and a sweep that would not fit is refused before any
band starts."""

import time
from pathlib import Path

import numpy as np
import pytest

from coupling import load_site
from fem.fem25d import Fem25dSettings, SectionModel, compute_section_frf
from fem.fem25d.cost import band_dofs, estimate_sweep
from fem.memory import InsufficientMemoryError

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def turin():
    return SectionModel.from_site(load_site(REPO / "sites" / "turin.toml"))


@pytest.mark.parametrize("upper_hz", [60.0, 300.0])
def test_estimated_unknowns_match_the_meshed_band(turin, upper_hz):
    from fem.fem25d.frf import _materials, element_size_function, section_geometry
    from fem.fem25d.operators import assemble_operators
    from fem.fem25d.pml import PerfectlyMatchedLayer
    from mesh.section import build_section

    settings = Fem25dSettings()
    geometry = section_geometry(turin, settings)
    section = build_section(geometry, element_size_function(turin, settings, upper_hz))
    pml = PerfectlyMatchedLayer(geometry.half_width_m, geometry.bottom_y_m, geometry.top_y_m,
                                geometry.pml_thickness_m, 10.0)
    meshed = assemble_operators(section, _materials(turin, geometry), turin, pml, order=2).n_dofs
    # 8.5 % high at 300 Hz on the half-space section of the surface default (Gmsh fills the wide soft
    # top layer a little coarser than the grid estimate); within 8 % at 60 Hz
    assert band_dofs(turin, settings, upper_hz) == pytest.approx(meshed, rel=0.1)


def test_a_sweep_that_would_not_fit_is_refused_before_any_band_starts(turin):
    settings = Fem25dSettings(band_upper_edges_hz=(300.0, 3000.0))
    started = time.perf_counter()
    with pytest.raises(InsufficientMemoryError, match=r"2.5D band 3000-3000 Hz .* needs about .* GB.*is it in Hz"):
        compute_section_frf(turin, [3000.0], settings=settings, progress=False, memory_limit_bytes=4e9)
    assert time.perf_counter() - started < 30  # refused from the estimate, not after meshing


def test_the_estimate_grows_with_frequency_and_spreads_bands_over_workers(turin):
    settings = Fem25dSettings()
    frequency = np.arange(1.0, 301.0)
    one, two = estimate_sweep(turin, frequency, settings, workers=1), estimate_sweep(turin, frequency, settings,
                                                                                      workers=2)
    dofs = [b.dofs for b in one.bands]
    assert dofs[-1] > 1.5 * dofs[0] and all(b >= 0.9 * a for a, b in zip(dofs, dofs[1:]))
    total = sum(b.seconds for b in one.bands)
    assert one.seconds == pytest.approx(total) and total / 2 <= two.seconds < 0.6 * total
    assert "300 frequencies in 14 bands" in two.summary()
