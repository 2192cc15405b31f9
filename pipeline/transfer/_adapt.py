"""Few-shot transfer to a target condition: leak-free k-shot splits and adaptation methods.

Seed 000, section 3.1: "applying transfer learning to corrective diagnosis
solves the problem of not being able to train machine learning models with
good performance in variable condition corrective diagnosis due to the
small number of target condition samples". :func:`few_shot_split` draws k
labelled target samples per class from a few target *recordings* and tests
on the other recordings; :func:`adapt` turns a model fitted on the source
into a predictor for the target, by one of :data:`ADAPT_METHODS`.
"""
from __future__ import annotations

import copy
import inspect
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import clone
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted
from numpy.typing import ArrayLike

from .._validation import DataFormatError, ParameterError, check_option, check_range, ensure_int, validate_type
from ..features._warnings import warn_external

__all__ = [
    "few_shot_split",
    "few_shot_capacity",
    "TARGET_SPLITS",
    "adapt",
    "coral_transform",
    "mean_shift_transform",
    "linear_mmd",
    "fit_pipeline",
    "ADAPT_METHODS",
    "SUPERVISED_METHODS",
    "UNSUPERVISED_METHODS",
]

#: Methods that use the k labelled target samples.
SUPERVISED_METHODS = ("target_only", "pooled", "fine_tune_all", "fine_tune_head", "elm_update")
#: Methods that use unlabelled target features only (k = 0 is enough).
UNSUPERVISED_METHODS = ("coral", "mmd")
#: Every method of :func:`adapt`.
ADAPT_METHODS = ("source_only",) + SUPERVISED_METHODS + UNSUPERVISED_METHODS

_OPTIONS = {
    "source_only": {},
    "target_only": {},
    "pooled": {},
    "fine_tune_all": {"epochs": 50, "lr": None, "batch_size": None, "random_state": None},
    "fine_tune_head": {"epochs": 50, "lr": None, "batch_size": None, "random_state": None},
    "elm_update": {"lam": 1.0},
    "coral": {"eps": 1.0, "align_mean": True},
    "mmd": {},
}


# --------------------------------------------------------------------------- split
#: How :func:`few_shot_split` keeps adaptation and test windows apart.
TARGET_SPLITS = ("recording", "within-recording")


def _time_order(table):
    """Position of each row in time within its recording (start sample, window index, or row order)."""
    for col in ("start_sample", "window_index"):
        if col in table.columns:
            return table[col].to_numpy(dtype=np.int64)
    return np.arange(len(table))


def few_shot_capacity(target_table: pd.DataFrame, *, label: str = "severity", group: str = "recording_id",
                      classes: Sequence[Any] | None = None, split: str = "recording", gap: int = 1) -> int:
    """The largest adaptation pool per class that :func:`few_shot_split` can draw from this target set.

    Parameters
    ----------
    target_table : pandas.DataFrame
        Feature table of the target set.
    label, group : str
        The class and recording columns.
    classes : sequence or None, default=None
        Classes that need samples; None: those present.
    split : {'recording', 'within-recording'}, default='recording'
        See :func:`few_shot_split`.
    gap : int, default=1
        Windows left out between the adaptation and the test part of a
        recording ('within-recording').

    Returns
    -------
    int
        The minimum over the classes present of the windows a pool can
        hold while leaving test data: for 'recording', the class's windows
        minus its smallest recording; for 'within-recording', the windows
        of each recording minus ``gap`` and one test window. 0 when a class
        cannot spare any.
    """
    check_option("split", split, TARGET_SPLITS)
    frame = pd.DataFrame({"g": target_table[group].astype(str).to_numpy(), "y": target_table[label].to_numpy()})
    present = pd.unique(frame["y"]).tolist()
    wanted = present if classes is None else [c for c in classes if c in present]
    caps = []
    for c in wanted:
        counts = frame.loc[frame["y"] == c, "g"].value_counts().to_numpy()
        if split == "recording":
            caps.append(int(counts.sum() - counts.min()))
        else:
            caps.append(int(np.clip(counts - gap - 1, 0, None).sum()))
    return min(caps) if caps else 0


