"""Tip-relief optimisation: amount, length and shape on pinion and gear (seed paper Table 5, Fig. 8).

The seed paper searches parabolic relief of both wheels with a genetic
algorithm.  Here ``scipy.optimize.differential_evolution`` (a maintained
evolutionary search with the same population-based global character) searches
the four continuous variables (amount and length of the pinion and of the gear
relief) once per shape, linear and parabolic, and the better shape wins.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy.optimize import differential_evolution
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int
from ..simulate._geometry import GearPair
from ._transmission_error import PairRelief, _mesh_grid, _static_te, te_fluctuation, transmission_error

__all__ = ["ReliefOptimum", "optimise_relief"]

_OBJECTIVES = ("te_ptp", "te_rms", "acceleration_rms")


@dataclass
class ReliefOptimum:
    """Result of :func:`optimise_relief`.

    Attributes
    ----------
    relief : PairRelief
        The best relief over the shapes searched.
    kind : str
        Its shape, 'linear' or 'parabolic'.
    objective : float
        Its objective value: the mean over the loads of the criterion with
        relief over the criterion without (1 = no gain).
    table : pandas.DataFrame
        One row per shape: amounts and lengths in um, objective, evaluations.
    loads : ndarray
        The loads of the search (N m).
    results : dict
        The optimiser's result per shape (``scipy.optimize.OptimizeResult``).
    """

    relief: PairRelief
    kind: str
    objective: float
    table: pd.DataFrame
    loads: np.ndarray
    results: dict = field(default_factory=dict)


def _criterion(name, pair, loads, *, speed, n_points):
    """A function of a relief (or None) giving the criterion per load (n_loads,)."""
    if name in ("te_ptp", "te_rms"):
        u, k = _mesh_grid(pair, n_points)
        force = loads / pair.base_radius2

        def crit(relief):
            te = _static_te(pair, u, k, relief, force)
            return te_fluctuation(te) if name == "te_ptp" else np.std(te, axis=-1)

        return crit

    def crit(relief):
        from ..simulate._dynamics import Case, simulate_gear_vibration

        mesh_hz = speed * pair.z1
        fs = mesh_hz * n_points
        cases = [Case(speed=speed, load=float(t), relief=relief) for t in loads]
        res = simulate_gear_vibration(pair, cases, fs=fs, n_samples=8 * n_points, model="1dof", backlash=1e-4,
                                      warmup=max(0.005, 10 / mesh_hz), oversample=1)
        acc = res.acceleration - res.acceleration.mean(axis=-1, keepdims=True)
        return np.sqrt(np.mean(acc**2, axis=-1))

    return crit


def optimise_relief(pair: GearPair, loads: float | ArrayLike, *, objective: str = "te_ptp",
                    kinds: Sequence[str] = ("linear", "parabolic"), max_amount: float | None = None,
                    max_length: float | None = None, speed: float = 10.0, n_points: int = 256, maxiter: int = 100,
                    popsize: int = 15, tol: float = 1e-6,
                    random_state: int | np.random.Generator | None = 0) -> ReliefOptimum:
    """Tip relief of pinion and gear minimising the transmission error over a load range.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    loads : float or array_like of shape (n_loads,)
        Output torques in N m over which the criterion is averaged.
    objective : {'te_ptp', 'te_rms', 'acceleration_rms'}, default='te_ptp'
        Criterion per load: the peak-to-peak of the quasi-static loaded TE
        (the seed paper's "maximum fluctuation"), its RMS about the mean, or
        the RMS acceleration of the 1-DOF model at ``speed`` (slow: a
        dynamic run per evaluation).  The objective is its mean over the
        loads, each divided by the value without relief, so that light and
        heavy loads count alike.
    kinds : sequence of {'linear', 'parabolic'}, default=('linear', 'parabolic')
        Shapes searched (one search each; the same shape on both gears).
    max_amount : float or None
        Upper bound of each amount in m; None takes three times the largest
        static deflection over the loads.
    max_length : float or None
        Upper bound of each relief length along the line of action in m;
        None takes half the active line of action (the largest
        :class:`gearpipe.simulate.TipRelief` accepts).
    speed : float, default=10
        Input-shaft speed in Hz for 'acceleration_rms'.
    n_points : int, default=256
        Samples per mesh period.
    maxiter, popsize, tol
        Passed to ``scipy.optimize.differential_evolution``.
    random_state : int, Generator or None, default=0
        Seed of the search.

    Returns
    -------
    ReliefOptimum

    References
    ----------
    Storn, R., Price, K. (1997). Differential evolution - a simple and
    efficient heuristic for global optimization over continuous spaces.
    J. Global Optim. 11, 341-359.
    """
    if not isinstance(pair, GearPair):
        raise TypeError(f"'pair' must be a GearPair, got {type(pair).__name__}.")
    check_option("objective", objective, _OBJECTIVES)
    kinds = list(kinds)
    if not kinds:
        raise ParameterError("'kinds' is empty; give 'linear', 'parabolic' or both.")
    for kd in kinds:
        check_option("kinds", kd, ("linear", "parabolic"))
    loads = np.atleast_1d(np.asarray(loads, float))
    for i, t in enumerate(loads):
        check_range(f"loads[{i}]", t, 0, None, low_inclusive=False, unit="N m")
    n_points = ensure_int("n_points", n_points, minimum=16)
    active = pair.end_of_contact - pair.start_of_contact
    if max_length is None:
        max_length = active / 2
    check_range("max_length", max_length, 0, active / 2, low_inclusive=False, unit="m")
    if max_amount is None:
        te0, _ = transmission_error(pair, loads.max(), n_points=n_points)
        max_amount = 3 * float(te0.max())
    check_range("max_amount", max_amount, 0, 2e-4, low_inclusive=False, unit="m")
    crit = _criterion(objective, pair, loads, speed=speed, n_points=n_points)
    base = crit(None)
    min_length = 0.02 * active
    bounds = [(0.0, max_amount), (min_length, max_length)] * 2
    rng = np.random.default_rng(random_state)
    rows, results = [], {}
    for kd in kinds:
        def f(x, kd=kd):
            return float(np.mean(crit(PairRelief.from_vector(x, kd)) / base))

        res = differential_evolution(f, bounds, maxiter=maxiter, popsize=popsize, tol=tol, polish=True,
                                     seed=np.random.default_rng(rng.integers(2**63)), updating="immediate")
        results[kd] = res
        rows.append({"kind": kd, "amount_pinion_um": res.x[0] * 1e6, "length_pinion_um": res.x[1] * 1e6,
                     "amount_gear_um": res.x[2] * 1e6, "length_gear_um": res.x[3] * 1e6,
                     "objective": res.fun, "evaluations": res.nfev})
    table = pd.DataFrame(rows)
    best = int(table["objective"].idxmin())
    kd = table.loc[best, "kind"]
    return ReliefOptimum(relief=PairRelief.from_vector(results[kd].x, kd), kind=kd,
                         objective=float(table.loc[best, "objective"]), table=table, loads=loads, results=results)
