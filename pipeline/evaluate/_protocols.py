"""Evaluation protocols on new operating conditions, every one split by recording and condition.

Windows of one recording are near-copies of each other; a random split of
windows between train and test measures how well a model remembers a
recording, not how it does on a new condition. Each protocol here holds out
whole conditions (or a whole domain), checks that no recording has windows
on both sides (:func:`gearpipe.io.check_recording_split`), and reports the
metrics of :func:`evaluate_predictions`.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import clone

from .._validation import DataFormatError, ParameterError, ensure_int, validate_type
from ..features._warnings import warn_external
from ._metrics import evaluate_predictions

__all__ = ["leave_one_condition_out_eval", "train_test_by_condition", "sim_to_real_eval",
           "cross_validate_by_recording"]


def _new_model(make_pipeline):
    """A fresh unfitted estimator from a factory (called) or an estimator (cloned)."""
    if hasattr(make_pipeline, "fit"):
        return clone(make_pipeline)
    if callable(make_pipeline):
        model = make_pipeline()
        if not hasattr(model, "fit"):
            raise TypeError(f"'make_pipeline()' must return an estimator with fit, got {type(model).__name__}.")
        return model
    raise TypeError(
        "'make_pipeline' must be an unfitted estimator or a callable returning one, e.g. "
        f"lambda: make_severity_pipeline('elm', random_state=0); got {type(make_pipeline).__name__}."
    )


def _check_table(table, label, by, name="table"):
    validate_type(name, table, pd.DataFrame)
    for col in (label, by, "recording_id"):
        if col not in table.columns:
            raise DataFormatError(f"{name!r} lacks the column {col!r} that the protocol needs.")
    if len(table) == 0:
        raise ParameterError(f"{name!r} is empty.")


def _run_split(table, train_idx, test_idx, make_pipeline, *, label, by, what):
    """Fit on the train rows, predict the test rows; return (model, y_true, y_pred)."""
    from ..io import check_recording_split
    from ..transfer import fit_pipeline

    check_recording_split(table, train_idx, test_idx)
    train, test = table.iloc[train_idx], table.iloc[test_idx]
    unseen = sorted(set(pd.unique(test[label]).tolist()) - set(pd.unique(train[label]).tolist()), key=str)
    if unseen:
        warn_external(
            f"{what}: class(es) {unseen} of {label!r} occur in the test set ({len(test)} rows) but not in the "
            f"training set ({len(train)} rows); they cannot be predicted.",
            UserWarning,
        )
    model = fit_pipeline(_new_model(make_pipeline), train, label=label)
    return model, test[label].to_numpy(), np.asarray(model.predict(test))


def _predictions(table, test_idx, y_true, y_pred, fold=None):
    out = pd.DataFrame({"row": table.index[test_idx], "y_true": y_true, "y_pred": y_pred})
    if fold is not None:
        out.insert(0, "fold", [fold] * len(out))
    return out


def leave_one_condition_out_eval(table: pd.DataFrame, make_pipeline: Any, *, by: str = "condition",
                                 label: str = "severity") -> dict[str, Any]:
    """Leave one operating condition out: train on all the others, test on it; every condition in turn.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with ``label``, ``by`` and ``recording_id`` columns.
    make_pipeline : estimator or callable
        An unfitted estimator on feature tables (cloned for every fold) or
        a factory ``make_pipeline() -> estimator``, e.g.
        ``lambda: make_severity_pipeline('elm', random_state=0)``.
    by : str, default='condition'
        The column whose values are the held-out conditions: 'condition',
        'speed_hz' or 'load' (each distinct value is one fold), or any other.
    label : str, default='severity'
        The class column.

    Returns
    -------
    dict
        ``'folds'``: DataFrame, one row per held-out value (in order of
        appearance) with ``held_out``, ``n_train``, ``n_test``,
        ``n_train_recordings``, ``n_test_recordings``, ``accuracy`` and
        ``macro_f1``; ``'mean_accuracy'`` and ``'std_accuracy'`` over the
        folds (std with ddof=1); ``'overall'``: :func:`evaluate_predictions`
        of all test predictions pooled, per condition by ``by``;
        ``'predictions'``: DataFrame of ``fold``, ``row`` (the index of
        ``table``), ``y_true``, ``y_pred``.

    Raises
    ------
    ParameterError
        If ``by`` has fewer than 2 values, or a recording has rows in two
        conditions (no leak-free split exists).
    DataFormatError
        If a needed column is missing.

    Warns
    -----
    UserWarning
        When a held-out condition holds classes that the other conditions
        lack.

    See Also
    --------
    gearpipe.io.leave_one_condition_out : the splits.
    gearpipe.transfer.transfer_curve : the same with k target samples for adaptation.
    """
    from ..io import leave_one_condition_out

    _check_table(table, label, by)
    folds, preds = [], []
    rec = table["recording_id"].astype(str).to_numpy()
    for value, train_idx, test_idx in leave_one_condition_out(table.reset_index(drop=True), column=by):
        _, y_true, y_pred = _run_split(table, train_idx, test_idx, make_pipeline, label=label, by=by,
                                       what=f"leave_one_condition_out_eval (held out {by}={value!r})")
        m = evaluate_predictions(y_true, y_pred)
        folds.append({"held_out": value, "n_train": len(train_idx), "n_test": len(test_idx),
                      "n_train_recordings": int(np.unique(rec[train_idx]).size),
                      "n_test_recordings": int(np.unique(rec[test_idx]).size),
                      "accuracy": m["accuracy"], "macro_f1": m["macro_f1"]})
        preds.append(_predictions(table, test_idx, y_true, y_pred, fold=value))
    folds = pd.DataFrame(folds)
    predictions = pd.concat(preds, ignore_index=True)
    overall = evaluate_predictions(predictions["y_true"].to_numpy(), predictions["y_pred"].to_numpy(),
                                   conditions=predictions["fold"].to_numpy())
    return {
        "folds": folds,
        "mean_accuracy": float(folds["accuracy"].mean()),
        "std_accuracy": float(folds["accuracy"].std(ddof=1)) if len(folds) > 1 else float("nan"),
        "overall": overall,
        "predictions": predictions,
    }


def _as_list(values, name):
    if isinstance(values, (str, bytes)) or np.ndim(values) == 0:
        values = [values]
    values = list(values)
    if not values:
        raise ParameterError(f"{name!r} is empty; name at least one condition.")
    return values


def _single_split_result(table, train_idx, test_idx, model, y_true, y_pred, conditions):
    res = evaluate_predictions(y_true, y_pred, conditions=conditions)
    res.update({
        "n_train": int(len(train_idx)),
        "n_test": int(len(test_idx)),
        "predictions": _predictions(table, test_idx, y_true, y_pred),
        "model": model,
    })
    return res


def train_test_by_condition(table: pd.DataFrame, train_conditions: Any, test_conditions: Any, make_pipeline: Any, *,
                            by: str = "condition", label: str = "severity") -> dict[str, Any]:
    """Train on some operating conditions, test on others.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with ``label``, ``by`` and ``recording_id`` columns.
    train_conditions, test_conditions : value or list
        Values of ``by`` for training and for testing; they must not overlap
        (for a split inside one condition use
        :func:`gearpipe.io.split_by_recording`).
    make_pipeline : estimator or callable
        As in :func:`leave_one_condition_out_eval`.
    by : str, default='condition'
        The condition column ('condition', 'speed_hz', 'load', ...).
    label : str, default='severity'
        The class column.

    Returns
    -------
    dict
        The keys of :func:`evaluate_predictions` (``per_condition`` by
        ``by`` over the test rows), plus ``n_train``, ``n_test``,
        ``predictions`` (``row``, ``y_true``, ``y_pred``) and ``model`` (the
        fitted estimator).

    Raises
    ------
    ParameterError
        If the condition lists overlap or are empty, a condition does not
        occur (listing those that do), or a recording has rows on both sides.
    """
    from ..transfer import select_mask

    _check_table(table, label, by)
    train_conditions = _as_list(train_conditions, "train_conditions")
    test_conditions = _as_list(test_conditions, "test_conditions")
    both = [c for c in train_conditions if c in test_conditions]
    if both:
        raise ParameterError(
            f"Condition(s) {both} are in both train_conditions and test_conditions; hold out whole conditions, "
            "or split inside a condition with gearpipe.io.split_by_recording."
        )
    train_idx = np.flatnonzero(select_mask(table, {by: train_conditions}))
    test_idx = np.flatnonzero(select_mask(table, {by: test_conditions}))
    model, y_true, y_pred = _run_split(table, train_idx, test_idx, make_pipeline, label=label, by=by,
                                       what="train_test_by_condition")
    return _single_split_result(table, train_idx, test_idx, model, y_true, y_pred,
                                table[by].to_numpy()[test_idx])


def sim_to_real_eval(sim_table: pd.DataFrame, real_table: pd.DataFrame, make_pipeline: Any, *, label: str = "severity",
                     by: str = "condition") -> dict[str, Any]:
    """Train on simulated signals only, test on recorded ones.

    Parameters
    ----------
    sim_table, real_table : pandas.DataFrame
        Feature tables of the simulated and the recorded domain, extracted
        with the same settings (checked by
        :func:`gearpipe.transfer.combine_tables`).
    make_pipeline : estimator or callable
        As in :func:`leave_one_condition_out_eval`.
    label : str, default='severity'
        The class column.
    by : str, default='condition'
        The column of ``real_table`` reported per condition.

    Returns
    -------
    dict
        As :func:`train_test_by_condition`; ``predictions['row']`` is the
        index of ``real_table``.

    Raises
    ------
    DataFormatError
        If the tables differ in feature columns or lack ``label``.
    ParameterError
        If the label is numeric in one table and text in the other.

    Warns
    -----
    UserWarning
        For classes present in only one domain; when recording ids of the
        two tables collide (they are prefixed with the domain so that the
        leak check tells them apart).
    """
    from ..transfer import combine_tables

    _check_table(sim_table, label, by, "sim_table")
    _check_table(real_table, label, by, "real_table")
    table = combine_tables({"sim": sim_table, "real": real_table}, label=label)
    is_real = (table["domain"] == "real").to_numpy()
    train_idx, test_idx = np.flatnonzero(~is_real), np.flatnonzero(is_real)
    model, y_true, y_pred = _run_split(table, train_idx, test_idx, make_pipeline, label=label, by=by,
                                       what="sim_to_real_eval")
    res = _single_split_result(table, train_idx, test_idx, model, y_true, y_pred, table[by].to_numpy()[test_idx])
    res["predictions"]["row"] = real_table.index.to_numpy()
    return res


def _cv_impossible(table, single, why):
    """The result of a cross-validation that cannot run, with the reason said once."""
    summary = f"cross-validation by recording impossible: {why}; no cross-validated accuracy"
    warn_external(f"cross_validate_by_recording: {summary}.", UserWarning)
    return {"folds": pd.DataFrame(), "overall": None, "predictions": None, "n_splits": 0, "n_scored": 0,
            "n_rows": len(table), "single_recording_classes": single, "missing_classes": [], "summary": summary}


def cross_validate_by_recording(table: pd.DataFrame, make_pipeline: Any, *, n_splits: int = 5, label: str = "severity",
                                by: str = "condition",
                                random_state: int | np.random.Generator | None = None) -> dict[str, Any]:
    """K-fold cross-validation by recording, stratified by class, that says when a fold cannot test a class.

    Whole recordings form the folds (:func:`gearpipe.io.group_kfold` with
    ``stratify=label``, a :class:`~sklearn.model_selection.StratifiedGroupKFold`).
    A class whose recordings all sit in one fold's test part is absent from
    that fold's training part, so the model cannot predict it there: its
    test windows are left out of the score (and counted), the fold is
    flagged in ``folds['missing_classes']``, and a fold with nothing left
    to score is skipped. When no class has two recordings, every fold
    would test classes its training part lacks: no fold is run and the
    result says that cross-validation by recording is impossible, instead
    of an accuracy of 0.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with ``label``, ``by`` and ``recording_id`` columns;
        each recording holds one label.
    make_pipeline : estimator or callable
        As in :func:`leave_one_condition_out_eval`.
    n_splits : int, default=5
        Number of folds asked for; at most the number of recordings and the
        number of windows of the smallest class are used.
    label : str, default='severity'
        The class column.
    by : str, default='condition'
        The column reported per condition in ``overall``.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the fold assignment.

    Returns
    -------
    dict
        ``'folds'``: DataFrame, one row per fold, with ``fold``,
        ``n_train``, ``n_test``, ``n_train_recordings``,
        ``n_test_recordings``, ``missing_classes`` (test classes the
        training part lacks), ``n_scored``, ``accuracy`` and ``macro_f1``
        (NaN for a skipped fold); ``'overall'``: :func:`evaluate_predictions`
        of the scored windows pooled (None when nothing could be scored);
        ``'predictions'``: DataFrame of ``fold``, ``row`` (the index of
        ``table``), ``y_true``, ``y_pred`` (None likewise); ``'n_splits'`` (0 when impossible),
        ``'n_scored'`` and ``'n_rows'`` (windows scored, and in the table);
        ``'single_recording_classes'`` and ``'missing_classes'`` (lists);
        ``'summary'``: one line for people.

    Raises
    ------
    ParameterError
        If a recording holds several labels, or ``n_splits`` is below 2.
    DataFormatError
        If a needed column is missing.

    Warns
    -----
    UserWarning
        When cross-validation by recording is impossible, and when folds
        lack a test class in their training part (naming the classes and
        the windows left out).

    See Also
    --------
    leave_one_condition_out_eval : hold out whole operating conditions instead.
    """
    from ..io import group_kfold
    from ..transfer import fit_pipeline

    _check_table(table, label, by)
    n_splits = ensure_int("n_splits", n_splits, minimum=2)
    y = table[label].to_numpy()
    where = table[by].to_numpy()
    rec = table["recording_id"].astype(str).to_numpy()
    per_class = pd.Series(rec).groupby(y).nunique()
    single = sorted(per_class.index[per_class < 2].tolist(), key=str)
    n_rec = int(np.unique(rec).size)
    if (per_class < 2).all():
        return _cv_impossible(
            table, single,
            f"every class of {label!r} has a single recording ({n_rec} recording(s) for {per_class.size} "
            f"class(es)), so each fold would test a class that its training part lacks; test on other "
            f"recordings or conditions instead (e.g. gearpipe evaluate)")
    k = min(n_splits, n_rec, int(pd.Series(y).value_counts().min()))
    if k < 2:
        return _cv_impossible(table, single, f"the smallest class of {label!r} has a single window")
    folds, preds, scored_where = [], [], []
    for i, (train_idx, test_idx) in enumerate(group_kfold(table, k, stratify=y, shuffle=True,
                                                          random_state=random_state)):
        trained = pd.unique(y[train_idx])
        missing = sorted(set(pd.unique(y[test_idx]).tolist()) - set(trained.tolist()), key=str)
        # a training part of one class fits no classifier: the whole fold is skipped
        scored = test_idx[np.isin(y[test_idx], trained)] if trained.size >= 2 else test_idx[:0]
        row = {"fold": i, "n_train": len(train_idx), "n_test": len(test_idx),
               "n_train_recordings": int(np.unique(rec[train_idx]).size),
               "n_test_recordings": int(np.unique(rec[test_idx]).size),
               "missing_classes": missing, "n_scored": len(scored),
               "accuracy": float("nan"), "macro_f1": float("nan")}
        if len(scored):
            model = fit_pipeline(_new_model(make_pipeline), table.iloc[train_idx], label=label)
            y_pred = np.asarray(model.predict(table.iloc[scored]))
            m = evaluate_predictions(y[scored], y_pred)
            row.update(accuracy=m["accuracy"], macro_f1=m["macro_f1"])
            preds.append(_predictions(table, scored, y[scored], y_pred, fold=i))
            scored_where.append(where[scored])
        folds.append(row)
    folds = pd.DataFrame(folds)
    flagged = folds[folds["missing_classes"].map(len) > 0]
    missing_all = sorted({c for m in flagged["missing_classes"] for c in m}, key=str)
    n_scored = int(folds["n_scored"].sum())
    overall = predictions = None
    if preds:
        predictions = pd.concat(preds, ignore_index=True)
        overall = evaluate_predictions(predictions["y_true"].to_numpy(), predictions["y_pred"].to_numpy(),
                                       conditions=np.concatenate(scored_where))
    n_skipped = int((folds["n_scored"] == 0).sum())
    if overall is None:
        summary = f"cross-validation by recording ({k} folds) gave no score"
    else:
        summary = (f"cross-validated by recording ({k} folds): accuracy {overall['accuracy']:.3f}, "
                   f"macro-F1 {overall['macro_f1']:.3f}")
    if len(flagged) or n_skipped:
        note = (f"in {len(flagged)} of {k} folds the training part lacks test class(es) {missing_all} of "
                f"{label!r}" + (f" (class(es) {single} have a single recording)" if single else "")
                + (f", and {n_skipped} fold(s) could not be scored at all (nothing left to test, or a "
                   f"training part of a single class)" if n_skipped else "")
                + f"; {len(table) - n_scored} test windows are not scored, so the score covers {n_scored} of "
                f"{len(table)} windows")
        summary += f" [{note}]"
        warn_external(f"cross_validate_by_recording: {note}.", UserWarning)
    return {"folds": folds, "overall": overall, "predictions": predictions, "n_splits": k, "n_scored": n_scored,
            "n_rows": len(table), "single_recording_classes": single, "missing_classes": missing_all,
            "summary": summary}