def _within_recording_pool(groups, order, rows, pool_size, gap, owner, c, k):
    """Pool rows (the first windows of each recording of a class) and the rows left out as the gap."""
    recs = pd.unique(groups[rows])
    per = {r: rows[groups[rows] == r] for r in recs}
    per = {r: idx[np.argsort(order[idx], kind="stable")] for r, idx in per.items()}
    room = {r: max(len(idx) - gap - 1, 0) for r, idx in per.items()}
    if pool_size > sum(room.values()):
        raise ParameterError(
            f"{owner}: k={k} labelled sample(s) per class requested (pool {pool_size}), but class {c!r} has "
            f"{sum(len(v) for v in per.values())} window(s) in {len(recs)} recording(s); after a gap of {gap} "
            f"window(s) and at least one test window per recording, {sum(room.values())} can be used. Lower k."
        )
    take = dict.fromkeys(per, 0)
    left = pool_size
    while left > 0:  # spread the pool over the recordings, one window at a time
        for r in per:
            if left > 0 and take[r] < room[r]:
                take[r] += 1
                left -= 1
    pool = np.concatenate([per[r][:take[r]] for r in per]) if per else np.empty(0, np.int64)
    dropped = np.concatenate([per[r][take[r]:take[r] + gap] if take[r] else per[r][:0] for r in per])
    return pool.astype(np.int64), dropped.astype(np.int64)


def _group_labels(table, label, group, owner):
    """One label per group; raise if a group carries several."""
    frame = pd.DataFrame({"g": table[group].astype(str).to_numpy(), "y": table[label].to_numpy()})
    n = frame.groupby("g", sort=False)["y"].nunique(dropna=False)
    if (n > 1).any():
        bad = n.index[n > 1][0]
        raise ParameterError(
            f"{owner}: {group} {bad!r} has several {label!r} labels "
            f"{sorted(frame.loc[frame.g == bad, 'y'].unique().tolist())}; the split is by {group}, so each "
            "needs one label."
        )
    return frame


def _check_disjoint(groups, a, b, what):
    shared = np.intersect1d(groups[a], groups[b])
    if shared.size:  # pragma: no cover - guarded by construction; kept as the contract's check
        raise ParameterError(f"{what}: {shared.size} recording(s) on both sides, e.g. {list(shared[:5])}.")


