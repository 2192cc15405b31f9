"""Steady-state nonlinear dynamics of a gear pair with backlash: bifurcation and Lyapunov exponent.

The classic dimensionless single-DOF model of Kahraman & Singh (1990): the
relative displacement on the line of action, scaled by half the backlash b,

    x'' + 2 zeta x' + k(tau) f(x) = F_m + F_a Omega^2 cos(Omega tau),
    f(x) = x - 1 (x > 1),  0 (|x| <= 1),  x + 1 (x < -1),
    k(tau) = 1 + kappa cos(Omega tau),

with tau = omega_n t (omega_n from the mean mesh stiffness), Omega the
excitation (mesh) frequency over omega_n, F_m the mean load and F_a the
alternating (transmission-error) excitation, both over k b; the
transmission error e(t) = e_a cos(Omega tau) enters through its acceleration,
hence the Omega^2 (``forcing='error'``; ``'force'`` drops it).  The seed paper
(section 5, Fig. 11) draws the bifurcation diagram and the largest Lyapunov
exponent with the mesh stiffness set constant (kappa = 0).

Every parameter value is integrated at once (vectorised RK4, a whole number of
steps per excitation period, so Poincare samples fall on steps); the
Lyapunov exponent follows Benettin et al. (1980): the variational equation
is integrated along the orbit and renormalised once per period.  The
restoring force is continuous, so no saltation is needed at the contact
boundaries |x| = 1.

References
----------
Kahraman, A., Singh, R. (1990). Non-linear dynamics of a spur gear pair.
J. Sound Vib. 142(1), 49-75.
Benettin, G., Galgani, L., Giorgilli, A., Strelcyn, J.-M. (1980). Lyapunov
characteristic exponents for smooth dynamical systems. Meccanica 15, 9-20.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int

__all__ = ["BacklashOscillator", "bifurcation", "lyapunov_max", "count_poincare_points"]


@dataclass(frozen=True)
class BacklashOscillator:
    """Dimensionless single-DOF gear pair with backlash (Kahraman & Singh 1990).

    Parameters
    ----------
    zeta : float, default=0.03
        Damping ratio of the mesh.
    mean_force : float, default=0.1
        F_m, the mean load over k b (b half the backlash).
    alternating_force : float, default=0.26
        F_a, the amplitude of the transmission-error excitation over b.
    stiffness_variation : float, default=0.0
        kappa, the relative amplitude of the mesh-stiffness variation (0: the
        constant stiffness of the seed paper's Fig. 11).
    frequency : float, default=1.0
        Omega, the excitation frequency over the natural frequency.
    forcing : {'error', 'force'}, default='error'
        'error': a transmission error excitation, F_a Omega^2 cos(Omega tau)
        (Kahraman & Singh 1990); 'force': an external force F_a cos(Omega tau).

    Notes
    -----
    The defaults give, over Omega in [0.5, 1.85], the sequence of the seed
    paper's Fig. 11: period 1 up to 0.65, period 2 (0.66-0.74), period 4,
    chaos from 0.76 with periodic windows, a wide period-3 window (1.42-1.71,
    interrupted by chaos), then period 2.
    """

    zeta: float = 0.03
    mean_force: float = 0.1
    alternating_force: float = 0.26
    stiffness_variation: float = 0.0
    frequency: float = 1.0
    forcing: str = "error"

    def check(self) -> BacklashOscillator:
        """Check every parameter against its range.

        Returns
        -------
        BacklashOscillator
            ``self``.

        Raises
        ------
        ParameterError
            Naming the first parameter out of range.
        """
        check_range("zeta", self.zeta, 0, 2)
        check_range("mean_force", self.mean_force, -10, 10)
        check_range("alternating_force", self.alternating_force, 0, 10)
        check_range("stiffness_variation", self.stiffness_variation, 0, 0.9)
        check_range("frequency", self.frequency, 0, 20, low_inclusive=False)
        check_option("forcing", self.forcing, ("error", "force"))
        return self


def _restoring(x):
    return np.where(x > 1, x - 1, np.where(x < -1, x + 1, 0.0))


def _params(model, parameter, values):
    """Per-value parameter arrays (each of shape (n_values,)) for a scan of ``parameter``."""
    if not isinstance(model, BacklashOscillator):
        raise TypeError(f"'model' must be a BacklashOscillator, got {type(model).__name__}.")
    names = [f.name for f in fields(model) if f.name != "forcing"]
    check_option("parameter", parameter, names)
    values = np.atleast_1d(np.asarray(values, float))
    if values.ndim != 1 or values.size == 0:
        raise ParameterError(f"'values' must be a non-empty 1-D sequence, got shape {values.shape}.")
    for v in values:
        replace(model, **{parameter: float(v)}).check()
    out = {n: np.full(values.size, float(getattr(model, n))) for n in names}
    out[parameter] = values
    out["forcing_power"] = 2.0 if model.forcing == "error" else 0.0
    return out


def _integrate(p, x0, v0, n_periods, steps_per_period, *, record_from=None, tangent=False):
    """RK4 over ``n_periods`` excitation periods; Poincare samples and the log-growth of a tangent vector.

    The step is a fixed fraction of each value's period, so the excitation
    phase at every stage is the same for all values and is tabulated once.

    Returns (poincare (n_values, n_recorded, 2), log_growth (n_values,)).
    """
    n = p["frequency"].size
    h = 2 * np.pi / p["frequency"] / steps_per_period
    half = 0.5 * h
    phase = 2 * np.pi * np.arange(2 * steps_per_period + 1) / (2 * steps_per_period)
    cos = np.cos(phase)
    forcing = p["alternating_force"] * p["frequency"] ** p["forcing_power"]
    fm, kap, c = p["mean_force"], p["stiffness_variation"], 2 * p["zeta"]

    def acc(i, x, v):
        return fm + forcing * cos[i] - c * v - (1 + kap * cos[i]) * _restoring(x)

    def slope(i, x):
        # d(acc)/dx; the restoring force is continuous, its slope jumps at |x| = 1
        return -(1 + kap * cos[i]) * (np.abs(x) > 1)

    x = np.full(n, float(x0))
    v = np.full(n, float(v0))
    dx, dv = np.full(n, np.sqrt(0.5)), np.full(n, np.sqrt(0.5))
    log_growth = np.zeros(n)
    record_from = n_periods if record_from is None else record_from
    samples = np.empty((n, max(n_periods - record_from, 0), 2))
    for period in range(n_periods):
        for j in range(steps_per_period):
            i0, i1, i2 = 2 * j, 2 * j + 1, 2 * j + 2
            a1 = acc(i0, x, v)
            x2, v2 = x + half * v, v + half * a1
            a2 = acc(i1, x2, v2)
            x3, v3 = x + half * v2, v + half * a2
            a3 = acc(i1, x3, v3)
            x4, v4 = x + h * v3, v + h * a3
            a4 = acc(i2, x4, v4)
            if tangent:
                # the variational equation along the same RK4 stages (Benettin et al. 1980)
                b1 = slope(i0, x) * dx - c * dv
                dx2, dv2 = dx + half * dv, dv + half * b1
                b2 = slope(i1, x2) * dx2 - c * dv2
                dx3, dv3 = dx + half * dv2, dv + half * b2
                b3 = slope(i1, x3) * dx3 - c * dv3
                dx4, dv4 = dx + h * dv3, dv + h * b3
                b4 = slope(i2, x4) * dx4 - c * dv4
                dx = dx + h / 6 * (dv + 2 * dv2 + 2 * dv3 + dv4)
                dv = dv + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            x = x + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            raise ParameterError("The integration diverged; raise 'steps_per_period'.")
        if tangent:
            norm = np.hypot(dx, dv)
            if period >= record_from:
                log_growth += np.log(norm)
            dx, dv = dx / norm, dv / norm
        if period >= record_from:
            samples[:, period - record_from, 0] = x
            samples[:, period - record_from, 1] = v
    return samples, log_growth


def bifurcation(model: BacklashOscillator, parameter: str, values: ArrayLike, *, n_transient: int = 300,
                n_points: int = 64, steps_per_period: int = 256, x0: float = 0.0, v0: float = 0.0,
                return_lyapunov: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Steady-state Poincare samples of the backlash oscillator over a parameter scan.

    Parameters
    ----------
    model : BacklashOscillator
        The other parameters of the scan.
    parameter : str
        Name of the field of ``model`` to vary (e.g. ``'frequency'``).
    values : array_like of shape (n_values,)
        Values of ``parameter``.
    n_transient : int, default=300
        Excitation periods integrated and discarded before sampling.
    n_points : int, default=64
        Poincare samples per value, one per excitation period (at
        tau = 2 pi j / Omega).
    steps_per_period : int, default=256
        RK4 steps per excitation period.
    x0, v0 : float, default=0
        Initial state (the same for every value; coexisting attractors may
        depend on it).
    return_lyapunov : bool, default=False
        Also return the largest Lyapunov exponent over the ``n_points``
        sampled periods (as :func:`lyapunov_max`, in the same integration).

    Returns
    -------
    points : ndarray of shape (n_values, n_points, 2)
        Displacement x and velocity x' at the Poincare samples.
    exponents : ndarray of shape (n_values,), optional

    See Also
    --------
    count_poincare_points, lyapunov_max
    """
    p = _params(model, parameter, values)
    n_transient = ensure_int("n_transient", n_transient, minimum=0)
    n_points = ensure_int("n_points", n_points, minimum=1)
    steps = ensure_int("steps_per_period", steps_per_period, minimum=16)
    points, growth = _integrate(p, x0, v0, n_transient + n_points, steps, record_from=n_transient,
                                tangent=return_lyapunov)
    if return_lyapunov:
        return points, growth / (n_points * 2 * np.pi / p["frequency"])
    return points


def lyapunov_max(model: BacklashOscillator, parameter: str, values: ArrayLike, *, n_transient: int = 300,
                 n_periods: int = 300, steps_per_period: int = 256, x0: float = 0.0, v0: float = 0.0) -> np.ndarray:
    """Largest Lyapunov exponent of the backlash oscillator over a parameter scan (Benettin's method).

    Parameters
    ----------
    model, parameter, values, n_transient
        As in :func:`bifurcation`.
    n_periods : int, default=300
        Excitation periods over which the growth of the tangent vector is
        averaged (renormalised once per period).
    steps_per_period, x0, v0
        As in :func:`bifurcation`.

    Returns
    -------
    exponents : ndarray of shape (n_values,)
        Largest exponent per unit dimensionless time tau; negative on a
        stable periodic orbit (about -zeta where the motion is in contact),
        positive where the motion is chaotic.
    """
    p = _params(model, parameter, values)
    n_transient = ensure_int("n_transient", n_transient, minimum=0)
    n_periods = ensure_int("n_periods", n_periods, minimum=1)
    steps = ensure_int("steps_per_period", steps_per_period, minimum=16)
    _, growth = _integrate(p, x0, v0, n_transient + n_periods, steps, record_from=n_transient, tangent=True)
    return growth / (n_periods * 2 * np.pi / p["frequency"])


def count_poincare_points(points: np.ndarray, *, tol: float = 1e-3, max_period: int = 16) -> np.ndarray | int:
    """Number of distinct Poincare points per scan value: the period of the motion.

    Parameters
    ----------
    points : ndarray of shape (n_values, n_points, 2) or (n_points, 2)
        From :func:`bifurcation`.
    tol : float, default=1e-3
        Two samples are the same point when their states differ by less than
        ``tol`` (dimensionless, as the state).
    max_period : int, default=16
        A motion that does not return within ``max_period`` periods counts
        as non-periodic (chaotic or quasi-periodic).

    Returns
    -------
    periods : ndarray of int, shape (n_values,) or scalar
        The smallest p <= max_period with the samples p-periodic within
        ``tol``, or 0 where there is none (chaos).
    """
    pts = np.asarray(points, float)
    single = pts.ndim == 2
    pts = pts[None] if single else pts
    if pts.ndim != 3 or pts.shape[-1] != 2:
        raise ParameterError(f"'points' must have shape (n_values, n_points, 2), got {np.shape(points)}.")
    n = pts.shape[1]
    max_period = ensure_int("max_period", max_period, minimum=1)
    if n < 2 * max_period:
        raise ParameterError(f"{n} Poincare samples cannot show periods up to {max_period}; "
                             f"give at least {2 * max_period}.")
    out = np.zeros(pts.shape[0], int)
    for period in range(max_period, 0, -1):
        # samples period apart coincide: the orbit repeats after period excitation periods
        d = np.max(np.abs(pts[:, period:] - pts[:, :-period]), axis=(1, 2))
        out = np.where(d < tol, period, out)
    return out[0] if single else out
