"""The generation model: vehicle, roughness, rail on discrete pads, coupled wheel-rail-soil solve.

Conventions (``docs/physics.md``): time dependence ``exp(+i omega t)``, SI units, frequencies in
Hz, one-sided PSDs over Hz, vertical displacements and forces positive downward.

Soil FRF dataset (the contract with the soil models)
    SoilFRF                 invert and receiver receptances versus distance, per frequency
    stokes_soil_frf         analytic full-space soil, footprint-averaged, as a SoilFRF
    FullSpace, stokes_green, kelvin_green
                            the damped full space and its Green's tensors

Sub-models
    Vehicle, Train          4-DOF car (Table 1) and a train of cars with axle delays
    Rail, Pads              Euler-Bernoulli rail and its discrete pads
    beam_receptance, discrete_support_receptance
                            closed-form beam receptances, rail on rigid discrete pads
    SNCFRoughness, FRARoughness, TableRoughness, random_profile
                            rail-defect PSDs (eq. 6 and others) and seeded profiles

Coupled solve and spectra
    solve_coupled, CoupledResult, coupled_matrix
                            eq. 3 for m axles and n pads, batched over frequencies
    force_psd, response_psd, velocity_psd
                            eq. 4, eq. 5 (incoherent) and the coherent sum

Site file
    load_site               a TOML site file as a dict (every section)
    CouplingSite            its coupling sections as typed, frozen dataclasses
                            (``CouplingSite.from_file(path)``)

Prediction (``docs/api.md``)
    predict, PredictionResult
                            the whole chain for a site and a soil dataset, no files written;
                            ``result.to_dataset()`` (xarray) and ``result.metrics_frame()``
                            (pandas) give the results in one call each
    run_prediction          the same, writing data, figures and report.md to a folder
"""

from .coupled import CoupledResult, coupled_matrix, solve_coupled
from .greens import FullSpace, kelvin_green, stokes_green, stokes_soil_frf
from .prediction import PredictionResult, predict, run_prediction
from .psd import force_psd, response_psd, velocity_psd
from .rail import Pads, Rail, beam_receptance, discrete_support_receptance
from .roughness import FRARoughness, Roughness, SNCFRoughness, TableRoughness, random_profile
from .site import CouplingSite, Operation, Prediction, Receiver, load_site
from .soil_frf import SoilFRF
from .vehicle import Train, Vehicle

__all__ = [
    "CoupledResult", "coupled_matrix", "solve_coupled",
    "FullSpace", "kelvin_green", "stokes_green", "stokes_soil_frf",
    "PredictionResult", "predict", "run_prediction",
    "force_psd", "response_psd", "velocity_psd",
    "Pads", "Rail", "beam_receptance", "discrete_support_receptance",
    "FRARoughness", "Roughness", "SNCFRoughness", "TableRoughness", "random_profile",
    "CouplingSite", "Operation", "Prediction", "Receiver", "load_site",
    "SoilFRF",
    "Train", "Vehicle",
]
