"""Natural frequencies, their sensitivities to stiffness parameters, and model correction.

A :class:`LumpedModel` is a mass matrix and a stiffness matrix linear in named
stiffness parameters, K = sum_p k_p G_p (joint springs, bearing springs, the
mean mesh spring).  :func:`gear_train_model` builds the 6-DOF geared rotor of
:mod:`gearpipe.simulate` (motor, pinion, gear, load torsion; pinion and gear
translation on the line of action), the motor held by its speed controller.

Sensitivities (seed paper eq. 11-12): for mass-normalised modes
(phi^T M phi = 1), d lambda_i / d k_p = phi_i^T G_p phi_i, so
d f_i / d k_p = phi_i^T G_p phi_i / (8 pi^2 f_i); central finite differences
of the eigen-solution check it.

Correction (seed paper eq. 13, Tables 3-4, 6): the stiffness parameters are
adjusted within bounds so that the computed frequencies match measured ones.
The seed paper uses particle swarm with a linearly decreasing inertia;
:func:`correct_model` uses ``scipy.optimize.least_squares`` (trust-region
reflective, bounded) on the logarithms of the parameters with the analytic
Jacobian: the residual is smooth and its exact Jacobian costs one
eigen-solution, so a few tens of evaluations reach machine precision, where
the swarm (``method='pso'``, :func:`particle_swarm`, kept for comparison)
spends thousands and, on four stiffnesses of the Table 3 pair, stopped in a
local minimum from four of five seeds.  Several starts (the nominal point and
space-filling points within the bounds) guard against a local minimum.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy.linalg import eigh
from scipy.optimize import least_squares
from scipy.stats import qmc
from numpy.typing import ArrayLike
from scipy.optimize import OptimizeResult

from .._validation import ParameterError, check_option, check_range, ensure_int
from ..simulate._dynamics import DriveTrain
from ..simulate._geometry import GearPair
from ..simulate._mesh_stiffness import mesh_stiffness

__all__ = ["LumpedModel", "gear_train_model", "natural_frequencies", "modal_sensitivity", "correct_model",
           "Correction", "particle_swarm"]


@dataclass(frozen=True)
class LumpedModel:
    """Masses and a stiffness linear in named parameters: K = sum_p values[p] * patterns[p].

    Parameters
    ----------
    masses : ndarray of shape (n_dof,)
        Diagonal of the mass matrix (kg or kg m^2 per coordinate).
    patterns : dict of str to ndarray of shape (n_dof, n_dof)
        dK / dk_p for each stiffness parameter (symmetric, positive semi-definite).
    values : dict of str to float
        The parameter values (N/m or N m/rad).
    dofs : tuple of str
        Names of the coordinates.
    """

    masses: np.ndarray
    patterns: dict
    values: dict
    dofs: tuple = ()

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the stiffness parameters, in pattern order."""
        return tuple(self.patterns)

    def stiffness_matrix(self) -> np.ndarray:
        """The stiffness matrix K = sum_p values[p] * patterns[p].

        Returns
        -------
        ndarray of shape (n_dof, n_dof)
            Symmetric stiffness matrix.
        """
        n = len(self.masses)
        K = np.zeros((n, n))
        for name, G in self.patterns.items():
            K += self.values[name] * G
        return K

    def with_values(self, **values) -> LumpedModel:
        """A copy with some parameter values replaced.

        Parameters
        ----------
        **values
            New values by parameter name.

        Returns
        -------
        LumpedModel

        Raises
        ------
        ParameterError
            If a name is not a parameter of the model.
        """
        unknown = sorted(set(values) - set(self.patterns))
        if unknown:
            raise ParameterError(f"Unknown model parameter(s) {unknown}; the model has {list(self.patterns)}.")
        return replace(self, values={**self.values, **{k: float(v) for k, v in values.items()}})


def _spring(n, i, j=None, vector=None):
    """Pattern u u^T of a spring between coordinates i and j (j None: to ground), or along ``vector``."""
    u = np.zeros(n)
    if vector is not None:
        u[:] = vector
    else:
        u[i] = 1.0
        if j is not None:
            u[j] = -1.0
    return np.outer(u, u)


