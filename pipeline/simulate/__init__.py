"""Simulate stage: gear-pair geometry, mesh stiffness, faults, dynamics, datasets."""
from ._demo import demo_signals
from ._dynamics import (
    MODELS,
    Case,
    DriveTrain,
    GearVibration,
    natural_frequencies,
    simulate_gear_vibration,
    simulate_reference,
)
from ._faults import FAULT_TYPES, RootCrack, Spall, TipRelief, ToothChip, make_fault, max_crack_depth
from ._generator import default_config, generate_batch, generate_dataset, load_config
from ._geometry import GearPair
from ._mesh_stiffness import (
    fit_fourier_series,
    fourier_series,
    hertzian_stiffness,
    mesh_stiffness,
    mesh_tables,
    rectangular_mesh_stiffness,
    single_double_stiffness,
    tooth_pair_stiffness,
)
from ._tooth_errors import ToothErrors
from ._profiles import Constant, Ramp, SineRipple, Tabulated, profile_from_dict
from ._tribology import Lubricant, squeeze_film_damping, xu_friction_coefficient
from ._twin import simulate_gfd_twin

__all__ = [
    "GearPair",
    "RootCrack",
    "Spall",
    "ToothChip",
    "TipRelief",
    "ToothErrors",
    "FAULT_TYPES",
    "make_fault",
    "max_crack_depth",
    "hertzian_stiffness",
    "tooth_pair_stiffness",
    "mesh_stiffness",
    "mesh_tables",
    "rectangular_mesh_stiffness",
    "single_double_stiffness",
    "fit_fourier_series",
    "fourier_series",
    "Constant",
    "Ramp",
    "SineRipple",
    "Tabulated",
    "profile_from_dict",
    "MODELS",
    "Case",
    "DriveTrain",
    "Lubricant",
    "natural_frequencies",
    "xu_friction_coefficient",
    "squeeze_film_damping",
    "GearVibration",
    "simulate_gear_vibration",
    "simulate_reference",
    "demo_signals",
    "default_config",
    "load_config",
    "generate_batch",
    "generate_dataset",
    "simulate_gfd_twin",
]
