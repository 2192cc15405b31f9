"""Compiled RK4 steps of the batched gear-vibration integrator (numba).

The same arithmetic as the numpy loop in
:func:`gearpipe.simulate.simulate_gear_vibration` (``_mesh_force``,
``_acceleration`` and the classical RK4 update), one case at a time: the
numpy loop pays Python and dispatch overhead on every step whatever the
batch size, this kernel pays per case and step only, so splitting a batch
over processes divides the work. Results agree with the numpy loop to
rounding (matrix products are summed in another order than BLAS sums them).
:func:`periodic_lookup` interpolates the mesh tables at the angles of a
block, with the arithmetic of the numpy gather. Compiled on first use and
cached on disk like the EMD kernels.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = ["rk4_block", "periodic_lookup"]

_JIT = {"nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def _mesh_force(delta, ddelta, k0, k1, e0, e1, damping, has_backlash, backlash):
    """``_dynamics._mesh_force`` of one case from its deflection and rate along the line of action."""
    if not has_backlash:
        return (k0 + k1) * delta - (k0 * e0 + k1 * e1) + damping * ddelta
    d0 = delta - e0
    d0 = d0 if d0 > 0 else (d0 + backlash if d0 < -backlash else 0.0)
    d1 = delta - e1
    d1 = d1 if d1 > 0 else (d1 + backlash if d1 < -backlash else 0.0)
    elastic = k0 * d0 + k1 * d1
    touching = (d0 != 0 and k0 > 0) or (d1 != 0 and k1 > 0)
    force = elastic + (damping * ddelta if touching else 0.0)
    # the teeth push, never pull: the force keeps the sign of the elastic part or vanishes
    if elastic > 0:
        return max(force, 0.0)
    if elastic < 0:
        return min(force, 0.0)
    return 0.0


@njit(**_JIT)
def _stage(qs, vs, c, idx, tab, c_all, f_ext, A, B, g, gm, minv, has_backlash, backlash, out):
    """Mesh force and acceleration (into ``out``) of case ``c`` at half step ``idx``; returns (force, delta).

    Every array is read by scalar index: slicing a view of ``f_ext`` per
    stage cost as much as the arithmetic of a 1-DOF case.
    """
    d = qs.shape[0]
    delta = 0.0
    ddelta = 0.0
    for i in range(d):
        delta += qs[i] * g[i]
        ddelta += vs[i] * g[i]
    k0 = tab[c, 0, idx]
    k1 = tab[c, 1, idx]
    e0 = tab[c, 2, idx]
    e1 = tab[c, 3, idx]
    damping = c_all[c, idx]
    force = _mesh_force(delta, ddelta, k0, k1, e0, e1, damping, has_backlash, backlash)
    for i in range(d):
        s = 0.0
        for k in range(d):
            s += -qs[k] * A[i, k]
        t = 0.0
        for k in range(d):
            t += vs[k] * B[i, k]
        out[i] = s - t - force * gm[i] + f_ext[c, i, idx] * minv[i]
    return force, delta


@njit(**_JIT)
def _accel_1dof(q, v, k0, k1, e0, e1, damping, fe, g0, a00, b00, gm0, minv0, has_backlash, backlash):
    """``_stage`` of a one-coordinate model in scalars: (acceleration, force, delta), the same arithmetic."""
    delta = 0.0 + q * g0
    ddelta = 0.0 + v * g0
    force = _mesh_force(delta, ddelta, k0, k1, e0, e1, damping, has_backlash, backlash)
    return (0.0 + (-q * a00)) - (0.0 + v * b00) - force * gm0 + fe * minv0, force, delta


@njit(**_JIT)
def _rk4_block_1dof(q, v, tab, c_all, f_ext, A, B, g, gm, minv, sensor, h, n_sub, has_backlash, backlash,
                    rec, start, n_out):
    """``rk4_block`` for one coordinate (the 1-DOF model), the state in scalars: 4x faster, equal bit for bit."""
    hh = 0.5 * h
    h6 = h / 6
    g0, a00, b00, gm0, minv0, s0 = g[0], A[0, 0], B[0, 0], gm[0], minv[0], sensor[0]
    for c in range(q.shape[0]):
        qc = q[c, 0]
        vc = v[c, 0]
        for i_out in range(n_out):
            for j in range(n_sub):
                i0 = 2 * (i_out * n_sub + j)
                i1 = i0 + 1
                i2 = i0 + 2
                a1, f1, delta = _accel_1dof(qc, vc, tab[c, 0, i0], tab[c, 1, i0], tab[c, 2, i0], tab[c, 3, i0],
                                            c_all[c, i0], f_ext[c, 0, i0], g0, a00, b00, gm0, minv0,
                                            has_backlash, backlash)
                if j == 0:
                    rec[0, c, start + i_out] = a1 * s0
                    rec[1, c, start + i_out] = delta
                    rec[2, c, start + i_out] = f1
                    rec[3, c, start + i_out] = vc * s0
                q2 = qc + hh * vc
                v2 = vc + hh * a1
                a2 = _accel_1dof(q2, v2, tab[c, 0, i1], tab[c, 1, i1], tab[c, 2, i1], tab[c, 3, i1], c_all[c, i1],
                                 f_ext[c, 0, i1], g0, a00, b00, gm0, minv0, has_backlash, backlash)[0]
                q3 = qc + hh * v2
                v3 = vc + hh * a2
                a3 = _accel_1dof(q3, v3, tab[c, 0, i1], tab[c, 1, i1], tab[c, 2, i1], tab[c, 3, i1], c_all[c, i1],
                                 f_ext[c, 0, i1], g0, a00, b00, gm0, minv0, has_backlash, backlash)[0]
                q4 = qc + h * v3
                v4 = vc + h * a3
                a4 = _accel_1dof(q4, v4, tab[c, 0, i2], tab[c, 1, i2], tab[c, 2, i2], tab[c, 3, i2], c_all[c, i2],
                                 f_ext[c, 0, i2], g0, a00, b00, gm0, minv0, has_backlash, backlash)[0]
                qn = qc + h6 * (vc + 2 * v2 + 2 * v3 + v4)
                vn = vc + h6 * (a1 + 2 * a2 + 2 * a3 + a4)
                qc = qn
                vc = vn
        q[c, 0] = qc
        v[c, 0] = vc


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
    if d == 1:  # loops of one trip cost more than the 1-DOF arithmetic
        _rk4_block_1dof(q, v, tab, c_all, f_ext, A, B, g, gm, minv, sensor, h, n_sub, has_backlash, backlash,
                        rec, start, n_out)
        return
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
    qc = np.empty(d)  # the case's state in a local copy, written back at the end of the block
    vc = np.empty(d)
    hh = 0.5 * h
    h6 = h / 6
    for c in range(n):
        for i in range(d):
            qc[i] = q[c, i]
            vc[i] = v[c, i]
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
        for i in range(d):
            q[c, i] = qc[i]
            v[c, i] = vc[i]


@njit(**_JIT)
def periodic_lookup(tables, which, theta, period, scale, out):
    """Linear interpolation of periodic tables at angles; fills and returns ``out``.

    ``tables`` (n_tables, r, N), ``which`` (n,) the table of each case,
    ``theta`` (n, m) angles (rad), ``period`` the tables' period (rad),
    ``scale`` = N / period; ``out`` (n, r, m).  The arithmetic of the numpy
    code it replaces (``np.mod(theta, period) * scale``, then a gather), to
    the last bit, without numpy's floor division inside ``np.mod`` or the
    (n, r, m) index arrays of the gather.
    """
    r, n_tab = tables.shape[1], tables.shape[2]
    n, m = theta.shape
    i0s = np.empty(m, np.intp)
    i1s = np.empty(m, np.intp)
    frac = np.empty(m)
    for c in range(n):
        for j in range(m):
            # np.mod: the C remainder, moved into [0, period) when its sign differs from the period's
            w = np.fmod(theta[c, j], period)
            if w != 0.0:
                if (w < 0) != (period < 0):
                    w += period
            else:
                w = 0.0
            x = w * scale
            i = int(np.floor(x))
            frac[j] = x - i
            i %= n_tab
            i0s[j] = i
            i1s[j] = (i + 1) % n_tab
        t = which[c]
        for k in range(r):
            for j in range(m):
                out[c, k, j] = tables[t, k, i0s[j]] * (1 - frac[j]) + tables[t, k, i1s[j]] * frac[j]
    return out