def few_shot_split(target_table: pd.DataFrame, k: int, *, random_state: int | np.random.Generator | None = None,
                   label: str = "severity", group: str = "recording_id", classes: Sequence[Any] | None = None,
                   pool_size: int | None = None, return_pool: bool = False, split: str = "recording",
                   gap: int = 1) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split a target set into k labelled samples per class and a test set of other recordings.

    The recordings (``group``) of each class are shuffled and taken in that
    order until their windows hold ``pool_size`` samples: these recordings
    form the *adaptation pool*. The ``k`` adaptation samples of the class
    are drawn at random from the windows of its pool; the test set is every
    window of the *other* recordings. No recording ever has windows on both
    sides, even windows that are not among the k samples.

    Parameters
    ----------
    target_table : pandas.DataFrame
        Feature table of the target set (one condition, or one domain).
    k : int
        Labelled adaptation samples per class, >= 0. With ``k=0`` and
        ``pool_size=0`` everything is test.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the draw of recordings and windows.
    label : str, default='severity'
        The class column.
    group : str, default='recording_id'
        The column naming the recording of each window.
    classes : sequence or None, default=None
        The classes that need k samples each (e.g. the classes of the source
        model); None means the classes present in the target. Rows of other
        classes are left out of both sets, with a warning.
    pool_size : int or None, default=None
        Samples per class the pool must hold, >= k; None means k. Give the
        largest k of a learning curve here to keep the test set the same
        for every k: then, for one ``random_state``, the adaptation sets are
        nested (the 1-shot sample is among the 5-shot ones).
    return_pool : bool, default=False
        Also return every row of the pool recordings (labelled or not):
        the unlabelled target data of :func:`adapt` methods 'coral' and
        'mmd', disjoint from the test recordings.
    split : {'recording', 'within-recording'}, default='recording'
        'recording': whole recordings on each side (above). 'within-recording'
        is looser, for target sets with one recording per class and
        condition: the adaptation pool is the first windows in time of
        every recording of the class (by ``start_sample``), then ``gap``
        windows are left out, and the rest of each recording is test.
        Windows of one recording then lie on both sides, split in time:
        slow drifts of a recording help the model, so accuracies are
        optimistic next to the 'recording' split.
    gap : int, default=1
        'within-recording': windows left out between pool and test in
        each recording.

    Returns
    -------
    adapt_idx : ndarray of int
        Sorted row positions (``iloc``) of the ``k * n_classes`` adaptation samples.
    test_idx : ndarray of int
        Sorted row positions of the test windows.
    pool_idx : ndarray of int
        Only with ``return_pool=True``: sorted row positions of the pool
        (a superset of ``adapt_idx``, disjoint from ``test_idx``).

    Raises
    ------
    ParameterError
        If the target set is empty; a class of ``classes`` is missing from
        it (when ``pool_size > 0``); a class has fewer windows than
        ``pool_size`` once one recording is kept for the test set (naming the
        class, k and the counts); a recording has several labels.
    DataFormatError
        If ``label`` or ``group`` is not a column.

    See Also
    --------
    adapt : use the adaptation samples.
    gearpipe.io.check_recording_split : the leak check run on the result.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"recording_id": list("aabbccdd"), "severity": [0] * 4 + [1] * 4})
    >>> adapt_idx, test_idx = few_shot_split(t, 1, random_state=0)
    >>> len(adapt_idx), sorted(set(t.recording_id[test_idx]) & set(t.recording_id[adapt_idx]))
    (2, [])
    """
    owner = "few_shot_split"
    validate_type("target_table", target_table, pd.DataFrame)
    k = ensure_int("k", k, minimum=0)
    pool_size = k if pool_size is None else ensure_int("pool_size", pool_size, minimum=0)
    check_option("split", split, TARGET_SPLITS)
    gap = ensure_int("gap", gap, minimum=0)
    if pool_size < k:
        raise ParameterError(f"'pool_size' ({pool_size}) must be at least k ({k}).")
    for name, col in (("label", label), ("group", group)):
        if col not in target_table.columns:
            raise DataFormatError(f"{owner}: the target table lacks the {name} column {col!r}.")
    n = len(target_table)
    if n == 0:
        raise ParameterError(
            f"{owner}: the target set is empty (0 rows); check the target filter and the target condition."
        )
    frame = _group_labels(target_table, label, group, owner)
    present = sorted(pd.unique(frame["y"]).tolist())
    wanted = present if classes is None else np.asarray(list(classes)).tolist()
    if classes is not None and pool_size > 0:
        missing = [c for c in wanted if c not in present]
        if missing:
            raise ParameterError(
                f"{owner}: class(es) {missing} of {label!r} are missing from the target set, which has "
                f"{present}; {k} labelled sample(s) per class cannot be drawn. Restrict the source to the "
                "target's classes, or pass classes= the target's classes."
            )
    extra = [c for c in present if c not in wanted]
    if extra:
        warn_external(
            f"{owner}: the target set holds class(es) {extra} of {label!r} outside classes={wanted}; their "
            f"{int(frame['y'].isin(extra).sum())} row(s) are left out of both the adaptation and the test set.",
            UserWarning,
        )
    rng = np.random.default_rng(random_state)
    groups = frame["g"].to_numpy()
    y = frame["y"].to_numpy()
    if split == "within-recording":
        return _split_within(frame, y=frame["y"].to_numpy(), groups=frame["g"].to_numpy(), wanted=wanted,
                             present=present, k=k, pool_size=pool_size, gap=gap, rng=rng,
                             order=_time_order(target_table), owner=owner, return_pool=return_pool)
    adapt_parts, pool_groups = [], []
    for c in [c for c in wanted if c in present]:
        in_class = y == c
        recs, counts = np.unique(groups[in_class], return_counts=True)
        total = int(counts.sum())
        available = total - int(counts.min())
        if pool_size > available:
            raise ParameterError(
                f"{owner}: k={k} labelled sample(s) per class requested"
                + (f" (pool_size={pool_size})" if pool_size != k else "")
                + f", but class {c!r} has only {total} sample(s) in the target set in {len(recs)} recording(s); "
                f"keeping at least one recording for the test set leaves {available}. Lower k, or add "
                "target recordings of that class."
            )
        order = rng.permutation(len(recs))
        chosen, held = [], 0
        for i in order:
            if held >= pool_size:
                break
            chosen.append(i)
            held += int(counts[i])
        if len(chosen) == len(recs):
            # keep one recording for the test set: drop the smallest one, which still leaves pool_size
            smallest = min(chosen, key=lambda i: counts[i])
            chosen.remove(smallest)
        pool_recs = recs[chosen]
        pool_groups.append(pool_recs)
        rows = np.flatnonzero(in_class & np.isin(groups, pool_recs))
        adapt_parts.append(rows[rng.permutation(rows.size)[:k]])
    pool_recs = np.concatenate(pool_groups) if pool_groups else np.empty(0, dtype=object)
    keep = np.isin(y, wanted)
    in_pool = np.isin(groups, pool_recs)
    adapt_idx = np.sort(np.concatenate(adapt_parts)) if adapt_parts else np.empty(0, dtype=np.int64)
    adapt_idx = adapt_idx.astype(np.int64)
    test_idx = np.flatnonzero(keep & ~in_pool)
    pool_idx = np.flatnonzero(keep & in_pool)
    _check_disjoint(groups, adapt_idx, test_idx, owner)
    _check_disjoint(groups, pool_idx, test_idx, owner)
    if group == "recording_id":
        from ..io import check_recording_split

        meta = pd.DataFrame({"recording_id": groups})
        check_recording_split(meta, adapt_idx, test_idx)
        check_recording_split(meta, pool_idx, test_idx)
    if return_pool:
        return adapt_idx, test_idx, pool_idx
    return adapt_idx, test_idx


def _split_within(frame, *, y, groups, wanted, present, k, pool_size, gap, rng, order, owner, return_pool):
    adapt_parts, pool_parts, gap_parts = [], [], []
    for c in [c for c in wanted if c in present]:
        rows = np.flatnonzero(y == c)
        pool, dropped = _within_recording_pool(groups, order, rows, pool_size, gap, owner, c, k)
        pool_parts.append(pool)
        gap_parts.append(dropped)
        adapt_parts.append(pool[rng.permutation(pool.size)[:k]])
    cat = lambda parts: np.sort(np.concatenate(parts)).astype(np.int64) if parts else np.empty(0, np.int64)  # noqa: E731
    adapt_idx, pool_idx, gap_idx = cat(adapt_parts), cat(pool_parts), cat(gap_parts)
    keep = np.isin(y, wanted)
    keep[pool_idx] = False
    keep[gap_idx] = False
    test_idx = np.flatnonzero(keep)
    if return_pool:
        return adapt_idx, test_idx, pool_idx
    return adapt_idx, test_idx


# --------------------------------------------------------------------------- alignment
def _as_2d(X, name):
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ParameterError(f"{name!r} must be 2-D of shape (n_samples, n_features), got shape {X.shape}.")
    if not np.all(np.isfinite(X)):
        raise ParameterError(f"{name!r} holds NaN or inf values.")
    return X


def _sqrtm(C, inverse=False):
    w, V = np.linalg.eigh(C)
    w = np.clip(w, np.finfo(float).tiny, None)
    return (V * (w ** (-0.5 if inverse else 0.5))) @ V.T


def _regularised_cov(X, eps):
    C = np.cov(X, rowvar=False).reshape(X.shape[1], X.shape[1]) if X.shape[0] > 1 else np.zeros((X.shape[1],) * 2)
    scale = float(np.trace(C)) / C.shape[0]
    C[np.diag_indices_from(C)] += eps * (scale if scale > 0 else 1.0)
    return C


def coral_transform(Xs: ArrayLike, Xt: ArrayLike, *, eps: float = 1.0, align_mean: bool = True) -> np.ndarray:
    """Re-colour source features to the covariance of the target features (CORAL).

    With ``C_s`` and ``C_t`` the covariances of the source and target
    features, each regularised by ``eps * trace(C) / n_features`` on the
    diagonal, the source features are whitened and re-coloured::

        Xs_aligned = (Xs - mean_s) C_s^(-1/2) C_t^(1/2) + mean_t      (align_mean=True)
        Xs_aligned = Xs C_s^(-1/2) C_t^(1/2)                           (align_mean=False)

    A classifier trained on ``Xs_aligned`` is applied to target features
    unchanged.

    Parameters
    ----------
    Xs : array_like of shape (n_source, n_features)
        Source features (labels are not needed here).
    Xt : array_like of shape (n_target, n_features)
        Unlabelled target features, >= 2 rows.
    eps : float, default=1.0
        Diagonal loading, relative to the mean variance of each domain: for
        standardised features (mean variance 1), ``eps=1`` is the ``+ I`` of
        the paper's algorithm. Larger values trust the covariances less.
    align_mean : bool, default=True
        Also move the source mean onto the target mean. The paper's
        algorithm 1 does not centre (its features are standardised per
        domain first); here the features are scaled on the source only, so
        the shift of the means is most of the domain gap.

    Returns
    -------
    Xs_aligned : ndarray of shape (n_source, n_features)

    Raises
    ------
    ParameterError
        If the arrays are not 2-D, hold NaN or inf, differ in the number of
        features, or the target has fewer than 2 rows.

    References
    ----------
    .. [1] B. Sun, J. Feng and K. Saenko, "Return of frustratingly easy
       domain adaptation", Proc. AAAI 2016, pp. 2058-2065.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> Xs = rng.normal(size=(500, 2)); Xt = 3 * rng.normal(size=(500, 2)) + 1
    >>> Z = coral_transform(Xs, Xt, eps=1e-6)
    >>> np.round(Z.std(axis=0) / Xt.std(axis=0), 1), np.round(Z.mean(axis=0) - Xt.mean(axis=0), 6) + 0
    (array([1., 1.]), array([0., 0.]))
    """
    Xs, Xt = _as_2d(Xs, "Xs"), _as_2d(Xt, "Xt")
    if Xs.shape[1] != Xt.shape[1]:
        raise ParameterError(f"'Xs' has {Xs.shape[1]} features but 'Xt' has {Xt.shape[1]}; they must match.")
    if Xt.shape[0] < 2 or Xs.shape[0] < 2:
        raise ParameterError(
            f"CORAL needs at least 2 source and 2 target rows to estimate covariances, got {Xs.shape[0]} and "
            f"{Xt.shape[0]}."
        )
    eps = check_range("eps", eps, 0.0, None, low_inclusive=False)
    A = _sqrtm(_regularised_cov(Xs, eps), inverse=True) @ _sqrtm(_regularised_cov(Xt, eps))
    if align_mean:
        return (Xs - Xs.mean(axis=0)) @ A + Xt.mean(axis=0)
    return Xs @ A


def linear_mmd(Xs: ArrayLike, Xt: ArrayLike) -> float:
    """Squared maximum mean discrepancy with a linear kernel: ``||mean(Xs) - mean(Xt)||^2``.

    Parameters
    ----------
    Xs, Xt : array_like of shape (n_samples, n_features)
        Source and target features.

    Returns
    -------
    float

    References
    ----------
    .. [1] A. Gretton, K. M. Borgwardt, M. J. Rasch, B. Schölkopf and
       A. Smola, "A kernel two-sample test", JMLR 13 (2012), pp. 723-773.
    """
    Xs, Xt = _as_2d(Xs, "Xs"), _as_2d(Xt, "Xt")
    d = Xs.mean(axis=0) - Xt.mean(axis=0)
    return float(d @ d)


def mean_shift_transform(Xs: ArrayLike, Xt: ArrayLike) -> np.ndarray:
    """Move the source features onto the target mean: the minimiser of the linear MMD.

    Parameters
    ----------
    Xs : array_like of shape (n_source, n_features)
        Source features.
    Xt : array_like of shape (n_target, n_features)
        Unlabelled target features, >= 1 row.

    Returns
    -------
    Xs_shifted : ndarray of shape (n_source, n_features)
        ``Xs - mean(Xs) + mean(Xt)``; its :func:`linear_mmd` to ``Xt`` is 0.
    """
    Xs, Xt = _as_2d(Xs, "Xs"), _as_2d(Xt, "Xt")
    if Xs.shape[1] != Xt.shape[1]:
        raise ParameterError(f"'Xs' has {Xs.shape[1]} features but 'Xt' has {Xt.shape[1]}; they must match.")
    if Xt.shape[0] < 1:
        raise ParameterError("The mean shift needs at least 1 target row, got 0.")
    return Xs - Xs.mean(axis=0) + Xt.mean(axis=0)


# --------------------------------------------------------------------------- adapt
def fit_pipeline(pipe: Any, table: pd.DataFrame, *, label: str = "severity") -> Any:
    """Fit a severity pipeline (or any estimator on a feature table) with its routed fit parameters.

    Parameters
    ----------
    pipe : estimator
        E.g. from :func:`gearpipe.models.make_severity_pipeline`; fitted in place.
    table : pandas.DataFrame
        Training feature table with the ``label`` column.
    label : str, default='severity'
        The column holding the class labels.

    Returns
    -------
    pipe : estimator
        The fitted estimator; for a Pipeline whose classifier takes
        ``groups``, the recording ids are passed for early stopping by
        recording (:func:`gearpipe.models.severity_fit_params`).
    """
    from ..models import severity_fit_params

    if label not in table.columns:
        raise DataFormatError(f"The training table lacks the label column {label!r}.")
    params = {}
    if isinstance(pipe, Pipeline) and "classifier" in pipe.named_steps:
        params = severity_fit_params(pipe, table)
    return pipe.fit(table, table[label].to_numpy(), **params)


def _split_pipeline(pipe):
    if not isinstance(pipe, Pipeline) or len(pipe.steps) < 2:
        raise TypeError(
            "'pipeline' must be a fitted sklearn Pipeline of feature step(s) and a final classifier, such as "
            f"make_severity_pipeline(...) after fit; got {type(pipe).__name__}."
        )
    check_is_fitted(pipe)
    return pipe[:-1], pipe.steps[-1]


def _assemble(features, name, clf):
    return Pipeline(copy.deepcopy(features.steps) + [(name, clf)])


def _options(method, options):
    allowed = _OPTIONS[method]
    unknown = [o for o in options if o not in allowed]
    if unknown:
        listed = ", ".join(repr(a) for a in allowed) if allowed else "none"
        raise ParameterError(
            f"Method {method!r} does not take the option(s) {unknown}; its options are {listed}."
        )
    return {**allowed, **options}


def _labels_of(table, label, method):
    if label not in table.columns:
        raise DataFormatError(f"adapt(method={method!r}): the adaptation table lacks the label column {label!r}.")
    return table[label].to_numpy()


def _single_condition_fit(pipe, table, label, column="condition"):
    """Fit, turning the condition projection off (with a warning) if the table has one condition."""
    feats = pipe.steps[0][1]
    if getattr(feats, "projection", "none") not in (False, None, "none"):
        col = getattr(feats, "condition_column", column)
        n_cond = table[col].nunique() if col in table.columns else 0
        if n_cond < 2:
            warn_external(
                "adapt(method='target_only'): the working-condition projection needs 2 or more conditions, "
                f"but the {len(table)} adaptation sample(s) come from {n_cond} condition(s) in {col!r}; it is "
                "switched off (projection='none') for this model.",
                UserWarning,
            )
            pipe.set_params(**{f"{pipe.steps[0][0]}__projection": "none"})
    return fit_pipeline(pipe, table, label=label)


def adapt(pipeline: Pipeline, source_table: pd.DataFrame, adapt_table: pd.DataFrame, method: str = "source_only", *,
          label: str = "severity", **options) -> Pipeline:
    """A predictor for the target condition from a source-fitted pipeline and target samples.

    Parameters
    ----------
    pipeline : sklearn.pipeline.Pipeline
        Fitted on ``source_table``: feature step(s) then a classifier, e.g.
        :func:`gearpipe.models.make_severity_pipeline` after
        :func:`fit_pipeline`. Not changed.
    source_table : pandas.DataFrame
        The source feature table it was fitted on (used by 'pooled',
        'coral' and 'mmd').
    adapt_table : pandas.DataFrame
        Target rows for the adaptation: the k labelled samples per class of
        :func:`few_shot_split` for the supervised methods; unlabelled target
        windows (labels ignored) for 'coral' and 'mmd'. Never the test
        windows for supervised methods; see Notes for the unsupervised ones.
    method : str, default='source_only'
        One of :data:`ADAPT_METHODS`:

        - 'source_only': ``pipeline`` itself.
        - 'target_only': the same (unfitted) pipeline fitted on
          ``adapt_table`` alone; with one condition there the projection is
          switched off, with a warning.
        - 'pooled': the same pipeline refitted on source plus adaptation
          rows (scalers and projection then see the target condition).
        - 'fine_tune_all', 'fine_tune_head': the MLP trained further on the
          adaptation samples (:meth:`~gearpipe.models.MLPClassifierTorch.fine_tune`
          with ``mode='all'`` or ``'head'``); options ``epochs`` (50),
          ``lr``, ``batch_size``, ``random_state``.
        - 'elm_update': the ELM's output weights re-solved on the adaptation
          samples, pulled toward the source solution
          (:func:`~gearpipe.models.elm_output_update`); option ``lam`` (1.0).
        - 'coral': the source features, after the pipeline's feature step,
          re-coloured to the covariance of the target features
          (:func:`coral_transform`), and the classifier refitted on them;
          options ``eps`` (1.0) and ``align_mean`` (True).
        - 'mmd': the source features moved onto the target mean
          (:func:`mean_shift_transform`, which zeroes the linear MMD), and the
          classifier refitted.
    label : str, default='severity'
        The class column.
    **options
        Options of the method (above); others raise.

    Returns
    -------
    predictor : sklearn.pipeline.Pipeline
        Fitted; ``predict(target_table)``. The feature step is a copy of the
        source-fitted one except for 'target_only' and 'pooled'.

    Raises
    ------
    ParameterError
        For an unknown method or option; a supervised method other than
        fine-tuning and ELM update without adaptation samples; 'coral' with
        fewer than 2 unlabelled rows.
    TypeError
        If ``pipeline`` is not a fitted Pipeline, or the method needs another
        classifier ('fine_tune_*': MLPClassifierTorch, 'elm_update':
        ExtremeLearningMachine).

    Notes
    -----
    Scalers and the projection are fitted on the source only, or on source
    plus the adaptation rows ('target_only', 'pooled'), never on test
    windows. The unsupervised methods use the target rows given as
    ``adapt_table`` without their labels. :func:`transfer_curve` passes the
    *adaptation pool* of :func:`few_shot_split` (``return_pool=True``): the
    windows of target recordings set aside for adaptation, disjoint from the
    test recordings, so that nothing of the test windows, not even their
    unlabelled features, shapes the model. Passing the test windows
    themselves is the transductive setting of the CORAL paper; it is allowed,
    but it is then an evaluation on data the model has seen.

    With an empty ``adapt_table`` (k = 0), 'fine_tune_*' and 'elm_update'
    return ``pipeline`` unchanged: with no target sample the update has
    nothing to do (the ELM update's solution is the source weights).

    See Also
    --------
    few_shot_split : the leak-free adaptation / test split.
    transfer_curve : accuracy against k for several methods.
    """
    validate_type("method", method, str)
    check_option("method", method, ADAPT_METHODS)
    opts = _options(method, options)
    features, (clf_name, clf) = _split_pipeline(pipeline)
    validate_type("source_table", source_table, pd.DataFrame)
    validate_type("adapt_table", adapt_table, pd.DataFrame)
    if method == "source_only":
        return pipeline
    n_adapt = len(adapt_table)
    if method in ("target_only", "pooled"):
        if n_adapt == 0:
            raise ParameterError(
                f"adapt(method={method!r}) needs labelled adaptation samples (k >= 1), got an empty adaptation table."
            )
        _labels_of(adapt_table, label, method)
        if method == "target_only":
            return _single_condition_fit(clone(pipeline), adapt_table, label)
        pooled = pd.concat([source_table, adapt_table], ignore_index=True)
        return fit_pipeline(clone(pipeline), pooled, label=label)
    if method in ("fine_tune_all", "fine_tune_head", "elm_update"):
        from ..models import ExtremeLearningMachine, MLPClassifierTorch

        need = ExtremeLearningMachine if method == "elm_update" else MLPClassifierTorch
        if not isinstance(clf, need):
            raise TypeError(
                f"adapt(method={method!r}) needs a {need.__name__} as the pipeline's classifier, got "
                f"{type(clf).__name__}. Build the pipeline with classifier="
                f"{'elm' if need is ExtremeLearningMachine else 'mlp'!r}."
            )
        if n_adapt == 0:
            return pipeline
        y = _labels_of(adapt_table, label, method)
        Z = features.transform(adapt_table)
        if method == "elm_update":
            lam = check_range("lam", opts["lam"], 0.0, None)
            tuned = clf.fit_transfer(Z, y, lam=lam)
        else:
            tuned = clf.fine_tune(Z, y, mode="all" if method == "fine_tune_all" else "head", epochs=opts["epochs"],
                                  lr=opts["lr"], batch_size=opts["batch_size"], random_state=opts["random_state"])
        return _assemble(features, clf_name, tuned)
    # unsupervised alignment: re-colour / shift the source features, refit the classifier
    ys = _labels_of(source_table, label, method)
    Zs = features.transform(source_table)
    Zt = features.transform(adapt_table) if n_adapt else np.empty((0, Zs.shape[1]))
    if method == "coral":
        if n_adapt < 2:
            raise ParameterError(
                f"adapt(method='coral') needs at least 2 unlabelled target rows in 'adapt_table', got {n_adapt}."
            )
        Zs_aligned = coral_transform(Zs, Zt, eps=opts["eps"], align_mean=bool(opts["align_mean"]))
    else:
        if n_adapt < 1:
            raise ParameterError("adapt(method='mmd') needs at least 1 unlabelled target row in 'adapt_table', got 0.")
        Zs_aligned = mean_shift_transform(Zs, Zt)
    refit = clone(clf)
    fit_kw = {}
    if "groups" in inspect.signature(refit.fit).parameters and "recording_id" in source_table.columns:
        fit_kw["groups"] = source_table["recording_id"].astype(str).to_numpy()
    refit.fit(Zs_aligned, ys, **fit_kw)
    return _assemble(features, clf_name, refit)
