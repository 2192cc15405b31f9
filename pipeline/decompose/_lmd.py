"""Local mean decomposition (LMD), after Smith (2005), in vectorised numpy.

The signal is split into product functions ``PF_k(t) = a_k(t) s_k(t)``: an
envelope ``a_k >= 0`` times a frequency-modulated signal ``|s_k| <= 1``, from
the highest frequency down, plus a residue. ``x == sum(PFs) + residue`` holds
by construction: each residue is defined as the signal minus the PFs taken
out of it.

One sifting step on a signal ``y``:

1. find the local extrema ``n_i`` of ``y`` (a flat extremum -- a plateau --
   counts once, at its middle sample);
2. add mirrored extrema at both ends (Rilling's rule: mirror about the first
   or last extremum, or about the end sample when that sample lies beyond the
   neighbouring extremum, in which case it acts as an extremum itself);
3. local means ``m_i = (n_i + n_{i+1}) / 2`` and local magnitudes
   ``a_i = |n_i - n_{i+1}| / 2``, each held constant from extremum ``i`` to
   extremum ``i + 1`` (step functions);
4. smooth both step functions with a centred moving average whose span is
   the odd integer nearest one third of the longest distance between
   successive extrema (at least 3), repeated until no flat step remains,
   i.e. ``ceil((G - 1) / (w - 1))`` passes for a longest step ``G`` and a
   span ``w``;
5. ``h = y - m`` and ``s = h / a``.

Steps 1--5 are repeated on ``s`` while the envelope ``a`` found at a step
differs from 1 by more than ``tol`` anywhere (or up to ``max_iter`` times);
the envelope of the product function is the product of all ``a`` found.
Samples where the converged FM signal still exceeds 1 in magnitude (by about
``tol``, mostly near the ends) are scaled back to ``±1`` and the factor moved
into the envelope, so ``|s| <= 1`` and ``a * s == PF`` hold exactly.
Product functions are extracted until ``max_pfs`` is reached, the residue
has fewer than 3 extrema (it is then monotonic or has a single turn), or it
is below ``1e-10`` times the peak of the signal. Two guards keep rounding
noise out: sample-to-sample steps below ``8 eps`` times the peak count as
flat, and a smoothed local magnitude is never below ``1e-8`` times its
largest value.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_signal, check_range, ensure_int
from ._common import check_min_length

__all__ = ["LMDResult", "lmd", "LMD_MIN_SAMPLES"]

#: Shortest signal accepted by :func:`lmd` (and by ``decompose(..., 'lmd')``).
LMD_MIN_SAMPLES = 16

# Smallest local magnitude, relative to the largest of the same signal.
_MAG_FLOOR = 1e-8
# Differences between samples up to this many times max|y| count as flat.
_FLAT_RTOL = 8 * np.finfo(np.float64).eps
# PF extraction stops once the residue is this small relative to the signal.
_RESIDUE_RTOL = 1e-10


class LMDResult(NamedTuple):
    """Result of :func:`lmd`.

    Attributes
    ----------
    pfs : ndarray of shape (n_pfs, ..., n_times)
        Product functions, highest frequency first. ``pfs == envelopes * fm``.
    envelopes : ndarray of shape (n_pfs, ..., n_times)
        Instantaneous amplitudes ``a_k(t) >= 0``, in the units of ``x``.
    fm : ndarray of shape (n_pfs, ..., n_times)
        Purely frequency-modulated signals ``s_k(t)``, ``|s_k| <= 1``.
    residue : ndarray of shape (..., n_times)
        ``x - pfs.sum(axis=0)``.
    n_pfs : ndarray of int, shape (...)
        Number of product functions found per signal. For a batch, signals
        with fewer than ``pfs.shape[0]`` product functions are padded at the
        end with zero rows (envelope 0, FM signal 0).
    """

    pfs: np.ndarray
    envelopes: np.ndarray
    fm: np.ndarray
    residue: np.ndarray
    n_pfs: np.ndarray


def _extrema(y, atol=None):
    """Positions (int) and values of the local extrema of 1-D ``y``.

    A plateau counts once, at its middle sample (rounded down); steps no
    larger than ``atol`` (default: rounding level, ``8 eps max|y|``) count as
    flat. The ends of ``y`` are never extrema here; they are handled by
    mirroring. Successive extrema alternate between maxima and minima.
    """
    d = np.diff(y)
    if atol is None:
        atol = _FLAT_RTOL * np.max(np.abs(y))
    nz = np.flatnonzero(np.abs(d) > atol)
    if nz.size < 2:
        return np.empty(0, dtype=np.intp), np.empty(0)
    rising = d[nz] > 0
    k = np.flatnonzero(rising[:-1] != rising[1:])
    start = nz[k] + 1          # first sample of the (possibly 1-sample) plateau
    stop = nz[k + 1]           # last sample of it
    pos = (start + stop) // 2
    return pos, y[start]


def _mirror_left(pos, val, y0):
    """Mirror all extrema at the left end (Rilling's rule); ``y0`` is the first sample."""
    p0, v0, v1 = pos[0], val[0], val[1]
    beyond = (y0 < v1) if v0 > v1 else (y0 > v1)
    if beyond:
        # The end sample acts as an extremum of v1's kind; mirror about t = 0.
        return (np.concatenate([-pos[::-1], [0], pos]),
                np.concatenate([val[::-1], [y0], val]))
    return (np.concatenate([2 * p0 - pos[:0:-1], pos]),
            np.concatenate([val[:0:-1], val]))


def _local_mean_magnitude(y, pos, val):
    """Smoothed local mean and local magnitude of 1-D ``y``, each of shape (n_times,)."""
    n = y.size
    pos, val = _mirror_left(pos, val, y[0])
    rp, rv = _mirror_left((n - 1) - pos[::-1], val[::-1], y[-1])
    pos, val = (n - 1) - rp[::-1], rv[::-1]

    inside = (pos >= 0) & (pos <= n - 1)
    first, last = np.flatnonzero(inside)[[0, -1]]
    gaps = np.diff(pos[max(first - 1, 0):last + 2])
    longest = int(gaps.max())
    w = max(3, 2 * (longest // 6) + 1)               # odd span nearest longest / 3
    n_pass = max(1, -(-(longest - 1) // (w - 1)))    # until no flat step remains
    half = w // 2
    pad = n_pass * half        # each "valid" pass below trims 2 * half samples

    lo, hi = -pad, n - 1 + pad
    keep = slice(max(np.searchsorted(pos, lo, side="right") - 1, 0),
                 np.searchsorted(pos, hi, side="left") + 1)
    pos, val = pos[keep], val[keep]
    grid = np.arange(lo, hi + 1)
    seg = np.clip(np.searchsorted(pos, grid, side="right") - 1, 0, pos.size - 2)
    steps = np.empty((2, grid.size))
    steps[0] = (0.5 * (val[:-1] + val[1:]))[seg]
    steps[1] = (0.5 * np.abs(val[:-1] - val[1:]))[seg]

    buf = np.zeros((2, grid.size + 1))
    for _ in range(n_pass):
        m = steps.shape[1]
        np.cumsum(steps, axis=1, out=buf[:, 1:m + 1])
        steps = (buf[:, w:m + 1] - buf[:, :m + 1 - w]) / w
    mean, mag = steps
    # Guard against division by a vanishing magnitude (rounding-level ripple).
    return mean, np.maximum(mag, _MAG_FLOOR * mag.max())


def _lmd_1d(x, max_pfs, max_iter, tol):
    """LMD of one 1-D float64 signal: lists of PFs, envelopes, FM signals."""
    pfs, envs, fms = [], [], []
    u = x
    scale = np.max(np.abs(x))
    while len(pfs) < max_pfs:
        pos, val = _extrema(u, _FLAT_RTOL * scale)
        if pos.size < 3 or np.max(np.abs(u)) <= _RESIDUE_RTOL * scale:
            break
        y = u
        env = np.ones_like(u)
        for _ in range(max_iter):
            m, a = _local_mean_magnitude(y, pos, val)
            y = (y - m) / a
            env = env * a
            if np.max(np.abs(a - 1.0)) <= tol:
                break
            pos, val = _extrema(y)
            if pos.size < 3:
                break
        pf = env * y
        excess = np.maximum(np.abs(y), 1.0)
        fm = y / excess
        env = env * excess
        pfs.append(pf)
        envs.append(env)
        fms.append(fm)
        u = u - pf
    return pfs, envs, fms


def lmd(x: ArrayLike, *, max_pfs: int | None = None, max_iter: int = 30, tol: float = 0.01) -> LMDResult:
    """Local mean decomposition of signals into product functions.

    Each product function (PF) is an envelope times a purely
    frequency-modulated signal, ``PF_k(t) = a_k(t) s_k(t)`` with
    ``a_k >= 0`` and ``|s_k| <= 1``; PF 1 has the highest frequency.
    The algorithm is given in the module docstring of
    ``gearpipe.decompose._lmd``.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time along the last axis; any leading axes are a batch.
        At least 16 samples.
    max_pfs : int or None, default=None
        Largest number of product functions to extract per signal. ``None``
        extracts until the residue has fewer than 3 extrema.
    max_iter : int, default=30
        Largest number of sifting iterations per product function.
    tol : float, default=0.01
        Sifting stops once the local magnitude of the sifted signal differs
        from 1 by at most ``tol`` at every sample (Smith's ``a(t) = 1``).

    Returns
    -------
    result : LMDResult
        Named tuple ``(pfs, envelopes, fm, residue, n_pfs)``; ``pfs``,
        ``envelopes`` and ``fm`` have shape (n_pfs, ..., n_times), where
        n_pfs is the largest count over the batch, ``residue`` has shape
        (..., n_times) and ``n_pfs`` the batch shape. All float64 except
        ``n_pfs``. ``pfs.sum(axis=0) + residue == x`` to rounding.

    Raises
    ------
    ParameterError
        If ``x`` holds NaN or inf, has fewer than 16 samples, or a parameter
        is out of range.

    See Also
    --------
    decompose : the same decomposition with a fixed number of components.

    Notes
    -----
    Runs on one signal at a time (a Python loop over the batch); each
    sifting step is vectorised. About 10 ms per 1024-sample signal for
    three product functions (``max_pfs=3``).

    References
    ----------
    .. [1] J. S. Smith, "The local mean decomposition and its application to
       EEG perception data", J. R. Soc. Interface, 2(5), 443--454, 2005.
       https://doi.org/10.1098/rsif.2005.0058
    .. [2] G. Rilling, P. Flandrin and P. Goncalves, "On empirical mode
       decomposition and its algorithms", IEEE-EURASIP Workshop on Nonlinear
       Signal and Image Processing NSIP-03, 2003 (end mirroring).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1024) / 1024
    >>> x = (1 + 0.5 * np.cos(2 * np.pi * 4 * t)) * np.sin(2 * np.pi * 100 * t) \\
    ...     + np.sin(2 * np.pi * 10 * t)
    >>> res = lmd(x, max_pfs=2)
    >>> res.pfs.shape
    (2, 1024)
    >>> bool(np.allclose(res.pfs.sum(0) + res.residue, x))
    True
    >>> bool(np.all(np.abs(res.fm) <= 1) and np.all(res.envelopes >= 0))
    True
    """
    x = as_signal(x, "x", min_samples=1, dtype=np.float64)
    check_min_length(x, "lmd", LMD_MIN_SAMPLES)
    max_pfs = np.inf if max_pfs is None else ensure_int("max_pfs", max_pfs, minimum=0)
    max_iter = ensure_int("max_iter", max_iter, minimum=1)
    tol = check_range("tol", tol, 0.0, None, low_inclusive=False)
    return _lmd_batch(x, max_pfs, max_iter, tol)


def _lmd_batch(x, max_pfs, max_iter, tol):
    """LMD over a validated float64 array of shape (..., n_times)."""
    batch, n = x.shape[:-1], x.shape[-1]
    flat = x.reshape(-1, n)
    results = [_lmd_1d(row, max_pfs, max_iter, tol) for row in flat]
    counts = np.array([len(r[0]) for r in results], dtype=int)
    k = int(counts.max()) if counts.size else 0
    out = np.zeros((3, k, flat.shape[0], n))
    for j, (pfs, envs, fms) in enumerate(results):
        c = len(pfs)
        if c:
            out[0, :c, j] = pfs
            out[1, :c, j] = envs
            out[2, :c, j] = fms
    pfs, envs, fms = (a.reshape((k,) + batch + (n,)) for a in out)
    residue = x - pfs.sum(axis=0)
    return LMDResult(pfs, envs, fms, residue, counts.reshape(batch))
