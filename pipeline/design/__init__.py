"""Design stage: tip-relief optimisation, backlash nonlinear dynamics, modal correction, dynamic reliability.

The model side of the method paper (seed 000, sections 4-5): the loaded
transmission error and its optimisation by tip relief (Table 5, Fig. 8), the
bifurcation and Lyapunov analysis of the backlash oscillator (Fig. 11), the
sensitivity of natural frequencies and the correction of stiffness
parameters (eq. 11-13, Tables 3-4, 6), and Monte Carlo reliability against
resonance (Fig. 13).  Built on :mod:`gearpipe.simulate`.
"""
from ._backlash import BacklashOscillator, bifurcation, count_poincare_points, lyapunov_max
from ._modes import (Correction, LumpedModel, correct_model, gear_train_model, modal_sensitivity, natural_frequencies,
                     particle_swarm)
from ._relief import ReliefOptimum, optimise_relief
from ._reliability import Reliability, dynamic_reliability, monte_carlo_reliability
from ._transmission_error import PairRelief, seed_pair, te_fluctuation, te_step_ratio, transmission_error

__all__ = [
    "PairRelief",
    "seed_pair",
    "transmission_error",
    "te_fluctuation",
    "te_step_ratio",
    "ReliefOptimum",
    "optimise_relief",
    "BacklashOscillator",
    "bifurcation",
    "lyapunov_max",
    "count_poincare_points",
    "LumpedModel",
    "gear_train_model",
    "natural_frequencies",
    "modal_sensitivity",
    "Correction",
    "correct_model",
    "particle_swarm",
    "Reliability",
    "monte_carlo_reliability",
    "dynamic_reliability",
]
