"""Loaded transmission error of a spur pair with tip relief, quasi-static and dynamic.

Quasi-static: at each pinion angle the tooth pairs in contact share the load F
through their stiffness k_i (potential energy method) and profile deviation
e_i (tip relief), and only a pair that touches carries load,

    F = sum_i k_i max(delta - e_i, 0),

so the loaded transmission error delta (the approach of the two gears on the
line of action, m) is the root of a piecewise-linear increasing function.
Without relief it steps between F / k_double and F / k_single as pairs enter
and leave contact (seed paper Fig. 8, dashed); a well chosen relief lets a
pair take up load gradually and removes the steps.

Dynamic: the 1-DOF model of :mod:`gearpipe.simulate` at a speed, its dynamic
transmission error over whole mesh periods after the transient.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int
from ..simulate._dynamics import Case, simulate_gear_vibration
from ..simulate._faults import TipRelief
from ..simulate._geometry import GearPair
from ..simulate._mesh_stiffness import tooth_pair_stiffness

__all__ = ["PairRelief", "transmission_error", "te_fluctuation", "te_step_ratio", "seed_pair"]


@dataclass(frozen=True)
class PairRelief:
    """Tip relief of pinion and gear, each with its own amount, length and shape.

    A drop-in for :class:`gearpipe.simulate.TipRelief` (same ``check`` and
    ``deviation``), so it goes wherever a relief does (``Case.relief``).

    Parameters
    ----------
    pinion, gear : TipRelief or None
        Relief of the pinion tips (``on='pinion'``) and of the gear tips
        (``on='gear'``); None leaves that gear unmodified.
    """

    pinion: TipRelief | None = None
    gear: TipRelief | None = None

    def check(self, pair: GearPair) -> PairRelief:
        """Check each side's relief against the pair (see :meth:`TipRelief.check`).

        Parameters
        ----------
        pair : GearPair
            The gear pair.

        Returns
        -------
        PairRelief
            ``self``.

        Raises
        ------
        ParameterError
            If a side is not a :class:`TipRelief` on that side, or is out of range.
        """
        for name, which in (("pinion", self.pinion), ("gear", self.gear)):
            if which is None:
                continue
            if not isinstance(which, TipRelief) or which.on != name:
                raise ParameterError(f"PairRelief.{name} must be a TipRelief with on={name!r}, got {which!r}.")
            which.check(pair)
        return self

    def deviation(self, pair: GearPair, s: ArrayLike) -> np.ndarray:
        """Profile deviation in m of a pair at line-of-action positions ``s`` (from T1).

        Parameters
        ----------
        pair : GearPair
            The gear pair.
        s : array_like
            Positions along the line of action in m, from T1.

        Returns
        -------
        ndarray of the shape of ``s``
            Sum of the pinion's and the gear's tip relief at ``s``, in m.
        """
        out = np.zeros(np.shape(s))
        for which in (self.pinion, self.gear):
            if which is not None:
                out = out + which.deviation(pair, s)
        return out

    @classmethod
    def from_vector(cls, x: ArrayLike, kind: str = "parabolic") -> PairRelief:
        """From ``[amount_pinion, length_pinion, amount_gear, length_gear]`` in m.

        Parameters
        ----------
        x : array_like of shape (4,)
            Amounts and lengths in m (the optimiser's vector).
        kind : {'linear', 'parabolic'}, default='parabolic'
            Shape of both reliefs.

        Returns
        -------
        PairRelief
        """
        a1, l1, a2, l2 = (float(v) for v in x)
        return cls(TipRelief(a1, l1, kind, "pinion"), TipRelief(a2, l2, kind, "gear"))

    def to_dict(self) -> dict[str, Any]:
        """The two reliefs as a dict (None for a side without relief).

        Returns
        -------
        dict
        """
        return {"pinion": None if self.pinion is None else asdict(self.pinion),
                "gear": None if self.gear is None else asdict(self.gear)}


def seed_pair(**overrides) -> GearPair:
    """The gear pair of the seed paper's Table 3: m 2.5 mm, z 47/61, face width 21 mm.

    Masses and inertias are those of solid steel discs (7850 kg/m^3) of the
    pitch radius and face width with a bore of D_n = 31 mm (Table 3);
    material and pressure angle are the defaults of :class:`GearPair`.

    Parameters
    ----------
    **overrides
        Fields of :class:`GearPair` to change.

    Returns
    -------
    GearPair
    """
    module, z1, z2, width, bore = 2.5e-3, 47, 61, 0.021, 0.031 / 2
    rho = 7850.0

    def disc(z):
        r = module * z / 2
        mass = rho * np.pi * (r**2 - bore**2) * width
        return float(mass), float(mass * (r**2 + bore**2) / 2)

    (m1, j1), (m2, j2) = disc(z1), disc(z2)
    params = dict(z1=z1, z2=z2, module=module, face_width=width, mass1=m1, mass2=m2, inertia1=j1, inertia2=j2,
                  bore_radius1=bore, bore_radius2=bore)
    params.update(overrides)
    return GearPair(**params)


def _mesh_grid(pair, n_points):
    """Pinion angles over one mesh period and the stiffness of the newer and the older pair there."""
    step = 2 * np.pi / pair.z1
    u = np.arange(n_points) * step / n_points
    k = tooth_pair_stiffness(pair, np.concatenate([u, u + step])).reshape(2, n_points)
    return u, k


def _static_te(pair, u, k, relief, force):
    """Loaded TE (m) of shape (n_loads, n_points) for forces (n_loads,) on the line of action."""
    step = 2 * np.pi / pair.z1
    if relief is None:
        e = np.zeros_like(k)
    else:
        s = pair.start_of_contact + pair.base_radius1 * np.stack([u, u + step])
        e = relief.deviation(pair, s)
    e = np.where(k > 0, e, np.inf)           # a pair out of contact never touches
    lo = np.argmin(e, axis=0)
    cols = np.arange(u.size)
    e_lo, k_lo = e[lo, cols], k[lo, cols]
    e_hi, k_hi = e[1 - lo, cols], k[1 - lo, cols]
    f = np.asarray(force, float)[:, None]
    one = e_lo + f / k_lo                    # only the pair with the smaller relief touches
    touch = np.isfinite(e_hi)
    k_hi_on = np.where(touch, k_hi, 0.0)
    both = (f + k_lo * e_lo + k_hi_on * np.where(touch, e_hi, 0.0)) / (k_lo + k_hi_on)
    return np.where(one <= e_hi, one, both)


def transmission_error(pair: GearPair, load: float | ArrayLike, *, relief: TipRelief | PairRelief | None = None,
                       kind: str = "static", n_points: int = 512, speed: float = 10.0, fs: float | None = None,
                       n_meshes: int = 8, damping_ratio: float = 0.07,
                       backlash: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Loaded transmission error over one mesh period (static) or several (dynamic).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    load : float or array_like of shape (n_loads,)
        Output torque on the gear in N m (as ``Case.load``); the mesh force
        is load / rb2.
    relief : TipRelief, PairRelief or None
        Profile modification.
    kind : {'static', 'dynamic'}, default='static'
        'static': the quasi-static loaded TE; 'dynamic': the dynamic
        transmission error of the 1-DOF model (``gearpipe.simulate``) at
        ``speed``, over ``n_meshes`` mesh periods after the transient.
    n_points : int, default=512
        Samples per mesh period.
    speed : float, default=10
        Input-shaft speed in Hz (dynamic only).
    fs : float or None
        Sampling rate of the dynamic run; None takes ``n_points`` samples per
        mesh period.
    n_meshes : int, default=8
        Mesh periods returned (dynamic only).
    damping_ratio : float, default=0.07
        Mesh damping ratio (dynamic only).
    backlash : float, default=1e-4
        Backlash in m of the dynamic run: with it a relieved pair that does
        not touch carries no force (without backlash the dynamics keeps every
        pair in linear contact, so a relieved pair would pull).  1e-4 m is
        far more than any deflection here, so back-flank contact never occurs.

    Returns
    -------
    te : ndarray of shape (n_loads, n_angles) (or (n_angles,) for a scalar load)
        Transmission error in m on the line of action (positive: the gear lags).
    angle : ndarray of shape (n_angles,)
        Pinion angle in rad from the entry of a tooth pair.
    """
    if not isinstance(pair, GearPair):
        raise TypeError(f"'pair' must be a GearPair, got {type(pair).__name__}.")
    check_option("kind", kind, ("static", "dynamic"))
    n_points = ensure_int("n_points", n_points, minimum=16)
    loads = np.atleast_1d(np.asarray(load, float))
    for i, t in enumerate(loads):
        check_range(f"load[{i}]", t, 0, None, low_inclusive=False, unit="N m")
    if relief is not None:
        relief.check(pair)
    scalar = np.ndim(load) == 0
    if kind == "static":
        u, k = _mesh_grid(pair, n_points)
        te = _static_te(pair, u, k, relief, loads / pair.base_radius2)
        return (te[0] if scalar else te), u
    speed = check_range("speed", speed, 0, None, low_inclusive=False, unit="Hz")
    n_meshes = ensure_int("n_meshes", n_meshes, minimum=1)
    mesh_hz = speed * pair.z1
    fs = mesh_hz * n_points if fs is None else check_range("fs", fs, 0, None, low_inclusive=False, unit="Hz")
    n_samples = int(round(n_meshes * fs / mesh_hz))
    cases = [Case(speed=speed, load=float(t), relief=relief, damping_ratio=damping_ratio) for t in loads]
    res = simulate_gear_vibration(pair, cases, fs=fs, n_samples=n_samples, model="1dof", backlash=backlash,
                                  warmup=max(0.005, 10 / mesh_hz), oversample=1)
    return (res.dte[0] if scalar else res.dte), res.angle[0]


def te_fluctuation(te: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Peak-to-peak transmission error: the seed paper's "maximum fluctuation" (Fig. 8).

    Parameters
    ----------
    te : array_like of shape (..., n_angles)
        Transmission error in m.
    axis : int, default=-1
        Angle axis.

    Returns
    -------
    ndarray of shape (...)
        Peak-to-peak in m.

    Examples
    --------
    >>> float(te_fluctuation([1.0, 3.0, 2.0]))
    2.0
    """
    te = np.asarray(te, float)
    return np.ptp(te, axis=axis)


def te_step_ratio(te: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Largest jump between neighbouring samples over the peak-to-peak, on a periodic curve.

    Measures the single/double-contact steps of the TE: near 1 when the
    curve steps as pairs enter and leave contact, of order 2 pi / n_points
    times a few for a smooth curve.

    Parameters
    ----------
    te : array_like of shape (..., n_angles)
        One period of the transmission error (any unit).
    axis : int, default=-1
        Angle axis.

    Returns
    -------
    ndarray of shape (...)
        Largest ``|te[i+1] - te[i]|`` (cyclically) over the peak-to-peak.

    Examples
    --------
    >>> float(te_step_ratio([0.0, 0.0, 1.0, 1.0]))
    1.0
    """
    te = np.moveaxis(np.asarray(te, float), axis, -1)
    jumps = np.abs(np.diff(np.concatenate([te, te[..., :1]], axis=-1), axis=-1))
    return jumps.max(axis=-1) / np.maximum(np.ptp(te, axis=-1), 1e-300)