def gear_train_model(pair: GearPair, drive: DriveTrain | None = None, *,
                     mesh_stiffness_value: float | None = None) -> LumpedModel:
    """The 6-DOF geared rotor as a :class:`LumpedModel` at the mean mesh stiffness.

    Coordinates: motor, pinion, gear, load angles (rad), pinion and gear
    displacements on the line of action (m).  Parameters: ``shaft_stiffness1``
    and ``shaft_stiffness2`` (N m/rad), ``bearing_stiffness1`` and
    ``bearing_stiffness2`` (N/m, pinion and gear), ``mesh_stiffness`` (N/m,
    the mean over a mesh period unless given) and ``control_stiffness``
    (N m/rad, the speed controller's hold of the motor, J w^2 with w its
    bandwidth, as in :func:`gearpipe.simulate.build_system`).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    drive : DriveTrain or None
        Shaft, bearing and controller stiffness; None takes the defaults.
    mesh_stiffness_value : float or None
        Mean mesh stiffness in N/m.

    Returns
    -------
    LumpedModel
    """
    if not isinstance(pair, GearPair):
        raise TypeError(f"'pair' must be a GearPair, got {type(pair).__name__}.")
    drive = DriveTrain() if drive is None else drive
    if mesh_stiffness_value is None:
        theta = np.arange(512) * (2 * np.pi / pair.z1) / 512
        mesh_stiffness_value = float(mesh_stiffness(pair, theta).mean())
    r = pair.z1 / pair.z2
    j_total = pair.inertia_motor + pair.inertia1 + (pair.inertia2 + pair.inertia_load) * r**2
    n = 6
    g = np.array([0.0, pair.base_radius1, -pair.base_radius2, 0.0, 1.0, -1.0])
    patterns = {
        "shaft_stiffness1": _spring(n, 0, 1),
        "shaft_stiffness2": _spring(n, 2, 3),
        "bearing_stiffness1": _spring(n, 4),
        "bearing_stiffness2": _spring(n, 5),
        "mesh_stiffness": _spring(n, 0, vector=g),
        "control_stiffness": _spring(n, 0),
    }
    values = {
        "shaft_stiffness1": drive.shaft_stiffness1,
        "shaft_stiffness2": drive.shaft_stiffness2,
        "bearing_stiffness1": drive.bearing_stiffness,
        "bearing_stiffness2": drive.bearing_stiffness,
        "mesh_stiffness": mesh_stiffness_value,
        "control_stiffness": j_total * (2 * np.pi * drive.control_bandwidth_hz) ** 2,
    }
    masses = np.array([pair.inertia_motor, pair.inertia1, pair.inertia2, pair.inertia_load, pair.mass1, pair.mass2])
    return LumpedModel(masses=masses, patterns=patterns, values={k: float(v) for k, v in values.items()},
                       dofs=("motor", "pinion", "gear", "load", "pinion_x", "gear_x"))


def _modes(model):
    if not isinstance(model, LumpedModel):
        raise TypeError(f"'model' must be a LumpedModel, got {type(model).__name__}.")
    lam, phi = eigh(model.stiffness_matrix(), np.diag(model.masses))   # phi^T M phi = I
    if lam[0] <= 0:
        raise ParameterError(f"The model has a rigid-body or unstable mode (eigenvalue {lam[0]:.3g}); "
                             "hold it to ground (e.g. control_stiffness > 0).")
    return lam, phi


