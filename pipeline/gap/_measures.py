"""Gap measures between a simulated and a recorded dataset.

Plain functions on arrays: feature tables ``Xs`` (simulated) and ``Xr``
(recorded) of shape (n_samples, n_features), or averaged spectra on a shared
order (or frequency) axis.  Every figure can be given a confidence interval
with :func:`bootstrap_ci`.

References: Gretton et al. (2012) for :func:`mmd_test`, Lopez-Paz and Oquab
(2017) for :func:`domain_classifier_auc`.
"""
from __future__ import annotations

import warnings
from typing import NamedTuple
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats
from scipy.spatial.distance import cdist, pdist
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int

__all__ = [
    "MMDResult",
    "DomainAUCResult",
    "mmd_test",
    "domain_classifier_auc",
    "feature_wasserstein",
    "mesh_bands",
    "band_log_power_gap",
    "bootstrap_ci",
    "classifier_gap",
]

_MIN_SAMPLES_POWER = 10


class MMDResult(NamedTuple):
    """Result of :func:`mmd_test`: unbiased MMD², permutation p-value, RBF bandwidth.

    Attributes
    ----------
    statistic : float
        Unbiased MMD² estimate.
    pvalue : float
        Permutation p-value.
    bandwidth : float
        RBF kernel bandwidth (median heuristic).
    """

    statistic: float
    pvalue: float
    bandwidth: float


class DomainAUCResult(NamedTuple):
    """Result of :func:`domain_classifier_auc`: out-of-fold AUC and the per-fold AUCs.

    Attributes
    ----------
    auc : float
        ROC AUC of the pooled out-of-fold scores.
    fold_aucs : ndarray of shape (n_folds,)
        AUC of each fold.
    """

    auc: float
    fold_aucs: np.ndarray


def _as_table(X, name):
    arr = np.asarray(X, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ParameterError(f"{name!r} must be a table of shape (n_samples, n_features), got shape {arr.shape}.")
    if arr.shape[0] < 2:
        raise ParameterError(f"{name!r} needs at least 2 rows (samples), got {arr.shape[0]}.")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name!r} holds non-finite values (NaN or inf).")
    return arr


def _pair(Xs, Xr):
    Xs = _as_table(Xs, "Xs")
    Xr = _as_table(Xr, "Xr")
    if Xs.shape[1] != Xr.shape[1]:
        raise ParameterError(
            f"'Xs' and 'Xr' must have the same number of features, got {Xs.shape[1]} and {Xr.shape[1]}."
        )
    small = min(Xs.shape[0], Xr.shape[0])
    if small < _MIN_SAMPLES_POWER:
        warnings.warn(
            f"Only {Xs.shape[0]} simulated and {Xr.shape[0]} recorded samples: the two-sample test has "
            f"low statistical power (fewer than {_MIN_SAMPLES_POWER} per side); a large p-value does not "
            "show the datasets match.",
            UserWarning,
            stacklevel=3,
        )
    return Xs, Xr


def _mmd2_unbiased(K, a, same=None):
    """Unbiased MMD² from the pooled kernel ``K`` and a boolean mask ``a`` of the first sample.

    ``same``: optional boolean matrix of the pairs of rows that are copies of
    one unit (a bootstrap resample); the within-sample terms then leave those
    pairs out, as the U-statistic leaves out the diagonal, instead of counting
    a resampled row's copies as perfectly similar neighbours.
    """
    b = ~a
    if same is None:
        m, n = a.sum(), b.sum()
        Kaa = K[np.ix_(a, a)]
        Kbb = K[np.ix_(b, b)]
        Kab = K[np.ix_(a, b)]
        return (
            (Kaa.sum() - np.trace(Kaa)) / (m * (m - 1))
            + (Kbb.sum() - np.trace(Kbb)) / (n * (n - 1))
            - 2 * Kab.mean()
        )
    within = []
    for mask in (a, b):
        keep = ~same[np.ix_(mask, mask)]
        within.append(K[np.ix_(mask, mask)][keep].mean() if keep.any() else np.nan)
    return within[0] + within[1] - 2 * K[np.ix_(a, b)].mean()


