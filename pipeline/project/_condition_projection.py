"""Working-condition projection: remove the directions of the features that carry the condition.

Seed 000, section 3.2: "the projection matrix is calculated to project the
feature values and determine whether the goal of removing working
conditions can be achieved". The seed does not say how the matrix is
built; gearpipe uses nuisance-attribute projection (NAP) from speaker
verification, where the "session" plays the role of the operating condition
and the speaker that of the fault class.
"""
from __future__ import annotations

import numbers
import warnings
from numbers import Integral, Real
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, OneToOneFeatureMixin, TransformerMixin, clone
from .._sklearn import Interval, StrOptions, fit_context as _fit_context
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import FLOAT_DTYPES, check_is_fitted, validate_data
from threadpoolctl import threadpool_limits
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int, validate_type
from ..features._warnings import OutOfRangeWarning, warn_external

__all__ = [
    "nuisance_subspace",
    "ConditionProjection",
    "projection_diagnostics",
    "PROBES",
]

#: Names of the built-in probe classifiers of :func:`projection_diagnostics`.
PROBES = ("logreg", "rf")


# --------------------------------------------------------------------------- helpers
def _labels_1d(values, name, n_samples, owner):
    """Integer codes and unique values of a 1-D label array of length ``n_samples``."""
    if isinstance(values, (pd.Series, pd.Index)):
        arr = values.to_numpy()
    else:
        arr = np.asarray(values)
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1 or arr.shape[0] != n_samples:
        raise ParameterError(
            f"{owner}: {name!r} must be a 1-D array with one value per sample ({n_samples}), "
            f"got shape {arr.shape}."
        )
    codes, uniques = pd.factorize(arr, sort=True, use_na_sentinel=True)
    if (codes < 0).any():
        row = int(np.flatnonzero(codes < 0)[0])
        raise ParameterError(f"{owner}: {name!r} is missing (None or NaN) at row {row}; every sample needs one.")
    return codes, np.asarray(uniques)


def _seed(random_state):
    """An int seed for scikit-learn objects from None / int / Generator (never the global RNG)."""
    return int(np.random.default_rng(random_state).integers(0, 2**31 - 1))


def _cell_mean_deviations(X, class_codes, cond_codes):
    """Rows ``mean(X | class, condition) - mean(X | class)`` for every class seen in >= 2 conditions.

    The class mean is the unweighted mean of its condition means, so that a
    condition with more samples does not pull the centre towards itself.
    """
    rows = []
    for k in np.unique(class_codes):
        in_class = class_codes == k
        conds = np.unique(cond_codes[in_class])
        if conds.size < 2:
            continue
        means = np.stack([X[in_class & (cond_codes == c)].mean(axis=0) for c in conds])
        rows.append(means - means.mean(axis=0))
    return np.concatenate(rows, axis=0) if rows else np.empty((0, X.shape[1]))


