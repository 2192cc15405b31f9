"""Compiled EMD, EEMD and CEEMDAN: PyEMD 1.10.0's algorithm under numba.

Every step follows ``PyEMD.EMD`` with :data:`~gearpipe.decompose.EMD_CONFIG`
(``extrema_detection='simple'``, ``nbsym=2``, cubic envelopes, the three
Huang/Rilling stopping tests, ``MAX_ITERATION=1000``, ``FIXE=FIXE_H=0``),
line for line:

* extrema: sign changes of the first difference, flat plateaus reduced to
  their middle sample (rounded half to even, as ``np.round``), zero
  crossings counted with runs of zeros as one crossing
  (``EMD._find_extrema_simple``);
* boundary: ``nbsym`` extrema mirrored about the first/last extremum or the
  end sample (``EMD.prepare_points_simple``), consecutive duplicate knots
  removed;
* envelopes: with more than 3 knots SciPy's ``CubicSpline`` (not-a-knot
  ends; its tridiagonal system solved as LAPACK ``dgtsv`` does, with partial
  pivoting; evaluated as ``PPoly`` does), with 3 knots PyEMD's
  ``cubic_spline_3pts``;
* stopping: ``check_imf`` (scaled variance, standard deviation, energy
  ratio) together with ``|#extrema - #zero crossings| < 2``, and
  ``end_condition`` (range, total power) between IMFs.

What differs is only floating-point summation order (numpy sums by pairwise
blocks, these kernels left to right), which changes results at the level of
1e-15 relative and so, on a knife-edge threshold test, could in principle
change an iteration count. The extrema detected in one sifting step are
reused for the envelopes and the next step, where PyEMD finds them three
times.

The functions are compiled on first use and cached on disk
(``cache=True``, in ``__pycache__`` next to this file, or numba's user-wide
cache directory when that is read-only), so later processes load them in
a second or two (see :mod:`gearpipe._jit`).
"""
from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = ["emd_batch", "eemd_batch", "ceemdan_batch"]

# error codes returned by the kernels (PyEMD raises in these cases)
_OK = 0
_ERR_EDGE = 1  # "Left edge BUG" / "Right edge BUG" in PyEMD
_ERR_ONE_SIDED = 2  # extrema of one kind only
_ERR_FEW_KNOTS = 3  # fewer than 3 knots for an envelope



# error_model="numpy": x / 0 gives inf or nan as in numpy (PyEMD's std test relies on it)
_JIT = {"nogil": True, "error_model": "numpy"}


# --------------------------------------------------------------------- extrema
@njit(**_JIT)
def _round_half_even(twice):
    """``np.round(twice / 2)`` for a non-negative integer ``twice``."""
    h = twice // 2
    if twice % 2 == 1 and h % 2 == 1:
        h += 1
    return h


@njit(**_JIT)
def _find_extrema(s, d, counts_max, counts_min, ind_max, ind_min):
    """Fill ``ind_max``/``ind_min`` with extrema indices; return (n_max, n_min, n_zero).

    ``d``, ``counts_max`` and ``counts_min`` are work arrays of length n.
    """
    n = s.shape[0]
    nzc = 0
    for i in range(n - 1):
        if s[i] * s[i + 1] < 0:
            nzc += 1
    # runs of exact zeros count once each (PyEMD's indz)
    in_run = False
    for i in range(n):
        if s[i] == 0:
            if not in_run:
                nzc += 1
                in_run = True
        else:
            in_run = False
    for i in range(n - 1):
        d[i] = s[i + 1] - s[i]
    for i in range(n):
        counts_max[i] = 0
        counts_min[i] = 0
    nd = n - 1
    for i in range(nd - 1):
        d1 = d[i]
        d2 = d[i + 1]
        if d1 * d2 < 0:
            if d1 < 0:
                counts_min[i + 1] += 1
            elif d1 > 0:
                counts_max[i + 1] += 1
    # flat plateaus: runs of d == 0, [deb, fin) in d
    any_zero = False
    for i in range(nd):
        if d[i] == 0:
            any_zero = True
            break
    if any_zero:
        # collect runs
        debs = np.empty(nd, dtype=np.int64)
        fins = np.empty(nd, dtype=np.int64)
        nr = 0
        i = 0
        while i < nd:
            if d[i] == 0:
                j = i
                while j < nd and d[j] == 0:
                    j += 1
                debs[nr] = i
                fins[nr] = j
                nr += 1
                i = j
            else:
                i += 1
        first = 0
        last = nr
        if nr > 0 and debs[0] == 1:  # sic: PyEMD drops a run starting at d[1]
            first = 1
        if last - first > 0 and fins[last - 1] == n - 1:
            last -= 1
        for r in range(first, last):
            deb = debs[r]
            fin = fins[r]
            before = d[deb - 1] if deb >= 1 else d[nd - 1]  # d[-1] wraps, as in numpy
            after = d[fin]
            mid = _round_half_even(fin + deb)
            if before > 0 and after < 0:
                counts_max[mid] += 1
            elif before < 0 and after > 0:
                counts_min[mid] += 1
    n_max = 0
    n_min = 0
    for i in range(n):
        for _ in range(counts_max[i]):
            ind_max[n_max] = i
            n_max += 1
        for _ in range(counts_min[i]):
            ind_min[n_min] = i
            n_min += 1
    return n_max, n_min, nzc