def mmd_test(Xs: ArrayLike, Xr: ArrayLike, *, n_permutations: int = 200,
             random_state: int | np.random.Generator | None = None) -> MMDResult:
    """Kernel two-sample test: unbiased MMD² with an RBF kernel and a permutation p-value.

    The test of [Gretton2012]_.

    Parameters
    ----------
    Xs : array-like of shape (n_sim, n_features)
        Simulated feature vectors.
    Xr : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    n_permutations : int, default=200
        Number of label permutations for the p-value.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the permutations.

    Returns
    -------
    MMDResult
        ``statistic`` (unbiased MMD², may be slightly negative when the samples
        match), ``pvalue`` in (0, 1] computed as (1 + #{perm >= obs}) /
        (1 + n_permutations), and ``bandwidth`` sigma of the kernel
        ``exp(-d² / (2 sigma²))``, set by the median heuristic on the pooled data.

    Raises
    ------
    ParameterError
        If the tables disagree in their number of features, have fewer than
        2 rows, or hold non-finite values.

    Warns
    -----
    UserWarning
        When a side has fewer than 10 samples (low power).

    References
    ----------
    .. [Gretton2012] A. Gretton, K. Borgwardt, M. Rasch, B. Schölkopf, A. Smola,
       "A kernel two-sample test", JMLR 13 (2012) 723-773.
    """
    Xs, Xr = _pair(Xs, Xr)
    n_permutations = ensure_int("n_permutations", n_permutations, minimum=1)
    rng = np.random.default_rng(random_state)
    Z = np.vstack([Xs, Xr])
    d = pdist(Z)
    pos = d[d > 0]
    sigma = float(np.median(pos)) if pos.size else 1.0
    D2 = cdist(Z, Z, "sqeuclidean")
    K = np.exp(-D2 / (2 * sigma**2))
    a = np.zeros(len(Z), dtype=bool)
    a[: len(Xs)] = True
    stat = _mmd2_unbiased(K, a)
    null = np.empty(n_permutations)
    for i in range(n_permutations):
        null[i] = _mmd2_unbiased(K, rng.permutation(a))
    pvalue = (1 + np.sum(null >= stat)) / (1 + n_permutations)
    return MMDResult(float(stat), float(pvalue), sigma)


