"""Keep the features the working condition (and the recording) moves little against the class.

A feature whose class means shift between the training conditions, or between
two recordings of one class, as much as they differ between classes will
shift again at a condition never trained on; a tree ensemble that splits on it
there reads the shift as a class change.  :func:`condition_stability`
measures, per feature, the spread of a class's recording (or condition) means
against the spread of the class means, and :class:`ConditionStableSelector`
keeps the features below a ratio.  With one recording per class there is
nothing to measure and every feature is kept.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted
from numpy.typing import ArrayLike

from .._validation import DataFormatError, ParameterError, check_range, ensure_int

__all__ = ["condition_stability", "ConditionStableSelector"]


def condition_stability(X: ArrayLike, y: ArrayLike, condition: ArrayLike,
                        groups: ArrayLike | None = None) -> np.ndarray:
    """Ratio of the spread within a class (across conditions or recordings) to the spread between classes.

    Parameters
    ----------
    X : array_like, shape (n_samples, n_features)
        Features.
    y : array_like, shape (n_samples,)
        Class labels.
    condition : array_like, shape (n_samples,)
        Operating-condition labels.
    groups : array_like of shape (n_samples,) or None, default=None
        The units compared within a class, e.g. recording ids (a recording
        at another condition, or another recording at the same one, is a
        nuisance the classifier must not read as a class); None: the conditions.

    Returns
    -------
    ratio : ndarray, shape (n_features,)
        V_within / V_class.  V_within is the variance of the group means of a
        class, averaged over the classes with two or more groups; V_class the
        variance of the class means within a condition, averaged over the
        conditions that hold two or more classes.  NaN when no class has two
        groups (nothing to measure); ``inf`` for a feature whose class means
        do not differ.  The ratio does not change under an affine scale of a
        feature.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise DataFormatError(f"condition_stability: X must be 2-D (n_samples, n_features), got shape {X.shape}.")
    y, condition = np.asarray(y), np.asarray(condition).astype(str)
    groups = condition if groups is None else np.asarray(groups).astype(str)
    if not len(y) == len(condition) == len(groups) == len(X):
        raise DataFormatError(f"condition_stability: X has {len(X)} rows, y {len(y)}, condition "
                              f"{len(condition)}, groups {len(groups)}.")
    frame = pd.DataFrame(X)
    # ddof=0: one recording per class and condition is the common case
    within = frame.groupby([y, groups]).mean()
    spans = within.groupby(level=0).size()
    if spans.max() < 2:
        return np.full(X.shape[1], np.nan)
    v_within = within.groupby(level=0).var(ddof=0)[spans.to_numpy() >= 2].mean().to_numpy()
    between = frame.groupby([condition, y]).mean()
    shared = between.groupby(level=0).filter(lambda g: len(g) >= 2)
    if shared.empty:
        return np.full(X.shape[1], np.nan)
    v_class = shared.groupby(level=0).var(ddof=0).mean().to_numpy()
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(v_class > 0, v_within / np.where(v_class > 0, v_class, 1.0), np.inf)
    return ratio


class ConditionStableSelector(TransformerMixin, BaseEstimator):
    """Select the features whose condition-to-class variance ratio stays below ``max_ratio``.

    Parameters
    ----------
    max_ratio : float, default=0.5
        Largest :func:`condition_stability` ratio kept.
    min_features : int, default=1
        The ``min_features`` features of smallest ratio are kept whatever their
        ratio, so the selection is never empty.

    Attributes
    ----------
    ratio_ : ndarray, shape (n_features,)
        The measured ratios (NaN when the training set holds one condition per class).
    support_ : ndarray of bool, shape (n_features,)
        The kept features (all of them when nothing could be measured).
    """

    def __init__(self, max_ratio: float = 0.5, min_features: int = 1) -> None:
        self.max_ratio = max_ratio
        self.min_features = min_features

    def fit(self, X: ArrayLike, y: ArrayLike | None = None, condition: ArrayLike | None = None,
            groups: ArrayLike | None = None) -> ConditionStableSelector:
        """Measure the ratios on the training features.

        Parameters
        ----------
        X : array_like, shape (n_samples, n_features)
            Training features.
        y : array_like, shape (n_samples,)
            Class labels.
        condition : array_like, shape (n_samples,)
            Operating-condition labels.
        groups : array_like of shape (n_samples,) or None, default=None
            Recording ids (see :func:`condition_stability`); None: the conditions.

        Returns
        -------
        self : ConditionStableSelector
        """
        if y is None or condition is None:
            raise ParameterError("ConditionStableSelector.fit needs the class labels y and the condition labels.")
        check_range("max_ratio", self.max_ratio, 0, np.inf, low_inclusive=False)
        ensure_int("min_features", self.min_features, minimum=1)
        self.ratio_ = condition_stability(X, y, condition, groups)
        if np.all(np.isnan(self.ratio_)):
            self.support_ = np.ones(len(self.ratio_), dtype=bool)
        else:
            self.support_ = self.ratio_ <= self.max_ratio
            ranked = np.argsort(np.where(np.isnan(self.ratio_), np.inf, self.ratio_), kind="stable")
            self.support_[ranked[:self.min_features]] = True
        self.n_features_in_ = len(self.ratio_)
        return self

    def transform(self, X: ArrayLike) -> np.ndarray:
        """Keep the selected columns.

        Parameters
        ----------
        X : array_like, shape (n_samples, n_features)
            Features, the same columns in the same order as in ``fit``.

        Returns
        -------
        ndarray, shape (n_samples, n_selected)
        """
        check_is_fitted(self, "support_")
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise DataFormatError(f"ConditionStableSelector.transform: expected {self.n_features_in_} features, "
                                  f"got shape {X.shape}.")
        return X[:, self.support_]
