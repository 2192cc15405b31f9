"""Localise a sim-to-real gap: which features, which operating conditions, which classes.

:func:`localise_gap` breaks the gap between a simulated and a recorded feature
table down by feature (1-D Wasserstein distance with a bootstrap interval,
mean shift, spread ratio, and the permutation importance of the feature in a
domain classifier), by operating condition and by class (the gap score of
:func:`~gearpipe.gap.gap_score` and the domain AUC within each group).
:func:`residual_parts` compares two such breakdowns, of the plain simulation
and of the simulation with effects, and keeps the parts whose gap the effects
did not remove.

Units
-----
Both tables are standardised with the mean and standard deviation of the
**recorded** features (as in :func:`~gearpipe.gap.gap_score`), so the
Wasserstein distance and the mean shift of a feature are in units of the
recorded feature's standard deviation: a shift of the whole simulated
distribution by ``d`` recorded standard deviations gives ``wasserstein = |d|``
and ``mean_shift = -d``.  A feature that is constant in the recording keeps
its raw units.
"""
from __future__ import annotations

import numbers
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_range, ensure_int, validate_type
from ..features._warnings import warn_external
from ._calibrate import _MIN_STD, _as_features, _check_seed, _score, _standardise
from ._features import _band_mask
from ._measures import bootstrap_ci
from ._task import _sorted

__all__ = ["localise_bands", "localise_gap", "residual_parts"]

_FEATURE_COLUMNS = ["rank", "feature", "wasserstein", "wasserstein_low", "wasserstein_high", "mean_shift",
                    "std_ratio", "importance", "share"]
_GROUP_STATS = ["n_sim", "n_real", "mmd", "auc", "low_power"]
_MAX_FOLDS = 5
_MAX_LISTED = 5
# residual_parts: the kinds of breakdown table it understands, (name column, value column)
_PART_KINDS = (("feature", "wasserstein"), ("band", "abs_gap_db"))


# ----------------------------------------------------------------------------- validation
def _numeric_frame(X, name, names=None):
    """``X`` as (values of shape (n, d), list of d column names); numpy input is named f0, f1, ..."""
    if isinstance(X, pd.DataFrame):
        if X.columns.duplicated().any():
            dup = _sorted(set(X.columns[X.columns.duplicated()].tolist()))
            raise ParameterError(f"{name!r} has duplicated column names {dup}; give every feature its own name.")
        bad = [c for c in X.columns
               if not pd.api.types.is_numeric_dtype(X[c]) or pd.api.types.is_bool_dtype(X[c])]
        if bad:
            raise ParameterError(
                f"{name!r} holds non-numeric column(s) {bad[:10]}; a feature table must hold only numeric "
                "feature columns. Move labels, conditions and ids into 'sim_meta' / 'real_meta'."
            )
        return _as_features(X, name), list(X.columns)
    arr = _as_features(X, name)
    if names is None or len(names) != arr.shape[1]:
        names = [f"f{j}" for j in range(arr.shape[1])]
    return arr, list(names)


def _check_tables(sim_features, real_features):
    """Validated (Xs, Xr, names); the recorded columns are put in the simulated order."""
    sim_names = list(sim_features.columns) if isinstance(sim_features, pd.DataFrame) else None
    real_names = list(real_features.columns) if isinstance(real_features, pd.DataFrame) else None
    Xs, ns = _numeric_frame(sim_features, "sim_features", real_names)
    Xr, nr = _numeric_frame(real_features, "real_features", sim_names)
    if ns != nr:
        only_s = [c for c in ns if c not in nr]
        only_r = [c for c in nr if c not in ns]
        if not only_s and not only_r and len(ns) == len(nr):
            Xr = Xr[:, [nr.index(c) for c in ns]]
        else:
            raise ParameterError(
                f"'sim_features' and 'real_features' must hold the same feature columns: only in "
                f"'sim_features': {only_s[:10]}, only in 'real_features': {only_r[:10]} ({len(ns)} and "
                f"{len(nr)} columns). Compute both tables with the same feature function, or select the "
                "shared columns."
            )
    return Xs, Xr, ns