def domain_classifier_auc(Xs: ArrayLike, Xr: ArrayLike, *, cv: int = 5,
                          random_state: int | np.random.Generator | None = None, groups: ArrayLike | None = None,
                          classifier: str = "logistic") -> DomainAUCResult:
    """Classifier two-sample test: cross-validated ROC AUC of telling simulated from recorded.

    An AUC near 0.5 means the classifier cannot tell the domains apart; near
    1 means they are fully separable [LopezPaz2017]_.

    Parameters
    ----------
    Xs : array-like of shape (n_sim, n_features)
        Simulated feature vectors (label 0).
    Xr : array-like of shape (n_real, n_features)
        Recorded feature vectors (label 1).
    cv : int, default=5
        Number of folds.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the fold shuffling and of the classifier.
    groups : array-like of shape (n_sim + n_real,), default=None
        Recording id of every row, ``Xs`` rows first then ``Xr`` rows; when
        given, the folds keep each recording whole (StratifiedGroupKFold), so
        windows of one recording never sit on both sides.
    classifier : {'logistic', 'gbm'}, default='logistic'
        Standardised logistic regression, or gradient boosting (100 trees of
        depth 3, single-threaded so the result does not depend on the machine).

    Returns
    -------
    DomainAUCResult
        ``auc``: ROC AUC of the pooled out-of-fold probabilities;
        ``fold_aucs``: the AUC of each fold.

    Raises
    ------
    ParameterError
        If the tables do not match, ``cv`` exceeds the samples (or groups) of
        the smaller side, or ``groups`` has the wrong length.

    References
    ----------
    .. [LopezPaz2017] D. Lopez-Paz, M. Oquab, "Revisiting classifier two-sample
       tests", ICLR 2017.
    """
    from sklearn.ensemble import GradientBoostingClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    Xs, Xr = _pair(Xs, Xr)
    cv = ensure_int("cv", cv, minimum=2)
    check_option("classifier", classifier, ("logistic", "gbm"))
    rng = np.random.default_rng(random_state)
    seed = int(rng.integers(2**31 - 1))
    X = np.vstack([Xs, Xr])
    y = np.r_[np.zeros(len(Xs), int), np.ones(len(Xr), int)]
    if groups is None:
        if cv > min(len(Xs), len(Xr)):
            raise ParameterError(
                f"'cv'={cv} folds need at least {cv} samples per domain, got {len(Xs)} simulated and "
                f"{len(Xr)} recorded. Lower cv."
            )
        splitter = StratifiedKFold(cv, shuffle=True, random_state=seed)
        splits = splitter.split(X, y)
    else:
        groups = np.asarray(groups)
        if groups.shape != (len(X),):
            raise ParameterError(
                f"'groups' must have one entry per row, Xs rows first then Xr rows: expected shape "
                f"({len(X)},), got {groups.shape}."
            )
        n_gs, n_gr = len(np.unique(groups[y == 0])), len(np.unique(groups[y == 1]))
        if cv > min(n_gs, n_gr):
            raise ParameterError(
                f"'cv'={cv} folds by recording need at least {cv} recordings per domain, got {n_gs} "
                f"simulated and {n_gr} recorded. Lower cv."
            )
        splitter = StratifiedGroupKFold(cv, shuffle=True, random_state=seed)
        splits = splitter.split(X, y, groups)
    if classifier == "logistic":
        make = lambda: make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))  # noqa: E731
    else:
        make = lambda: GradientBoostingClassifier(n_estimators=100, max_depth=3, random_state=seed)  # noqa: E731
    proba = np.full(len(X), np.nan)
    fold_aucs = []
    for train, test in splits:
        if len(np.unique(y[train])) < 2:
            raise ParameterError("A training fold holds only one domain; lower 'cv' or provide more groups.")
        model = make().fit(X[train], y[train])
        proba[test] = model.predict_proba(X[test])[:, 1]
        if len(np.unique(y[test])) == 2:
            fold_aucs.append(roc_auc_score(y[test], proba[test]))
    return DomainAUCResult(float(roc_auc_score(y, proba)), np.asarray(fold_aucs))


def feature_wasserstein(Xs: ArrayLike, Xr: ArrayLike, feature_names: Sequence[str] | None = None) -> pd.DataFrame:
    """Per-feature 1-D Wasserstein distance, on features scaled by their pooled range.

    Parameters
    ----------
    Xs : array-like of shape (n_sim, n_features)
        Simulated feature vectors.
    Xr : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    feature_names : sequence of str, default=None
        Names of the features; ``feature_0``, ``feature_1``, ... when omitted.

    Returns
    -------
    pandas.DataFrame
        Columns ``feature``, ``wasserstein`` (in units of the pooled range,
        0..1) and ``mean_shift`` (recorded minus simulated mean, same units),
        sorted by ``wasserstein`` descending.  A constant feature scores 0.

    Raises
    ------
    ParameterError
        If the tables do not match or ``feature_names`` has the wrong length.
    """
    Xs, Xr = _pair(Xs, Xr)
    n_feat = Xs.shape[1]
    if feature_names is None:
        feature_names = [f"feature_{j}" for j in range(n_feat)]
    feature_names = list(feature_names)
    if len(feature_names) != n_feat:
        raise ParameterError(f"'feature_names' has {len(feature_names)} names for {n_feat} features.")
    pooled = np.vstack([Xs, Xr])
    lo, span = pooled.min(axis=0), np.ptp(pooled, axis=0)
    scale = np.where(span > 0, span, 1.0)
    S, R = (Xs - lo) / scale, (Xr - lo) / scale
    w = np.array([stats.wasserstein_distance(S[:, j], R[:, j]) for j in range(n_feat)])
    w[span == 0] = 0.0
    table = pd.DataFrame({"feature": feature_names, "wasserstein": w, "mean_shift": R.mean(0) - S.mean(0)})
    return table.sort_values("wasserstein", ascending=False, kind="stable").reset_index(drop=True)