# --------------------------------------------------------------------- mirroring
@njit(**_JIT)
def _rev(a):
    return a[::-1].copy()


@njit(**_JIT)
def _prepare_points(s, ind_max, ind_min, nbsym):
    """Mirrored knots (positions, values) of both envelopes; PyEMD's prepare_points_simple.

    Returns ``tmax, zmax, tmin, zmin, err``.
    """
    n = s.shape[0]
    end_max = ind_max.shape[0]
    end_min = ind_min.shape[0]
    empty = np.empty(0, dtype=np.float64)
    if end_max == 0 or end_min == 0:
        return empty, empty, empty, empty, _ERR_ONE_SIDED
    zero = np.zeros(1, dtype=np.int64)
    last = np.full(1, n - 1, dtype=np.int64)

    # left bound
    if ind_max[0] < ind_min[0]:
        if s[0] > s[ind_min[0]]:
            lmax = _rev(ind_max[1:min(end_max, nbsym + 1)])
            lmin = _rev(ind_min[0:min(end_min, nbsym)])
            lsym = ind_max[0]
        else:
            lmax = _rev(ind_max[0:min(end_max, nbsym)])
            lmin = np.concatenate((_rev(ind_min[0:min(end_min, nbsym - 1)]), zero))
            lsym = 0
    else:
        if s[0] < s[ind_max[0]]:
            lmax = _rev(ind_max[0:min(end_max, nbsym)])
            lmin = _rev(ind_min[1:min(end_min, nbsym + 1)])
            lsym = ind_min[0]
        else:
            lmax = np.concatenate((_rev(ind_max[0:min(end_max, nbsym - 1)]), zero))
            lmin = _rev(ind_min[0:min(end_min, nbsym)])
            lsym = 0

    # right bound
    if ind_max[end_max - 1] < ind_min[end_min - 1]:
        if s[n - 1] < s[ind_max[end_max - 1]]:
            rmax = _rev(ind_max[max(end_max - nbsym, 0):])
            rmin = _rev(ind_min[max(end_min - nbsym - 1, 0):end_min - 1])
            rsym = ind_min[end_min - 1]
        else:
            rmax = _rev(np.concatenate((ind_max[max(end_max - nbsym + 1, 0):], last)))
            rmin = _rev(ind_min[max(end_min - nbsym, 0):])
            rsym = n - 1
    else:
        if s[n - 1] > s[ind_min[end_min - 1]]:
            rmax = _rev(ind_max[max(end_max - nbsym - 1, 0):end_max - 1])
            rmin = _rev(ind_min[max(end_min - nbsym, 0):])
            rsym = ind_max[end_max - 1]
        else:
            rmax = _rev(ind_max[max(end_max - nbsym, 0):])
            rmin = _rev(np.concatenate((ind_min[max(end_min - nbsym + 1, 0):], last)))
            rsym = n - 1

    if lmin.shape[0] == 0:
        lmin = ind_min.copy()
    if rmin.shape[0] == 0:
        rmin = ind_min.copy()
    if lmax.shape[0] == 0:
        lmax = ind_max.copy()
    if rmax.shape[0] == 0:
        rmax = ind_max.copy()

    # time is 0..n-1, so T[i] == i
    tlmin = 2.0 * lsym - lmin.astype(np.float64)
    tlmax = 2.0 * lsym - lmax.astype(np.float64)
    trmin = 2.0 * rsym - rmin.astype(np.float64)
    trmax = 2.0 * rsym - rmax.astype(np.float64)

    if tlmin[0] > 0 or tlmax[0] > 0:
        if lsym == ind_max[0]:
            lmax = _rev(ind_max[0:min(end_max, nbsym)])
        else:
            lmin = _rev(ind_min[0:min(end_min, nbsym)])
        if lsym == 0:
            return empty, empty, empty, empty, _ERR_EDGE
        lsym = 0
        tlmin = 2.0 * lsym - lmin.astype(np.float64)
        tlmax = 2.0 * lsym - lmax.astype(np.float64)

    if trmin[trmin.shape[0] - 1] < n - 1 or trmax[trmax.shape[0] - 1] < n - 1:
        if rsym == ind_max[end_max - 1]:
            rmax = _rev(ind_max[max(end_max - nbsym, 0):])
        else:
            rmin = _rev(ind_min[max(end_min - nbsym, 0):])
        if rsym == n - 1:
            return empty, empty, empty, empty, _ERR_EDGE
        rsym = n - 1
        trmin = 2.0 * rsym - rmin.astype(np.float64)
        trmax = 2.0 * rsym - rmax.astype(np.float64)

    tmax = np.concatenate((tlmax, ind_max.astype(np.float64), trmax))
    zmax = np.concatenate((s[lmax], s[ind_max], s[rmax]))
    tmin = np.concatenate((tlmin, ind_min.astype(np.float64), trmin))
    zmin = np.concatenate((s[lmin], s[ind_min], s[rmin]))
    tmax, zmax = _drop_repeated(tmax, zmax)
    tmin, zmin = _drop_repeated(tmin, zmin)
    return tmax, zmax, tmin, zmin, _OK