def _meta_column(meta, name, column, n_rows):
    """The values of ``meta[column]`` as an array of ``n_rows``, or None when there is none."""
    if meta is None:
        return None
    validate_type(name, meta, pd.DataFrame)
    if len(meta) != n_rows:
        features = "sim_features" if name == "sim_meta" else "real_features"
        raise ParameterError(
            f"{name!r} has {len(meta)} rows but {features!r} has {n_rows}; the metadata must hold one row per "
            "feature row, in the same order."
        )
    if column not in meta.columns:
        return None
    return meta[column].to_numpy()


# ----------------------------------------------------------------------------- per feature
def _wasserstein(s, r):
    return stats.wasserstein_distance(s, r)


def _permutation_importance(Zs, Zr, n_repeats, cv_seed, rng):
    """Out-of-fold domain AUC and the mean AUC drop when each feature is permuted in the held-out folds."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedKFold
    from sklearn.preprocessing import StandardScaler

    X = np.vstack([Zs, Zr])
    y = np.r_[np.zeros(len(Zs), int), np.ones(len(Zr), int)]
    cv = int(min(_MAX_FOLDS, len(Zs), len(Zr)))
    folds = list(StratifiedKFold(cv, shuffle=True, random_state=cv_seed).split(X, y))
    models = []
    proba = np.empty(len(X))
    for train, test in folds:
        scaler = StandardScaler().fit(X[train])  # training-fold statistics only
        model = LogisticRegression(max_iter=2000).fit(scaler.transform(X[train]), y[train])
        proba[test] = model.predict_proba(scaler.transform(X[test]))[:, 1]
        models.append((scaler, model))
    base = float(roc_auc_score(y, proba))
    drops = np.empty((n_repeats, X.shape[1]))
    permuted = np.empty(len(X))
    for r in range(n_repeats):
        for j in range(X.shape[1]):
            for (_, test), (scaler, model) in zip(folds, models):
                Xt = X[test].copy()
                Xt[:, j] = rng.permutation(Xt[:, j])
                permuted[test] = model.predict_proba(scaler.transform(Xt))[:, 1]
            drops[r, j] = base - roc_auc_score(y, permuted)
    return base, drops.mean(axis=0)


def _feature_table(Xs, Xr, names, n_boot, n_repeats, cv_seed, boot_seed, rng):
    Zs, Zr = _standardise(Xs, Xr)
    n_feat = Xs.shape[1]
    w = np.array([_wasserstein(Zs[:, j], Zr[:, j]) for j in range(n_feat)])
    low = np.full(n_feat, np.nan)
    high = np.full(n_feat, np.nan)
    if n_boot > 0:
        for j in range(n_feat):
            # one seed for every feature: all features see the same resampled rows
            _, low[j], high[j] = bootstrap_ci(_wasserstein, Zs[:, j], Zr[:, j], n_boot=n_boot,
                                              random_state=boot_seed)
    std_s, std_r = Xs.std(axis=0), Xr.std(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(std_r > _MIN_STD, std_s / np.where(std_r > _MIN_STD, std_r, 1.0),
                         np.where(std_s > _MIN_STD, np.inf, 1.0))
    auc, importance = _permutation_importance(Zs, Zr, n_repeats, cv_seed, rng)
    total = w.sum()
    table = pd.DataFrame({
        "feature": names,
        "wasserstein": w,
        "wasserstein_low": low,
        "wasserstein_high": high,
        "mean_shift": Zr.mean(axis=0) - Zs.mean(axis=0),
        "std_ratio": ratio,
        "importance": importance,
        "share": w / total if total > 0 else np.full(n_feat, np.nan),
    })
    return _ranked(table, "wasserstein"), auc


# ----------------------------------------------------------------------------- per band
_BROAD_DB = 3.0  # a mesh or sideband band whose gap is within this of its surrounding floor's is a broad hump
_NEAR_ORDERS = 6.5  # the surrounding floor of a mesh harmonic: the bins this close outside its bands


def _edges_text(ivs, scale=1.0, fmt=".1f"):
    return ", ".join(f"{lo * scale:{fmt}}-{hi * scale:{fmt}}" for lo, hi in ivs)


def localise_bands(sim_spectra: ArrayLike, real_spectra: ArrayLike, orders: ArrayLike, bands: dict[str, Any], *,
                   z1: float, hz_per_order: float | None = None, n_boot: int = 100, alpha: float = 0.05,
                   random_state: int | np.random.Generator | None = None) -> pd.DataFrame:
    """Band log-power gaps of per-signal spectra, with a bootstrap noise floor, the band edges and the strongest line.

    Parameters
    ----------
    sim_spectra : array-like of shape (n_sim, n_orders)
        Relative power spectra of the simulated signals (each divided by its total power).
    real_spectra : array-like of shape (n_real, n_orders)
        The same for the recorded signals, on the same axis.
    orders : array-like of shape (n_orders,)
        The order axis (cycles per input-shaft revolution).
    bands : dict
        Band name -> (low, high) or a list of them, in orders
        (:func:`~gearpipe.gap._features.gap_bands`): ``mesh{h}``,
        ``mesh{h}_sb{k}`` and ``floor{j}``.
    z1 : float
        Mesh order.
    hz_per_order : float, optional
        Shaft speed in Hz, to give the edges and lines in Hz too (when fs is known).
    n_boot : int, default=100
        Bootstrap replicates of the noise floor (the signals of both sides resampled).
    alpha : float, default=0.05
        The intervals of all bands together cover ``1 - alpha``.
    random_state : None, int or numpy.random.Generator
        Seed of the random numbers: None, an int or a numpy.random.Generator.

    Returns
    -------
    pandas.DataFrame
        One row per band, those beyond the noise floor first, then by
        ``abs_gap_db``: ``band``, ``kind`` ('mesh', 'sideband', 'floor'),
        ``n_bins``, ``edges`` (orders), ``edges_hz`` ('' when unknown),
        ``gap_db`` (recorded minus simulated mean band power), ``gap_low``,
        ``gap_high`` (the interval, simultaneous over the bands: the bootstrap
        standard error times the normal quantile of ``alpha / (2 n_bands)``),
        ``noise_db`` (its half-width: the spread sampling alone gives the
        band), ``beyond_floor`` (the interval excludes 0), ``abs_gap_db``, ``line_order``, ``line_mesh_ratio``,
        ``line_hz``, ``line_gap_db`` (the bin of the band with the largest
        excess power on the side the band's gap favours), ``shape`` ('line':
        the excess sits at the band's lines; 'broad': a mesh or sideband band
        as far off as its surrounding floor, a broad hump rather than a
        sideband; for a floor band, 'line' when one bin carries most of the
        excess) and ``note`` (the strongest line in words).

    Notes
    -----
    Two independent simulations of one design differ by several dB in the
    weak sideband bands of 12-signal averages; without the floor such bands
    top every localisation.  The bootstrap interval is that spread,
    measured on the data at hand.
    """
    Ps = np.asarray(sim_spectra, dtype=float)
    Pr = np.asarray(real_spectra, dtype=float)
    orders = np.asarray(orders, dtype=float)
    if Ps.ndim != 2 or Pr.ndim != 2 or Ps.shape[1] != orders.size or Pr.shape[1] != orders.size:
        raise ParameterError(
            f"'sim_spectra' and 'real_spectra' must be (n_signals, {orders.size}) to match 'orders', got "
            f"{Ps.shape} and {Pr.shape}."
        )
    n_boot = ensure_int("n_boot", n_boot, minimum=10)
    rng = np.random.default_rng(random_state)
    names = list(bands)
    masks = np.array([_band_mask(orders, bands[n]) for n in names])
    empty = [n for n, m in zip(names, masks) if not m.any()]
    if empty:
        raise ParameterError(f"Bands {empty} hold no bin of the order axis; use longer signals or fewer bands.")
    tiny = np.finfo(float).tiny
    Bs, Br = Ps @ masks.T.astype(float), Pr @ masks.T.astype(float)
    gap = 10 * np.log10((Br.mean(0) + tiny) / (Bs.mean(0) + tiny))
    i_s = rng.integers(0, len(Bs), (n_boot, len(Bs)))
    i_r = rng.integers(0, len(Br), (n_boot, len(Br)))
    reps = 10 * np.log10((Br[i_r].mean(1) + tiny) / (Bs[i_s].mean(1) + tiny))
    # simultaneous over the bands (Bonferroni): with 60 bands, 95 % intervals one by one would put three beyond
    # the floor by chance alone; the bootstrap standard error scaled by the normal quantile resolves that level
    floor = reps.std(axis=0, ddof=1) * stats.norm.ppf(1 - alpha / (2 * len(names)))
    low, high = gap - floor, gap + floor
    ms, mr = Ps.mean(0), Pr.mean(0)
    structured = masks[[not n.startswith("floor") for n in names]].any(axis=0)
    rows = []
    for b, name in enumerate(names):
        m = masks[b]
        kind = "floor" if name.startswith("floor") else "sideband" if "_sb" in name else "mesh"
        excess = (mr - ms) if gap[b] >= 0 else (ms - mr)
        k = np.flatnonzero(m)[np.argmax(excess[m])]
        line_db = 10 * np.log10((mr[k] + tiny) / (ms[k] + tiny))
        if kind == "floor":
            pos = np.clip(excess[m], 0, None)
            shape = "line" if pos.sum() > 0 and excess[k] > 0.5 * pos.sum() else "broad"
        else:
            h = int(name[4:].split("_")[0])
            near = (np.abs(orders - h * z1) <= _NEAR_ORDERS) & ~structured
            g_near = 10 * np.log10((mr[near].sum() + tiny) / (ms[near].sum() + tiny)) if near.any() else np.nan
            shape = "broad" if np.isfinite(g_near) and abs(gap[b] - g_near) < _BROAD_DB else "line"
        ivs = np.atleast_2d(np.asarray(bands[name], dtype=float))
        hz = hz_per_order
        side = "excess" if gap[b] >= 0 else "missing"
        note = (f"{side} {'line' if shape == 'line' else 'power'} at order {orders[k]:.2f} = "
                f"{orders[k] / z1:.2f} x mesh order" + (f", {orders[k] * hz:.0f} Hz" if hz else "")
                + f" ({line_db:+.1f} dB)")
        rows.append({"band": name, "kind": kind, "n_bins": int(m.sum()), "edges": _edges_text(ivs),
                     "edges_hz": _edges_text(ivs, hz, ".0f") if hz else "", "gap_db": gap[b], "gap_low": low[b],
                     "gap_high": high[b], "noise_db": (high[b] - low[b]) / 2,
                     "beyond_floor": bool(low[b] > 0 or high[b] < 0), "abs_gap_db": abs(gap[b]),
                     "line_order": orders[k], "line_mesh_ratio": orders[k] / z1,
                     "line_hz": orders[k] * hz if hz else np.nan, "line_gap_db": line_db, "shape": shape,
                     "note": note})
    table = pd.DataFrame(rows)
    table = table.sort_values(["beyond_floor", "abs_gap_db"], ascending=[False, False], kind="stable")
    return table.reset_index(drop=True)


# ----------------------------------------------------------------------------- per group
def _ranked(table, by):
    table = table.sort_values(by, ascending=False, na_position="last", kind="stable").reset_index(drop=True)
    table.insert(0, "rank", np.arange(1, len(table) + 1))
    return table


def _empty_groups(key):
    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in
                         zip(["rank", key] + _GROUP_STATS, [int, object, int, int, float, float, bool])})


def _group_table(Xs, Xr, gs, gr, key, min_per_group, seed):
    """Per-group table, (sim-only, real-only) values, rows with a missing value, and the low-power groups."""
    if gs is None or gr is None:
        return _empty_groups(key), [], [], (0, 0), []
    ms, mr = pd.isna(gs), pd.isna(gr)
    vs, vr = set(gs[~ms].tolist()), set(gr[~mr].tolist())
    shared = _sorted(vs & vr)
    rows, small = [], []
    for v in shared:
        S, R = Xs[gs == v], Xr[gr == v]
        ns, nr = len(S), len(R)
        mmd = auc = np.nan
        if min(ns, nr) >= 2:
            mmd = _score(S, R, "mmd", seed)
            auc = _score(S, R, "auc", seed) + 0.5
        low_power = min(ns, nr) < min_per_group
        if low_power:
            small.append((key, v, ns, nr))
        rows.append({key: v, "n_sim": ns, "n_real": nr, "mmd": float(mmd), "auc": float(auc),
                     "low_power": bool(low_power)})
    table = _ranked(pd.DataFrame(rows, columns=[key] + _GROUP_STATS), "mmd") if rows else _empty_groups(key)
    return table, _sorted(vs - vr), _sorted(vr - vs), (int(ms.sum()), int(mr.sum())), small


def localise_gap(sim_features: pd.DataFrame | ArrayLike, real_features: pd.DataFrame | ArrayLike, *,
                 sim_meta: pd.DataFrame | None = None, real_meta: pd.DataFrame | None = None,
                 condition: str = "condition", label: str = "severity", n_boot: int = 100, n_repeats: int = 5,
                 min_per_group: int = 5, random_state: int | np.random.Generator | None = 0) -> dict[str, Any]:
    """Say where a gap between a simulated and a recorded feature table lies.

    Parameters
    ----------
    sim_features : pandas.DataFrame or array-like of shape (n_sim, n_features)
        Simulated feature vectors, numeric feature columns only.  A numpy
        array takes the column names of ``real_features`` when that is a
        DataFrame of as many columns, else ``f0, f1, ...``.
    real_features : pandas.DataFrame or array-like of shape (n_real, n_features)
        Recorded feature vectors with the same columns (in any order).
    sim_meta, real_meta : pandas.DataFrame or None, default=None
        One row per feature row (matched by position, not by index) holding
        the ``condition`` and ``label`` columns.  When a table is None or
        lacks a column, the per-condition or per-class table is empty.
    condition : str, default='condition'
        The operating-condition column of the metadata.
    label : str, default='severity'
        The class column of the metadata.
    n_boot : int, default=100
        Bootstrap replicates of the Wasserstein intervals; 0 skips them (NaN).
    n_repeats : int, default=5
        Permutations per feature for the permutation importance.
    min_per_group : int, default=5
        Fewest rows per group and side below which a group is flagged
        ``low_power``.
    random_state : None, int or numpy.random.Generator, default=0
        Seed of the folds, the permutations and the bootstrap.

    Returns
    -------
    dict
        ``'features'`` : pandas.DataFrame, one row per feature, sorted by
        ``wasserstein`` (largest first): ``rank`` (1, 2, ...), ``feature``,
        ``wasserstein`` (1-D Wasserstein distance in recorded standard
        deviations), ``wasserstein_low`` / ``wasserstein_high`` (95 %
        percentile bootstrap interval, rows of both tables resampled, scale
        fixed by the full recording), ``mean_shift`` ((mean_real - mean_sim)
        / std_real, signed), ``std_ratio`` (std_sim / std_real; inf when only
        the recorded feature is constant, 1 when both are), ``importance``
        (permutation importance: drop of the out-of-fold ROC AUC of a
        logistic-regression domain classifier, standardised with training-fold
        statistics, stratified K-fold with ``min(5, n_sim, n_real)`` folds,
        when the feature is permuted in the held-out folds, mean over
        ``n_repeats``; about 0 for a feature the classifier does not use) and
        ``share`` (wasserstein / sum of wasserstein; NaN when all are 0).

        ``'conditions'`` : pandas.DataFrame, one row per condition present in
        both tables, sorted by ``mmd``: ``rank``, ``condition`` (the value),
        ``n_sim``, ``n_real``, ``mmd`` (:func:`~gearpipe.gap.gap_score`
        ``'mmd'`` within the group, standardised by the group's recorded
        rows), ``auc`` (domain-classifier AUC within the group, 0.5 when the
        domains cannot be told apart), ``low_power`` (fewer than
        ``min_per_group`` rows on a side).  ``mmd`` and ``auc`` are NaN when
        a side has fewer than 2 rows.

        ``'classes'`` : pandas.DataFrame, the same per class, with the class
        value in a ``class`` column.

        ``'unmatched'`` : dict of lists ``'conditions_sim_only'``,
        ``'conditions_real_only'``, ``'classes_sim_only'``,
        ``'classes_real_only'``: the values present on one side only.

        ``'overall'`` : dict with ``n_sim``, ``n_real`` and ``auc``, the
        out-of-fold domain AUC over all rows that ``importance`` is a drop of
        (the same folds as :func:`~gearpipe.gap.domain_classifier_auc` with
        ``cv=min(5, n_sim, n_real)`` and this ``random_state``).

    Raises
    ------
    ParameterError
        If the tables do not hold the same feature columns (the message lists
        the columns found on one side only), a table holds non-numeric
        columns, fewer than 2 rows or non-finite values, or a metadata table
        does not have one row per feature row.
    TypeError
        If a metadata table is not a DataFrame, or a count or the seed has
        the wrong type.

    Warns
    -----
    UserWarning
        Once, when some group (or the whole table) has fewer than
        ``min_per_group`` rows on a side, with the counts; and when rows with
        a missing condition or class are left out of the group tables.

    Notes
    -----
    The Wasserstein distance is never negative and is biased upwards on
    finite samples, so even matched distributions give a positive interval
    (about ``n^-1/2`` wide of 0); compare a feature's interval with the
    others', not with 0.

    See Also
    --------
    residual_parts : the parts a set of effects leaves unexplained.
    gap_score, feature_wasserstein, domain_classifier_auc

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> rng = np.random.default_rng(0)
    >>> real = pd.DataFrame(rng.normal(size=(100, 3)), columns=["a", "b", "c"])
    >>> sim = pd.DataFrame(rng.normal(size=(100, 3)), columns=["a", "b", "c"])
    >>> sim["b"] -= 2.0
    >>> out = localise_gap(sim, real, n_boot=20)
    >>> out["features"]["feature"].iloc[0]
    'b'
    """
    Xs, Xr, names = _check_tables(sim_features, real_features)
    n_boot = ensure_int("n_boot", n_boot, minimum=0)
    n_repeats = ensure_int("n_repeats", n_repeats, minimum=1)
    min_per_group = ensure_int("min_per_group", min_per_group, minimum=1)
    _check_seed(random_state)
    for pname, value in (("condition", condition), ("label", label)):
        if isinstance(value, (pd.DataFrame, pd.Series, np.ndarray, list)):
            raise TypeError(f"{pname!r} must be a column name, got a {type(value).__name__}.")
    leaked = [c for c in (condition, label) if c in names]
    if leaked:
        raise ParameterError(
            f"The feature tables hold the metadata column(s) {leaked}; a label or condition used as a feature "
            "makes the gap trivially large. Drop them from the feature tables and pass them in "
            "'sim_meta' / 'real_meta'."
        )
    cs = _meta_column(sim_meta, "sim_meta", condition, len(Xs))
    cr = _meta_column(real_meta, "real_meta", condition, len(Xr))
    ls = _meta_column(sim_meta, "sim_meta", label, len(Xs))
    lr = _meta_column(real_meta, "real_meta", label, len(Xr))

    rng = np.random.default_rng(random_state)
    cv_seed = int(rng.integers(2**31 - 1))  # first draw: the folds of domain_classifier_auc(random_state=...)
    boot_seed = int(rng.integers(2**31 - 1))
    group_seed = int(rng.integers(2**31 - 1))
    perm_rng = np.random.default_rng(int(rng.integers(2**31 - 1)))

    features, auc = _feature_table(Xs, Xr, names, n_boot, n_repeats, cv_seed, boot_seed, perm_rng)
    conditions, c_sim, c_real, c_missing, c_small = _group_table(Xs, Xr, cs, cr, "condition", min_per_group,
                                                                 group_seed)
    classes, k_sim, k_real, k_missing, k_small = _group_table(Xs, Xr, ls, lr, "class", min_per_group, group_seed)

    small = c_small + k_small
    if min(len(Xs), len(Xr)) < min_per_group:
        small.insert(0, ("all rows", None, len(Xs), len(Xr)))
    if small:
        listed = "; ".join(f"{what}={v!r}: {ns} simulated / {nr} recorded" if v is not None
                           else f"{what}: {ns} simulated / {nr} recorded" for what, v, ns, nr in small[:_MAX_LISTED])
        more = f" and {len(small) - _MAX_LISTED} more" if len(small) > _MAX_LISTED else ""
        warn_external(
            f"localise_gap: {len(small)} group(s) have fewer than min_per_group={min_per_group} rows on a side "
            f"({listed}{more}): their mmd and auc are noisy (NaN below 2 rows), and a small gap there does not "
            "show the datasets match.",
            UserWarning,
        )
    missing = [f"{n} {side} rows with a missing {col!r}"
               for col, counts in ((condition, c_missing), (label, k_missing))
               for side, n in zip(("simulated", "recorded"), counts) if n]
    if missing:
        warn_external(
            f"localise_gap: {', '.join(missing)} are left out of the per-condition / per-class tables "
            "(they still count in the per-feature table). Fill the missing values to include them.",
            UserWarning,
        )
    return {
        "features": features,
        "conditions": conditions,
        "classes": classes,
        "unmatched": {
            "conditions_sim_only": c_sim,
            "conditions_real_only": c_real,
            "classes_sim_only": k_sim,
            "classes_real_only": k_real,
        },
        "overall": {"n_sim": len(Xs), "n_real": len(Xr), "auc": auc},
    }


# ----------------------------------------------------------------------------- residual parts
def _part_kind(table, name):
    validate_type(name, table, pd.DataFrame)
    for key, value in _PART_KINDS:
        if key in table.columns and value in table.columns:
            return key, value
    kinds = " or ".join(f"({k!r}, {v!r})" for k, v in _PART_KINDS)
    raise ParameterError(
        f"{name!r} is not a breakdown table: it needs the columns {kinds}, got {list(table.columns)[:20]}. "
        "Pass localise_gap(...)['features'] or a band_log_power_gap(...) table."
    )


def _part_values(table, name, key, value):
    if table[key].duplicated().any():
        dup = _sorted(set(table.loc[table[key].duplicated(), key].tolist()))
        raise ParameterError(f"{name!r} lists the {key}(s) {dup[:10]} more than once; pass one row per {key}.")
    vals = pd.to_numeric(table[value], errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(vals) | (vals < 0)
    if bad.any():
        raise ParameterError(
            f"{name!r} column {value!r} must hold finite non-negative gaps; {key}(s) "
            f"{table.loc[bad, key].tolist()[:10]} hold {vals[bad][:10].tolist()}."
        )
    return pd.Series(vals, index=table[key].to_numpy())


def residual_parts(before: pd.DataFrame, after: pd.DataFrame, *, threshold: float = 0.5,
                   min_after: float = 0.0) -> pd.DataFrame:
    """The localised parts of a gap that a set of effects did not explain.

    Parameters
    ----------
    before : pandas.DataFrame
        Breakdown of the gap of the plain simulation: the ``'features'`` table
        of :func:`localise_gap` (keyed by ``feature``, gap in
        ``wasserstein``), or a :func:`~gearpipe.gap.band_log_power_gap` table
        (keyed by ``band``, gap in ``abs_gap_db``, dB).
    after : pandas.DataFrame
        The same breakdown of the simulation with the effects, of the same
        kind and over the same features or bands.
    threshold : float, default=0.5
        Keep the parts whose gap keeps more than this fraction of its size
        (``after / before > threshold``).
    min_after : float, default=0.0
        Keep only parts whose gap after the effects exceeds this, in the
        units of the input (e.g. 0.25 standard deviations, 1 dB), so parts
        that never had a gap beyond sampling noise are not listed.

    Returns
    -------
    pandas.DataFrame
        Columns ``feature`` (or ``band``), ``before``, ``after`` (the gaps, in
        the units of the input) and ``remaining`` = after / before (inf where
        the effects opened a gap that was not there), one row per kept part,
        sorted by ``after`` (largest first).  Parts with no gap before or
        after (0 / 0) are dropped.

    Raises
    ------
    ParameterError
        If a table is neither kind, the two are of different kinds, they do
        not list the same features or bands (the message lists the
        differences), a name is repeated, a gap is negative or non-finite, or
        ``threshold`` is negative.
    TypeError
        If a table is not a DataFrame.

    Notes
    -----
    The ratio of two small gaps is noisy: a feature with no gap in either
    table has ``remaining`` near 1 and is kept.  Look at ``after`` (the table
    is sorted by it) or at the Wasserstein intervals to tell a real residual
    from sampling noise.

    Examples
    --------
    >>> import pandas as pd
    >>> before = pd.DataFrame({"feature": ["rms", "kurtosis"], "wasserstein": [2.0, 1.5]})
    >>> after = pd.DataFrame({"feature": ["rms", "kurtosis"], "wasserstein": [0.1, 1.4]})
    >>> residual_parts(before, after)["feature"].tolist()
    ['kurtosis']
    """
    kb = _part_kind(before, "before")
    ka = _part_kind(after, "after")
    if kb != ka:
        raise ParameterError(
            f"'before' and 'after' are different kinds of breakdown: 'before' is keyed by {kb[0]!r} ({kb[1]!r}), "
            f"'after' by {ka[0]!r} ({ka[1]!r}). Compare two feature tables or two band tables."
        )
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real):
        raise TypeError(f"'threshold' must be a real number, got {threshold!r} ({type(threshold).__name__}).")
    threshold = check_range("threshold", threshold, 0.0, None)
    min_after = check_range("min_after", min_after, 0.0, None)
    key, value = kb
    b = _part_values(before, "before", key, value)
    a = _part_values(after, "after", key, value)
    only_b = [k for k in b.index if k not in set(a.index)]
    only_a = [k for k in a.index if k not in set(b.index)]
    if only_b or only_a:
        raise ParameterError(
            f"'before' and 'after' must list the same {key}s: only in 'before': {only_b[:10]}, only in "
            f"'after': {only_a[:10]}. Compute both with the same features or bands."
        )
    a = a.reindex(b.index)
    with np.errstate(divide="ignore", invalid="ignore"):
        remaining = np.where(b.to_numpy() > 0, a.to_numpy() / b.to_numpy(), np.where(a.to_numpy() > 0, np.inf, np.nan))
    table = pd.DataFrame({key: b.index.to_numpy(), "before": b.to_numpy(), "after": a.to_numpy(),
                          "remaining": remaining})
    table = table.loc[(remaining > threshold) & (a.to_numpy() > min_after)]  # NaN (0 / 0) is False; inf kept
    return table.sort_values("after", ascending=False, kind="stable").reset_index(drop=True)