def _intervals(name, spec):
    arr = np.asarray(spec, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.all(arr[:, 1] > arr[:, 0]):
        raise ParameterError(
            f"Band {name!r} must be an interval (low, high) with low < high, or a list of such "
            f"intervals, got {spec!r}."
        )
    return arr


def mesh_bands(z1: float, n_harmonics: int = 3, sideband_orders: Sequence[float] = (1, 2),
               width: float = 0.5) -> dict[str, Any]:
    """Named order bands around the mesh harmonics, their sidebands and the broadband floor.

    Parameters
    ----------
    z1 : float
        Mesh order: number of teeth on the reference (input) shaft's gear.
    n_harmonics : int, default=3
        Number of mesh harmonics ``h * z1``.
    sideband_orders : sequence of float, default=(1, 2)
        Sideband spacings in shaft orders.
    width : float, default=0.5
        Half-width of every band in orders.

    Returns
    -------
    dict
        ``"mesh{h}"`` -> (h z1 - width, h z1 + width);
        ``"mesh{h}-sb{k}"`` and ``"mesh{h}+sb{k}"`` -> the bands at h z1 -+ k;
        ``"floor"`` -> the list of intervals of (width, (n_harmonics + 0.5) z1)
        not covered by another band.  Bands are half-open [low, high).

    Raises
    ------
    ParameterError
        If ``z1`` or ``width`` is not positive, or sidebands would overlap
        the mesh band (``min(sideband_orders) < 2 * width``).

    Examples
    --------
    >>> bands = mesh_bands(20, n_harmonics=1, sideband_orders=(1,), width=0.5)
    >>> list(bands)
    ['mesh1', 'mesh1-sb1', 'mesh1+sb1', 'floor']
    >>> bands["mesh1"]
    (19.5, 20.5)
    """
    z1 = check_range("z1", z1, 0.0, None, low_inclusive=False)
    width = check_range("width", width, 0.0, None, low_inclusive=False)
    n_harmonics = ensure_int("n_harmonics", n_harmonics, minimum=1)
    sbs = [check_range("sideband_orders", k, 0.0, None, low_inclusive=False) for k in sideband_orders]
    if sbs and min(sbs) < 2 * width:
        raise ParameterError(
            f"'sideband_orders' {tuple(sideband_orders)} must be at least 2 * width = {2 * width:g} apart "
            "from the mesh line so the bands do not overlap; lower 'width'."
        )
    bands = {}
    for h in range(1, n_harmonics + 1):
        c = h * z1
        bands[f"mesh{h}"] = (c - width, c + width)
        for k in sbs:
            bands[f"mesh{h}-sb{k:g}"] = (c - k - width, c - k + width)
            bands[f"mesh{h}+sb{k:g}"] = (c + k - width, c + k + width)
    covered = sorted(bands.values())
    floor, start, stop = [], width, (n_harmonics + 0.5) * z1
    for lo, hi in covered:
        if lo > start:
            floor.append((start, min(lo, stop)))
        start = max(start, hi)
    if start < stop:
        floor.append((start, stop))
    bands["floor"] = [(lo, hi) for lo, hi in floor if hi > lo]
    return bands


def band_log_power_gap(spec_s: ArrayLike, spec_r: ArrayLike, orders: ArrayLike, bands: dict[str, Any], *,
                       kind: str = "amplitude") -> pd.DataFrame:
    """Log-power difference per named band between averaged simulated and recorded spectra.

    Parameters
    ----------
    spec_s : array-like of shape (n_orders,) or (n_sim, n_orders)
        Simulated spectra (one row per signal, averaged here).
    spec_r : array-like of shape (n_orders,) or (n_real, n_orders)
        Recorded spectra on the same axis.
    orders : array-like of shape (n_orders,)
        The shared order (or frequency) axis.
    bands : dict
        Band name -> (low, high) or a list of such intervals; half-open [low, high).
        See :func:`mesh_bands`.
    kind : {'amplitude', 'power'}, default='amplitude'
        Whether the spectra hold amplitudes (squared here) or powers.

    Returns
    -------
    pandas.DataFrame
        One row per band, in the order of ``bands``: ``band``, ``n_bins``,
        ``power_sim_db`` and ``power_real_db`` (mean power per bin, dB),
        ``gap_db`` = power_real_db - power_sim_db (positive where the recording
        holds more), and ``abs_gap_db``.

    Raises
    ------
    ParameterError
        If the spectra do not share the axis, hold negative or non-finite
        values, or a band holds no bin of the axis.
    """
    check_option("kind", kind, ("amplitude", "power"))
    orders = np.asarray(orders, dtype=float)
    if orders.ndim != 1:
        raise ParameterError(f"'orders' must be 1-D, got shape {orders.shape}.")
    means = []
    for name, spec in (("spec_s", spec_s), ("spec_r", spec_r)):
        arr = np.asarray(spec, dtype=float)
        arr = arr[None, :] if arr.ndim == 1 else arr
        if arr.ndim != 2 or arr.shape[1] != orders.size:
            raise ParameterError(
                f"{name!r} must have shape (n_signals, {orders.size}) to match 'orders', got {np.shape(spec)}."
            )
        if not np.all(np.isfinite(arr)) or (kind == "power" and np.any(arr < 0)):
            raise ParameterError(f"{name!r} must hold finite{' non-negative' if kind == 'power' else ''} values.")
        power = np.abs(arr) ** 2 if kind == "amplitude" else arr
        means.append(power.mean(axis=0))
    ps, pr = means
    tiny = np.finfo(float).tiny
    rows = []
    for name, spec in bands.items():
        ivs = _intervals(name, spec)
        mask = np.zeros(orders.size, dtype=bool)
        for lo, hi in ivs:
            mask |= (orders >= lo) & (orders < hi)
        if not mask.any():
            raise ParameterError(
                f"Band {name!r} {spec!r} holds no bin of the axis (which spans {orders[0]:g}..{orders[-1]:g} "
                f"in steps of {np.median(np.diff(orders)) if orders.size > 1 else 0:g}); widen or drop it."
            )
        s_db = 10 * np.log10(max(ps[mask].mean(), tiny))
        r_db = 10 * np.log10(max(pr[mask].mean(), tiny))
        rows.append({"band": name, "n_bins": int(mask.sum()), "power_sim_db": s_db, "power_real_db": r_db,
                     "gap_db": r_db - s_db, "abs_gap_db": abs(r_db - s_db)})
    return pd.DataFrame(rows)


def bootstrap_ci(func: Callable[..., Any], *arrays, n_boot: int = 200, alpha: float = 0.05,
                 random_state: int | np.random.Generator | None = None,
                 groups: Sequence[ArrayLike | None] | None = None, paired: bool = False) -> tuple[float, float, float]:
    """Percentile bootstrap confidence interval of ``func(*arrays)``.

    Parameters
    ----------
    func : callable
        ``func(*arrays) -> float``, e.g. ``lambda a, b: mmd_test(a, b).statistic``.
    *arrays : array-like
        Samples, resampled along their first axis (rows).
    n_boot : int, default=200
        Number of bootstrap replicates.
    alpha : float, default=0.05
        The interval covers ``1 - alpha``.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the resampling.
    groups : sequence of (array-like or None), default=None
        One entry per array: the group (recording) of each row, so whole
        groups are resampled; ``None`` resamples that array's rows.
    paired : bool, default=False
        Resample all arrays with the same row indices (they must share their
        length), e.g. features and labels.  Not combined with ``groups``.

    Returns
    -------
    estimate, low, high : float
        ``func`` on the original arrays and the ``alpha/2``, ``1 - alpha/2``
        percentiles of the replicates (non-finite replicates are dropped).

    Raises
    ------
    ParameterError
        If no array is given, ``alpha`` is outside (0, 1), ``groups`` does not
        match the arrays, or fewer than half of the replicates are finite.
    """
    if not arrays:
        raise ParameterError("bootstrap_ci needs at least one array to resample.")
    n_boot = ensure_int("n_boot", n_boot, minimum=1)
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    arrays = [np.asarray(a) for a in arrays]
    rng = np.random.default_rng(random_state)
    if paired:
        if groups is not None:
            raise ParameterError("'paired=True' cannot be combined with 'groups'.")
        if len({len(a) for a in arrays}) != 1:
            raise ParameterError(f"'paired=True' needs arrays of one length, got {[len(a) for a in arrays]}.")
    if groups is None:
        groups = [None] * len(arrays)
    groups = list(groups)
    if len(groups) != len(arrays):
        raise ParameterError(f"'groups' needs one entry per array ({len(arrays)}), got {len(groups)}.")
    plans = []
    for a, g in zip(arrays, groups):
        if g is None:
            plans.append(None)
            continue
        g = np.asarray(g)
        if g.shape != (len(a),):
            raise ParameterError(f"A 'groups' entry has shape {g.shape} for an array of {len(a)} rows.")
        _, inv = np.unique(g, return_inverse=True)
        plans.append([np.flatnonzero(inv == k) for k in range(inv.max() + 1)])
    estimate = float(func(*arrays))
    reps = np.empty(n_boot)
    for b in range(n_boot):
        if paired:
            idx = rng.integers(0, len(arrays[0]), len(arrays[0]))
            sample = [a[idx] for a in arrays]
        else:
            sample = []
            for a, plan in zip(arrays, plans):
                if plan is None:
                    idx = rng.integers(0, len(a), len(a))
                else:
                    picks = rng.integers(0, len(plan), len(plan))
                    idx = np.concatenate([plan[k] for k in picks])
                sample.append(a[idx])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                reps[b] = float(func(*sample))
            except (ValueError, FloatingPointError):
                reps[b] = np.nan
    finite = reps[np.isfinite(reps)]
    if finite.size < max(1, n_boot // 2):
        raise ParameterError(
            f"Only {finite.size} of {n_boot} bootstrap replicates gave a finite value; "
            "the statistic is unstable on resampled data (too few samples?)."
        )
    low, high = np.quantile(finite, [alpha / 2, 1 - alpha / 2])
    return estimate, float(low), float(high)


def _balanced_accuracy(y, pred):
    classes = np.unique(y)
    return float(np.mean([np.mean(pred[y == c] == c) for c in classes]))


def _groups_per_class(y, groups):
    """The fewest distinct groups (recordings) any class has."""
    frame = pd.DataFrame({"y": np.asarray(y), "g": np.asarray(groups)})
    return int(frame.groupby("y")["g"].nunique().min())


def _reference_mask(mask, n, name):
    mask = np.asarray(mask)
    if mask.shape != (n,) or mask.dtype != bool:
        raise ParameterError(f"{name!r} must be a boolean mask with one entry per row ({n}), got "
                             f"{mask.dtype} of shape {mask.shape}.")
    return mask


def _healthy_referenced(Xs, ys, Xr, yr, groups_real, healthy_reference, sim_reference, healthy_label):
    """Both sides minus the mean of their own healthy reference rows; the reference rows of the recording
    (and a given ``sim_reference``) are removed from the rows returned."""
    ref_r = _reference_mask(healthy_reference, len(Xr), "healthy_reference")
    if not ref_r.any():
        raise ParameterError("'healthy_reference' selects no recorded row.")
    if np.any(yr[ref_r] != healthy_label):
        raise ParameterError(f"'healthy_reference' selects recorded rows outside the healthy class {healthy_label!r}.")
    if sim_reference is None:
        ref_s, keep_s = ys == healthy_label, np.ones(len(Xs), bool)
    else:
        ref_s = _reference_mask(sim_reference, len(Xs), "sim_reference")
        keep_s = ~ref_s
    if not np.any(ref_s & (ys == healthy_label)) or np.any(ys[ref_s] != healthy_label):
        raise ParameterError(f"The simulation's healthy reference must be rows of the healthy class {healthy_label!r} "
                             "(at least one).")
    keep_r = ~ref_r
    Xs_out, ys_out = (Xs - Xs[ref_s].mean(axis=0))[keep_s], ys[keep_s]
    Xr_out, yr_out = (Xr - Xr[ref_r].mean(axis=0))[keep_r], yr[keep_r]
    groups = None if groups_real is None else np.asarray(groups_real)[keep_r]
    if len(np.unique(ys_out)) < 2 or len(np.unique(yr_out)) < 2:
        raise ParameterError("After the reference rows are set aside, each side needs at least two classes.")
    return Xs_out, ys_out, Xr_out, yr_out, groups


def classifier_gap(Xs: ArrayLike, ys: ArrayLike, Xr: ArrayLike, yr: ArrayLike, *, groups_real: ArrayLike | None = None,
                   n_boot: int = 100, alpha: float = 0.05, healthy_reference: ArrayLike | None = None,
                   sim_reference: ArrayLike | None = None, healthy_label: Any = 0,
                   random_state: int | np.random.Generator | None = None) -> dict[str, Any]:
    """How well a fault classifier trained on simulated features does on the recording.

    A standardised logistic regression is trained on the simulated rows and
    their labels and tested on every recorded row (balanced accuracy); the
    interval resamples the recorded rows (the classifier fixed).  The
    reference is what the features can reach on the recording itself: the
    balanced accuracy of the same classifier cross-validated within the
    recording (folds by recording when ``groups_real`` is given).  The
    classifier gap is the reference minus the transfer accuracy.

    With ``healthy_reference`` each side is first expressed relative to the
    healthy state of its own domain, as a deployment starts from healthy
    data of the real machine: the recorded rows minus the mean of the
    recorded reference rows (healthy recordings set aside, never scored),
    the simulated rows minus the mean of the simulation's healthy rows (or
    of ``sim_reference``).  An offset between the domains that the healthy
    and the faulty state share (sensor, transmission path, what the
    simulator leaves out) cancels; what is left is the change from healthy,
    which the classifier trained on the simulation must point the same way
    as the recording's.

    Parameters
    ----------
    Xs : array-like of shape (n_sim, n_features)
        Simulated feature vectors.
    ys : array-like of shape (n_sim,)
        Their classes.
    Xr : array-like of shape (n_real, n_features)
        Recorded feature vectors.
    yr : array-like of shape (n_real,)
        Their classes (the same set as ``ys``).
    groups_real : array-like of shape (n_real,), optional
        Recording id of every recorded row, so the reference's folds keep recordings whole.
    n_boot : int, default=100
        Bootstrap replicates of the transfer accuracy's interval.
    alpha : float, default=0.05
        The interval covers ``1 - alpha``.
    healthy_reference : array-like of bool, shape (n_real,), optional
        Recorded rows of the healthy class that serve as the recording's
        healthy reference (e.g. healthy recordings at other operating
        conditions, or the first windows of one); they are left out of the
        scoring and of the within-recording reference.  None: no referencing.
    sim_reference : array-like of bool, shape (n_sim,), optional
        With ``healthy_reference``: the simulated rows that give the
        simulation's healthy reference, left out of the training (e.g. the
        simulation at the conditions of the recorded reference).  None: every
        simulated row of ``healthy_label``, kept in the training.
    healthy_label : default=0
        The healthy class.
    random_state : None, int or numpy.random.Generator
        Seed of the random numbers: None, an int or a numpy.random.Generator.

    Returns
    -------
    dict
        ``accuracy`` (balanced accuracy on the recording, chance = 1 / n_classes),
        ``accuracy_low``, ``accuracy_high``, ``reference`` (cross-validated
        within the recording, NaN when too few rows or groups), ``gap``
        (``reference - accuracy``).

    Raises
    ------
    ParameterError
        If the tables do not match, a side holds fewer than two classes, the
        recording holds a class the simulation lacks, or a reference mask does
        not match its table or holds no row of the healthy class (a recorded
        reference row of another class is refused too).

    Examples
    --------
    A recording offset from the simulation in every feature, healthy and
    faulty alike: the classifier trained on the simulation calls every
    recorded row faulty, until both sides are referenced to their healthy rows.

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> ys = np.repeat([0, 1], 40)
    >>> Xs = rng.normal(size=(80, 3)) + 3.0 * ys[:, None]
    >>> yr = np.repeat([0, 1], [60, 40])
    >>> Xr = rng.normal(size=(100, 3)) + 3.0 * yr[:, None] + 10.0
    >>> round(classifier_gap(Xs, ys, Xr, yr, random_state=0)["accuracy"], 2)
    0.5
    >>> ref = np.arange(100) < 20  # 20 healthy rows set aside as the recording's reference
    >>> classifier_gap(Xs, ys, Xr, yr, healthy_reference=ref, random_state=0)["accuracy"] > 0.9
    True
    """
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    Xs, Xr = _as_table(Xs, "Xs"), _as_table(Xr, "Xr")
    ys, yr = np.asarray(ys), np.asarray(yr)
    if Xs.shape[1] != Xr.shape[1] or ys.shape != (len(Xs),) or yr.shape != (len(Xr),):
        raise ParameterError(
            f"'Xs' {Xs.shape}, 'ys' {ys.shape}, 'Xr' {Xr.shape} and 'yr' {yr.shape} do not match: one label per "
            "row, the same features on both sides."
        )
    if len(np.unique(ys)) < 2 or len(np.unique(yr)) < 2:
        raise ParameterError("A classifier gap needs at least two classes on each side.")
    missing = sorted(set(yr.tolist()) - set(ys.tolist()), key=str)
    if missing:
        raise ParameterError(f"The recording holds classes {missing} that the simulation lacks.")
    n_boot = ensure_int("n_boot", n_boot, minimum=1)
    rng = np.random.default_rng(random_state)
    if healthy_reference is not None:
        Xs, ys, Xr, yr, groups_real = _healthy_referenced(Xs, ys, Xr, yr, groups_real, healthy_reference,
                                                         sim_reference, healthy_label)
    elif sim_reference is not None:
        raise ParameterError("'sim_reference' needs 'healthy_reference': the recording's side of the referencing.")

    def make():
        return make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))

    pred = make().fit(Xs, ys).predict(Xr)
    acc = _balanced_accuracy(yr, pred)
    reps = []
    for _ in range(n_boot):
        i = rng.integers(0, len(yr), len(yr))
        if len(np.unique(yr[i])) == len(np.unique(yr)):
            reps.append(_balanced_accuracy(yr[i], pred[i]))
    low, high = np.quantile(reps, [alpha / 2, 1 - alpha / 2]) if reps else (np.nan, np.nan)
    reference = np.nan
    n_min = np.min(np.unique(yr, return_counts=True)[1])
    seed = int(rng.integers(2**31 - 1))
    if groups_real is None and n_min >= 2:
        folds = StratifiedKFold(int(min(5, n_min)), shuffle=True, random_state=seed).split(Xr, yr)
    elif groups_real is not None and _groups_per_class(yr, groups_real) >= 2:
        # as many folds as the class with the fewest recordings allows (at most 5)
        folds = StratifiedGroupKFold(int(min(5, _groups_per_class(yr, groups_real))), shuffle=True,
                                     random_state=seed).split(Xr, yr, np.asarray(groups_real))
    else:
        folds = None
    if folds is not None:
        cv_pred = np.empty_like(yr)
        ok = True
        for train, test in folds:
            if len(np.unique(yr[train])) < 2:
                ok = False
                break
            cv_pred[test] = make().fit(Xr[train], yr[train]).predict(Xr[test])
        reference = _balanced_accuracy(yr, cv_pred) if ok else np.nan
    return {"accuracy": acc, "accuracy_low": float(low), "accuracy_high": float(high), "reference": reference,
            "gap": reference - acc}
