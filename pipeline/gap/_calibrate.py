"""Calibrate candidate effects to a recording, rank them, and name the cause of a gap.

For every candidate :class:`~gearpipe.gap.Effect`, its numeric parameters are
fitted so that ``effect.apply(sim_batch)`` best matches the recorded feature
table on a gap measure (:func:`gap_score`); the effects are then ranked by how
much of the gap they remove (the *shrinkage*), with a bootstrap confidence
interval, and :func:`diagnose_effects` names the best one, or says
``'unexplained'`` when no candidate shrinks the gap significantly.

Optimiser
---------
Parameters are mapped to the unit box ``[0, 1]^d`` (:mod:`gearpipe.gap._space`:
linear, logarithmic for bounds spanning a factor of 100 or more, rounded for
integers, one coordinate per element of a sequence, frequencies capped at
0.45 fs).  The search is a seeded space-filling start followed by an
emulator-based (Bayesian) search: the effect's own current values and
``n_init - 1`` Latin hypercube points (``n_init = max(d + 1, 0.3 budget)``) are
evaluated; then, until the budget ends, a Gaussian process fitted to every
evaluation so far predicts the per-feature quantile differences between the
simulation and the recording, and the next evaluation is where it predicts
the best match (:func:`_emulator_search`).  A simulation's features scatter
so little that, in recorded standard deviations, the basin of the true
parameters is a few hundredths of the box wide (a shaft modulation's phase
and depths, a resonance): Nelder-Mead and Gauss-Newton from the best
space-filling point stopped in another basin, while the emulator, which
sees the features move smoothly over the whole box, finds it (on 12 of the
hardest benchmark cases the median MMD shrinkage of the hidden effect's own
calibration rose from 0.37 to 0.91 at the same budget).  Every evaluation
applies the effect with one fixed ``random_state`` (common random numbers),
so the objective is a deterministic function of the parameters and the
whole calibration is reproducible.  An effect with a ``local_share``
(:class:`~gearpipe.gap.MeshTipRelief`, whose basin is narrower than the
emulator resolves) spends that share of each calibration's evaluations last
on a Nelder-Mead search of the measure itself from the best point
(:func:`_local_search`).  The point kept is, of the evaluated ones whose
gap on the calibration measure lies within 1 % of the plain simulation's
gap of the smallest, the one whose feature means lie nearest the
recording's (:func:`_final_point`: a shrunk Hotelling distance, what the
domain classifier of the AUC agreement separates and the MMD hardly sees).  An all-integer space of at most
``budget`` points (the model index of :class:`~gearpipe.gap.DynamicModel`) is
evaluated point by point instead.  An in-model effect (one evaluation is a
simulation) is searched on at most its ``search_rows`` simulated signals,
spread evenly over the batch's rows; its final gap is computed on all of them.

Data-driven starts
------------------
:func:`rank_effects` (and so :func:`~gearpipe.gap.diagnose_gap`) given the
recorded batch asks every candidate for its :meth:`~gearpipe.gap.Effect.guess`:
values in ``bounds`` replace the effect's own values as the first start (a
transmission path's resonance where the recording's spectrum most exceeds the
simulation's; a shaft modulation's depths and phase off the demodulated mesh
harmonic, where the search over the box alone ended half a turn off in
phase), other values are fixed on the effect (the per-tooth error
pattern that :class:`~gearpipe.gap.ToothProfileErrors` measures by
demodulating the recording's mesh harmonics: a randomly drawn gear is another
gear than the recording's, and no RMS makes its sidebands match), and so are
the bounded values an effect lists in ``measured_params`` (the defect order of
a :class:`~gearpipe.gap.BearingTone`, read off the recording's envelope
spectrum within about 0.1 %, where a search over the box ended 2-150 % off and
left 0.13-0.70 of the gap).

A second look
-------------
A candidate with a ``scan_start`` (:class:`~gearpipe.gap.MeshTipRelief`)
gets one more budget, whatever its rank: its search resumes from
every earlier evaluation, with its scan's point as the next start
(:func:`~gearpipe.gap._relief_scan.relief_scan`: the mesh lines of one
re-simulated signal per (condition, class) group, at most four, matched over
a coarse and a fine grid; about a minute and a half).  A relief about the static
deflection (2 um over 3 mm) has a basin a few hundredths of the box wide
among neighbouring valleys, where the emulator ended on every seed tried;
the scan's point lay within 3 % of both values on seeds 0 and 1 (36 signals
a side).  Every relief is scanned, not only a leading one, because a relief
whose first fit ended in another valley does not lead (the 2-um relief in
three of seven diagnoses); ``second_look='leader'`` scans only a leader that
removes ``min_shrinkage`` of the gap, as before.

Which parameters are fitted
---------------------------
Every parameter in the effect's ``bounds`` by default, integers and
sequences included; pass ``params=`` to :func:`calibrate_effect` to fit a
chosen subset and keep the others at the values set on the effect.

Significance
------------
An effect is *significant* when the lower end of the 95 % bootstrap interval of
its shrinkage exceeds ``min_shrinkage`` (default 0.5): it must remove at least
half of the gap with confidence.  The first choice, 0.2, proved too lax: with
additive noise withheld from the candidates, ``SensorBandLimit`` (clipping
lowers the kurtosis much as noise does) removed about a third of the gap with a
lower bound of 0.14-0.21, so the diagnosis named a wrong effect for some seeds,
while the true effect, once calibrated, removes 0.75-0.97 (lower bound >= 0.6).
0.5 sits between partial mimics and the issue's 70 % shrinkage target.

An effect must also open **no new gap** (:func:`new_gaps`): on no feature may
its calibrated simulation lie twice, and one standard deviation, farther from
the recording than the plain simulation does.  A partial mimic typically pays
for what it fixes with a part it breaks (a rattle that imitates noise in the
floor bands raises the crest factor; clipping that imitates it raises the
kurtosis), while the cause of a gap closes it without moving matched parts.
"""
from __future__ import annotations

import numbers
import warnings
from typing import NamedTuple
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy.spatial.distance import cdist, pdist
from scipy.optimize import minimize, minimize_scalar
from scipy.stats import qmc
from sklearn.base import clone
from numpy.typing import ArrayLike

from .._validation import (
    ParameterError,
    check_option,
    check_range,
    ensure_int,
    validate_type,
)
from ._effects import EFFECTS, IN_MODEL_EFFECTS, Effect
from ._measures import _mmd2_unbiased, domain_classifier_auc
from ._space import param_space, to_params
from ..io._dataset import SignalBatch

__all__ = ["Calibration", "auc_agrees", "calibrate_effect", "diagnose_effects", "gap_score", "rank_effects"]

_MEASURES = ("mmd", "auc", "wasserstein")
_REPORTED = ("mmd", "auc")  # the two measures, reported for every calibration
_BANDWIDTH_SCALES = (0.5, 1.0, 2.0, 4.0)
_MIN_STD = 1e-12
_NEW_GAP_RATIO, _NEW_GAP_UNITS = 2.0, 1.0  # see new_gaps
_COMPRESS = 2.0  # standard scores above about this are compressed (asinh) in the MMD
_INIT_FRACTION = 0.3  # share of the budget spent on the space-filling start