@njit(**_JIT)
def _drop_repeated(t, z):
    """Delete knot i where t[i] == t[i + 1] (numpy.delete of PyEMD's duplicates)."""
    m = t.shape[0]
    keep = np.ones(m, dtype=np.bool_)
    for i in range(m - 1):
        if t[i + 1] == t[i]:
            keep[i] = False
    return t[keep], z[keep]


# --------------------------------------------------------------------- splines
@njit(**_JIT)
def _gtsv(dl, d, du, b):
    """Solve a tridiagonal system in place as LAPACK dgtsv does (partial pivoting).

    ``dl`` (n-1), ``d`` (n), ``du`` (n-1) are overwritten; the solution is
    returned in ``b``. Returns False for a singular system.
    """
    n = d.shape[0]
    du2 = np.zeros(max(n - 2, 0))
    for i in range(n - 2):
        if abs(d[i]) >= abs(dl[i]):
            if d[i] == 0:
                return False
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
            du2[i] = 0.0
        else:
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            du2[i] = du[i + 1]
            du[i + 1] = -fact * du2[i]
            du[i] = temp
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - fact * b[i + 1]
    if n > 1:
        i = n - 2
        if abs(d[i]) >= abs(dl[i]):
            if d[i] == 0:
                return False
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
        else:
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            du[i] = temp
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - fact * b[i + 1]
    if d[n - 1] == 0:
        return False
    b[n - 1] = b[n - 1] / d[n - 1]
    if n > 1:
        b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) / d[n - 2]
    for i in range(n - 3, -1, -1):
        b[i] = (b[i] - du[i] * b[i + 1] - du2[i] * b[i + 2]) / d[i]
    return True


