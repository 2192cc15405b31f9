"""A warning for fits that stay near chance on their own training data.

A classifier that cannot even fit its training windows has learnt nothing,
and whatever it later scores on test data is luck; the usual causes are in
the data or the set-up, not the model, so the warning names the ones it can
see.
"""
from __future__ import annotations

import numpy as np

from ..features._warnings import warn_external

__all__ = ["NearChanceWarning", "chance_level", "warn_if_near_chance"]

#: Near chance: a training accuracy below chance + min(this margin, half the way from chance to 1).
CHANCE_MARGIN = 0.1


class NearChanceWarning(UserWarning):
    """A classifier's training accuracy stays near chance."""


def chance_level(y_idx: np.ndarray) -> float:
    """Accuracy of a guess without features: the larger of 1 / n_classes and the majority class's share.

    Parameters
    ----------
    y_idx : ndarray of int of shape (n_samples,)
        Class indices (>= 0).

    Returns
    -------
    float
        The chance accuracy, in (0, 1].

    Examples
    --------
    >>> chance_level(np.array([0, 0, 0, 1]))
    0.75
    >>> chance_level(np.array([0, 1, 2]))
    0.3333333333333333
    """
    counts = np.bincount(np.asarray(y_idx))
    counts = counts[counts > 0]
    return float(max(1.0 / counts.size, counts.max() / counts.sum()))


def _constant_columns(X):
    """Number of features (columns of a 2-D X, samples of windows otherwise) constant over the samples."""
    if X is None:
        return 0, 0
    X = np.asarray(X).reshape(X.shape[0], -1)
    spread = np.ptp(X, axis=0)
    return int(np.sum(spread <= 1e-12 * np.maximum(np.abs(X).max(axis=0), 1.0))), X.shape[1]


def warn_if_near_chance(y_idx, y_pred_idx, *, owner, X=None, single_recording_classes=(), best_epoch=None,
                        n_epochs=None, max_epochs=None, margin=CHANCE_MARGIN):
    """Warn when the training accuracy is below chance plus a margin, naming the causes in sight.

    Near chance means below ``chance + min(margin, (1 - chance) / 2)``,
    where ``chance`` is :func:`chance_level` of the training labels.

    Parameters
    ----------
    y_idx, y_pred_idx : ndarray of int of shape (n_samples,)
        True and predicted class indices on the training samples.
    owner : str
        Name of the estimator, to start the message with.
    X : ndarray of shape (n_samples, ...) or None, default=None
        The training inputs, to look for constant features.
    single_recording_classes : sequence, default=()
        Classes with a single training recording.
    best_epoch, n_epochs, max_epochs : int or None, default=None
        Epoch kept by early stopping, epochs run and the maximum, for
        trained networks.
    margin : float, default=0.1
        Accuracy above chance below which the fit counts as near chance.

    Returns
    -------
    accuracy : float
        The training accuracy.

    Warns
    -----
    NearChanceWarning
        With the accuracy, the chance level and the likely causes.
    """
    y_idx, y_pred_idx = np.asarray(y_idx), np.asarray(y_pred_idx)
    if y_idx.size == 0:
        return float("nan")
    accuracy = float(np.mean(y_idx == y_pred_idx))
    chance = chance_level(y_idx)
    if accuracy >= chance + min(margin, (1.0 - chance) / 2):
        return accuracy
    causes = []
    n_const, n_feat = _constant_columns(X)
    if n_feat and n_const == n_feat:
        causes.append("every feature is constant over the training samples")
    elif n_const:
        causes.append(f"{n_const} of {n_feat} features are constant over the training samples")
    if len(single_recording_classes):
        causes.append(f"class(es) {list(single_recording_classes)} have a single training recording (too little "
                      "variety to learn from, and early stopping validates on windows of the same recording)")
    if best_epoch is not None and best_epoch <= 1 and (n_epochs or 0) > 1:
        causes.append("early stopping kept the first epoch (the validation loss never improved)")
    elif n_epochs is not None and max_epochs is not None and n_epochs >= max_epochs:
        causes.append(f"training ran all {max_epochs} epoch(s) (too few epochs, or a learning rate too small)")
    if not causes:
        causes.append("the features carry no information the model can use about the labels (mislabelled "
                      "rows, or features that miss the fault)")
    warn_external(
        f"{owner}: training accuracy {accuracy:.3f} is near chance ({chance:.3f} for {np.unique(y_idx).size} "
        f"classes); the model has not learnt its training data. Likely cause(s): " + "; ".join(causes) + ".",
        NearChanceWarning,
    )
    return accuracy
