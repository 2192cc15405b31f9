"""The early-stopping validation split of the trained classifiers, stratified by class and grouped by recording.

Windows cut from one recording are near-copies of each other: a validation
set that shares recordings with the training set says little about a new
recording, and one that holds every recording of a class leaves that class
out of training (the network then learns the other classes only and early
stopping keeps the first epoch). :func:`early_stopping_split` holds out
whole recordings of every class that has two or more
(:class:`~sklearn.model_selection.StratifiedGroupKFold`, each such class
on both sides), and, for a class with a single training recording, a
contiguous block of its windows (with a warning naming the classes).
"""
from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError
from ..features._warnings import warn_external

__all__ = ["EarlyStoppingWarning", "early_stopping_split"]


class EarlyStoppingWarning(UserWarning):
    """The early-stopping validation split is weaker than a split by recording (or impossible)."""


def _window_split(y_idx, fraction, seed):
    """Random windows, stratified by class where every class has two or more."""
    from sklearn.model_selection import ShuffleSplit, StratifiedShuffleSplit

    n = y_idx.shape[0]
    n_classes = np.unique(y_idx).size
    n_val = math.ceil(fraction * n)
    counts = np.bincount(y_idx)
    if counts[counts > 0].min() >= 2 and n_classes <= n_val <= n - n_classes:
        splitter = StratifiedShuffleSplit(n_splits=1, test_size=fraction, random_state=seed)
    else:
        splitter = ShuffleSplit(n_splits=1, test_size=fraction, random_state=seed)
    return next(splitter.split(np.zeros(n), y_idx))


def _recording_split(y_idx, groups, classes, fraction, rng):
    """Validation mask holding whole recordings of each class in ``classes`` (>= 2 recordings each).

    StratifiedGroupKFold with about ``1 / fraction`` folds balances the
    class shares of the folds; the fold that puts most classes on both
    sides is kept, and a class left on one side is then moved by one
    recording, so that every class trains and validates.
    """
    from sklearn.model_selection import StratifiedGroupKFold

    rows = np.flatnonzero(np.isin(y_idx, classes))
    n_groups = np.unique(groups[rows]).size
    # StratifiedGroupKFold refuses more folds than the largest class has rows
    max_rows = int(np.max(np.unique(y_idx[rows], return_counts=True)[1]))
    n_splits = int(np.clip(round(1.0 / fraction), 2, min(n_groups, max_rows)))
    seed = int(rng.integers(0, 2**31 - 1))
    cv = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    recs = {c: np.unique(groups[rows][y_idx[rows] == c]) for c in classes}
    with warnings.catch_warnings():  # "least populated class" with fewer recordings than folds: handled below
        warnings.filterwarnings("ignore", message=".*least populated class.*", category=UserWarning)
        folds = list(cv.split(np.zeros(rows.size), y_idx[rows], groups[rows]))
    best, best_score = None, -1
    for _, val in folds:
        held = set(groups[rows[val]].tolist())
        val_recs = {c: np.array([r for r in recs[c] if r in held]) for c in classes}
        score = sum(0 < v.size < recs[c].size for c, v in val_recs.items())
        if score > best_score:
            best, best_score = val_recs, score
    mask = np.zeros(y_idx.shape[0], dtype=bool)
    for c in classes:
        held = best[c]
        if held.size == 0:
            held = rng.choice(recs[c], 1)
        elif held.size == recs[c].size:
            held = np.delete(held, rng.integers(held.size))
        mask |= (y_idx == c) & np.isin(groups, held)
    return mask


def early_stopping_split(y_idx: np.ndarray, groups: ArrayLike | None, fraction: float,
                         random_state: int | np.random.Generator | None, *, classes: np.ndarray,
                         owner: str) -> tuple[np.ndarray, np.ndarray | None, list[Any]]:
    """Training and validation row positions for early stopping.

    With ``groups`` (recording ids), every class with two or more
    recordings has whole recordings on both sides
    (:class:`~sklearn.model_selection.StratifiedGroupKFold`); a class with a
    single recording cannot, so the last ``fraction`` of its windows (in
    row order, which is time order for windows cut one after the other)
    become its validation part: one contiguous block, so that only the
    windows at the block's edge overlap the training part. Without
    ``groups`` the split is of random windows, stratified by class where
    every class has two windows or more.

    Parameters
    ----------
    y_idx : ndarray of int of shape (n_samples,)
        Class index of each sample (``np.unique(y, return_inverse=True)[1]``).
    groups : array_like of shape (n_samples,) or None
        Recording id of each sample.
    fraction : float in [0, 1)
        Share held out: of the recordings of each class with two or more
        (roughly, through ``round(1 / fraction)`` folds), of the windows of
        each single-recording class, of all windows without ``groups``.
        0 gives no validation split.
    random_state : None, int or numpy.random.Generator
        Seed of the split.
    classes : ndarray of shape (n_classes,)
        Class labels, to name them in warnings.
    owner : str
        Name of the caller, to start the messages with.

    Returns
    -------
    train : ndarray of int
        Positions of the training samples.
    val : ndarray of int or None
        Positions of the validation samples; None when no split is possible
        (``fraction`` 0, fewer than 2 samples, or no class with 2 windows).
    single : list
        The classes that have a single recording (empty without ``groups``).

    Raises
    ------
    ParameterError
        If ``groups`` does not hold one id per sample.

    Warns
    -----
    EarlyStoppingWarning
        When a class has a single recording (naming the classes), or when
        no validation split is possible.
    """
    y_idx = np.asarray(y_idx)
    n = y_idx.shape[0]
    everything = np.arange(n)
    if fraction == 0 or n < 2:
        return everything, None, []
    rng = np.random.default_rng(random_state)
    if groups is None:
        train, val = _window_split(y_idx, fraction, int(rng.integers(0, 2**31 - 1)))
        return train, val, []
    groups = np.asarray(groups)
    if groups.shape != (n,):
        raise ParameterError(f"{owner}: 'groups' must hold one id per sample ({n}), got shape {groups.shape}.")
    groups = groups.astype(str)
    present = np.unique(y_idx)
    n_recs = np.array([np.unique(groups[y_idx == c]).size for c in present])
    multi, single = present[n_recs >= 2], present[n_recs < 2]
    val_mask = _recording_split(y_idx, groups, multi, fraction, rng) if multi.size else np.zeros(n, dtype=bool)
    too_short = []
    for c in single:
        rows = np.flatnonzero(y_idx == c)
        if rows.size < 2:
            too_short.append(c)
            continue
        n_val = int(np.clip(round(fraction * rows.size), 1, rows.size - 1))
        val_mask[rows[rows.size - n_val:]] = True
    labels = np.asarray(classes)
    single_labels = labels[single].tolist()
    if single.size:
        what = "every class has" if single.size == present.size else f"class(es) {single_labels} have"
        warn_external(
            f"{owner}: {what} a single training recording, so early stopping cannot hold out a recording of "
            f"{'them' if single.size > 1 else 'it'}; the validation part of {single_labels} is the last "
            f"{fraction:.0%} of each one's windows (a contiguous block of the same recording, which says less "
            f"about a new recording than a held-out recording would). More recordings per class give an honest "
            f"early stop.",
            EarlyStoppingWarning,
        )
    if not val_mask.any():
        lone = labels[np.asarray(too_short, dtype=int)].tolist()
        warn_external(
            f"{owner}: no class has two windows to split (class(es) {lone} have one); training for all epochs "
            f"without early stopping.",
            EarlyStoppingWarning,
        )
        return everything, None, single_labels
    return np.flatnonzero(~val_mask), np.flatnonzero(val_mask), single_labels