def nuisance_subspace(X: ArrayLike, y: ArrayLike | None, condition: ArrayLike, *, n_components: int | str = "auto",
                      variance_threshold: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nuisance (working-condition) subspace of features by nuisance-attribute projection.

    For each class, the mean of the features in each operating condition
    minus the class's mean over its conditions; these deviations of all
    classes are stacked into a matrix ``D`` (one row per class and
    condition) and decomposed, ``D = W S Vt``. The leading right singular
    vectors (rows of ``Vt``) are the directions in which the condition moves
    the features while the class stays fixed: the nuisance subspace.

    Parameters
    ----------
    X : array_like of shape (n_samples, n_features)
        Training features, finite (typically scaled to [0, 1] by
        :class:`gearpipe.features.UnitRangeScaler`).
    y : array_like of shape (n_samples,) or None
        Class (fault severity) labels. ``None`` treats all samples as one
        class: then the deviations are those of the condition means from
        the overall mean, which also removes class information whenever the
        classes are unevenly spread over the conditions.
    condition : array_like of shape (n_samples,)
        Operating-condition label of each sample (any hashable values; a
        continuous speed or load should be binned first, because every
        distinct value is a condition).
    n_components : int, 'auto' or 'rank', default='auto'
        Dimension of the nuisance subspace. An int is used as given (clipped,
        with a warning, to the rank of ``D``). 'rank' takes the numerical
        rank of ``D``: every within-class direction of condition change,
        which is at most ``n_classes * (n_conditions - 1)``. 'auto' takes
        the smallest number of directions whose squared singular values
        reach ``variance_threshold`` of the total.
    variance_threshold : float in (0, 1], default=0.95
        Share of the condition-mean scatter that 'auto' removes.

    Returns
    -------
    components : ndarray of shape (n_nuisance, n_features)
        Orthonormal rows spanning the nuisance subspace (``U.T`` in the
        notation ``P = I - U U^T``).
    singular_values : ndarray of shape (min(n_rows, n_features),)
        All singular values of ``D``, in decreasing order.
    mean : ndarray of shape (n_features,)
        Mean of ``X``.

    Raises
    ------
    ParameterError
        If ``condition`` has a single value (nothing to remove), no class is
        observed in two or more conditions (condition and class are
        confounded), or labels are missing or of the wrong length.

    See Also
    --------
    ConditionProjection : the estimator that applies ``P = I - U U^T``.

    References
    ----------
    .. [1] W. M. Campbell, D. E. Sturim, D. A. Reynolds and A. Solomonoff,
       "SVM based speaker verification using a GMM supervector kernel and
       NAP variability compensation", Proc. ICASSP 2006, pp. I-97-I-100.
    .. [2] A. Solomonoff, W. M. Campbell and I. Boardman, "Advances in
       channel compensation for SVM speaker recognition", Proc. ICASSP 2005,
       pp. I-629-I-632.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0., 0.], [0., 1.], [1., 0.], [1., 1.]])
    >>> comps, s, mean = nuisance_subspace(X, [0, 0, 1, 1], ["a", "b", "a", "b"])
    >>> np.abs(comps).round(6)
    array([[0., 1.]])
    """
    X = np.asarray(X, dtype=np.float64)
    return _nuisance_subspace(X, y, condition, n_components, variance_threshold, "nuisance_subspace")


def _nuisance_subspace(X, y, condition, n_components, variance_threshold, owner):
    if X.ndim != 2:
        raise ParameterError(f"{owner}: X must be 2-D of shape (n_samples, n_features), got shape {X.shape}.")
    if not np.all(np.isfinite(X)):
        row, col = (int(i) for i in np.argwhere(~np.isfinite(X))[0])
        raise ParameterError(f"{owner}: X holds NaN or inf, first at row {row}, column {col}. Drop or impute first.")
    n, d = X.shape
    if isinstance(n_components, str):
        check_option("n_components", n_components, ["auto", "rank"])
    else:
        n_components = ensure_int("n_components", n_components, minimum=1)
        if n_components > d:
            raise ParameterError(
                f"{owner}: n_components={n_components} exceeds the number of features ({d}); "
                "removing every direction would leave nothing. Use 'auto' or a smaller int."
            )
    variance_threshold = check_range("variance_threshold", variance_threshold, 0.0, 1.0, low_inclusive=False)
    cond_codes, conds = _labels_1d(condition, "condition", n, owner)
    if conds.size < 2:
        raise ParameterError(
            f"{owner}: 'condition' has a single value ({conds[0]!r}) over all {n} samples, so there is no "
            "working-condition variation to remove. Fit on training data from at least 2 operating conditions."
        )
    if y is None:
        class_codes = np.zeros(n, dtype=np.int64)
    else:
        y_arr = np.asarray(y)
        if y_arr.ndim == 1:
            check_classification_targets(y_arr)
        class_codes, _ = _labels_1d(y, "y", n, owner)
    D = _cell_mean_deviations(X, class_codes, cond_codes)
    if D.shape[0] == 0:
        raise ParameterError(
            f"{owner}: no class is observed in 2 or more operating conditions (each class lies in one condition), "
            "so condition and class are confounded and within-class condition effects cannot be estimated. "
            "Fit on data where at least one class spans several conditions."
        )
    _, s, vt = np.linalg.svd(D, full_matrices=False)
    # Numerical rank: relative to the largest singular value, and absolute with respect to the
    # magnitude of X, so that condition means equal up to rounding count as equal.
    eps = np.finfo(np.float64).eps
    scale = float(np.abs(X).max()) * np.sqrt(D.shape[0])
    tol = max(max(D.shape) * eps * (s[0] if s.size else 0.0), 1e3 * eps * scale)
    rank = int(np.sum(s > tol))
    if rank == 0:
        warn_external(
            f"{owner}: the condition means of every class coincide (the condition-mean scatter is 0), "
            "so there is nothing to remove; the projection is the identity.",
            UserWarning,
        )
        k = 0
    elif n_components == "rank":
        k = rank
    elif n_components == "auto":
        ratio = np.cumsum(s[:rank] ** 2) / np.sum(s[:rank] ** 2)
        k = int(np.searchsorted(ratio, variance_threshold - 1e-12) + 1)
        k = min(k, rank)
    else:
        k = n_components
        if k > rank:
            warn_external(
                f"{owner}: n_components={k} exceeds the rank ({rank}) of the condition-mean scatter; "
                f"only {rank} direction(s) carry condition information, so {rank} are removed.",
                UserWarning,
            )
            k = rank
    return vt[:k].copy(), s, X.mean(axis=0)


# --------------------------------------------------------------------------- estimator
class ConditionProjection(OneToOneFeatureMixin, TransformerMixin, BaseEstimator):
    """Project the working condition out of the features (nuisance-attribute projection).

    ``fit`` learns, from training features labelled with their class (fault
    severity) and operating condition, the directions in which the
    condition moves the features while the class stays fixed
    (:func:`nuisance_subspace`); ``transform`` removes them::

        Xt = (X - mean_) @ projection_ + mean_,   projection_ = I - U U^T,

    with ``U = nuisance_components_.T``. Adding ``mean_`` back keeps the
    projected features near their original range (e.g. [0, 1] after
    :class:`~gearpipe.features.UnitRangeScaler`): along the nuisance
    directions every sample is set to the training mean, the other
    directions are unchanged. This is the "projection matrix that removes
    the working condition" of the seed paper (section 3.2).

    In an sklearn :class:`~sklearn.pipeline.Pipeline`, pass the conditions
    through the fit parameters: ``pipe.fit(X, y, projection__condition=c)``
    (with metadata routing enabled, call
    ``ConditionProjection().set_fit_request(condition=True)`` and
    ``pipe.fit(X, y, condition=c)``). ``transform`` and ``predict`` need no
    condition, so the fitted pipeline applies to data of unseen conditions.

    Parameters
    ----------
    n_components : int, 'auto' or 'rank', default='auto'
        Dimension of the removed subspace. 'auto' removes the fewest
        directions that hold ``variance_threshold`` of the within-class
        condition-mean scatter; 'rank' removes all of them (at most
        ``n_classes * (n_conditions - 1)``), which drives linear condition
        information to zero but, on features where the condition and the
        class interact, also removes class information; an int removes that
        many (clipped, with a warning, to the rank).
    variance_threshold : float in (0, 1], default=0.95
        Share of the condition-mean scatter removed when
        ``n_components='auto'``.
    condition_column : str or None, default=None
        When ``X`` is a DataFrame holding this column, ``fit`` takes the
        conditions from it (unless ``condition`` is passed), and ``fit`` and
        ``transform`` drop it from the features.

    Attributes
    ----------
    mean_ : ndarray of shape (n_features,)
        Mean of the training features.
    nuisance_components_ : ndarray of shape (n_nuisance, n_features)
        Orthonormal rows spanning the removed subspace.
    projection_ : ndarray of shape (n_features, n_features)
        ``I - nuisance_components_.T @ nuisance_components_``: symmetric and
        idempotent.
    n_components_ : int
        Number of removed directions (0 when the condition means coincide).
    singular_values_ : ndarray
        All singular values of the within-class condition-mean deviations.
    explained_variance_ratio_ : ndarray
        ``singular_values_**2`` over their sum: the share of the
        condition-mean scatter along each direction.
    conditions_ : ndarray
        The distinct conditions seen in ``fit``, sorted.
    classes_ : ndarray or None
        The distinct classes seen in ``fit`` (None when ``y`` was None).
    n_features_in_ : int
        Number of features seen in ``fit``.
    feature_names_in_ : ndarray of shape (n_features,)
        Feature names, when ``fit`` got a DataFrame with string column names.

    See Also
    --------
    nuisance_subspace : the function that finds the subspace.
    projection_diagnostics : checks that the condition is gone and the class is kept.

    Notes
    -----
    The projection is linear: it removes the condition's effect on the
    *means* of the features (within each class). A linear classifier then
    cannot predict the condition beyond chance from the mean shift, but the
    condition can still leak through nonlinear structure (a change of
    spread or of the shape of the class clusters), which a nonlinear
    classifier such as a random forest can read. Judge it with a linear
    probe, as :func:`projection_diagnostics` does first, and look at the
    nonlinear probe as well.

    Whether the class survives depends on the features: when a feature
    mixes condition and class (an energy that grows with the amplitude,
    the severity, and falls with the decay rate set by the frequency, the
    condition), the nuisance direction is not orthogonal to the class
    direction, and removing it costs class accuracy. On the seed's
    demonstration signals (4 frequencies as conditions, 2 amplitudes as
    severity; 5-fold cross-validation by recording, features scaled on the
    training folds) the defaults remove 2 directions and give, with EMD
    features: linear probe, condition 52 % -> 27 % (chance 25 %), severity
    92.5 % -> 93.5 %; random forest, condition 67 % -> 41 %, severity
    96.5 % -> 93 %. With wavelet-packet features the top nuisance direction
    is almost the class direction (cosine 0.96) and severity falls from
    81 % to 58 %: there a linear projection cannot separate the two.

    If the condition columns were appended to the features
    (:class:`~gearpipe.features.ConditionAppender`, seed section 3.1), they
    are pure nuisance and the projection flattens them: the two uses of the
    condition are alternatives, or keep those columns out of the projection
    with a :class:`~sklearn.compose.ColumnTransformer`.

    References
    ----------
    .. [1] W. M. Campbell, D. E. Sturim, D. A. Reynolds and A. Solomonoff,
       "SVM based speaker verification using a GMM supervector kernel and
       NAP variability compensation", Proc. ICASSP 2006, pp. I-97-I-100.
    .. [2] A. Solomonoff, W. M. Campbell and I. Boardman, "Advances in
       channel compensation for SVM speaker recognition", Proc. ICASSP 2005,
       pp. I-629-I-632.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0., 0.], [0., 1.], [1., 0.], [1., 1.]])
    >>> proj = ConditionProjection().fit(X, [0, 0, 1, 1], condition=["a", "b", "a", "b"])
    >>> proj.transform(X)
    array([[0. , 0.5],
           [0. , 0.5],
           [1. , 0.5],
           [1. , 0.5]])
    """

    _parameter_constraints = {
        "n_components": [Interval(Integral, 1, None, closed="left"), StrOptions({"auto", "rank"})],
        "variance_threshold": [Interval(Real, 0, 1, closed="right")],
        "condition_column": [None, str],
    }

    def __init__(self, n_components: int | str = "auto", *, variance_threshold: float = 0.95,
                 condition_column: str | None = None) -> None:
        self.n_components = n_components
        self.variance_threshold = variance_threshold
        self.condition_column = condition_column

    def _split_condition(self, X, condition, owner, *, fitting):
        """Features and condition from X (dropping ``condition_column`` from a DataFrame)."""
        col = self.condition_column
        if col is not None and isinstance(X, pd.DataFrame) and col in X.columns:
            if fitting and condition is not None:
                raise ParameterError(
                    f"{owner}: got both 'condition' and a DataFrame with condition_column={col!r}; pass one."
                )
            if fitting:
                condition = X[col]
            X = X.drop(columns=[col])
        elif fitting and col is not None and condition is None:
            where = f"the DataFrame (columns {list(X.columns)[:6]}...)" if isinstance(X, pd.DataFrame) else (
                f"X, which is a {type(X).__name__}, not a DataFrame"
            )
            raise ParameterError(f"{owner}: condition_column={col!r} is not in {where}; pass 'condition' instead.")
        return X, condition

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike | pd.DataFrame, y: ArrayLike | None = None,
            condition: ArrayLike | None = None) -> ConditionProjection:
        """Learn the nuisance subspace from labelled training features.

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Training features, finite.
        y : array_like of shape (n_samples,) or None, default=None
            Class labels; ``None`` treats all samples as one class (see
            :func:`nuisance_subspace`).
        condition : array_like of shape (n_samples,) or None, default=None
            Operating condition of each sample. Required unless ``X`` is a
            DataFrame with ``condition_column``.

        Returns
        -------
        self : ConditionProjection
            The fitted projection.

        Raises
        ------
        ParameterError
            If the conditions are missing, have a single value (nothing to
            remove) or are confounded with the classes; if ``n_components``
            exceeds the number of features.
        ValueError
            If ``X`` holds NaN or inf (scikit-learn's message).
        """
        owner = f"{type(self).__name__}.fit"
        X, condition = self._split_condition(X, condition, owner, fitting=True)
        if condition is None:
            raise ParameterError(
                f"{owner}: 'condition' is required: the operating condition of each sample. In a Pipeline pass it "
                "as pipe.fit(X, y, <step name>__condition=conditions), or set condition_column for DataFrame input."
            )
        X = validate_data(self, X, dtype=FLOAT_DTYPES)
        comps, s, mean = _nuisance_subspace(
            X.astype(np.float64, copy=False), y, condition, self.n_components, self.variance_threshold, owner
        )
        self.mean_ = mean
        self.nuisance_components_ = comps
        self.n_components_ = int(comps.shape[0])
        self.projection_ = np.eye(X.shape[1]) - comps.T @ comps
        self.singular_values_ = s
        total = np.sum(s**2)
        self.explained_variance_ratio_ = s**2 / total if total > 0 else np.zeros_like(s)
        self.conditions_ = _labels_1d(condition, "condition", X.shape[0], owner)[1]
        self.classes_ = None if y is None else _labels_1d(y, "y", X.shape[0], owner)[1]
        return self

    def transform(self, X: ArrayLike | pd.DataFrame) -> np.ndarray:
        """Remove the nuisance subspace: ``(X - mean_) @ projection_ + mean_``.

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Features of any condition (no condition labels needed); a
            DataFrame may hold ``condition_column``, which is dropped.

        Returns
        -------
        Xt : ndarray of shape (n_samples, n_features)
            Projected features, in the floating dtype of ``X``.

        Raises
        ------
        ValueError
            If ``X`` has another number of features than in ``fit``, or
            holds NaN or inf (scikit-learn's messages).
        """
        check_is_fitted(self)
        X, _ = self._split_condition(X, None, f"{type(self).__name__}.transform", fitting=False)
        X = validate_data(self, X, reset=False, dtype=FLOAT_DTYPES)
        Xt = (X - self.mean_) @ self.projection_ + self.mean_
        return Xt.astype(X.dtype, copy=False)

    def diagnostics(self, X: ArrayLike | pd.DataFrame, y: ArrayLike, condition: ArrayLike | None = None, *,
                    groups: ArrayLike | None = None, cv: int | Any = 5, probes: Sequence[str] | dict[str, Any] = PROBES,
                    preprocessor: Any | None = None,
                    random_state: int | np.random.Generator | None = 0) -> pd.DataFrame:
        """Cross-validated accuracy of predicting condition and class, before and after projection.

        Runs :func:`projection_diagnostics` with a clone of this projection
        (refitted inside every fold; ``self`` is not changed and need not be
        fitted). Parameters and return value are those of
        :func:`projection_diagnostics`.

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Features.
        y : array_like of shape (n_samples,)
            Class labels.
        condition : array_like of shape (n_samples,) or None, default=None
            Conditions; ``None`` takes them from ``condition_column``.
        groups : array_like of shape (n_samples,) or None, default=None
            Recording ids; folds then never split a recording.
        cv : int or cross-validation splitter, default=5
            Number of folds or a splitter.
        probes : sequence of str or dict, default=('logreg', 'rf')
            Probe classifiers.
        preprocessor : estimator or None, default=None
            Fitted on each training fold before the projection.
        random_state : None, int or numpy.random.Generator, default=0
            Seed of the folds and of the random-forest probe.

        Returns
        -------
        report : DataFrame
            See :func:`projection_diagnostics`.
        """
        X, condition = self._split_condition(X, condition, f"{type(self).__name__}.diagnostics", fitting=True)
        projection = clone(self).set_params(condition_column=None)
        return projection_diagnostics(
            X, y, condition, projection=projection, groups=groups, cv=cv, probes=probes,
            preprocessor=preprocessor, random_state=random_state,
        )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = False
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]
        return tags


# --------------------------------------------------------------------------- diagnostics
def _probe(name, seed):
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if name == "logreg":
        return make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000))
    return RandomForestClassifier(n_estimators=200, random_state=seed, n_jobs=1)


def _probes(probes, seed):
    if isinstance(probes, dict):
        for key, est in probes.items():
            validate_type("probes keys", key, str)
            if not hasattr(est, "fit") or not hasattr(est, "score"):
                raise TypeError(f"probe {key!r} must be a classifier with fit and score, got {type(est).__name__}.")
        return {k: v for k, v in probes.items()}
    if isinstance(probes, str):
        probes = [probes]
    out = {}
    for name in probes:
        check_option("probes", name, PROBES)
        out[name] = _probe(name, seed)
    if not out:
        raise ParameterError("'probes' is empty; name at least one of 'logreg' and 'rf', or pass a dict.")
    return out


def _splits(X, strat, groups, cv, seed, owner):
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    if isinstance(cv, numbers.Integral) and not isinstance(cv, bool):
        n_splits = ensure_int("cv", cv, minimum=2)
        if groups is None:
            splitter = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
        else:
            splitter = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    elif hasattr(cv, "split"):
        splitter = cv
    else:
        raise TypeError(f"{owner}: 'cv' must be an int or a splitter with a split method, got {type(cv).__name__}.")
    try:
        return list(splitter.split(X, strat, groups))
    except ValueError as err:
        raise ParameterError(f"{owner}: cannot form the cross-validation folds: {err}") from None


def _fold(Xa, y_codes, c_codes, train, test, projection, preprocessor, probe_set, scores, n_components):
    """Score every probe on one fold, before and after a projection fitted on its training part."""
    Xtr, Xte = Xa[train], Xa[test]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfRangeWarning)
        if preprocessor is not None:
            prep = clone(preprocessor).fit(Xtr, y_codes[train])
            Xtr, Xte = prep.transform(Xtr), prep.transform(Xte)
    proj = clone(projection).fit(Xtr, y_codes[train], condition=c_codes[train])
    n_components.append(proj.n_components_)
    stages = {"before": (Xtr, Xte), "after": (proj.transform(Xtr), proj.transform(Xte))}
    for stage, (A, B) in stages.items():
        for target, labels in (("condition", c_codes), ("class", y_codes)):
            for pname, probe in probe_set.items():
                est = clone(probe).fit(A, labels[train])
                scores[(pname, target, stage)].append(float(est.score(B, labels[test])))


def projection_diagnostics(X: ArrayLike, y: ArrayLike, condition: ArrayLike, *,
                           projection: ConditionProjection | None = None, groups: ArrayLike | None = None,
                           cv: int | Any = 5, probes: Sequence[str] | dict[str, Any] = PROBES,
                           preprocessor: Any | None = None,
                           random_state: int | np.random.Generator | None = 0) -> pd.DataFrame:
    """How well condition and class can be predicted from the features, before and after projection.

    For every fold of a cross-validation, on the training part: fit
    ``preprocessor`` (optional, e.g. :class:`~gearpipe.features.UnitRangeScaler`),
    then a clone of ``projection`` (with the fold's classes and conditions);
    train each probe classifier to predict the condition and, separately,
    the class, on the features before and after projection; score it on the
    held-out part. The projection is refitted in every fold, so nothing of
    the held-out samples leaks into it.

    Parameters
    ----------
    X : array_like of shape (n_samples, n_features)
        Features.
    y : array_like of shape (n_samples,)
        Class (fault severity) labels.
    condition : array_like of shape (n_samples,)
        Operating condition of each sample.
    projection : ConditionProjection or None, default=None
        The projection to test (cloned; None means ``ConditionProjection()``).
    groups : array_like of shape (n_samples,) or None, default=None
        Recording ids. When given, an int ``cv`` uses
        :class:`~sklearn.model_selection.StratifiedGroupKFold`, so that the
        windows of a recording never sit on both sides; otherwise
        :class:`~sklearn.model_selection.StratifiedKFold`. Both stratify by
        class and condition together and shuffle with ``random_state``.
    cv : int or cross-validation splitter, default=5
        Number of folds, or a splitter whose ``split(X, labels, groups)`` is
        called with the joint class-and-condition labels.
    probes : sequence of {'logreg', 'rf'} or dict of str to classifier, default=('logreg', 'rf')
        The classifiers that try to read condition and class. 'logreg' is
        a linear probe (standardisation, then logistic regression); 'rf' a
        nonlinear one (random forest, 200 trees). A dict gives named
        estimators of your own (cloned per fold).
    preprocessor : transformer or None, default=None
        Fitted on each training fold, applied before the projection and the
        "before" probes alike.
    random_state : None, int or numpy.random.Generator, default=0
        Seed of the fold shuffle and of the random forest.

    Returns
    -------
    report : pandas.DataFrame
        Indexed by (``probe``, ``target``) with target 'condition' or
        'class'; columns ``chance`` (share of the most frequent label: the
        accuracy of always guessing it), ``before`` and ``after`` (mean
        held-out accuracy over folds), ``before_std`` and ``after_std``
        (their standard deviation over folds), and ``n_splits``.
        ``report.attrs['n_components']`` lists the projection dimension
        chosen in each fold.

    Raises
    ------
    ParameterError
        If the labels are missing or misshaped, folds cannot be formed, or
        the projection cannot be fitted on a training fold.

    See Also
    --------
    ConditionProjection.diagnostics : the same as a method.

    Notes
    -----
    The test folds of a cross-validation often fall slightly outside the
    range the preprocessor was fitted on; the resulting
    :class:`~gearpipe.features.OutOfRangeWarning` is silenced here. The
    projection is linear, so the linear probe is the one that must fall to
    chance on the condition; the nonlinear probe shows what is left in
    nonlinear structure.

    The probes run with one BLAS thread (``threadpoolctl``, restored on
    return): their matrices are small, and on a busy machine several BLAS
    threads make them slower, not faster.
    """
    owner = "projection_diagnostics"
    Xa = np.asarray(X, dtype=np.float64) if not isinstance(X, pd.DataFrame) else X.to_numpy(dtype=np.float64)
    if Xa.ndim != 2:
        raise ParameterError(f"{owner}: X must be 2-D of shape (n_samples, n_features), got shape {Xa.shape}.")
    n = Xa.shape[0]
    y_codes, _ = _labels_1d(y, "y", n, owner)
    c_codes, _ = _labels_1d(condition, "condition", n, owner)
    g = None if groups is None else _labels_1d(groups, "groups", n, owner)[0]
    seed = _seed(random_state)
    if projection is None:
        projection = ConditionProjection()
    if not isinstance(projection, ConditionProjection):
        raise TypeError(f"{owner}: 'projection' must be a ConditionProjection, got {type(projection).__name__}.")
    probe_set = _probes(probes, seed)
    strat = y_codes * (c_codes.max() + 1) + c_codes
    splits = _splits(Xa, strat, g, cv, seed, owner)
    scores = {(p, t, s): [] for p in probe_set for t in ("condition", "class") for s in ("before", "after")}
    n_components = []
    with threadpool_limits(limits=1, user_api="blas"):
        for train, test in splits:
            _fold(Xa, y_codes, c_codes, train, test, projection, preprocessor, probe_set, scores, n_components)
    chance = {
        "condition": float(np.bincount(c_codes).max() / n),
        "class": float(np.bincount(y_codes).max() / n),
    }
    rows = []
    for pname in probe_set:
        for target in ("condition", "class"):
            before, after = scores[(pname, target, "before")], scores[(pname, target, "after")]
            rows.append({
                "probe": pname,
                "target": target,
                "chance": chance[target],
                "before": float(np.mean(before)),
                "after": float(np.mean(after)),
                "before_std": float(np.std(before)),
                "after_std": float(np.std(after)),
                "n_splits": len(splits),
            })
    report = pd.DataFrame(rows).set_index(["probe", "target"])
    report.attrs["n_components"] = n_components
    return report