class Calibration(NamedTuple):
    """Result of :func:`calibrate_effect`.

    Attributes
    ----------
    effect_name : str
        Class name of the effect.
    params : dict
        All parameters of the calibrated effect (fitted and fixed ones).
    score_before : float
        :func:`gap_score` of the plain simulation.
    score_after : float
        :func:`gap_score` of the simulation with the calibrated effect.
    n_evals : int
        Number of objective evaluations used (at most ``budget``).
    fitted : tuple of str
        The coordinates fitted (``'snr_db'``, ``'frequency[0]'``, ...).
    apply_seed : int or None
        The ``random_state`` every evaluation applied the effect with:
        ``effect.set_params(**params).apply(sim_batch, random_state=apply_seed)``
        reproduces the calibrated simulation (an effect with random structure,
        such as per-tooth errors, gives another realisation with another seed).
    """

    effect_name: str
    params: dict
    score_before: float
    score_after: float
    n_evals: int
    fitted: tuple = ()
    apply_seed: int | None = None


# ----------------------------------------------------------------------------- validation
def _as_features(X, name):
    if isinstance(X, pd.DataFrame):
        X = X.to_numpy()
    arr = np.asarray(X)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise TypeError(f"{name!r} must be a numeric feature table, got dtype {arr.dtype}.")
    arr = arr.astype(float)
    if arr.ndim != 2:
        raise ParameterError(
            f"{name!r} must be a table of shape (n_samples, n_features), got shape {arr.shape}. "
            "Reshape a single feature with X.reshape(-1, 1)."
        )
    if arr.shape[0] < 2:
        raise ParameterError(f"{name!r} needs at least 2 rows (samples), got {arr.shape[0]}.")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name!r} holds non-finite values (NaN or inf).")
    return arr


def _check_pair(Xs, Xr, sim_name="sim_features", real_name="real_features"):
    Xs = _as_features(Xs, sim_name)
    Xr = _as_features(Xr, real_name)
    if Xs.shape[1] != Xr.shape[1]:
        raise ParameterError(
            f"{sim_name!r} and {real_name!r} must have the same number of features (columns), got "
            f"{Xs.shape[1]} and {Xr.shape[1]}. Compute both with the same feature function."
        )
    return Xs, Xr


def _check_seed(random_state):
    if random_state is not None and not isinstance(random_state, (numbers.Integral, np.random.Generator)):
        raise TypeError(
            f"'random_state' must be None, an int or a numpy.random.Generator, got {type(random_state).__name__}."
        )


def _resolve_effect(effect, name="effect"):
    if isinstance(effect, str):
        library = {**EFFECTS, **IN_MODEL_EFFECTS}
        check_option(name, effect, sorted(library))
        return library[effect]()
    if isinstance(effect, type) and issubclass(effect, Effect):
        return effect()
    return validate_type(name, effect, Effect, "Effect (an instance, a subclass or a name in EFFECTS)")


# ----------------------------------------------------------------------------- the measure
def _standardise(Xs, Xr):
    mean = Xr.mean(axis=0)
    std = Xr.std(axis=0)
    std = np.where(std > _MIN_STD, std, 1.0)
    return (Xs - mean) / std, (Xr - mean) / std


def _mmd_fixed(Zs, Zr, sigma, units=None):
    Z = np.vstack([Zs, Zr])
    D2 = cdist(Z, Z, "sqeuclidean")
    a = np.zeros(len(Z), dtype=bool)
    a[: len(Zs)] = True
    same = None if units is None else units[:, None] == units[None, :]
    return float(np.mean([_mmd2_unbiased(np.exp(-D2 / (2 * (s * sigma) ** 2)), a, same)
                          for s in _BANDWIDTH_SCALES]))


def _real_bandwidth(Zr):
    d = pdist(Zr)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 1.0


def _compress(Z):
    """Standard scores beyond a few units compressed logarithmically (asinh), see gap_score."""
    return _COMPRESS * np.arcsinh(Z / _COMPRESS)


def _column_wasserstein(Zs, Zr):
    """1-D Wasserstein distance of every column, from quantiles on one grid (vectorised)."""
    m = max(len(Zs), len(Zr))
    q = (np.arange(m) + 0.5) / m
    return np.mean(np.abs(np.quantile(Zs, q, axis=0) - np.quantile(Zr, q, axis=0)), axis=0)


def _mean_wasserstein(Zs, Zr):
    return float(np.mean(_column_wasserstein(Zs, Zr)))


def new_gaps(Xs0, Xs1, Xr, names=None):
    """Features where an effect opens a gap the plain simulation did not have.

    A feature counts when its Wasserstein distance to the recording (in
    recorded standard deviations) after the effect exceeds both twice and one
    unit more than before: a cause of the gap closes it, it does not move a
    matched part of the features away.  Returns the column names (or indices).
    """
    w0 = _column_wasserstein(*_standardise(Xs0, Xr))
    w1 = _column_wasserstein(*_standardise(Xs1, Xr))
    idx = np.flatnonzero(w1 > np.maximum(_NEW_GAP_RATIO * w0, w0 + _NEW_GAP_UNITS))
    return [names[i] if names is not None else int(i) for i in idx]