def natural_frequencies(model: LumpedModel, *,
                        return_modes: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Natural frequencies in Hz, ascending (and the mass-normalised mode shapes).

    Parameters
    ----------
    model : LumpedModel
        The model.
    return_modes : bool, default=False
        Also return the mass-normalised mode shapes.

    Returns
    -------
    freqs : ndarray of shape (n_dof,)
        f_i = sqrt(lambda_i) / (2 pi) of K phi = lambda M phi.
    modes : ndarray of shape (n_dof, n_dof), optional
        Column i is mode i with phi_i^T M phi_i = 1.
    """
    lam, phi = _modes(model)
    f = np.sqrt(lam) / (2 * np.pi)
    return (f, phi) if return_modes else f


def _check_parameters(model, parameters):
    parameters = list(model.parameters if parameters is None else parameters)
    if not parameters:
        raise ParameterError("'parameters' is empty; name at least one model parameter.")
    for p in parameters:
        check_option("parameters", p, model.parameters)
    return parameters


def modal_sensitivity(model: LumpedModel, parameters: Sequence[str] | None = None, *, method: str = "analytic",
                      relative: bool = False, step: float = 1e-6) -> np.ndarray:
    """Sensitivity of the natural frequencies to stiffness parameters (seed paper eq. 11-12).

    Parameters
    ----------
    model : LumpedModel
        The model.
    parameters : sequence of str or None
        Parameter names (None: all).
    method : {'analytic', 'finite_difference'}, default='analytic'
        'analytic': df_i/dk_p = phi_i^T G_p phi_i / (8 pi^2 f_i) with
        mass-normalised modes; 'finite_difference': central differences of
        the eigen-solution with relative step ``step``.
    relative : bool, default=False
        Return the dimensionless (k_p / f_i) df_i/dk_p instead.
    step : float, default=1e-6
        Relative step of the finite differences.

    Returns
    -------
    S : ndarray of shape (n_dof, n_parameters)
        df_i / dk_p in Hz per parameter unit (N/m or N m/rad), or relative.
    """
    check_option("method", method, ("analytic", "finite_difference"))
    parameters = _check_parameters(model, parameters)
    f, phi = natural_frequencies(model, return_modes=True)
    S = np.empty((f.size, len(parameters)))
    for j, p in enumerate(parameters):
        if method == "analytic":
            dlam = np.einsum("ki,kl,li->i", phi, model.patterns[p], phi)
            S[:, j] = dlam / (8 * np.pi**2 * f)
        else:
            h = step * model.values[p]
            up = natural_frequencies(model.with_values(**{p: model.values[p] + h}))
            down = natural_frequencies(model.with_values(**{p: model.values[p] - h}))
            S[:, j] = (up - down) / (2 * h)
    if relative:
        S = S * np.array([model.values[p] for p in parameters])[None, :] / f[:, None]
    return S


@dataclass
class Correction:
    """Result of :func:`correct_model`.

    Attributes
    ----------
    model : LumpedModel
        The corrected model.
    values : dict
        The corrected parameter values.
    frequencies : ndarray
        Its natural frequencies matched to the measured ones (Hz).
    residual : ndarray
        Relative frequency errors (computed - measured) / measured.
    table : pandas.DataFrame
        Per parameter: initial, corrected value and their ratio.
    nfev : int
        Eigen-solutions used (all starts).
    results : list
        The optimiser's result of each start (``scipy.optimize.OptimizeResult``).
    """

    model: LumpedModel
    values: dict
    frequencies: np.ndarray
    residual: np.ndarray
    table: pd.DataFrame
    nfev: int
    results: list = field(default_factory=list)


def correct_model(model: LumpedModel, measured_frequencies: ArrayLike, parameters: Sequence[str],
                  bounds: dict[str, tuple[float, float]], *, modes: Sequence[int] | None = None,
                  method: str = "least_squares", n_starts: int = 4, n_particles: int = 30, n_iterations: int = 100,
                  random_state: int | None = 0) -> Correction:
    """Adjust stiffness parameters so that the computed natural frequencies match measured ones.

    Parameters
    ----------
    model : LumpedModel
        The initial model (its values are the first start).
    measured_frequencies : array_like of shape (n_measured,)
        Measured natural frequencies in Hz, ascending.
    parameters : sequence of str
        Parameters to correct; the others keep their values.  At most
        ``n_measured`` of them (otherwise they are not identifiable).
    bounds : dict of str to (float, float)
        Lower and upper bound of each corrected parameter (> 0).
    modes : sequence of int or None
        Indices of the computed modes the measured frequencies belong to;
        None: the lowest ``n_measured``.
    method : {'least_squares', 'pso'}, default='least_squares'
        'least_squares': ``scipy.optimize.least_squares`` from several starts
        (see Notes); 'pso': the seed paper's particle swarm with the linearly
        decreasing inertia of its eq. 13 (:func:`particle_swarm`), for
        comparison.
    n_starts : int, default=4
        Starts of the local search: the initial values and ``n_starts - 1``
        Latin-hypercube points within the bounds (log scale); the best fit is kept.
    n_particles, n_iterations : int, default=30, 100
        Swarm size and iterations of 'pso'.
    random_state : int or None, default=0
        Seed of the Latin-hypercube points and of the swarm.

    Returns
    -------
    Correction

    Notes
    -----
    The residual is (f_i(k) - f_i,measured) / f_i,measured over the chosen
    modes, minimised by ``scipy.optimize.least_squares`` (method 'trf') over
    log k with the analytic Jacobian (k_p df_i/dk_p / f_i,measured).  The
    seed paper's particle swarm would work on the same residual; see the
    module notes for why a gradient method is used.
    """
    parameters = _check_parameters(model, parameters)
    check_option("method", method, ("least_squares", "pso"))
    measured = np.atleast_1d(np.asarray(measured_frequencies, float))
    if measured.ndim != 1 or not np.all(np.isfinite(measured)) or np.any(measured <= 0):
        raise ParameterError(f"'measured_frequencies' must be positive finite Hz values, got {measured_frequencies!r}.")
    n_dof = len(model.masses)
    modes = np.arange(measured.size) if modes is None else np.asarray(modes, int)
    if modes.shape != measured.shape or np.any(modes < 0) or np.any(modes >= n_dof):
        raise ParameterError(f"'modes' must give one mode index in [0, {n_dof}) per measured frequency, got {modes}.")
    if len(parameters) > measured.size:
        raise ParameterError(f"{len(parameters)} parameters cannot be identified from {measured.size} frequencies; "
                             "correct fewer parameters or measure more modes.")
    missing = [p for p in parameters if p not in bounds]
    if missing:
        raise ParameterError(f"'bounds' gives no (low, high) for {missing}.")
    lo, hi = [], []
    for p in parameters:
        a, b = bounds[p]
        check_range(f"bounds[{p!r}][0]", a, 0, None, low_inclusive=False)
        check_range(f"bounds[{p!r}][1]", b, a, None, low_inclusive=False)
        lo.append(np.log(a))
        hi.append(np.log(b))
    lo, hi = np.array(lo), np.array(hi)
    n_starts = ensure_int("n_starts", n_starts, minimum=1)

    def build(z):
        return model.with_values(**{p: float(np.exp(v)) for p, v in zip(parameters, z)})

    def residual(z):
        return (natural_frequencies(build(z))[modes] - measured) / measured

    def jacobian(z):
        m = build(z)
        return modal_sensitivity(m, parameters)[modes] * np.exp(z)[None, :] / measured[:, None]

    x0 = np.clip(np.log([model.values[p] for p in parameters]), lo, hi)
    starts = [x0]
    if n_starts > 1:
        lhs = qmc.LatinHypercube(len(parameters), seed=random_state).random(n_starts - 1)
        starts += list(lo + lhs * (hi - lo))
    if method == "pso":
        best = particle_swarm(lambda z: float(np.sum(residual(z) ** 2)), lo, hi, n_particles=n_particles,
                              n_iterations=n_iterations, random_state=random_state)
        best.fun = residual(best.x)
        results = [best]
    else:
        results = [least_squares(residual, z, jac=jacobian, bounds=(lo, hi), method="trf", x_scale="jac",
                                 xtol=1e-14, ftol=1e-14, gtol=1e-14) for z in starts]
        best = min(results, key=lambda r: r.cost)
    corrected = build(best.x)
    table = pd.DataFrame({"parameter": parameters,
                          "initial": [model.values[p] for p in parameters],
                          "corrected": [corrected.values[p] for p in parameters]})
    table["ratio"] = table["corrected"] / table["initial"]
    return Correction(model=corrected, values={p: corrected.values[p] for p in parameters},
                      frequencies=natural_frequencies(corrected)[modes], residual=best.fun, table=table,
                      nfev=int(sum(r.nfev + (r.get("njev") or 0) for r in results)), results=results)


def particle_swarm(func: Callable[..., Any], lower: np.ndarray, upper: np.ndarray, *, n_particles: int = 30,
                   n_iterations: int = 100, inertia: tuple[float, float] = (0.9, 0.4), c1: float = 2.0, c2: float = 2.0,
                   random_state: int | np.random.Generator | None = 0) -> OptimizeResult:
    """Minimise ``func`` in a box by particle swarm with a linearly decreasing inertia (seed paper eq. 13).

    The inertia at iteration t is w(t) = w_min + (w_max - w_min)(t_max - t) / t_max: large early for a
    global search, small late for a local one (Shi & Eberhart 1998; the seed paper's eq. 13 writes
    ``+ k_max`` where the form it describes needs ``+ k_min``).  Velocities are clamped to a fifth of
    the box, positions to the box.

    Parameters
    ----------
    func : callable
        ``func(x) -> float`` for x of shape (n_dim,).
    lower, upper : ndarray of shape (n_dim,)
        The box.
    n_particles, n_iterations : int, default=30, 100
        Swarm size and number of iterations.
    inertia : (float, float), default=(0.9, 0.4)
        (w_max, w_min).
    c1, c2 : float, default=2.0
        Cognitive and social acceleration.
    random_state : int, Generator or None, default=0
        Seed of the random numbers: None, an int or a numpy.random.Generator.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x``, ``fun`` (best value), ``nfev``.

    References
    ----------
    Shi, Y., Eberhart, R. (1998). A modified particle swarm optimizer. Proc. IEEE ICEC, 69-73.
    """
    from scipy.optimize import OptimizeResult

    rng = np.random.default_rng(random_state)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    n_particles = ensure_int("n_particles", n_particles, minimum=2)
    n_iterations = ensure_int("n_iterations", n_iterations, minimum=1)
    w_max, w_min = inertia
    span = upper - lower
    x = lower + rng.random((n_particles, lower.size)) * span
    v = np.zeros_like(x)
    f = np.array([func(xi) for xi in x])
    p_best, p_val = x.copy(), f.copy()
    g = int(np.argmin(p_val))
    for t in range(n_iterations):
        w = w_min + (w_max - w_min) * (n_iterations - t) / n_iterations
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = w * v + c1 * r1 * (p_best - x) + c2 * r2 * (p_best[g] - x)
        v = np.clip(v, -0.2 * span, 0.2 * span)
        x = np.clip(x + v, lower, upper)
        f = np.array([func(xi) for xi in x])
        better = f < p_val
        p_best[better], p_val[better] = x[better], f[better]
        g = int(np.argmin(p_val))
    return OptimizeResult(x=p_best[g], fun=p_val[g], nfev=n_particles * (n_iterations + 1))
