"""Gear-pair dynamics, a family of lumped models integrated for many signals at once.

The models of review seed 001 (Tables 1 and 2), from the fewest degrees of
freedom to the most:

* ``'1dof'`` - the relative displacement x = rb1 theta1 - rb2 theta2 on the
  line of action (seed 000 eq. 5-9):  m_e x'' + c x' + F_k = F_load, with
  the elastic mesh force F_k = sum_i k_i(theta) (x - e_i);
* ``'2dof-torsion'`` - pinion and gear torsion (seed 001 Table 1 d, Table 2
  b); the pinion follows the speed profile through a speed controller, the
  load torque acts on the gear;
* ``'4dof'`` - motor, pinion, gear and load torsion on two torsional shafts
  (Table 2 c); the motor carries the speed controller, the load inertia the
  load torque;
* ``'6dof'`` - the 4-DOF plus pinion and gear translation along the line
  of action on bearing springs and dampers (Table 2 e);
* ``'8dof'`` - the 6-DOF plus pinion and gear translation across the line
  of action (Table 2, 8-DOF), where the tooth friction forces act.

All integrate the deviation from the nominal rigid rotation Theta(t) =
2 pi * integral(speed), so that speed may vary; the mesh stiffness is looked
up at the nominal pinion angle (the elastic deviation, micro-radians, is
left out of the phase).  The speed controller is a stiff PD on the angle
deviation plus feed-forward of the load and inertia torques.

Mesh damping: a ratio (c = 2 xi sqrt(k m_e) with the mean stiffness,
seed 001 section 2.1.3), proportional to the stiffness (c = mu k(theta)), or
the lubricant film's squeeze damping summed over the pairs in contact
(:func:`~gearpipe.simulate._tribology.squeeze_film_damping`).  With
``backlash`` set, each tooth pair carries load only in contact: no force
while 0 > delta_i > -backlash (tooth separation), back-flank contact beyond.

Tooth friction (``friction``): on each pair in contact a force mu N_i across
the line of action, opposing the sliding of the flanks, so reversing at the
pitch point.  On the pinion it acts at the arm s_i (the contact's distance
from T1), on the gear at L - s_i, giving the friction moments M_ft of
Table 2; in the 8-DOF it also drives the off-line translations.  mu is a
constant (Coulomb), or the load- and speed-dependent coefficient of Xu et
al. (2007) at the quasi-static load share of each pair and the case's mean
speed and load.  Per pair, k mu sign(V_s) and k mu sign(V_s) s are tabulated
over the pinion angle and smoothed like the stiffness (so the sign change at
the pitch point spans ``transition`` of a mesh period); the friction force of
a pair is then that times its dynamic deflection (plus its stiffness share of
the damping), in front-flank contact only.  The shift of the contact point
by the off-line translations is neglected (as in He et al. 2007).

The stiffness table is smoothed over ``transition`` of a mesh period (2 %
by default) with a Hann window: loaded teeth enter and leave contact
gradually (extended contact through tooth deflection), and a fixed-step
integrator is accurate only across resolved transitions.

The batched integrator is a fixed-step classical Runge-Kutta (RK4) scheme,
vectorised over signals, with the step set from the highest natural
frequency; :func:`simulate_reference` integrates the same equations with
``scipy.integrate.solve_ivp`` for verification.

References
----------
He, S., Gunda, R., Singh, R. (2007). Effect of sliding friction on the
dynamics of spur gear pair with realistic time-varying stiffness. J. Sound
Vib. 301, 927-949 (the friction moments and off-line forces).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.signal import fftconvolve, firwin, kaiserord

from .._validation import ParameterError, check_fs, check_option, check_range, ensure_int
from ._geometry import GearPair
from ._mesh_stiffness import _smooth, mesh_tables
from ._profiles import Constant, profile_from_dict
from ._tribology import Lubricant, squeeze_film_damping, xu_friction_coefficient

MODELS = ("1dof", "2dof-torsion", "4dof", "6dof", "8dof")
DAMPING = ("ratio", "proportional", "film")

__all__ = [
    "MODELS",
    "DriveTrain",
    "Case",
    "GearVibration",
    "simulate_gear_vibration",
    "simulate_reference",
    "build_system",
    "required_substeps",
    "highest_natural_frequency",
    "natural_frequencies",
]


@dataclass(frozen=True)
class DriveTrain:
    """Shafts, bearings and speed control of the 2- to 8-DOF models.

    Defaults follow the test rig of Chaari et al. (2009): torsional shaft
    stiffness 1e5 N m/rad, bearing stiffness 1e8 N/m.

    Parameters
    ----------
    shaft_stiffness1, shaft_stiffness2 : float
        Torsional stiffness motor-pinion and gear-load shafts, N m/rad.
    shaft_damping_ratio : float
        Damping ratio of each shaft's torsional mode.
    bearing_stiffness : float
        Bearing stiffness along the line of action, N/m.
    bearing_damping_ratio : float
        Damping ratio of each bearing mode.
    control_bandwidth_hz : float
        Bandwidth of the speed controller (on the motor, or on the pinion of
        the 2-DOF model), Hz.
    bearing_stiffness_offline : float or None
        Bearing stiffness across the line of action (8-DOF), N/m; None takes
        ``bearing_stiffness``.
    control_damping_ratio : float, default=0.7
        Damping ratio of the speed controller.
    """

    shaft_stiffness1: float = 1e5
    shaft_stiffness2: float = 1e5
    shaft_damping_ratio: float = 0.02
    bearing_stiffness: float = 1e8
    bearing_damping_ratio: float = 0.02
    control_bandwidth_hz: float = 20.0
    bearing_stiffness_offline: float | None = None
    control_damping_ratio: float = 0.7

    def to_dict(self) -> dict[str, Any]:
        """The drive train's parameters as a dict.

        Returns
        -------
        dict
        """
        return asdict(self)


@dataclass(frozen=True)
class Case:
    """One signal's operating condition, fault and parameter scatter.

    Parameters
    ----------
    speed : profile, float or dict
        Input (pinion) shaft speed in Hz: a number, a profile object, or its dict.
    load : profile, float or dict
        Output torque on the load in N m.
    fault : RootCrack, Spall, ToothChip or None
        Fault on pinion tooth 0 (None: healthy).
    relief : TipRelief or None
        Tip relief of the pair (None: unmodified profiles).
    phase : float, default=0
        Pinion angle in rad at t = 0 (tooth 0 enters contact at angle 0).
    stiffness_scale : float, default=1
        Factor on the mesh stiffness (manufacturing scatter).
    damping_ratio : float, default=0.07
        Mesh damping ratio (0.02-0.1 typical, review seed 001 section 2.1.3).
    tooth_errors : ToothErrors or None, default=None
        Per-tooth pitch and profile deviations of both wheels, added to the
        pair's e (None: every tooth exact).  With gear-tooth errors the
        ``phase`` also sets where in the hunting period the signal starts
        (pinion tooth 0 meets gear tooth 0 at angle 0).
    """

    speed: object = 30.0
    load: object = 20.0
    fault: object = None
    relief: object = None
    phase: float = 0.0
    stiffness_scale: float = 1.0
    damping_ratio: float = 0.07
    tooth_errors: object = None


@dataclass
class GearVibration:
    """Simulated signals of a batch, each row one :class:`Case`.

    Attributes
    ----------
    t : ndarray of shape (n_samples,)
        Sample times in s.
    acceleration : ndarray of shape (n_signals, n_samples)
        Acceleration in m/s^2 at the sensor: the pinion ('pinion') or gear
        ('gear') bearing along the line of action for '6dof' and '8dof', or
        across it ('pinion-offline', 'gear-offline', '8dof'); the relative
        acceleration x'' on the line of action for '1dof', '2dof-torsion'
        and '4dof'.
    dte : ndarray of shape (n_signals, n_samples)
        Dynamic transmission error: mesh deflection on the line of action, m.
    mesh_force : ndarray of shape (n_signals, n_samples)
        Dynamic mesh force, N.
    speed_hz : ndarray of shape (n_signals, n_samples)
        Input-shaft speed in Hz.
    angle : ndarray of shape (n_signals, n_samples)
        Nominal pinion angle in rad.
    tach : list of ndarray
        Per signal, times in s at which the pinion angle passes a multiple of
        2 pi (once per revolution, at the entry of tooth 0).
    fs : float
    info : dict
    friction_force : ndarray of shape (n_signals, n_samples) or None
        Total tooth friction force on the gear across the line of action, N
        (on the pinion it is opposite); None without ``friction``.
    state : ndarray of shape (n_signals, 2 * n_dof, n_samples) or None
        With ``record_state``: the deviation coordinates and their rates
        (names in ``info['state_names']``: rad or m, rad/s or m/s).
    """

    t: np.ndarray
    acceleration: np.ndarray
    dte: np.ndarray
    mesh_force: np.ndarray
    speed_hz: np.ndarray
    angle: np.ndarray
    tach: list
    fs: float
    info: dict = field(default_factory=dict)
    friction_force: np.ndarray | None = None
    state: np.ndarray | None = None


# --- the equations ---------------------------------------------------------------

@dataclass
class _System:
    """q'' = -A q - B q' - gm F + minv (f_ext(t) + Q_f), F the mesh force on delta = g . q.

    Q_f = sum_i phi_i (h0 + s_i h1) is the tooth friction, phi_i the signed
    friction force of pair i (on the gear, across the line of action) and
    s_i its contact position from T1.
    """

    A: np.ndarray
    B: np.ndarray
    g: np.ndarray
    gm: np.ndarray
    minv: np.ndarray
    w_load: np.ndarray    # f_ext = w_load * T_load(t) + w_acc * Theta''(t)
    w_acc: np.ndarray
    sensor: np.ndarray    # sensor signal = sensor . q''
    h0: np.ndarray
    h1: np.ndarray
    mass: np.ndarray
    K0: np.ndarray
    C0: np.ndarray
    names: tuple
    k_ref: float          # highest natural frequency (rad/s), for the step size


def _spring(K, i, j, k):
    K[i, i] += k
    K[j, j] += k
    K[i, j] -= k
    K[j, i] -= k


_SENSORS = {
    "1dof": (), "2dof-torsion": (), "4dof": (),
    "6dof": ("pinion", "gear"), "8dof": ("pinion", "gear", "pinion-offline", "gear-offline"),
}


def build_system(pair, model, drive, sensor="pinion"):
    """Matrices of one model of the family (deviation coordinates).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    model : {'1dof', '2dof-torsion', '4dof', '6dof', '8dof'}
    drive : DriveTrain
    sensor : str, default='pinion'
        Bearing and direction of the returned acceleration (6- and 8-DOF).

    Returns
    -------
    _System
    """
    check_option("model", model, MODELS)
    rb1, rb2 = pair.base_radius1, pair.base_radius2
    L = pair.line_of_action_length
    r = pair.z1 / pair.z2
    if model == "1dof":
        m_e, j1, j2 = pair.equivalent_mass, pair.inertia1, pair.inertia2
        m = np.array([m_e])
        K0 = np.zeros((1, 1))
        C0 = np.zeros((1, 1))
        g = np.array([1.0])
        w_load = np.array([1.0 / rb2])
        w_acc = np.zeros(1)
        # the friction moments of the 2-DOF projected on x = rb1 theta1 - rb2 theta2
        h0 = np.array([-m_e * rb2 * L / j2])
        h1 = np.array([m_e * (rb2 / j2 - rb1 / j1)])
        names = ("x",)
        sensor_vec = np.array([1.0])
        return _finish(m, K0, C0, g, w_load, w_acc, sensor_vec, h0, h1, names)
    if sensor not in _SENSORS[model] and _SENSORS[model]:
        check_option("sensor", sensor, _SENSORS[model])
    w_ctrl = 2 * np.pi * drive.control_bandwidth_hz
    zc = drive.control_damping_ratio
    if model == "2dof-torsion":
        j1, j2 = pair.inertia1, pair.inertia2
        m = np.array([j1, j2])
        K0 = np.zeros((2, 2))
        C0 = np.zeros((2, 2))
        # speed controller on the pinion
        j_total = j1 + j2 * r**2
        K0[0, 0] += j_total * w_ctrl**2
        C0[0, 0] += 2 * zc * j_total * w_ctrl
        g = np.array([rb1, -rb2])
        w_load = np.array([r, -1.0])
        w_acc = np.array([j_total - j1, -j2 * r])
        h0 = np.array([0.0, L])
        h1 = np.array([-1.0, -1.0])
        names = ("theta_pinion", "theta_gear")
        return _finish(m, K0, C0, g, w_load, w_acc, g.copy(), h0, h1, names)
    jm, j1, j2, jl = pair.inertia_motor, pair.inertia1, pair.inertia2, pair.inertia_load
    n_dof = {"4dof": 4, "6dof": 6, "8dof": 8}[model]
    m = np.array([jm, j1, j2, jl, pair.mass1, pair.mass2, pair.mass1, pair.mass2])[:n_dof]
    K0 = np.zeros((n_dof, n_dof))
    C0 = np.zeros((n_dof, n_dof))
    kt1, kt2 = drive.shaft_stiffness1, drive.shaft_stiffness2
    _spring(K0, 0, 1, kt1)
    _spring(K0, 2, 3, kt2)
    _spring(C0, 0, 1, 2 * drive.shaft_damping_ratio * np.sqrt(kt1 * jm * j1 / (jm + j1)))
    _spring(C0, 2, 3, 2 * drive.shaft_damping_ratio * np.sqrt(kt2 * j2 * jl / (j2 + jl)))
    kb = drive.bearing_stiffness
    kb_off = kb if drive.bearing_stiffness_offline is None else drive.bearing_stiffness_offline
    for i in range(4, n_dof):
        k = kb if i < 6 else kb_off
        K0[i, i] += k
        C0[i, i] += 2 * drive.bearing_damping_ratio * np.sqrt(k * m[i])
    # speed controller on the motor: PD on its angle deviation
    j_total = jm + j1 + (j2 + jl) * r**2
    K0[0, 0] += j_total * w_ctrl**2
    C0[0, 0] += 2 * zc * j_total * w_ctrl
    g = np.array([0.0, rb1, -rb2, 0.0, 1.0, -1.0, 0.0, 0.0])[:n_dof]
    # load torque on the load, feed-forward of it (through the ratio) on the motor
    w_load = np.array([r, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0])[:n_dof]
    # inertia torques of the nominal acceleration, and their feed-forward
    w_acc = np.array([j_total - jm, -j1, -j2 * r, -jl * r, 0.0, 0.0, 0.0, 0.0])[:n_dof]
    # friction: moment -phi s on the pinion, +phi (L - s) on the gear; force -phi / +phi across the line
    h0 = np.array([0.0, 0.0, L, 0.0, 0.0, 0.0, -1.0, 1.0])[:n_dof]
    h1 = np.array([0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0])[:n_dof]
    names = ("theta_motor", "theta_pinion", "theta_gear", "theta_load", "y_pinion", "y_gear",
             "x_pinion", "x_gear")[:n_dof]
    if n_dof == 4:
        sensor_vec = g.copy()
    else:
        sensor_vec = np.zeros(n_dof)
        sensor_vec[{"pinion": 4, "gear": 5, "pinion-offline": 6, "gear-offline": 7}[sensor]] = 1.0
    return _finish(m, K0, C0, g, w_load, w_acc, sensor_vec, h0, h1, names)


def _finish(m, K0, C0, g, w_load, w_acc, sensor_vec, h0, h1, names):
    minv = 1.0 / m
    return _System(
        A=minv[:, None] * K0,
        B=minv[:, None] * C0,
        g=g,
        gm=minv * g,
        minv=minv,
        w_load=w_load,
        w_acc=w_acc,
        sensor=sensor_vec,
        h0=h0,
        h1=h1,
        mass=m,
        K0=K0,
        C0=C0,
        names=names,
        k_ref=0.0,
    )


def natural_frequencies(pair: GearPair, model: str = "6dof", drive: DriveTrain | None = None,
                        k_mesh: float | None = None) -> np.ndarray:
    """Undamped natural frequencies of the linearised model, Hz, ascending.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    model : str, default='6dof'
        One of :data:`MODELS`.
    drive : DriveTrain or None
        Shaft, bearing and controller stiffness; None takes the defaults.
    k_mesh : float or None
        Mesh stiffness in N/m; None takes the mean potential-energy stiffness.

    Returns
    -------
    ndarray of shape (n_dof,)
        Frequencies of M^-1 (K0 + k g g^T), including the speed controller.
    """
    from ._mesh_stiffness import mesh_stiffness

    drive = DriveTrain() if drive is None else drive
    sys = build_system(pair, model, drive)
    if k_mesh is None:
        k_mesh = float(mesh_stiffness(pair, np.linspace(0, 2 * np.pi / pair.z1, 1024, endpoint=False)).mean())
    lam = np.linalg.eigvals(sys.A + k_mesh * np.outer(sys.gm, sys.g)).real
    return np.sort(np.sqrt(np.maximum(lam, 0.0))) / (2 * np.pi)


def _contact(d, backlash):
    """Deflection carried by a pair: none while separated (0 > d > -backlash)."""
    return np.where(d > 0, d, np.where(d < -backlash, d + backlash, 0.0))


def _mesh_force(sys, q, v, kab, eab, c, backlash):
    """Mesh force (n,) from states (n, d), slot stiffness/deviation (n, 2), damping (n,)."""
    delta = q @ sys.g
    ddelta = v @ sys.g
    if backlash is None:
        elastic = (kab[:, 0] + kab[:, 1]) * delta - (kab[:, 0] * eab[:, 0] + kab[:, 1] * eab[:, 1])
        return elastic + c * ddelta
    d0 = _contact(delta - eab[:, 0], backlash)
    d1 = _contact(delta - eab[:, 1], backlash)
    elastic = kab[:, 0] * d0 + kab[:, 1] * d1
    touching = ((d0 != 0) & (kab[:, 0] > 0)) | ((d1 != 0) & (kab[:, 1] > 0))
    force = elastic + np.where(touching, c * ddelta, 0.0)
    # contact pushes, it never pulls: front-flank force >= 0, back-flank force <= 0
    return np.where(elastic > 0, np.maximum(force, 0.0), np.where(elastic < 0, np.minimum(force, 0.0), 0.0))


def _friction(sys, q, v, kab, eab, c, backlash, tri):
    """Generalised friction force (n, d) and the total off-line friction force (n,).

    ``tri`` (n, 4) holds, per slot, k mu sigma and k mu sigma s (smoothed
    tables): the friction force of slot i is (k mu sigma)_i times its
    deflection plus its stiffness share of the damping, in contact only.
    """
    delta = q @ sys.g
    ddelta = v @ sys.g
    ksum = kab[:, 0] + kab[:, 1]
    share = np.where(ksum > 0, c * ddelta / np.where(ksum > 0, ksum, 1.0), 0.0)
    if backlash is None:
        d0, d1 = delta - eab[:, 0], delta - eab[:, 1]
    else:
        d0, d1 = _contact(delta - eab[:, 0], backlash), _contact(delta - eab[:, 1], backlash)
    # front-flank contact only (back-flank contact, with backlash, carries no friction)
    n0, n1 = np.maximum(d0 + share, 0.0), np.maximum(d1 + share, 0.0)
    total = tri[:, 0] * n0 + tri[:, 1] * n1
    moment = tri[:, 2] * n0 + tri[:, 3] * n1
    return total[:, None] * sys.h0 + moment[:, None] * sys.h1, total


def _acceleration(sys, q, v, force, f_ext):
    return -q @ sys.A.T - v @ sys.B.T - force[:, None] * sys.gm + f_ext * sys.minv


def _rhs(sys, q, v, kab, eab, c, f_ext, tri, backlash):
    """Acceleration, mesh force and off-line friction force at one stage."""
    force = _mesh_force(sys, q, v, kab, eab, c, backlash)
    if tri is None:
        return _acceleration(sys, q, v, force, f_ext), force, None
    qf, total = _friction(sys, q, v, kab, eab, c, backlash, tri)
    return _acceleration(sys, q, v, force, f_ext + qf), force, total


# --- preparation shared by the batched and the reference integrators -------------

def _check_friction(friction):
    """None, a Coulomb coefficient in [0, 1], or 'xu2007'."""
    if friction is None or friction == "xu2007":
        return friction
    if isinstance(friction, str):
        raise ParameterError(f"'friction' must be None, a Coulomb coefficient or 'xu2007', got {friction!r}.")
    return check_range("friction", friction, 0.0, 1.0)


def _tribology_tables(pair, raw, *, friction, film, speed_hz, load, lubricant, transition, n_per_mesh):
    """Smoothed per-slot friction tables (4, N) and film damping table (N,) of one case.

    ``raw`` are the unsmoothed mesh tables; each tooth pair's quantities are
    formed before the smoothing, so that a pair moving from the newer to the
    older slot keeps its own contact position.  Load- and speed-dependent
    values are taken at the case's mean speed and load.
    """
    from ._mesh_stiffness import _pair_slots

    n = raw.shape[-1]
    theta = 2 * np.pi * np.arange(n) / n
    (ua, _), (ub, _) = _pair_slots(pair, theta)
    s = pair.start_of_contact + pair.base_radius1 * np.stack([ua, ub])      # (2, N)
    k = raw[:2]
    ksum = k.sum(axis=0)
    # quasi-static load share of each pair (floor 1 N: the formulas have no unloaded limit)
    f_static = max(abs(load) / pair.base_radius2, 1.0)
    w_pair = f_static * np.divide(k, ksum, out=np.zeros_like(k), where=ksum > 0)
    omega1 = 2 * np.pi * speed_hz
    # rows: film damping, (unused), k mu sigma of both slots, k mu sigma s of both slots; _smooth
    # clips its first two rows at 0 (stiffness), which only the film damping may be
    rows = np.zeros((6, n))
    if friction is not None:
        sigma = np.sign(s - pair.base_radius1 * np.tan(pair.pressure_angle))
        if friction == "xu2007":
            with np.errstate(invalid="ignore", divide="ignore"):
                mu = np.where(w_pair > 0, xu_friction_coefficient(pair, s, omega1, w_pair, lubricant), 0.0)
        else:
            mu = np.full_like(s, friction)
        rows[2:4] = k * mu * sigma
        rows[4:6] = k * mu * sigma * s
    if film:
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.where(w_pair > 0, squeeze_film_damping(pair, s, omega1, w_pair, lubricant), 0.0)
        rows[0] = c.sum(axis=0)
    out = _smooth(rows, transition, n_per_mesh)
    return out[2:6], out[0]


def _prepare(pair, cases, *, model, drive, damping, backlash, n_per_mesh, sensor, transition,
             stiffness="potential_energy", n_harmonics=None, friction=None, lubricant=None, duration=1.0):
    if not isinstance(pair, GearPair):
        raise TypeError(f"'pair' must be a GearPair, got {type(pair).__name__}.")
    check_option("damping", damping, DAMPING)
    friction = _check_friction(friction)
    if backlash is not None:
        check_range("backlash", backlash, 0, 1e-3, unit="m")
    lubricant = Lubricant() if lubricant is None else lubricant
    if not isinstance(lubricant, Lubricant):
        raise TypeError(f"'lubricant' must be a Lubricant or None, got {type(lubricant).__name__}.")
    tribo = friction is not None or damping == "film"
    if tribo and (stiffness != "potential_energy" or n_harmonics is not None):
        raise ParameterError(
            "Tooth friction and film damping need the tooth pairs of stiffness='potential_energy' "
            "without n_harmonics (they act on each pair at its own contact position)."
        )
    drive = DriveTrain() if drive is None else drive
    sys = build_system(pair, model, drive, sensor)
    errors = _error_tables(pair, cases, n_per_mesh, transition, stiffness, n_harmonics)
    cache, raw_cache = {}, {}
    tables, speeds, loads, scale, zeta, phase, tri = [], [], [], [], [], [], []
    for i, case in enumerate(cases):
        if not isinstance(case, Case):
            raise TypeError(f"cases[{i}] must be a Case, got {type(case).__name__}.")
        key = (case.fault, case.relief)
        if key not in cache and tribo:
            # the tribology tables need each pair's raw curve; the stiffness is its smoothing
            raw_cache[key] = mesh_tables(pair, fault=case.fault, relief=case.relief, n_per_mesh=n_per_mesh,
                                         transition=0.0)
            cache[key] = _smooth(raw_cache[key], transition, n_per_mesh)
        elif key not in cache:
            cache[key] = mesh_tables(pair, fault=case.fault, relief=case.relief, n_per_mesh=n_per_mesh,
                                     method=stiffness, n_harmonics=n_harmonics, transition=transition)
        s = check_range(f"cases[{i}].stiffness_scale", case.stiffness_scale, 0.5, 1.5)
        tables.append(cache[key] * np.array([s, s, 1.0, 1.0])[:, None])
        speeds.append(profile_from_dict(case.speed))
        loads.append(profile_from_dict(case.load))
        scale.append(s)
        zeta.append(check_range(f"cases[{i}].damping_ratio", case.damping_ratio, 0.0, 0.5))
        phase.append(check_range(f"cases[{i}].phase", case.phase, -1e3, 1e3, unit="rad"))
        if tribo:
            tri.append(_tribology_tables(
                pair, raw_cache[key] * s, friction=friction, film=damping == "film",
                speed_hz=abs(speeds[-1].average(duration)), load=loads[-1].average(duration),
                lubricant=lubricant, transition=transition, n_per_mesh=n_per_mesh))
    tables = np.stack(tables)                      # (n, 4, n_table)
    k_mean = tables[:, :2].sum(axis=1).mean(axis=1)
    m_e = pair.equivalent_mass
    zeta = np.asarray(zeta)
    if damping == "ratio":
        c_const, mu = 2 * zeta * np.sqrt(k_mean * m_e), np.zeros_like(zeta)
    elif damping == "proportional":
        c_const, mu = np.zeros_like(zeta), 2 * zeta * np.sqrt(m_e / k_mean)
    else:
        c_const, mu = np.zeros_like(zeta), np.zeros_like(zeta)
    if tribo:
        if friction is not None:
            # the friction rows join the stiffness tables: one interpolation serves both
            tables = np.concatenate([tables, np.stack([f for f, _ in tri])], axis=1)
        c_film = np.stack([c for _, c in tri]) if damping == "film" else None
    else:
        c_film = None
    k_max = tables[:, :2].sum(axis=1).max()
    eig = np.linalg.eigvals(sys.A + k_max * np.outer(sys.gm, sys.g))
    sys.k_ref = float(np.sqrt(np.max(np.abs(eig))))
    return sys, tables, speeds, loads, np.asarray(phase), c_const, mu, c_film, errors


def _error_tables(pair, cases, n_per_mesh, transition, stiffness, n_harmonics):
    """The tooth-error tables of a batch: None without any, else (tables, case -> table index, revolutions).

    One table per distinct pattern (not per case: over the hunting period
    a table is ``z2 / gcd(z1, z2)`` times the stiffness table's length);
    index -1 marks a case without tooth errors.
    """
    from ._tooth_errors import ToothErrors

    patterns, which = [], []
    for i, case in enumerate(cases):
        te = getattr(case, "tooth_errors", None)
        if te is not None and not isinstance(te, ToothErrors):
            raise TypeError(f"cases[{i}].tooth_errors must be a ToothErrors or None, got {type(te).__name__}.")
        if te is None or not te.any():
            which.append(-1)
            continue
        idx = next((k for k, p in enumerate(patterns) if p is te), None)
        if idx is None:
            patterns.append(te)
            idx = len(patterns) - 1
        which.append(idx)
    if not patterns:
        return None
    if stiffness != "potential_energy" or n_harmonics is not None:
        raise ParameterError("Tooth errors need the tooth pairs of stiffness='potential_energy' without n_harmonics.")
    revs = max(p.revolutions(pair) for p in patterns)
    # a pinion-only pattern (1 revolution) is tiled to the common period
    tables = np.stack([np.tile(p.table(pair, n_per_mesh, transition), (1, revs // p.revolutions(pair)))
                       for p in patterns])
    return tables, np.asarray(which), revs


def _add_tooth_errors(tab, errors, theta):
    """Add the tooth-error deviation to the looked-up slot deviations (rows 2-3 of ``tab``), in place."""
    from ._rk4_numba import periodic_lookup

    if errors is None:
        return tab
    tables, which, revs = errors
    n_tab = tables.shape[-1]
    sel = np.flatnonzero(which >= 0)
    if sel.size:
        period = 2 * np.pi * revs
        value = periodic_lookup(np.ascontiguousarray(tables, dtype=np.float64),
                                np.ascontiguousarray(which[sel], dtype=np.intp),
                                np.ascontiguousarray(theta[sel], dtype=np.float64), period, n_tab / period,
                                np.empty((sel.size, 2, theta.shape[1])))
        tab[sel, 2:4] += value
    return tab


def _lookup(tables, theta):
    """Linear interpolation of per-signal periodic tables (n, r, N) at angles (n, m)."""
    from ._rk4_numba import periodic_lookup

    n, n_tab = tables.shape[0], tables.shape[-1]
    return periodic_lookup(np.ascontiguousarray(tables, dtype=np.float64), np.arange(n, dtype=np.intp),
                           np.ascontiguousarray(theta, dtype=np.float64), 2 * np.pi, n_tab / (2 * np.pi),
                           np.empty((n, tables.shape[1], theta.shape[1])))


def _damping(tab, c_const, mu, c_film, theta):
    """Mesh damping (n, m) at the looked-up stiffness ``tab`` (n, r, m)."""
    if c_film is not None:
        return _lookup(c_film[:, None, :], theta)[:, 0]
    return c_const[:, None] + mu[:, None] * (tab[:, 0] + tab[:, 1])


def _profile_rows(profiles, t, what):
    """``p.integral(t)``, ``p.derivative(t)`` or ``p.value(t)`` of every profile, (n, len(t)).

    The constant profiles in one product (the same arithmetic, row by row,
    cost a fifth of a 1-DOF simulation in Python calls), the others one by one.
    """
    out = np.empty((len(profiles), t.size))
    const = [i for i, p in enumerate(profiles) if type(p) is Constant]
    if const:
        level = np.array([profiles[i].level for i in const], dtype=float)[:, None]
        out[const] = level * t if what == "integral" else (0.0 if what == "derivative" else level)
    for i, p in enumerate(profiles):
        if type(p) is not Constant:
            out[i] = getattr(p, what)(t)
    return out


def _conditions(speeds, loads, phase, t):
    """Nominal angle, angular acceleration and load torque, each (n, len(t))."""
    theta = 2 * np.pi * _profile_rows(speeds, t, "integral") + phase[:, None]
    accel = 2 * np.pi * _profile_rows(speeds, t, "derivative")
    torque = _profile_rows(loads, t, "value")
    return theta, accel, torque


def _static_state(sys, tables, theta0, torque0, accel0, backlash):
    """Static equilibrium under the mean mesh stiffness, to start without a large transient.

    The mean rather than the instantaneous stiffness: the slow drive-train
    modes then start at their mean twist, and only the fast, well-damped
    mesh modes see the initial mismatch.
    """
    n, d = tables.shape[0], sys.g.size
    k = tables[:, 0].mean(axis=1) + tables[:, 1].mean(axis=1)
    f = torque0[:, None] * sys.w_load + accel0[:, None] * sys.w_acc
    e_force = (tables[:, 0] * tables[:, 2] + tables[:, 1] * tables[:, 3]).mean(axis=1)
    K = sys.A[None] + (k[:, None, None] * np.outer(sys.gm, sys.g)[None])
    rhs = f * sys.minv + e_force[:, None] * sys.gm
    if d == 1:
        q0 = rhs / np.maximum(K[:, :, 0], 1e-30)
    else:
        q0 = np.linalg.solve(K, rhs[..., None])[..., 0]
    return q0, np.zeros((n, d))


# --- public API -----------------------------------------------------------------

def simulate_gear_vibration(
    pair: GearPair,
    cases: Sequence[Case],
    *,
    fs: float,
    n_samples: int,
    model: str = "6dof",
    drive: DriveTrain | None = None,
    damping: str = "ratio",
    backlash: float | None = None,
    sensor: str = "pinion",
    warmup: float = 0.02,
    n_per_mesh: int = 512,
    transition: float = 0.02,
    stiffness: str = "potential_energy",
    n_harmonics: int | None = None,
    step_factor: float = 0.1,
    substeps: int | None = None,
    oversample: int = 8,
    chunk: int = 256,
    friction: float | str | None = None,
    lubricant: Lubricant | None = None,
    record_state: bool = False,
    progress: Callable[..., Any] | None = None,
    compiled: bool = True,
) -> GearVibration:
    """Simulate the vibration of a gear pair for a batch of cases at once.

    Parameters
    ----------
    pair : GearPair
        Geometry, material and inertias.
    cases : sequence of Case
        One per signal: speed and load profiles, fault, relief, phase, scatter.
    fs : float
        Sampling rate of the output in Hz.
    n_samples : int
        Samples per signal.
    model : {'6dof', '1dof', '2dof-torsion', '4dof', '8dof'}, default='6dof'
        The model of the family (module docstring; README table).
    drive : DriveTrain or None
        Shafts, bearings and speed control of the 2- to 8-DOF models.
    damping : {'ratio', 'proportional', 'film'}, default='ratio'
        Mesh damping: constant (the case's damping ratio of the mean
        stiffness), proportional to k(theta) (the same ratio at the mean), or
        the lubricant film's squeeze damping of each pair in contact at the
        case's mean speed and load (``lubricant``; the damping ratio is unused).
    backlash : float or None
        Total backlash in m; None keeps every pair in (linear) contact.
    sensor : {'pinion', 'gear', 'pinion-offline', 'gear-offline'}, default='pinion'
        Bearing whose acceleration the 6-DOF ('pinion', 'gear': along the
        line of action) and 8-DOF models return (also across the line).
    warmup : float, default=0.02
        Seconds integrated before t = 0 and discarded (decay of the start transient).
    n_per_mesh : int, default=512
        Mesh-stiffness table points per mesh period.
    transition : float, default=0.02
        Fraction of a mesh period over which stiffness changes are smoothed.
    stiffness : {'potential_energy', 'rectangular'}, default='potential_energy'
        Mesh stiffness model (see :func:`mesh_stiffness`).
    n_harmonics : int or None
        Use the Fourier series of that many mesh harmonics instead (0 gives
        the constant mean stiffness).
    step_factor : float, default=0.1
        Integration step h = step_factor / omega_max, omega_max the highest
        natural frequency (rad/s) at the largest mesh stiffness; rounded so
        that a whole number of steps fits each output sample.  Up to 2.5 (the
        RK4 stability limit is 2.83), for models whose fastest mode is a
        quasi-static one (very stiff bearings) and is damped numerically.
    substeps : int or None
        Integration steps per internal sample (``fs * oversample``); None sets
        it from ``step_factor``.
        Fix it to make results independent of how cases are batched.
    oversample : int, default=8
        The sensor velocity is recorded at ``oversample * fs``, low-pass
        filtered (linear-phase FIR, pass band to 0.8 fs/2, stop band from
        fs/2, 80 dB), differentiated and decimated, so that resonances and
        mesh harmonics above the Nyquist frequency do not alias into the
        acceleration; 1 returns the raw acceleration samples.  DTE and mesh
        force are sampled without filtering.
    chunk : int, default=256
        Internal samples per block of precomputed conditions (memory, not result).
    friction : None, float or 'xu2007'
        Tooth sliding friction: None (none), a Coulomb coefficient, or the
        coefficient of Xu et al. (2007) from each pair's Hertz pressure,
        slide-to-roll ratio and entraining velocity at the case's mean speed
        and load.  0.0 runs the friction terms with a zero coefficient.
    lubricant : Lubricant or None
        Oil and roughness for 'xu2007' and film damping (None: the defaults).
    record_state : bool, default=False
        Also return the deviation coordinates and rates (``state``).
    progress : callable or None, default=None
        Called after each block with the fraction of the integration done (0 to 1].
    compiled : bool, default=True
        Run the RK4 steps in the compiled kernel (``_rk4_numba.rk4_block``,
        the same arithmetic, equal to rounding); False runs the numpy loop.

    Returns
    -------
    GearVibration
    """
    fs = check_fs(fs)
    n_samples = ensure_int("n_samples", n_samples, minimum=1)
    warmup = check_range("warmup", warmup, 0, 10, unit="s")
    # RK4 is stable to h omega = 2.83; above ~0.3 only quasi-static (very stiff) modes should be that fast
    step_factor = check_range("step_factor", step_factor, 0, 2.5, low_inclusive=False)
    cases = list(cases)
    if not cases:
        raise ParameterError("'cases' is empty; give at least one Case.")
    duration = n_samples / fs
    sys, tables, speeds, loads, phase, c_const, mu, c_film, errors = _prepare(
        pair, cases, model=model, drive=drive, damping=damping, backlash=backlash,
        n_per_mesh=n_per_mesh, sensor=sensor, transition=transition,
        stiffness=stiffness, n_harmonics=n_harmonics, friction=friction, lubricant=lubricant,
        duration=duration,
    )
    with_friction = friction is not None
    for i, p in enumerate(speeds):
        p.check_positive(f"cases[{i}].speed", duration)
    q_os = ensure_int("oversample", oversample, minimum=1)
    fs_int = fs * q_os
    n_sub = required_substeps(sys.k_ref, fs_int, step_factor) if substeps is None else ensure_int("substeps", substeps, minimum=1)
    h = 1.0 / (fs_int * n_sub)
    taps = _antialias_taps(q_os, fs)
    pad = -(-(taps.size // 2) // q_os) + 1 if q_os > 1 else 0
    n_warm = max(int(round(warmup * fs)), pad)
    n_total = (n_warm + n_samples + pad) * q_os
    t0 = -n_warm / fs
    n = len(cases)

    theta0, acc0, torque0 = _conditions(speeds, loads, phase, np.array([t0]))
    q, v = _static_state(sys, tables, theta0[:, 0], torque0[:, 0], acc0[:, 0], backlash)
    d = sys.g.size
    # rows: sensor acceleration, DTE, mesh force, sensor velocity, friction force, then the state
    n_rows = 5 + (2 * d if record_state else 0)
    rec = np.zeros((n_rows, n, n_total))
    fric = None

    def stage(q_, v_, i):
        tri = tab[:, 4:8, i] if with_friction else None
        return _rhs(sys, q_, v_, tab[:, :2, i], tab[:, 2:4, i], c_all[:, i], f_ext[:, :, i], tri, backlash)

    for start in range(0, n_total, chunk):
        stop = min(start + chunk, n_total)
        # conditions at every half step of the block
        t_fine = t0 + (start + np.arange((stop - start) * 2 * n_sub + 1) / (2 * n_sub)) / fs_int
        theta, accel, torque = _conditions(speeds, loads, phase, t_fine)
        tab = _add_tooth_errors(_lookup(tables, theta), errors, theta)   # (n, 4 or 8, m)
        f_ext = torque[:, None, :] * sys.w_load[None, :, None] + accel[:, None, :] * sys.w_acc[None, :, None]
        c_all = _damping(tab, c_const, mu, c_film, theta)
        # the compiled kernel holds the frictionless mesh force; friction and the state record run in numpy
        use_kernel = compiled and not with_friction and not record_state
        if use_kernel:
            from ._rk4_numba import rk4_block

            q, v = np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(v, dtype=np.float64)
            rk4_block(q, v, np.ascontiguousarray(tab), np.ascontiguousarray(c_all), np.ascontiguousarray(f_ext),
                      sys.A, sys.B, sys.g, sys.gm, sys.minv, np.asarray(sys.sensor, dtype=np.float64), h, n_sub,
                      backlash is not None, 0.0 if backlash is None else float(backlash), rec, start, stop - start)
        for i_out in range(0 if use_kernel else stop - start):
            for j in range(n_sub):
                i0 = 2 * (i_out * n_sub + j)
                a1, k1f, fric = stage(q, v, i0)
                if j == 0:
                    col = start + i_out
                    rec[0, :, col] = a1 @ sys.sensor
                    rec[1, :, col] = q @ sys.g
                    rec[2, :, col] = k1f
                    rec[3, :, col] = v @ sys.sensor
                    if with_friction:
                        rec[4, :, col] = fric
                    if record_state:
                        rec[5:5 + d, :, col] = q.T
                        rec[5 + d:, :, col] = v.T
                q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
                a2 = stage(q2, v2, i0 + 1)[0]
                q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
                a3 = stage(q3, v3, i0 + 1)[0]
                q4, v4 = q + h * v3, v + h * a3
                a4 = stage(q4, v4, i0 + 2)[0]
                q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
                v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        if not np.all(np.isfinite(q)):
            raise ParameterError("The integration diverged; reduce 'step_factor' or check the parameters.")
        if progress is not None:
            progress(stop / n_total)

    if q_os > 1:
        # The sensor signal is band-limited before decimation.  Filtering the sampled
        # acceleration would keep what already aliased at the internal rate (the mass line of
        # a lumped model is flat up to the integrator's band), so the exact state velocity is
        # filtered and differentiated instead (4th-order central difference at fs * oversample).
        vel = fftconvolve(rec[3], taps[None, :], mode="same", axes=-1)
        acc = np.empty_like(vel)
        acc[:, 2:-2] = (-vel[:, 4:] + 8 * vel[:, 3:-1] - 8 * vel[:, 1:-3] + vel[:, :-4]) * (fs_int / 12)
        acc[:, :2] = acc[:, 2:3]
        acc[:, -2:] = acc[:, -3:-2]
        rec[0] = acc
        # DTE, forces and state are sampled as they are
        rec = rec[:, :, ::q_os]
    out = rec[:, :, n_warm:n_warm + n_samples]

    t = np.arange(n_samples) / fs
    theta_out, _, _ = _conditions(speeds, loads, phase, t)
    speed_out = np.stack([p.value(t) for p in speeds])
    return GearVibration(
        t=t,
        acceleration=out[0],
        dte=out[1],
        mesh_force=out[2],
        speed_hz=speed_out,
        angle=theta_out,
        tach=[_tach_times(t, th) for th in theta_out],
        fs=fs,
        info={"model": model, "substeps": n_sub, "step_s": h, "omega_max": sys.k_ref,
              "damping": damping, "backlash": backlash, "sensor": sensor, "warmup_s": warmup,
              "oversample": q_os, "n_per_mesh": n_per_mesh, "transition": transition, "step_factor": step_factor,
              "stiffness": stiffness, "n_harmonics": n_harmonics, "friction": friction,
              "state_names": sys.names + tuple(f"d{name}" for name in sys.names)},
        friction_force=out[4] if with_friction else None,
        state=np.ascontiguousarray(out[5:].transpose(1, 0, 2)) if record_state else None,
    )


def _antialias_taps(q, fs):
    """Linear-phase low-pass for decimation by ``q``: pass to 0.8 fs/2, stop from fs/2 (80 dB)."""
    if q == 1:
        return np.ones(1)
    fs_int = q * fs
    width = 0.2 * fs / 2
    numtaps, beta = kaiserord(80.0, width / (fs_int / 2))
    numtaps |= 1
    return firwin(numtaps, 0.9 * fs / 2, window=("kaiser", beta), fs=fs_int)


def required_substeps(omega_max, fs, step_factor=0.1):
    """Steps per output sample so that h * omega_max <= step_factor."""
    return max(1, int(np.ceil(omega_max / (fs * step_factor))))


def highest_natural_frequency(pair, cases, *, model="6dof", drive=None, n_per_mesh=512, **kw):
    """Highest natural frequency (rad/s) of the batch at its largest mesh stiffness."""
    sys = _prepare(pair, cases, model=model, drive=drive, damping="ratio", backlash=None,
                   n_per_mesh=n_per_mesh, sensor="pinion", transition=kw.get("transition", 0.02),
                   stiffness=kw.get("stiffness", "potential_energy"), n_harmonics=kw.get("n_harmonics"))[0]
    return sys.k_ref


def _tach_times(t, theta):
    """Times at which theta crosses a multiple of 2 pi (linear interpolation)."""
    rev = theta / (2 * np.pi)
    k = np.floor(rev)
    idx = np.flatnonzero(np.diff(k) > 0)
    target = k[idx + 1]
    frac = (target - rev[idx]) / (rev[idx + 1] - rev[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


def simulate_reference(pair: GearPair, case: Case, *, fs: float, n_samples: int, model: str = "6dof",
                       drive: DriveTrain | None = None, damping: str = "ratio", backlash: float | None = None,
                       sensor: str = "pinion", warmup: float = 0.02, n_per_mesh: int = 512, transition: float = 0.02,
                       stiffness: str = "potential_energy", n_harmonics: int | None = None,
                       friction: float | str | None = None, lubricant: Lubricant | None = None, rtol: float = 1e-10,
                       atol: float = 1e-14, method: str = "DOP853") -> GearVibration:
    """The same equations for one case, integrated by ``scipy.integrate.solve_ivp``.

    Slow; for verifying :func:`simulate_gear_vibration`.  Returns a
    :class:`GearVibration` with one signal (with its ``state`` and, with
    ``friction``, its ``friction_force``).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    case : Case
        The one signal's condition and fault.
    fs, n_samples, model, drive, damping, backlash, sensor, warmup, n_per_mesh, transition, stiffness, n_harmonics, friction, lubricant
        As in :func:`simulate_gear_vibration`.
    rtol, atol : float, default=1e-10, 1e-14
        Relative and absolute tolerance of the integrator.
    method : str, default='DOP853'
        ``solve_ivp`` method.

    Returns
    -------
    GearVibration
        One signal.
    """
    from scipy.integrate import solve_ivp

    fs = check_fs(fs)
    sys, tables, speeds, loads, phase, c_const, mu, c_film, errors = _prepare(
        pair, [case], model=model, drive=drive, damping=damping, backlash=backlash,
        n_per_mesh=n_per_mesh, sensor=sensor, transition=transition,
        stiffness=stiffness, n_harmonics=n_harmonics, friction=friction, lubricant=lubricant,
        duration=n_samples / fs,
    )
    d = sys.g.size
    t0 = -int(round(warmup * fs)) / fs

    def forces(t, y):
        q, v = y[None, :d], y[None, d:]
        theta, accel, torque = _conditions(speeds, loads, phase, np.array([t]))
        tab = _add_tooth_errors(_lookup(tables, theta), errors, theta)
        c = _damping(tab, c_const, mu, c_film, theta)[:, 0]
        tab = tab[:, :, 0]
        f_ext = (torque[:, 0] * sys.w_load + accel[:, 0] * sys.w_acc)[None]
        tri = tab[:, 4:8] if friction is not None else None
        a, F, fric = _rhs(sys, q, v, tab[:, :2], tab[:, 2:4], c, f_ext, tri, backlash)
        return q, v, F, a, fric

    def rhs(t, y):
        _, v, _, a, _ = forces(t, y)
        return np.concatenate([v[0], a[0]])

    theta0, acc0, torque0 = _conditions(speeds, loads, phase, np.array([t0]))
    q0, v0 = _static_state(sys, tables, theta0[:, 0], torque0[:, 0], acc0[:, 0], backlash)
    t = np.arange(n_samples) / fs
    max_step = 1.0 / (fs * 4)
    sol = solve_ivp(rhs, (t0, t[-1]), np.concatenate([q0[0], v0[0]]), method=method, t_eval=t,
                    rtol=rtol, atol=atol, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    acc, dte, force, fric_out = (np.zeros(n_samples) for _ in range(4))
    for i, ti in enumerate(t):
        q, v, F, a, fric = forces(ti, sol.y[:, i])
        acc[i], dte[i], force[i] = (a @ sys.sensor)[0], (q @ sys.g)[0], F[0]
        if fric is not None:
            fric_out[i] = fric[0]
    theta_out, _, _ = _conditions(speeds, loads, phase, t)
    return GearVibration(t=t, acceleration=acc[None], dte=dte[None], mesh_force=force[None],
                         speed_hz=speeds[0].value(t)[None], angle=theta_out, tach=[_tach_times(t, theta_out[0])],
                         fs=fs, info={"model": model, "method": method, "rtol": rtol, "nfev": sol.nfev,
                                      "state_names": sys.names + tuple(f"d{name}" for name in sys.names)},
                         friction_force=fric_out[None] if friction is not None else None,
                         state=sol.y[None])