def _score(Xs, Xr, measure, seed, rows=None):
    """gap_score on validated tables (no checks).

    ``rows``: for a bootstrap resample, the original row indices ``(of Xs, of Xr)``
    of the resampled rows, so that the MMD leaves out pairs of copies of one row.
    """
    Zs, Zr = _standardise(Xs, Xr)
    # copies of one resampled row are one unit (the sides' row numbers kept apart)
    units = None if rows is None else np.concatenate([np.asarray(rows[0]), len(Xs) + np.asarray(rows[1])])
    if measure == "mmd":
        Zs, Zr = _compress(Zs), _compress(Zr)
        return _mmd_fixed(Zs, Zr, _real_bandwidth(Zr), units)
    if measure == "wasserstein":
        return _mean_wasserstein(_compress(Zs), _compress(Zr))
    if units is None:
        cv = int(min(5, len(Zs), len(Zr)))
    else:  # the folds keep the copies of a row together: a copy in the training fold would be recognised
        cv = int(min(5, len(np.unique(rows[0])), len(np.unique(rows[1]))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return domain_classifier_auc(Zs, Zr, cv=cv, random_state=seed, groups=units).auc - 0.5


def bootstrap_rows(stat, n_sim, n_real, n_boot, alpha, rng):
    """Percentile interval of ``stat(i_sim, i_real)`` over resamples of the rows of both tables.

    ``stat`` gets the resampled row indices of each side (pass them on to
    :func:`_score` as ``rows``).  Returns ``(low, high)``; NaN when fewer than
    half of the replicates are finite.
    """
    reps = np.array([stat(rng.integers(0, n_sim, n_sim), rng.integers(0, n_real, n_real)) for _ in range(n_boot)])
    reps = reps[np.isfinite(reps)]
    if len(reps) < max(1, n_boot // 2):
        return np.nan, np.nan
    low, high = np.percentile(reps, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(low), float(high)


def gap_score(sim_features: ArrayLike, real_features: ArrayLike, *, measure: str = "mmd",
              random_state: int | np.random.Generator | None = 0) -> float:
    """A gap between two feature tables as one number to minimise.

    Both tables are standardised with the mean and standard deviation of the
    **recorded** features, so the scale does not move while the simulated side
    is being calibrated.

    Parameters
    ----------
    sim_features : array-like of shape (n_sim, n_features)
        Simulated feature vectors.
    real_features : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    measure : {'mmd', 'auc', 'wasserstein'}, default='mmd'
        ``'mmd'``: unbiased MMD² averaged over RBF kernels of bandwidths
        0.5, 1, 2 and 4 times the median pairwise distance of the recorded
        rows (fixed by the recording, so the score is comparable across
        candidate simulations; several scales keep a slope far from the
        optimum), on standard scores compressed beyond about 2 by
        ``2 asinh(z / 2)`` so that a feature hundreds of standard deviations
        away does not leave every kernel at zero.  ``'auc'``:
        cross-validated domain-classifier AUC minus 0.5
        (:func:`~gearpipe.gap.domain_classifier_auc`, up to 5 folds).
        ``'wasserstein'``: the mean over features of the 1-D Wasserstein
        distance of the compressed standard scores (positive even for two
        samples of one distribution).
    random_state : None, int or numpy.random.Generator, default=0
        Seed of the folds of ``'auc'``; unused by ``'mmd'``.

    Returns
    -------
    float
        0 when the tables match in distribution (the unbiased MMD² may be
        slightly negative), larger for larger gaps.

    Raises
    ------
    ParameterError
        If the tables differ in their number of columns, have fewer than 2
        rows or hold non-finite values, or ``measure`` is unknown.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> real = rng.normal(size=(50, 3))
    >>> near = gap_score(rng.normal(size=(50, 3)), real)
    >>> far = gap_score(rng.normal(2.0, 1.0, size=(50, 3)), real)
    >>> bool(far > 10 * abs(near))
    True
    """
    check_option("measure", measure, _MEASURES)
    _check_seed(random_state)
    Xs, Xr = _check_pair(sim_features, real_features)
    return float(_score(Xs, Xr, measure, random_state))


# ----------------------------------------------------------------------------- calibration
def _calibrate(effect, sim_batch, Xr, Xs0, feature_fn, measure, budget, params, rng, resume=None):
    """Core of calibrate_effect on validated input.

    ``resume``: the ``state`` of an earlier call on the same effect and data;
    the search then continues from its evaluations until ``budget`` in all.
    Returns (Calibration, calibrated effect, features after, seed of the measure, batch with the effect, state).
    """

    name = type(effect).__name__
    effect = clone(effect)
    space = param_space(effect, params, fs=sim_batch.fs)
    if resume is None:
        apply_seed = int(rng.integers(2**31 - 1))
        score_seed = int(rng.integers(2**31 - 1))
        cache = {}
    else:
        apply_seed, score_seed, cache = resume["apply_seed"], resume["score_seed"], resume["cache"]
    score_before = _score(Xs0, Xr, measure, score_seed)
    n_cols = Xr.shape[1]
    # a re-simulating effect searches on a few signals spread over the grid (one evaluation is a simulation)
    search_batch = sim_batch
    n_search = getattr(effect, "search_rows", None) if getattr(effect, "resimulates", False) else None
    if n_search is not None and sim_batch.n_signals > n_search:
        search_batch = sim_batch.subset(np.unique(np.linspace(0, sim_batch.n_signals - 1, n_search).round()
                                                  .astype(int)))

    def features_for(u, batch=None):
        eff = clone(effect).set_params(**to_params(space, u))
        out = eff.apply(sim_batch if batch is None else batch, random_state=apply_seed)
        X = _as_features(feature_fn(out), "feature_fn(batch)")
        if X.shape[1] != n_cols:
            raise ParameterError(
                f"'feature_fn' returned {X.shape[1]} columns for the batch with {name}, but "
                f"'real_features' has {n_cols}."
            )
        return eff, X, out

    limit = [budget]  # lowered while the emulator searches, when a local search is to follow

    def evaluate(u):
        """(score, u, features or None if refused) at box position u, cached; the budget counts distinct positions."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        key = tuple(np.round(u, 12))
        if key in cache:
            return cache[key]
        if len(cache) >= limit[0]:
            raise _BudgetExhausted
        try:
            X = features_for(u, search_batch)[1]
            s = _score(X, Xr, measure, score_seed)
        except ParameterError as err:
            if "feature_fn" in str(err):
                raise
            # the effect refuses these parameters (e.g. a speed ripple that stops the shaft)
            s, X = np.inf, None
        if not np.isfinite(s):
            s = (abs(score_before) + 1.0) * 10.0
        cache[key] = (float(s), u, X)
        return cache[key]

    current = effect.get_params()
    start = np.array([c.position(current[c.name] if c.index is None else current[c.name][c.index]) for c in space])
    if not space:
        best_u = np.zeros(0)
    else:
        d = len(space)
        n_init = min(budget, max(d + 1, int(budget * _INIT_FRACTION)))
        grid = _integer_grid(space)
        searched = grid is None or len(grid) > budget
        # an effect with a basin narrower than the emulator resolves keeps the last share of this call's
        # evaluations for a local search of the measure (never the space-filling start's)
        n_local = 0
        if searched:
            left = budget - len(cache) - (n_init if resume is None else 0)
            n_local = int(min(round(getattr(effect, "local_share", 0.0) * (budget - len(cache))), max(left, 0)))
        if not searched:  # a few integer values (a model index): try them all
            for u in grid:
                evaluate(u)
        elif resume is None:
            starts = [start]
            if n_init > 1:
                starts += list(qmc.LatinHypercube(d, seed=rng).random(n_init - 1))
            for u in starts:
                evaluate(u)
        else:  # a resumed search evaluates the start it is given (the effect's values), if new
            evaluate(start)
        if searched:
            limit[0] = budget - n_local
            _emulator_search(evaluate, cache, space, Xr, rng)
            limit[0] = budget
            if n_local:
                _local_search(evaluate, cache)
        best_u = _final_point(cache, Xr, score_before)
    best, Xs1, batch_after = features_for(best_u)
    score_after = _score(Xs1, Xr, measure, score_seed)
    cal = Calibration(name, dict(best.get_params()), float(score_before), float(score_after), max(len(cache), 1),
                      tuple(c.label for c in space), apply_seed)
    state = {"apply_seed": apply_seed, "score_seed": score_seed, "cache": cache}
    return cal, best, Xs1, score_seed, batch_after, state


_FINAL_TOL = 0.01  # evaluations within this share of the plain simulation's gap of the best are near-best
_MEAN_RIDGE = 0.3  # the correlation of the mean distance shrunk this far towards the identity


def _mean_distance(X, Xr):
    """Squared distance between the means of two feature tables as a linear classifier sees it.

    The mean difference in pooled within-table standard deviations, weighted
    by the inverse of the pooled within-table correlation shrunk
    ``_MEAN_RIDGE`` of the way towards the identity (Hotelling's T² up to
    the factor ``n_s n_r / (n_s + n_r)``, with a ridge: 27 features on 24
    signals a side leave the plain correlation nearly singular).  A shift of
    half a standard deviation in a few correlated features, which the
    domain classifier (a logistic regression) separates, counts here while
    the MMD hardly sees it.
    """
    mu, sd = Xr.mean(axis=0), Xr.std(axis=0)
    sd = np.where(sd > _MIN_STD, sd, 1.0)
    Zs, Zr = (X - mu) / sd, (Xr - mu) / sd
    pooled = np.vstack([Zs - Zs.mean(axis=0), Zr - Zr.mean(axis=0)])
    cov = np.atleast_2d(np.cov(pooled, rowvar=False))
    scale = np.sqrt(np.maximum(np.diag(cov), _MIN_STD))
    corr = cov / np.outer(scale, scale)
    v = (Zs.mean(axis=0) - Zr.mean(axis=0)) / scale
    return float(v @ np.linalg.solve((1 - _MEAN_RIDGE) * corr + _MEAN_RIDGE * np.eye(len(v)), v))


def _final_point(cache, Xr, score_before):
    """The box position a calibration keeps: of the near-best evaluations, the one whose mean is nearest.

    Near-best: a gap at most ``_FINAL_TOL`` times the plain simulation's gap
    above the smallest evaluated one.  Among them the MMD is flat (a bearing
    tone's amplitude 10 % off, a tooth pattern's RMS 4 % off change it by a
    few thousandths of the gap), while a linear domain classifier separates
    the means they leave half a standard deviation apart in a few features;
    :func:`_mean_distance` picks the one that leaves the means closest (on a
    hidden bearing tone, the share of the domain AUC's excess removed rose
    from 0.45 at the smallest MMD to 0.58, the MMD's shrinkage falling from
    0.997 to 0.992).
    """
    done = [v for v in cache.values() if v[2] is not None and np.isfinite(v[0])]
    if not done:
        return min(cache.values(), key=lambda t: t[0])[1]
    best = min(v[0] for v in done)
    near = [v for v in done if v[0] <= best + _FINAL_TOL * max(float(score_before), 0.0)]
    return min(near, key=lambda v: (_mean_distance(v[2], Xr), v[0]))[1]


def _unmeasured(effect, guessed):
    """The parameters to fit when ``guessed`` measured some (``measured_params``); None: the default set."""
    measured = [k for k in getattr(effect, "measured_params", ()) if k in guessed]
    if not measured:
        return None
    return [k for k in (getattr(effect, "fit_params", None) or effect.bounds) if k not in measured]


def _integer_grid(space, limit=64):
    """Box positions of every combination of an all-integer space (None otherwise, or above ``limit``)."""
    if not space or not all(c.integer for c in space):
        return None
    values = [np.arange(int(c.low), int(c.high) + 1) for c in space]
    if np.prod([len(v) for v in values]) > limit:
        return None
    mesh = np.meshgrid(*[[c.position(v) for v in vals] for c, vals in zip(space, values)], indexing="ij")
    return [np.array(u) for u in zip(*(m.ravel() for m in mesh))]


_UNIDENTIFIED_SHARE = 0.05  # a coordinate whose moves change the gap by less than this share of the removed gap


def unidentified_params(effect, sim_batch, Xr, feature_fn, measure, apply_seed, score_seed, score_before,
                        score_after, fs=None):
    """The fitted coordinates of a calibrated effect that the features cannot pin down.

    Each fitted coordinate is moved to a quarter and three quarters of its
    box (the others kept); when neither move changes the gap by more than 5 %
    of the share the effect removed, the data say nothing about that value
    (a random per-signal phase, a ripple frequency with no ripple), and the
    report marks it 'not identified' instead of printing it as a finding.
    Costs two evaluations per coordinate.  An effect with ``ridge_points``
    (:class:`~gearpipe.gap.MeshTipRelief`) names, per parameter, where its
    ridge lies (the parameter moved both ways, another parameter searched,
    8 evaluations each, over the interval where it keeps what the vibration
    sees); the parameter is not identified when either search finds a point
    that changes the gap by less than the same 5 % (the data cannot tell the
    value from its half or its double).
    Returns the coordinate labels.
    """
    space = param_space(effect, None, fs=fs)
    current = effect.get_params()
    u0 = np.array([c.position(current[c.name] if c.index is None else current[c.name][c.index]) for c in space])
    removed = score_before - score_after
    if not space or not np.isfinite(removed) or removed <= 0:
        return []
    out = []
    for k, c in enumerate(space):
        changes = []
        for v in (0.25, 0.75):
            u = u0.copy()
            u[k] = v
            try:
                moved = clone(effect).set_params(**to_params(space, u)).apply(sim_batch, random_state=apply_seed)
                changes.append(abs(_score(_as_features(feature_fn(moved), "feature_fn(batch)"), Xr, measure,
                                          score_seed) - score_after))
            except ParameterError:
                changes.append(np.inf)  # the effect refuses the value: the value matters
        if max(changes) < _UNIDENTIFIED_SHARE * removed:
            out.append(c.label)
    # a ridge the one-at-a-time moves do not see: the effect names where to look (an in-model effect's
    # ``ridge_points``: a parameter moved both ways, another searched over an interval); the parameter is not
    # identified when, moved one way or the other, the best of that search matches the recording as well as
    # the fit (a value the data cannot tell from its double or half is not a finding)
    ridges = getattr(effect, "ridge_points", None)
    config = (sim_batch.info or {}).get("generator") or {}
    for label, groups in (ridges(config, sim_batch.meta) if ridges is not None and config else {}).items():
        if label in out or not groups:
            continue
        best = []
        for fixed, free, (low, high) in groups:
            def change(v, fixed=fixed, free=free):
                try:
                    moved = clone(effect).set_params(**fixed, **{free: float(v)}).apply(sim_batch,
                                                                                       random_state=apply_seed)
                    return abs(_score(_as_features(feature_fn(moved), "feature_fn(batch)"), Xr, measure, score_seed)
                               - score_after)
                except ParameterError:
                    return np.inf
            res = minimize_scalar(change, bounds=(low, high), method="bounded",
                                  options={"maxiter": _RIDGE_EVALS, "xatol": 1e-3 * (high - low)})
            best.append(float(res.fun))
        if min(best) < _UNIDENTIFIED_SHARE * removed:
            out.append(label)
    return out


class _BudgetExhausted(Exception):
    pass


_RIDGE_EVALS = 8  # evaluations of the search along a ridge, per moved value
_N_QUANTILES = 5  # quantile levels per feature that the emulator predicts
_N_CANDIDATES = 2048  # points where the emulator is searched per proposal
_N_COMPONENTS = 8  # principal components of the targets the emulator models
_REFIT_EVERY = 4  # evaluations between fits of the emulator's kernel hyperparameters
_REFINE_BUDGETS = 2  # further budgets of the best candidates' search (see rank_effects' refine)
#: The values of ``second_look`` (rank_effects, diagnose_gap, the benchmarks, ``--second-look``), the default first.
SECOND_LOOKS = ("all", "leader", "none")


def _feature_quantiles(X):
    """The emulator's quantile levels of every feature, (_N_QUANTILES, n_features)."""
    return np.quantile(X, (np.arange(_N_QUANTILES) + 0.5) / _N_QUANTILES, axis=0)


def _emulator_targets(qx, qr, scale):
    """Quantile differences to the recording (``_feature_quantiles`` of each) in units of ``scale``, flattened."""
    return ((qx - qr) / scale).ravel()


def _emulator_kernel(d):
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    return (ConstantKernel(1.0, (1e-3, 1e3)) * Matern(np.full(d, 0.3), (1e-2, 1e1), nu=2.5)
            + WhiteKernel(1e-4, (1e-8, 1e-1)))


def _emulator_search(evaluate, cache, space, Xr, rng):
    """Emulator-based search: propose where a Gaussian-process model of the features matches the recording.

    A Gaussian process (Matern 5/2, one length scale per coordinate) is fitted
    from the box positions evaluated so far to the per-feature quantile
    differences between simulation and recording, each feature in units of
    how far it moves over those points (not of the recording's scatter: a
    simulation's features scatter so little that in recorded standard
    deviations the basin of the true parameters is a few hundredths of the
    box wide, and no local search finds it from afar).  The next point is the
    minimum of the predicted sum of squares over quasi-random candidates and
    steps around the best point so far, refined by smaller steps around the
    best candidate; it is evaluated, the model refitted, until the budget
    ends.  This is the Bayesian calibration of computer models (Kennedy and
    O'Hagan 2001) with the emulator's mean as the objective.
    """
    from sklearn.gaussian_process import GaussianProcessRegressor

    d = len(space)
    sampler = qmc.Sobol(d, seed=rng)
    kernel, n_fits = None, 0
    # every evaluation's quantiles once (recomputed at every proposal they cost as much as the fits)
    quantiles, qr = {}, _feature_quantiles(Xr)
    try:
        while True:
            items = [(key, v) for key, v in cache.items() if v[2] is not None]
            done = [v for _, v in items]
            if len(done) < 2:
                return
            U = np.array([v[1] for v in done])
            means = np.array([v[2].mean(axis=0) for v in done])
            spread = np.subtract(*np.percentile(means, [75, 25], axis=0)) / 1.349
            scale = np.maximum(np.maximum(spread, Xr.std(axis=0)), _MIN_STD)
            for key, v in items:
                if key not in quantiles:
                    quantiles[key] = _feature_quantiles(v[2])
            Y = np.array([_emulator_targets(quantiles[key], qr, scale) for key, _ in items])
            # the emulator models the leading principal components of the targets (the fit's cost grows with them)
            Y_mean = Y.mean(axis=0)
            _, sv, Vt = np.linalg.svd(Y - Y_mean, full_matrices=False)
            k = int(min(_N_COMPONENTS, np.searchsorted(np.cumsum(sv**2) / max(np.sum(sv**2), _MIN_STD), 0.999) + 1))
            k = min(k, Vt.shape[0])  # no more components than evaluations
            Vt = Vt[:k]
            # the kernel's hyperparameters are refitted every few evaluations only (the fit dominates the cost)
            refit = kernel is None or n_fits % _REFIT_EVERY == 0
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gp = GaussianProcessRegressor(kernel if kernel is not None else _emulator_kernel(d), normalize_y=True,
                                              optimizer="fmin_l_bfgs_b" if refit else None, random_state=0)
                gp.fit(U, (Y - Y_mean) @ Vt.T)
            kernel, n_fits = gp.kernel_, n_fits + 1

            def predicted(u):
                return np.sum((Y_mean + gp.predict(u).reshape(len(u), k) @ Vt) ** 2, axis=1)

            # coarse: quasi-random points and steps around the best evaluated one; fine: around the coarse best
            best = U[np.argmin(np.sum(Y ** 2, axis=1))]
            cand = np.vstack([sampler.random(_N_CANDIDATES),
                              np.clip(best + 0.05 * rng.standard_normal((_N_CANDIDATES // 4, d)), 0.0, 1.0)])
            coarse = cand[np.argmin(predicted(cand))]
            fine = np.vstack([coarse, np.clip(coarse + 0.01 * rng.standard_normal((_N_CANDIDATES // 4, d)), 0, 1)])
            J = predicted(fine)
            proposals = [fine[i] for i in np.argsort(J)[:3]]
            seen = {tuple(np.round(u, 12)) for u in U}
            u_next = next((u for u in proposals if tuple(np.round(u, 12)) not in seen), None)
            if u_next is None or np.min(np.abs(U - u_next).max(axis=1)) < 1e-4:
                u_next = rng.random(d)  # the model is settled here: look elsewhere
            evaluate(u_next)
    except _BudgetExhausted:
        return


def _local_search(evaluate, cache):
    """Nelder-Mead on the gap measure itself from the best evaluation, until the budget ends.

    The emulator models the features in units of how far they move over the
    whole box, so it places the optimum only to within about a hundredth of
    the box; where the basin is narrower than that (a tip relief's length:
    3 % off already leaves 0.3 of the gap), the measure itself, searched
    locally, goes the rest of the way.  The first simplex spans the spread
    of the best ``d + 1`` evaluations in every coordinate (between 0.002 and
    0.05 of the box); points are clipped to the box.
    """
    done = sorted((v for v in cache.values() if v[2] is not None), key=lambda t: t[0])
    if not done:
        return
    best = np.asarray(done[0][1], dtype=float)
    d = len(best)
    near = np.array([v[1] for v in done[: d + 1]])
    step = np.clip(np.abs(near - best).max(axis=0), _LOCAL_STEP[0], _LOCAL_STEP[1])
    # step into the box from a face
    simplex = np.vstack([best] + [best + np.where(np.arange(d) == i, step * (1 if best[i] <= 0.5 else -1), 0.0)
                                  for i in range(d)])
    try:
        minimize(lambda u: evaluate(u)[0], best, method="Nelder-Mead",
                 options={"initial_simplex": simplex, "xatol": 1e-5, "fatol": 0.0, "maxfev": _LOCAL_MAXFEV})
    except _BudgetExhausted:
        return


_LOCAL_STEP = (0.002, 0.05)  # the local search's first steps, share of the box
_LOCAL_MAXFEV = 500  # calls of the local search (cached positions cost no budget: this bounds the loop)


def _check_common(sim_batch, real_features, feature_fn, measure, budget, random_state):
    from ..io import SignalBatch

    validate_type("sim_batch", sim_batch, SignalBatch)
    if not callable(feature_fn):
        raise TypeError(f"'feature_fn' must be a callable batch -> feature table, got {type(feature_fn).__name__}.")
    check_option("measure", measure, _MEASURES)
    budget = ensure_int("budget", budget, minimum=1)
    _check_seed(random_state)
    Xr = _as_features(real_features, "real_features")
    Xs0 = _as_features(feature_fn(sim_batch), "feature_fn(sim_batch)")
    _check_pair(Xs0, Xr, "feature_fn(sim_batch)", "real_features")
    return Xr, Xs0, budget


def calibrate_effect(effect: Effect | type[Effect] | str, sim_batch: SignalBatch, real_features: ArrayLike, *,
                     feature_fn: Callable[..., Any], measure: str = "mmd", budget: int = 30,
                     params: str | Sequence[str] | None = None,
                     random_state: int | np.random.Generator | None = 0) -> Calibration:
    """Fit an effect's parameters so that simulation plus effect best matches a recording.

    Parameters
    ----------
    effect : Effect, Effect subclass or str
        The candidate (an instance keeps its fixed parameters; a class or a
        name in :data:`~gearpipe.gap.EFFECTS` starts from the defaults).
        It is not modified.
    sim_batch : SignalBatch
        The plain simulation.
    real_features : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    feature_fn : callable
        ``feature_fn(batch) -> array-like of shape (n_signals, n_features)``,
        the same function that produced ``real_features``.
    measure : {'mmd', 'auc', 'wasserstein'}, default='mmd'
        Gap measure of :func:`gap_score`.
    budget : int, default=30
        Maximum number of objective evaluations (each applies the effect and
        computes the features once).
    params : str or sequence of str, default=None
        Parameters to fit; by default every parameter in the effect's
        ``bounds`` (see the module docstring for how each is searched).
    random_state : None, int or numpy.random.Generator, default=0
        Seeds the random starts, the single noise draw of the effect used in
        every evaluation (common random numbers) and the ``'auc'`` folds.

    Returns
    -------
    Calibration
        ``effect_name``, ``params`` (all parameters, fitted ones within
        ``bounds``), ``score_before``, ``score_after``, ``n_evals`` and
        ``fitted``.

    Raises
    ------
    ParameterError
        If the feature tables disagree in columns, ``measure`` is unknown,
        ``budget < 1``, or ``params`` names a parameter not in ``bounds``.
    TypeError
        If ``sim_batch`` is not a SignalBatch or ``feature_fn`` is not callable.

    See Also
    --------
    rank_effects, diagnose_effects

    Notes
    -----
    See the module docstring for the optimiser.  ``score_after`` never
    exceeds the score at the effect's starting values by more than 1 % of
    ``score_before`` (the point kept is the near-best one whose feature
    means lie nearest the recording's); it may exceed ``score_before`` when
    the effect only makes the match worse.
    """
    effect = _resolve_effect(effect)
    Xr, Xs0, budget = _check_common(sim_batch, real_features, feature_fn, measure, budget, random_state)
    rng = np.random.default_rng(random_state)
    return _calibrate(effect, sim_batch, Xr, Xs0, feature_fn, measure, budget, params, rng)[0]


# ----------------------------------------------------------------------------- ranking
def _shrinkage(before, after):
    return 1.0 - after / before if before > 0 else np.nan


def shrinkage_interval(Xs0, Xs1, Xr, measure, seed, n_boot, alpha, rng):
    """Bootstrap interval of the share of the gap removed from ``Xs0`` to ``Xs1`` (rows of both paired).

    Returns ``(low, high)``, NaN when there is no gap to remove.
    """
    if not np.isfinite(_shrinkage(_score(Xs0, Xr, measure, seed), _score(Xs1, Xr, measure, seed))):
        return np.nan, np.nan

    def ratio(i, j):
        rows = (i, j)
        return _shrinkage(_score(Xs0[i], Xr[j], measure, seed, rows), _score(Xs1[i], Xr[j], measure, seed, rows))

    return bootstrap_rows(ratio, len(Xs0), len(Xr), n_boot, alpha, rng)


def _both_measures(Xs0, Xs1, Xr, seed):
    """MMD and domain AUC before and after, and the share of each removed."""
    out = {}
    for m in _REPORTED:
        before, after = _score(Xs0, Xr, m, seed), _score(Xs1, Xr, m, seed)
        shift = 0.5 if m == "auc" else 0.0  # report the AUC itself, not its excess over chance
        out.update({f"{m}_before": before + shift, f"{m}_after": after + shift,
                    f"shrinkage_{m}": _shrinkage(before, after)})
    return out


def auc_agrees(Xs1: np.ndarray, Xr: np.ndarray, shrinkage_auc: float, n_boot: int, alpha: float,
               rng: np.random.Generator, min_auc_shrinkage: float = 0.5) -> bool:
    """Whether the domain classifier agrees that an effect removes the gap.

    It agrees when the effect removes at least ``min_auc_shrinkage`` of the
    domain AUC's excess over 0.5, or when the classifier can no longer tell
    the simulation with the effect from the recording (the lower end of the
    bootstrap interval of its AUC, copies of a resampled row kept in one
    fold, reaches 0.5).  An effect that moves the MMD while a classifier
    still separates the two as well as before (a partial mimic: the issue's
    tip relief named TransmissionPath at AUC 0.997) does not agree.

    Parameters
    ----------
    Xs1 : ndarray of shape (n_sim, n_features)
        Features of the simulation with the calibrated effect.
    Xr : ndarray of shape (n_real, n_features)
        Features of the recording.
    shrinkage_auc : float
        Share of the domain AUC's excess over 0.5 that the effect removed (NaN if unknown).
    n_boot : int
        Bootstrap replicates of the AUC's interval.
    alpha : float
        The interval is the central 1 - alpha of the replicates.
    rng : numpy.random.Generator
        Random numbers of the bootstrap.
    min_auc_shrinkage : float, default=0.5
        Shrinkage that suffices on its own.

    Returns
    -------
    bool
        Whether the classifier agrees.
    """
    if np.isfinite(shrinkage_auc) and shrinkage_auc >= min_auc_shrinkage:
        return True
    seed = int(rng.integers(2**31 - 1))
    low, _ = bootstrap_rows(lambda i, j: _score(Xs1[i], Xr[j], "auc", seed, (i, j)), len(Xs1), len(Xr), n_boot,
                            alpha, rng)
    return bool(np.isfinite(low) and low <= 0.0)


def rank_effects(effects: Sequence[Effect | type[Effect] | str], sim_batch: SignalBatch, real_features: ArrayLike, *,
                 feature_fn: Callable[..., Any], measure: str = "mmd", budget: int = 30, n_boot: int = 100,
                 min_shrinkage: float = 0.5, alpha: float = 0.05, refine: int = 3,
                 real_batch: SignalBatch | None = None, min_auc_shrinkage: float = 0.5,
                 progress: Callable[..., Any] | None = None, second_look: str = "all",
                 random_state: int | np.random.Generator | None = 0) -> pd.DataFrame:
    """Calibrate every candidate effect and rank them by how much of the gap they remove.

    Parameters
    ----------
    effects : sequence of (Effect, Effect subclass or str)
        The candidates; at least one, each effect class at most once.
    sim_batch : SignalBatch
        The plain simulation.
    real_features : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    feature_fn : callable
        ``feature_fn(batch) -> array-like of shape (n_signals, n_features)``.
    measure : {'mmd', 'auc', 'wasserstein'}, default='mmd'
        Gap measure of :func:`gap_score`.
    budget : int, default=30
        Objective evaluations per effect.
    n_boot : int, default=100
        Bootstrap replicates of the shrinkage interval.
    min_shrinkage : float, default=0.5
        An effect is ``significant`` when the lower end of the interval
        exceeds this share of the gap.
    alpha : float, default=0.05
        The interval covers ``1 - alpha``.
    refine : int, default=3
        The candidates with the smallest gap after the first calibration
        get two more ``budget`` s of evaluations, continuing their search (the
        emulator keeps every earlier evaluation): the verdict rests on them,
        and a narrow basin (a resonance, integer parameters) often leaves the
        first fit short of the optimum.
    real_batch : SignalBatch, optional
        The recording whose features are ``real_features``; when given, each
        effect's :meth:`~gearpipe.gap.Effect.guess` from it starts the
        search (values in ``bounds``) or is fixed on the effect (e.g. the
        per-tooth error pattern that :class:`ToothProfileErrors` measures
        by demodulation: a random gear is another gear than the recording's),
        and a leading candidate's ``scan_start`` gives its search a second
        look (see the module docstring).
    min_auc_shrinkage : float, default=0.5
        The domain AUC must agree (:func:`auc_agrees`): the effect removes at
        least this share of the AUC's excess over 0.5, or leaves a simulation
        the classifier cannot tell from the recording.
    progress : callable, optional
        Called with a line of text after every calibrated candidate.
    second_look : {'all', 'leader', 'none'}, default='all'
        Which candidates with a ``scan_start`` get one more budget from their
        scan (module docstring, "A second look"): every one whatever its rank
        (about a minute and a half each), only the one leading after the refinement
        if it removes ``min_shrinkage`` of the gap, or none.
    random_state : None, int or numpy.random.Generator, default=0
        Seed; every effect gets its own child seed, so adding a candidate does
        not change the others' first calibration.

    Returns
    -------
    DataFrame
        One row per effect, sorted by ``shrinkage`` (largest first; NaN
        last): ``effect``, ``params`` (dict), ``score_before``,
        ``score_after``, ``shrinkage`` (``1 - after / before``; NaN when
        there is no gap, ``before <= 0``; may slightly exceed 1 because the
        unbiased MMD² can fall below 0), ``shrinkage_low``,
        ``shrinkage_high`` (percentile bootstrap interval, rows of the
        recorded table and, paired, of the plain and calibrated simulated
        tables resampled), ``auc_agrees`` (:func:`auc_agrees`; its interval
        is bootstrapped only where the MMD criteria hold), ``significant`` (the lower end exceeds ``min_shrinkage``, the effect
        opens no new gap and the AUC agrees), ``n_evals``,
        ``apply_seed`` (see :class:`Calibration`),
        ``new_gaps`` (the features where the calibrated effect opens a gap
        the plain simulation did not have, :func:`new_gaps`: a cause of the
        gap closes it without moving matched features away), and for both
        measures whatever ``measure`` was calibrated on: ``mmd_before``,
        ``mmd_after``, ``shrinkage_mmd``, ``auc_before``, ``auc_after``
        (the cross-validated domain AUC itself) and ``shrinkage_auc`` (the
        share of the AUC's excess over 0.5 removed), and ``note``: why an
        effect could not be calibrated on this batch (it is then listed
        last with NaN scores and a warning), else ''.

    Raises
    ------
    ParameterError
        If ``effects`` is empty or repeats an effect class, or as in
        :func:`calibrate_effect`.

    Notes
    -----
    The bootstrap resamples rows with replacement, which slightly inflates
    the within-sample kernel terms of the unbiased MMD²; before and after are
    inflated alike, so the ratio is less affected.  Calibration is not
    repeated inside the bootstrap: the interval covers the sampling
    variability of the measure at the calibrated parameters, not that of the
    fit itself.
    """

    if isinstance(effects, (str, Effect)) or not hasattr(effects, "__iter__"):
        raise TypeError(f"'effects' must be a sequence of effects, got {type(effects).__name__}.")
    effects = [_resolve_effect(e, "effects") for e in effects]
    if not effects:
        raise ParameterError(
            "'effects' is empty: give at least one candidate effect, e.g. [AdditiveNoise()] or list(EFFECTS)."
        )
    names = [type(e).__name__ for e in effects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(f"'effects' lists {dup} more than once; give each effect class once.")
    n_boot = ensure_int("n_boot", n_boot, minimum=1)
    refine = ensure_int("refine", refine, minimum=0)
    check_option("second_look", second_look, SECOND_LOOKS)
    min_shrinkage = check_range("min_shrinkage", min_shrinkage, 0.0, 1.0, high_inclusive=False)
    feature_names = list(map(str, real_features.columns)) if isinstance(real_features, pd.DataFrame) else None
    Xr, Xs0, budget = _check_common(sim_batch, real_features, feature_fn, measure, budget, random_state)
    seeds = np.random.SeedSequence(int(np.random.default_rng(random_state).integers(2**63 - 1))).spawn(len(effects))
    rows, fits = [], []
    for effect, ss in zip(effects, seeds):
        rng = np.random.default_rng(ss)
        fitted = None
        if real_batch is not None:
            guessed = effect.guess(sim_batch, real_batch)
            effect = clone(effect).set_params(**guessed)
            fitted = _unmeasured(effect, guessed)
        try:
            cal, _, Xs1, score_seed, _, state = _calibrate(effect, sim_batch, Xr, Xs0, feature_fn, measure, budget,
                                                            fitted, rng)
        except ParameterError as err:
            if "feature_fn" in str(err):
                raise
            # the effect cannot be applied to this batch at all: listed, never silently dropped
            warnings.warn(f"{type(effect).__name__} was not calibrated: {err}", UserWarning, stacklevel=2)
            rows.append({"effect": type(effect).__name__, "params": effect.get_params(), "score_before": np.nan,
                         "score_after": np.nan, "shrinkage": np.nan, "shrinkage_low": np.nan,
                         "shrinkage_high": np.nan, "auc_agrees": False, "significant": False, "n_evals": 0,
                         "apply_seed": None, "new_gaps": [],
                         "note": str(err)})
            continue
        fits.append([effect, cal, Xs1, score_seed, rng, state, fitted])
        if progress is not None:
            progress(f"calibrated {cal.effect_name} ({len(fits)} of {len(effects)}): "
                     f"removes {_shrinkage(cal.score_before, cal.score_after):.2f} of the gap")
    # the most promising candidates get further budgets, continuing their search
    for fit in sorted(fits, key=lambda f: f[1].score_after)[:refine]:
        effect, _, _, _, rng, state, fitted = fit
        cal, _, Xs1, _, _, _ = _calibrate(effect, sim_batch, Xr, Xs0, feature_fn, measure,
                                          (1 + _REFINE_BUDGETS) * budget, fitted, rng, resume=state)
        fit[1:3] = [cal, Xs1]
    _second_look(fits, sim_batch, real_batch, Xr, Xs0, feature_fn, measure, budget, min_shrinkage, progress,
                 second_look)
    for effect, cal, Xs1, score_seed, rng, _, _ in fits:

        shrink = _shrinkage(cal.score_before, cal.score_after)
        opened = new_gaps(Xs0, Xs1, Xr, feature_names)
        low, high = shrinkage_interval(Xs0, Xs1, Xr, measure, score_seed, n_boot, alpha, rng)
        both = _both_measures(Xs0, Xs1, Xr, score_seed)
        mmd_ok = bool(np.isfinite(low) and low > min_shrinkage and not opened)
        # the classifier's interval is bootstrapped only for the effects the MMD would name
        agrees = (auc_agrees(Xs1, Xr, both["shrinkage_auc"], n_boot, alpha, rng, min_auc_shrinkage) if mmd_ok
                  else bool(both["shrinkage_auc"] >= min_auc_shrinkage))
        rows.append({
            "effect": cal.effect_name,
            "params": cal.params,
            "score_before": cal.score_before,
            "score_after": cal.score_after,
            "shrinkage": shrink,
            "shrinkage_low": low,
            "shrinkage_high": high,
            "auc_agrees": agrees,
            "significant": mmd_ok and agrees,
            "n_evals": cal.n_evals,
            "apply_seed": cal.apply_seed,
            **both,
            "new_gaps": opened,
            "note": ("shrinkage above 1: the calibrated gap falls below 0, within the sampling noise of the unbiased "
                     "MMD²; read it as 1" if shrink > 1 else ""),
        })
    baseline = _score(Xs0, Xr, measure, 0)
    if baseline <= 0:
        warnings.warn(
            f"The plain simulation shows no gap on {measure!r} (score {baseline:.3g} <= 0): "
            "there is nothing for an effect to explain, and no effect is called significant.",
            UserWarning,
            stacklevel=2,
        )
    table = pd.DataFrame(rows).sort_values("shrinkage", ascending=False, na_position="last", kind="stable")
    return table.reset_index(drop=True)


def _second_look(fits, sim_batch, real_batch, Xr, Xs0, feature_fn, measure, budget, min_shrinkage, progress,
                 which="all"):
    """One more budget from its own scan for a candidate that has one (``scan_start``).

    With ``which='leader'`` only a candidate that leads the ranking after the
    refinement and already removes ``min_shrinkage`` of the gap (one the
    verdict may rest on) is scanned: the scan
    (:func:`~gearpipe.gap._relief_scan.relief_scan` for a tip relief) costs
    hundreds of re-simulations, and so no other diagnosis pays for it or
    changes; ``'all'`` scans every candidate with a ``scan_start``, ``'none'``
    none.  The search resumes from every earlier evaluation with the scan's
    point as its next start; ``fits`` is updated in place.
    """
    if real_batch is None or not fits or which == "none":
        return
    if which == "leader":
        lead = max(fits, key=lambda f: _shrinkage(f[1].score_before, f[1].score_after))
        chosen = [lead] if _shrinkage(lead[1].score_before, lead[1].score_after) >= min_shrinkage else []
    else:
        chosen = list(fits)
    for fit in chosen:
        effect, cal, _, _, rng, state, fitted = fit
        scan = getattr(effect, "scan_start", None)
        start = scan(sim_batch, real_batch) if scan is not None else {}
        if not start:
            continue
        cal, _, Xs1, _, _, _ = _calibrate(clone(effect).set_params(**start), sim_batch, Xr, Xs0, feature_fn,
                                          measure, cal.n_evals + budget, fitted, rng, resume=state)
        fit[1:3] = [cal, Xs1]
        if progress is not None:
            at = ", ".join(f"{k}={v:.3g}" for k, v in start.items())
            progress(f"second look at {cal.effect_name} from its scan ({at}): removes "
                     f"{_shrinkage(cal.score_before, cal.score_after):.2f} of the gap")


def diagnose_effects(effects: Sequence[Effect | type[Effect] | str], sim_batch: SignalBatch, real_features: ArrayLike,
                     *, feature_fn: Callable[..., Any], measure: str = "mmd", budget: int = 30, n_boot: int = 100,
                     min_shrinkage: float = 0.5, alpha: float = 0.05, real_batch: SignalBatch | None = None,
                     random_state: int | np.random.Generator | None = 0) -> dict[str, Any]:
    """Name the candidate effect that explains the gap, or say it is unexplained.

    Parameters
    ----------
    effects, sim_batch, real_features, feature_fn, measure, budget, n_boot, min_shrinkage, alpha, real_batch, random_state
        As in :func:`rank_effects`.

    Returns
    -------
    dict
        ``ranking``: the table of :func:`rank_effects`;
        ``best``: the name of the top-ranked effect when it is significant,
        else ``'unexplained'`` (the least bad candidate is never named);
        ``baseline_score``: the gap of the plain simulation;
        ``residual_score``: the gap left with the best effect, or the
        baseline when unexplained;
        ``shrinkage``: share of the gap the best effect removes (0 when
        unexplained);
        ``params``: the calibrated parameters of the best effect (``{}`` when
        unexplained);
        ``min_shrinkage``, ``measure``: the settings used.

    Raises
    ------
    ParameterError
        As :func:`rank_effects`.

    See Also
    --------
    rank_effects, calibrate_effect
    """
    ranking = rank_effects(effects, sim_batch, real_features, feature_fn=feature_fn, measure=measure,
                           budget=budget, n_boot=n_boot, min_shrinkage=min_shrinkage, alpha=alpha,
                           real_batch=real_batch, random_state=random_state)
    top = ranking.iloc[0]
    baseline = float(top["score_before"])
    if bool(top["significant"]):
        best, residual, shrink, params = top["effect"], float(top["score_after"]), float(top["shrinkage"]), top["params"]
    else:
        best, residual, shrink, params = "unexplained", baseline, 0.0, {}
    return {
        "ranking": ranking,
        "best": best,
        "baseline_score": baseline,
        "residual_score": residual,
        "shrinkage": shrink,
        "params": dict(params),
        "min_shrinkage": float(min_shrinkage),
        "measure": measure,
    }
