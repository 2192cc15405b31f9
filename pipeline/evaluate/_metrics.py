"""Metrics of a severity classifier: accuracy, macro F1, confusion matrix, accuracy per condition, verdicts per recording."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import ParameterError

__all__ = ["evaluate_predictions", "plot_confusion_matrix", "recording_verdicts"]


def _as_1d(values, name):
    if isinstance(values, (pd.Series, pd.Index)):
        arr = values.to_numpy()
    else:
        arr = np.asarray(values)
    if arr.ndim != 1:
        raise ParameterError(f"{name!r} must be 1-D (one value per sample), got shape {arr.shape}.")
    return arr


def recording_verdicts(y_pred: ArrayLike, recording_ids: ArrayLike) -> pd.DataFrame:
    """One verdict per recording: the class of most of its windows.

    A monitoring report gives one state per measurement; ``gearpipe predict``
    prints the same verdict for the recording it reads.

    Parameters
    ----------
    y_pred : array_like of shape (n_windows,)
        Predicted class of every window.
    recording_ids : array_like of shape (n_windows,)
        The recording each window was cut from.

    Returns
    -------
    pandas.DataFrame
        Indexed by recording: ``verdict`` (on a tie the smallest class),
        ``n_windows`` and ``n_votes`` (windows of the verdict's class).

    Raises
    ------
    ParameterError
        If the two are not 1-D of one length, or empty.
    """
    y_pred, ids = _as_1d(y_pred, "y_pred"), _as_1d(recording_ids, "recording_ids")
    if y_pred.shape != ids.shape or y_pred.size == 0:
        raise ParameterError(f"recording_verdicts: one recording per window is needed, got {y_pred.size} "
                             f"predictions and {ids.size} recording ids.")
    counts = pd.crosstab(pd.Series(ids, name="recording"), pd.Series(y_pred, name="verdict"))  # columns sorted
    return pd.DataFrame({"verdict": counts.idxmax(axis=1), "n_windows": counts.sum(axis=1),
                         "n_votes": counts.max(axis=1)})


def _macro_f1(y_true, y_pred, labels):
    """Unweighted mean over ``labels`` of F1 = 2 TP / (2 TP + FP + FN); 0 where TP + FP + FN = 0."""
    scores = []
    for c in labels:
        tp = np.sum((y_true == c) & (y_pred == c))
        fp = np.sum((y_true != c) & (y_pred == c))
        fn = np.sum((y_true == c) & (y_pred != c))
        denom = 2 * tp + fp + fn
        scores.append(0.0 if denom == 0 else 2 * tp / denom)
    return float(np.mean(scores)) if scores else float("nan")


def evaluate_predictions(y_true: ArrayLike, y_pred: ArrayLike, *, conditions: ArrayLike | None = None,
                         labels: Sequence[Any] | None = None) -> dict[str, Any]:
    """Accuracy, macro F1, confusion matrix and accuracy per operating condition.

    Parameters
    ----------
    y_true : array_like of shape (n_samples,)
        True classes.
    y_pred : array_like of shape (n_samples,)
        Predicted classes.
    conditions : array_like of shape (n_samples,) or None, default=None
        Operating condition of each sample (e.g. ``table['condition']``);
        gives the per-condition table.
    labels : sequence or None, default=None
        The classes, in the order of the confusion matrix and of the macro
        average; None means the sorted union of ``y_true`` and ``y_pred``.
        A class with neither a true nor a predicted sample is left out of
        the macro average (as in scikit-learn's ``f1_score`` with its
        default labels); it still gets its row and column of zeros in the
        confusion matrix.

    Returns
    -------
    dict
        ``'n'``: number of samples; ``'accuracy'``: share of correct
        predictions; ``'macro_f1'``: unweighted mean of the per-class F1;
        ``'confusion_matrix'``: DataFrame of counts, rows the true classes
        (index name 'true'), columns the predicted ones ('predicted'), in
        the order of ``labels``; ``'per_condition'``: DataFrame indexed by
        condition with columns ``n``, ``accuracy`` and ``macro_f1`` (None
        without ``conditions``).

    Raises
    ------
    ParameterError
        If the arrays are empty, differ in length, or hold a class outside
        ``labels``.

    Examples
    --------
    >>> res = evaluate_predictions([0, 0, 1, 1], [0, 1, 1, 1], conditions=["a", "a", "b", "b"])
    >>> res["accuracy"], round(res["macro_f1"], 4)
    (0.75, 0.7333)
    >>> res["confusion_matrix"].to_numpy().tolist()
    [[1, 1], [0, 2]]
    >>> res["per_condition"]["accuracy"].to_dict()
    {'a': 0.5, 'b': 1.0}
    """
    y_true = _as_1d(y_true, "y_true")
    y_pred = _as_1d(y_pred, "y_pred")
    if y_true.shape != y_pred.shape:
        raise ParameterError(
            f"'y_true' and 'y_pred' must have the same length, got {y_true.shape[0]} and {y_pred.shape[0]}."
        )
    if y_true.size == 0:
        raise ParameterError("Nothing to evaluate: 'y_true' and 'y_pred' are empty.")
    seen = pd.unique(np.concatenate([y_true, y_pred]))
    if labels is None:
        try:
            labels = sorted(seen.tolist())
        except TypeError:
            labels = list(seen)
    else:
        labels = list(labels)
        outside = [v for v in seen.tolist() if v not in labels]
        if outside:
            raise ParameterError(
                f"'y_true' or 'y_pred' holds class(es) {outside[:5]} that are not in labels={labels}; "
                "add them to 'labels' or pass labels=None."
            )
    index = {c: i for i, c in enumerate(labels)}
    cm = np.zeros((len(labels), len(labels)), dtype=np.int64)
    np.add.at(cm, ([index[v] for v in y_true.tolist()], [index[v] for v in y_pred.tolist()]), 1)
    cm = pd.DataFrame(cm, index=pd.Index(labels, name="true"), columns=pd.Index(labels, name="predicted"))
    active = [c for c in labels if (y_true == c).any() or (y_pred == c).any()]
    result = {
        "n": int(y_true.size),
        "accuracy": float(np.mean(y_true == y_pred)),
        "macro_f1": _macro_f1(y_true, y_pred, active),
        "confusion_matrix": cm,
        "per_condition": None,
    }
    if conditions is not None:
        cond = _as_1d(conditions, "conditions")
        if cond.shape != y_true.shape:
            raise ParameterError(
                f"'conditions' must have one value per sample ({y_true.size}), got {cond.shape[0]}."
            )
        rows = {}
        for c in pd.unique(cond):
            m = cond == c
            t, p = y_true[m], y_pred[m]
            act = [c2 for c2 in labels if (t == c2).any() or (p == c2).any()]
            rows[c] = {"n": int(m.sum()), "accuracy": float(np.mean(t == p)), "macro_f1": _macro_f1(t, p, act)}
        per = pd.DataFrame.from_dict(rows, orient="index")
        try:
            per = per.sort_index()
        except TypeError:
            pass
        per.index.name = "condition"
        result["per_condition"] = per
    return result


def plot_confusion_matrix(cm: pd.DataFrame | ArrayLike, ax: Any | None = None, *, normalize: bool = False,
                          cmap: str = "Blues") -> Any:
    """Draw a confusion matrix as a heat map with the counts written in the cells.

    Parameters
    ----------
    cm : pandas.DataFrame or array_like of shape (n_classes, n_classes)
        Counts, rows the true classes, columns the predicted ones (the
        ``'confusion_matrix'`` of :func:`evaluate_predictions`).
    ax : matplotlib Axes or None, default=None
        Where to draw; None makes a new figure.
    normalize : bool, default=False
        Show each row as shares of its true class (rows sum to 1).
    cmap : str, default='Blues'
        Colour map.

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax``.
    """
    import matplotlib.pyplot as plt

    if isinstance(cm, pd.DataFrame):
        values = cm.to_numpy(dtype=float)
        rows, cols = [str(v) for v in cm.index], [str(v) for v in cm.columns]
    else:
        values = np.asarray(cm, dtype=float)
        rows = cols = [str(i) for i in range(values.shape[0])]
    if values.ndim != 2 or values.shape[0] != values.shape[1]:
        raise ParameterError(f"'cm' must be a square matrix, got shape {values.shape}.")
    if normalize:
        sums = values.sum(axis=1, keepdims=True)
        values = np.divide(values, sums, out=np.zeros_like(values), where=sums > 0)
    if ax is None:
        _, ax = plt.subplots(figsize=(max(3.5, 1.8 + 0.6 * len(cols)), max(3.0, 1.2 + 0.6 * len(rows))),
                             layout="constrained")
    im = ax.imshow(values, cmap=cmap, vmin=0, vmax=1 if normalize else max(values.max(), 1))
    ax.set_xticks(range(len(cols)), cols)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    top = values.max() if values.size else 0
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            text = f"{values[i, j]:.2f}" if normalize else f"{values[i, j]:.0f}"
            ax.text(j, i, text, ha="center", va="center",
                    color="white" if values[i, j] > 0.5 * (1 if normalize else top) else "black", fontsize="small")
    ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    return ax.figure
