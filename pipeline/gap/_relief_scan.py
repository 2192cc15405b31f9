"""A scan of tip reliefs for the mesh lines a recording shows: the start of a leading relief's second search.

A tip relief acts on every tooth alike, so it moves the levels of the mesh
harmonics and no sideband.  Its basin in the gap measure is narrow (a relief
of 2 um over 3 mm, about the static mesh deflection, 36 signals a side: a
tenth off in the amount or the length leaves a fifth to a half of the gap) and the
gap has other valleys about a base pitch over the highest harmonics apart in
the length (a relief's harmonic content has sinc lobes in its length), so
the emulator, which resolves about a hundredth of the box, ends in one of
them.  The mesh lines alone, re-simulated on two or more signals of the
simulation (the same signals with and without the relief, so the ratio holds
none of the simulation's scatter), separate those valleys; this module scans
them in two stages and polishes the best points.

:func:`relief_scan` is called by :func:`~gearpipe.gap._calibrate.rank_effects`
only for a :class:`~gearpipe.gap.MeshTipRelief` that leads the ranking with a
share of the gap that could make a verdict, and only its start depends on it.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .._validation import ParameterError

__all__ = ["relief_scan"]

# stage 1: harmonics 1-4 (wide lobes) on a coarse grid of amounts (um, log axis) x length fractions
_COARSE_AMOUNTS = tuple(np.geomspace(0.5, 40.0, 12))
_COARSE_FRACTIONS = tuple(np.linspace(0.05, 1.0, 20))
_COARSE_HARMONICS = 4
# stage 2: every usable harmonic around stage 1's best point, steps of 5 % in the amount and 0.04 mm
_FINE_AMOUNT_SPAN, _FINE_AMOUNTS = (0.7, 1.4), 15
_FINE_LENGTH_STEP, _FINE_LENGTHS = 0.04e-3, 15  # m, steps on each side
_POLISH_STARTS, _POLISH_EVALS = 3, 25  # Nelder-Mead from the best fine points
_GROUPS = 4  # matched (condition, class) groups scanned, one simulated signal of each


def _log_power(m):
    return np.log(np.mean(np.abs(m) ** 2, axis=0) + 1e-300)


def relief_scan(effect, sim_batch, real_batch):
    """The relief (amount and length) whose mesh lines best match the recording's, or ``{}``.

    In each of up to four matched (condition, class) groups, spread over
    them, the recording's mesh lines over the simulation's (log power of
    every usable harmonic of the synchronous average, group means) are
    compared with the lines of one of the group's simulated signals
    re-simulated with a relief over its own plain lines.  Stage 1 scans
    harmonics 1-4 over 12 amounts (0.5-40 um, log axis) x 20 length
    fractions; stage 2 every harmonic over 15 amounts (x 0.7-1.4) x 31
    lengths (0.04 mm apart) around stage 1's best; Nelder-Mead polishes the
    three best (25 evaluations each).  About 800 re-simulated pairs of signals.

    Parameters
    ----------
    effect : MeshTipRelief
        Its ``kind``, ``on`` and ``bounds`` are kept.
    sim_batch : SignalBatch
        The plain simulation (``info['generator']``).
    real_batch : SignalBatch
        The recording.

    Returns
    -------
    dict
        ``amount_um`` and ``length_fraction``; ``{}`` when the simulation
        cannot be re-simulated case by case (the GFD twin, a relief by class),
        the batches cannot be demodulated, or no relief matches the lines
        better than none.
    """
    from scipy.optimize import minimize

    from ..simulate._faults import TipRelief
    from ..simulate._generator import simulate_cases
    from ._demodulate import demodulated_pair, mesh_baseband
    from ._inmodel import _active_half, _batch_cases, generator_config

    try:
        config = generator_config(sim_batch, type(effect).__name__)
    except ParameterError:
        return {}
    if sim_batch.info.get("twin_of") or config.get("corrections"):
        return {}
    demod = demodulated_pair(sim_batch, real_batch, type(effect).__name__, 64)
    if demod is None:
        return {}
    z1, spr, n_harm, (_, m_sim), (_, m_real), groups = demod
    if len(groups) > _GROUPS:
        groups = [groups[i] for i in np.linspace(0, len(groups) - 1, _GROUPS).round().astype(int)]
    rows = np.array([np.flatnonzero(s)[0] for s, _ in groups])
    measured = np.stack([_log_power(m_real[r]) - _log_power(m_sim[s]) for s, r in groups])
    plain = np.log(np.abs(m_sim[rows]) ** 2 + 1e-300)
    some = sim_batch.subset(rows)
    try:
        pair, drive, config, cases = _batch_cases(some, config)
    except (ParameterError, KeyError, TypeError, ValueError):  # not the generator's grid, a malformed config
        return {}
    half = _active_half(config)
    (a_lo, a_hi), (f_lo, f_hi) = effect.bounds["amount_um"], effect.bounds["length_fraction"]
    cache = {}

    def lines(points):
        """Mesh-line log power over the plain lines, (n_rows, n_harm), of every (amount_um, fraction) point."""
        todo = [p for p in dict.fromkeys(points) if p not in cache]
        if todo:
            moved = [dataclasses.replace(c, relief=TipRelief(amount=a * 1e-6, length=f * half * (1 - 1e-9),
                                                             kind=effect.kind, on=effect.on).check(pair))
                     for a, f in todo for c in cases]
            acc = simulate_cases(pair, drive, moved, config)[0]
            out = some.subset(np.tile(np.arange(len(rows)), len(todo)))
            out = dataclasses.replace(out, signals=np.asarray(acc, dtype=out.signals.dtype))
            m = mesh_baseband(out, z1, spr, n_harm)[1].reshape(len(todo), len(rows), n_harm)
            for p, mm in zip(todo, m):
                cache[p] = np.log(np.abs(mm) ** 2 + 1e-300) - plain
        return [cache[p] for p in points]

    def point(amount, fraction):
        return (round(float(np.clip(amount, max(a_lo, 1e-3), a_hi)), 6),
                round(float(np.clip(fraction, f_lo, f_hi)), 6))

    def misfits(points, k):
        return [float(np.sum((p[:, :k] - measured[:, :k]) ** 2)) for p in lines(points)]

    try:
        coarse = [point(a, f) for a in _COARSE_AMOUNTS for f in _COARSE_FRACTIONS]
        a1, f1 = min(zip(misfits(coarse, _COARSE_HARMONICS), coarse))[1]
        fine = [point(a, f1 + j * _FINE_LENGTH_STEP / half)
                for a in a1 * np.geomspace(*_FINE_AMOUNT_SPAN, _FINE_AMOUNTS)
                for j in range(-_FINE_LENGTHS, _FINE_LENGTHS + 1)]
        ranked = sorted(zip(misfits(fine, n_harm), fine))
        best = ranked[0]
        for _, (a, f) in ranked[:_POLISH_STARTS]:
            res = minimize(lambda p: misfits([point(np.exp(p[0]), p[1])], n_harm)[0], [np.log(a), f],
                           method="Nelder-Mead",
                           options={"maxfev": _POLISH_EVALS,
                                    "initial_simplex": [[np.log(a), f], [np.log(a) + 0.02, f], [np.log(a), f + 0.003]]})
            if res.fun < best[0]:
                best = (float(res.fun), point(np.exp(res.x[0]), res.x[1]))
    except ParameterError:  # a relief the simulator refuses for this pair
        return {}
    if not np.isfinite(best[0]) or best[0] >= float(np.sum(measured**2)):
        return {}
    return {"amount_um": best[1][0], "length_fraction": best[1][1]}
