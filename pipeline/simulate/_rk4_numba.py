"""Compiled RK4 steps of the batched gear-vibration integrator (numba).

The same arithmetic as the numpy loop in
:func:`gearpipe.simulate.simulate_gear_vibration` (``_mesh_force``,
``_acceleration`` and the classical RK4 update), one case at a time: the
numpy loop pays Python and dispatch overhead on every step whatever the
batch size, this kernel pays per case and step only, so splitting a batch
over processes divides the work. Results agree with the numpy loop to
rounding (matrix products are summed in another order than BLAS sums them).
Compiled on first use and cached on disk like the EMD kernels.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = ["rk4_block"]

_JIT = {"nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def _force(q, v, g, k0, k1, e0, e1, c, has_backlash, backlash):
    """``_mesh_force`` for one case."""
    delta = 0.0
    ddelta = 0.0
    for i in range(g.shape[0]):
        delta += q[i] * g[i]
        ddelta += v[i] * g[i]
    if not has_backlash:
        elastic = (k0 + k1) * delta - (k0 * e0 + k1 * e1)
        return elastic + c * ddelta, delta
    d0 = delta - e0
    d0 = d0 if d0 > 0 else (d0 + backlash if d0 < -backlash else 0.0)
    d1 = delta - e1
    d1 = d1 if d1 > 0 else (d1 + backlash if d1 < -backlash else 0.0)
    elastic = k0 * d0 + k1 * d1
    touching = (d0 != 0 and k0 > 0) or (d1 != 0 and k1 > 0)
    force = elastic + (c * ddelta if touching else 0.0)
    if elastic > 0:
        return max(force, 0.0), delta
    if elastic < 0:
        return min(force, 0.0), delta
    return 0.0, delta


@njit(**_JIT)
def _accel(q, v, force, f_ext, A, B, gm, minv, out):
    """``_acceleration`` for one case into ``out``."""
    d = q.shape[0]
    for i in range(d):
        s = 0.0
        for k in range(d):
            s += -q[k] * A[i, k]
        t = 0.0
        for k in range(d):
            t += v[k] * B[i, k]
        out[i] = s - t - force * gm[i] + f_ext[i] * minv[i]


@njit(**_JIT)
def _stage(qs, vs, c, idx, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, out):
    """Mesh force and acceleration (into ``out``) of case ``c`` at half step ``idx``; returns (force, delta)."""
    f, delta = _force(qs, vs, g, tab[c, 0, idx], tab[c, 1, idx], tab[c, 2, idx], tab[c, 3, idx],
                      c_all[c, idx], has_backlash, backlash)
    _accel(qs, vs, f, f_ext[c, :, idx], A, B, gm, minv, out)
    return f, delta


@njit(**_JIT)
def rk4_block(q, v, tab, c_all, f_ext, A, B, g, gm, minv, sensor, h, n_sub, has_backlash, backlash,
              rec, start, n_out):
    """Advance every case ``n_out`` internal samples of ``n_sub`` RK4 steps; record as the numpy loop does.

    ``q``, ``v`` (n, d) are updated in place; ``tab`` (n, 4, m), ``c_all``
    (n, m) and ``f_ext`` (n, d, m) hold the conditions at every half step
    of the block; ``rec`` (4, n, n_total) receives sensor acceleration,
    deflection, mesh force and sensor velocity at each internal sample;
    ``sensor`` (d,) weighs the coordinates into the sensor's acceleration and velocity.
    """
    n, d = q.shape
    a1 = np.empty(d)
    a2 = np.empty(d)
    a3 = np.empty(d)
    a4 = np.empty(d)
    q2 = np.empty(d)
    v2 = np.empty(d)
    q3 = np.empty(d)
    v3 = np.empty(d)
    q4 = np.empty(d)
    v4 = np.empty(d)
    hh = 0.5 * h
    h6 = h / 6
    for c in range(n):
        qc = q[c]
        vc = v[c]
        for i_out in range(n_out):
            for j in range(n_sub):
                i0 = 2 * (i_out * n_sub + j)
                f1, delta = _stage(qc, vc, c, i0, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, a1)
                if j == 0:
                    rec[0, c, start + i_out] = np.dot(a1, sensor)
                    rec[1, c, start + i_out] = delta
                    rec[2, c, start + i_out] = f1
                    rec[3, c, start + i_out] = np.dot(vc, sensor)
                for i in range(d):
                    q2[i] = qc[i] + hh * vc[i]
                    v2[i] = vc[i] + hh * a1[i]
                _stage(q2, v2, c, i0 + 1, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, a2)
                for i in range(d):
                    q3[i] = qc[i] + hh * v2[i]
                    v3[i] = vc[i] + hh * a2[i]
                _stage(q3, v3, c, i0 + 1, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, a3)
                for i in range(d):
                    q4[i] = qc[i] + h * v3[i]
                    v4[i] = vc[i] + h * a3[i]
                _stage(q4, v4, c, i0 + 2, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, a4)
                for i in range(d):
                    qn = qc[i] + h6 * (vc[i] + 2 * v2[i] + 2 * v3[i] + v4[i])
                    vn = vc[i] + h6 * (a1[i] + 2 * a2[i] + 2 * a3[i] + a4[i])
                    qc[i] = qn
                    vc[i] = vn