@njit(**_JIT)
def _not_a_knot_slopes(x, y):
    """Knot derivatives of SciPy's ``CubicSpline(x, y)`` (not-a-knot, n >= 4)."""
    m = x.shape[0]
    dx = np.empty(m - 1)
    slope = np.empty(m - 1)
    for i in range(m - 1):
        dx[i] = x[i + 1] - x[i]
        slope[i] = (y[i + 1] - y[i]) / dx[i]
    d = np.empty(m)
    du = np.empty(m - 1)
    dl = np.empty(m - 1)
    b = np.empty(m)
    for i in range(1, m - 1):
        d[i] = 2 * (dx[i - 1] + dx[i])
        b[i] = 3 * (dx[i] * slope[i - 1] + dx[i - 1] * slope[i])
    for i in range(1, m - 1):
        du[i] = dx[i - 1]
    for j in range(m - 2):
        dl[j] = dx[j + 1]
    d[0] = dx[1]
    du[0] = x[2] - x[0]
    w = x[2] - x[0]
    b[0] = ((dx[0] + 2 * w) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / w
    d[m - 1] = dx[m - 3]
    dl[m - 2] = x[m - 1] - x[m - 3]
    w = x[m - 1] - x[m - 3]
    b[m - 1] = (dx[m - 2] ** 2 * slope[m - 3] + (2 * w + dx[m - 2]) * dx[m - 3] * slope[m - 2]) / w
    _gtsv(dl, d, du, b)
    return b, dx, slope


@njit(**_JIT)
def _eval_cubic(x, y, out):
    """SciPy ``CubicSpline(x, y)(arange(n))`` into ``out`` (PPoly power-sum evaluation)."""
    s, dx, slope = _not_a_knot_slopes(x, y)
    m = x.shape[0]
    n = out.shape[0]
    k = 0
    for j in range(n):
        tj = float(j)
        while k < m - 2 and tj >= x[k + 1]:
            k += 1
        t = (s[k] + s[k + 1] - 2 * slope[k]) / dx[k]
        c0 = t / dx[k]
        c1 = (slope[k] - s[k]) / dx[k] - t
        c2 = s[k]
        c3 = y[k]
        z = tj - x[k]
        res = 0.0 + c3
        res = res + c2 * z
        zz = z * z
        res = res + c1 * zz
        res = res + c0 * (zz * z)
        out[j] = res


@njit(**_JIT)
def _eval_3pts(x, y, out):
    """PyEMD's ``cubic_spline_3pts`` evaluated on arange(n) into ``out``."""
    x0, x1, x2 = x[0], x[1], x[2]
    y0, y1, y2 = y[0], y[1], y[2]
    x1x0 = x1 - x0
    x2x1 = x2 - x1
    y1y0 = y1 - y0
    y2y1 = y2 - y1
    _x1x0 = 1.0 / x1x0
    _x2x1 = 1.0 / x2x1
    M = np.array([[2 * _x1x0, _x1x0, 0.0],
                  [_x1x0, 2.0 * (_x1x0 + _x2x1), _x2x1],
                  [0.0, _x2x1, 2.0 * _x2x1]])
    v1 = 3 * y1y0 * _x1x0 * _x1x0
    v3 = 3 * y2y1 * _x2x1 * _x2x1
    v = np.array([v1, v1 + v3, v3])
    k = np.linalg.solve(M, v)
    a1 = k[0] * x1x0 - y1y0
    b1 = -k[1] * x1x0 + y1y0
    a2 = k[1] * x2x1 - y2y1
    b2 = -k[2] * x2x1 + y2y1
    for j in range(out.shape[0]):
        tj = float(j)
        if tj < x1:
            t1 = (tj - x0) / x1x0
            t11 = 1.0 - t1
            out[j] = t11 * y0 + t1 * y1 + t1 * t11 * (a1 * t11 + b1 * t1)
        else:
            t2 = (tj - x1) / x2x1
            t22 = 1.0 - t2
            out[j] = t22 * y1 + t2 * y2 + t2 * t22 * (a2 * t22 + b2 * t2)


@njit(**_JIT)
def _envelope(t, z, out):
    m = t.shape[0]
    if m > 3:
        _eval_cubic(t, z, out)
        return _OK
    if m == 3:
        _eval_3pts(t, z, out)
        return _OK
    return _ERR_FEW_KNOTS


# --------------------------------------------------------------------- EMD
@njit(**_JIT)
def _check_imf(imf_new, imf_old, zmax, zmin, svar_thr, std_thr, energy_ratio_thr):
    """PyEMD's ``EMD.check_imf``."""
    for v in zmax:
        if v < 0:
            return False
    for v in zmin:
        if v > 0:
            return False
    n = imf_new.shape[0]
    e_new = 0.0
    for i in range(n):
        e_new += imf_new[i] ** 2
    if e_new < 1e-10:
        return False
    diff_sq = 0.0
    old_sq = 0.0
    lo = imf_old[0]
    hi = imf_old[0]
    for i in range(n):
        df = imf_new[i] - imf_old[i]
        diff_sq += df * df
        old_sq += imf_old[i] * imf_old[i]
        lo = min(lo, imf_old[i])
        hi = max(hi, imf_old[i])
    if diff_sq / (hi - lo) < svar_thr:
        return True
    std = 0.0
    for i in range(n):
        std += ((imf_new[i] - imf_old[i]) / imf_new[i]) ** 2
    if std < std_thr:
        return True
    if diff_sq / old_sq < energy_ratio_thr:
        return True
    return False


@njit(**_JIT)
def _emd_1d(signal, max_imf, cfg):
    """PyEMD ``EMD.emd(signal, max_imf=max_imf)`` on one 1-D signal.

    ``cfg`` = (std_thr, svar_thr, energy_ratio_thr, total_power_thr,
    range_thr, max_iteration, nbsym). ``max_imf <= 0`` means all IMFs.
    Returns ``(imfs, n_imfs, err)``: the IMFs PyEMD keeps (``EMD.imfs``) in
    rows ``0 .. n_imfs-1`` of ``imfs``.
    """
    std_thr, svar_thr, energy_ratio_thr, total_power_thr, range_thr = cfg[0], cfg[1], cfg[2], cfg[3], cfg[4]
    max_iteration = int(cfg[5])
    nbsym = int(cfg[6])
    n = signal.shape[0]
    cap = max_imf if max_imf > 0 else 8
    imfs = np.zeros((cap, n))
    d = np.empty(n)
    cnt_max = np.empty(n, dtype=np.int64)
    cnt_min = np.empty(n, dtype=np.int64)
    ind_max = np.empty(n, dtype=np.int64)
    ind_min = np.empty(n, dtype=np.int64)
    imf = np.empty(n)
    imf_old = np.empty(n)
    acc = np.zeros(n)  # running sum of the IMFs, row by row as numpy sums axis 0
    env_max = np.empty(n)
    env_min = np.empty(n)
    imf_no = 0
    ext_no = -1
    finished = False
    while not finished:
        for i in range(n):
            imf[i] = signal[i] - acc[i]
        it = 0
        n_max, n_min, nzm = _find_extrema(imf, d, cnt_max, cnt_min, ind_max, ind_min)
        while True:
            it += 1
            if it >= max_iteration:
                break
            ext_no = n_max + n_min
            if ext_no > 2:
                tmax, zmax, tmin, zmin, err = _prepare_points(
                    imf, ind_max[:n_max], ind_min[:n_min], nbsym)
                if err != _OK:
                    return imfs, imf_no, err
                err = _envelope(tmax, zmax, env_max)
                if err == _OK:
                    err = _envelope(tmin, zmin, env_min)
                if err != _OK:
                    return imfs, imf_no, err
                for i in range(n):
                    imf_old[i] = imf[i]
                    imf[i] = imf[i] - 0.5 * (env_max[i] + env_min[i])
                n_max, n_min, nzm = _find_extrema(imf, d, cnt_max, cnt_min, ind_max, ind_min)
                ext_no = n_max + n_min
                f1 = _check_imf(imf, imf_old, zmax, zmin, svar_thr, std_thr, energy_ratio_thr)
                if f1 and abs(ext_no - nzm) < 2:
                    break
            else:
                finished = True
                break
        if imf_no == imfs.shape[0]:
            grown = np.zeros((2 * imf_no, n))
            grown[:imf_no] = imfs
            imfs = grown
        imfs[imf_no] = imf
        imf_no += 1
        if imf_no == 1:
            for i in range(n):
                acc[i] = imf[i]
        else:
            for i in range(n):
                acc[i] = acc[i] + imf[i]
        # end_condition(S, IMF)
        lo = signal[0] - acc[0]
        hi = lo
        total = 0.0
        for i in range(n):
            r = signal[i] - acc[i]
            lo = min(lo, r)
            hi = max(hi, r)
            total += abs(r)
        if hi - lo < range_thr or total < total_power_thr or imf_no == max_imf:
            finished = True
    if ext_no <= 2:
        imf_no -= 1
    return imfs, imf_no, _OK


@njit(**_JIT)
def _emd_output(signal, max_imf, cfg):
    """``EMD.emd``'s return value: the IMFs, then the residue unless all of it is within 1e-8 of 0.

    Returns (rows (n_rows, n), err).
    """
    imfs, k, err = _emd_1d(signal, max_imf, cfg)
    n = signal.shape[0]
    res = signal.copy()
    if k > 0:
        acc = imfs[0].copy()  # sum(imfs, axis=0), accumulated row by row
        for j in range(1, k):
            for i in range(n):
                acc[i] = acc[i] + imfs[j, i]
        for i in range(n):
            res[i] = signal[i] - acc[i]
    nonzero = False
    for i in range(n):
        if abs(res[i]) > 1e-8:
            nonzero = True
            break
    rows = np.empty((k + 1 if nonzero else k, n))
    rows[:k] = imfs[:k]
    if nonzero:
        rows[k] = res
    return rows, err


@njit(**_JIT)
def emd_batch(signals, n_imfs, cfg):
    """First ``n_imfs`` IMFs of each row of ``signals`` (n_signals, n).

    Returns ``out`` (n_imfs, n_signals, n), zero where a signal has fewer
    IMFs, the IMF counts (n_signals,) and error codes (n_signals,).
    """
    n_sig, n = signals.shape
    out = np.zeros((n_imfs, n_sig, n))
    counts = np.zeros(n_sig, dtype=np.int64)
    errors = np.zeros(n_sig, dtype=np.int64)
    for j in range(n_sig):
        imfs, k, err = _emd_1d(signals[j], n_imfs, cfg)
        errors[j] = err
        k = min(k, n_imfs)
        counts[j] = k
        for r in range(k):
            out[r, j] = imfs[r]
    return out, counts, errors


# --------------------------------------------------------------------- EEMD
@njit(**_JIT)
def _eemd_trials(signal, noise, scale, n_imfs, cfg, out, counts, first, stop):
    """Trials ``first .. stop-1`` of EEMD: rows of EMD(signal + scale * noise[i])."""
    n = signal.shape[0]
    err = _OK
    work = np.empty(n)
    for t in range(first, stop):
        for i in range(n):
            work[i] = signal[i] + scale * noise[t, i]
        rows, e = _emd_output(work, n_imfs, cfg)
        k = min(rows.shape[0], n_imfs)
        out[t, :k] = rows[:k]
        counts[t] = k
        if e != _OK:
            err = e
    return err


@njit(**_JIT)
def _ensemble_mean(rows, counts, n_imfs):
    """Row-wise mean over the trials that have the row (PyEMD's ``ensemble_mean``)."""
    trials, _, n = rows.shape
    mean = np.zeros((n_imfs, n))
    n_rows = 0
    for r in range(n_imfs):
        c = 0
        for t in range(trials):
            if counts[t] > r:
                if c == 0:
                    mean[r] = rows[t, r]
                else:
                    for i in range(n):
                        mean[r, i] = mean[r, i] + rows[t, r, i]
                c += 1
        if c > 0:
            for i in range(n):
                mean[r, i] = mean[r, i] / c
            n_rows = r + 1
    return mean, n_rows


def eemd_batch(signals, noise, noise_width, n_imfs, cfg):
    """EEMD of each row of ``signals`` (n_signals, n) with the standard-normal ``noise`` (trials, n).

    Trial ``i`` of every signal decomposes ``s + noise_width * ptp(s) * noise[i]``;
    the ensemble IMF ``r`` is the mean of row ``r`` over the trials that have it.
    Returns ``out`` (n_imfs, n_signals, n) and error codes (n_signals,).
    """
    n_sig, n = signals.shape
    trials = noise.shape[0]
    out = np.zeros((n_imfs, n_sig, n))
    errors = np.zeros(n_sig, dtype=np.int64)
    rows = np.zeros((trials, n_imfs, n))
    counts = np.zeros(trials, dtype=np.int64)
    for j in range(n_sig):
        s = signals[j]
        scale = noise_width * np.abs(np.max(s) - np.min(s))
        rows[:] = 0.0
        errors[j] = _eemd_trials(s, noise, scale, n_imfs, cfg, rows, counts, 0, trials)
        mean, k = _ensemble_mean(rows, counts, n_imfs)
        out[:k, j] = mean[:k]
    return out, errors


# --------------------------------------------------------------------- CEEMDAN
@njit(**_JIT)
def _std(x):
    n = x.shape[0]
    m = 0.0
    for v in x:
        m += v
    m /= n
    s = 0.0
    for v in x:
        s += (v - m) ** 2
    return np.sqrt(s / n)


@njit(**_JIT)
def _ceemdan_1d(signal, noise, epsilon, n_imfs, cfg, ceemdan_range_thr, ceemdan_power_thr):
    """PyEMD ``CEEMDAN.ceemdan(signal, max_imf=n_imfs)[:-1]`` with the given ``noise`` (trials, n).

    Returns (modes (n_imfs, n), n_modes, err).
    """
    trials, n = noise.shape
    err = _OK
    scale_s = _std(signal)
    s = signal / scale_s
    # EMD of every noise realisation, each divided by the std of its first IMF
    noise_rows = []
    for t in range(trials):
        r, e = _emd_output(noise[t].copy(), -1, cfg)
        err = max(err, e)
        sd = _std(r[0])
        noise_rows.append(r / sd)
    modes = np.zeros((n_imfs, n))
    # first mode: EEMD-like mean of the first IMF
    first = np.zeros(n)
    work = np.empty(n)
    for t in range(trials):
        for i in range(n):
            work[i] = s[i] + epsilon * noise_rows[t][0, i]
        rows, e = _emd_output(work, 1, cfg)
        err = max(err, e)
        if rows.shape[0] > 0:
            for i in range(n):
                first[i] = first[i] + rows[0, i]
    for i in range(n):
        modes[0, i] = first[i] / trials
    n_modes = 1
    prev_res = s - modes[0]
    while n_modes < n_imfs:
        # end_condition: the residue has too few extrema, range or power
        acc = modes[0].copy()
        for j in range(1, n_modes):
            for i in range(n):
                acc[i] = acc[i] + modes[j, i]
        R = s - acc
        rows, e = _emd_output(R, 1, cfg)
        err = max(err, e)
        if rows.shape[0] == 1:
            break
        if np.max(R) - np.min(R) < ceemdan_range_thr:
            break
        if np.sum(np.abs(R)) < ceemdan_power_thr:
            break
        beta = epsilon * _std(prev_res)
        local_mean = np.zeros(n)
        for t in range(trials):
            nr = noise_rows[t]
            for i in range(n):
                work[i] = prev_res[i]
            if nr.shape[0] > n_modes:
                for i in range(n):
                    work[i] += beta * nr[n_modes, i]
            rows, e = _emd_output(work, 1, cfg)
            err = max(err, e)
            if rows.shape[0] > 0:
                last = rows[rows.shape[0] - 1]
                for i in range(n):
                    local_mean[i] += last[i] / trials
        for i in range(n):
            modes[n_modes, i] = prev_res[i] - local_mean[i]
        n_modes += 1
        prev_res = local_mean.copy()
    return modes * scale_s, n_modes, err


def ceemdan_batch(signals, noise, epsilon, n_imfs, cfg, range_thr=0.01, total_power_thr=0.05):
    """CEEMDAN of each row of ``signals`` (n_signals, n) with standard-normal ``noise`` (trials, n).

    Returns ``out`` (n_imfs, n_signals, n) and error codes (n_signals,).
    """
    n_sig, n = signals.shape
    out = np.zeros((n_imfs, n_sig, n))
    errors = np.zeros(n_sig, dtype=np.int64)
    for j in range(n_sig):
        modes, k, err = _ceemdan_1d(signals[j], noise, epsilon, n_imfs, cfg, range_thr, total_power_thr)
        out[:k, j] = modes[:k]
        errors[j] = err
    return out, errors
