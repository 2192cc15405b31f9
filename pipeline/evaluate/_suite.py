"""Cross-condition tasks: train on some operating conditions, score on others, with healthy references.

Every task splits whole conditions (so whole recordings). Deployment at a
new condition starts from healthy recordings made there, so each task sets
aside ``n_reference`` healthy recordings per test condition as references:
they are flagged in the ``reference`` column (the 'reference' correction
reads them), and they are left out of the score of every configuration,
so all configurations are scored on the same windows.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import ParameterError
from ._metrics import evaluate_predictions, recording_verdicts
from ._protocols import _new_model

__all__ = ["condition_parts", "reference_mask", "score_task", "condition_tasks"]


def condition_parts(table: pd.DataFrame, column: str = "condition") -> pd.DataFrame:
    """Split generator condition labels ('speed20hz_load30') into a speed part and a load part.

    Parameters
    ----------
    table : pandas.DataFrame
        A table with the condition column.
    column : str, default='condition'
        The condition column.

    Returns
    -------
    pandas.DataFrame
        Columns ``speed_part`` and ``load_part``, index of ``table``; a missing
        part is 'all' (e.g. 'load50' has no speed part).
    """
    parts = table[column].astype(str).str.split("_")
    speed = parts.map(lambda p: next((q for q in p if not q.startswith("load")), "all"))
    load = parts.map(lambda p: next((q for q in p if q.startswith("load")), "all"))
    return pd.DataFrame({"speed_part": speed, "load_part": load}, index=table.index)


def reference_mask(table: pd.DataFrame, test_rows: ArrayLike, *, by: str = "condition", label: str = "severity",
                   healthy: int | str = 0, n_reference: int = 1, random_state: int = 0) -> np.ndarray:
    """Rows of ``n_reference`` healthy recordings per ``by`` value among ``test_rows``.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with ``recording_id``, ``by`` and ``label`` columns.
    test_rows : array_like of bool, shape (n_rows,)
        The test rows of a task.
    by : str, default='condition'
        One set of references per value of this column.
    label : str, default='severity'
        The class column.
    healthy : int or str, default=0
        The healthy class.
    n_reference : int, default=1
        Healthy recordings set aside per condition.
    random_state : int, default=0
        Seed of the choice of recordings.

    Returns
    -------
    ndarray of bool, shape (n_rows,)
        The reference rows. A condition with fewer than ``n_reference + 1``
        healthy recordings keeps one out of the references, so healthy
        windows remain to be scored (with a single one, it gives none).
    """
    rng = np.random.default_rng(random_state)
    test_rows = np.asarray(test_rows, bool)
    mask = np.zeros(len(table), bool)
    if n_reference < 1:
        return mask
    rec = table["recording_id"].astype(str).to_numpy()
    cond = table[by].astype(str).to_numpy()
    healthy_rows = test_rows & (table[label].to_numpy() == healthy)
    for c in np.unique(cond[test_rows]):
        recs = np.unique(rec[healthy_rows & (cond == c)])
        take = min(n_reference, len(recs) - 1)
        if take < 1:
            continue
        chosen = rng.choice(recs, size=take, replace=False)
        mask |= healthy_rows & (cond == c) & np.isin(rec, chosen)
    return mask


def score_task(table: pd.DataFrame, train_rows: ArrayLike, test_rows: ArrayLike, make_pipeline: Any, *,
               label: str = "severity", reference: ArrayLike | None = None,
               fit_params: dict[str, Any] | Callable[..., Any] | None = None) -> dict[str, Any]:
    """Fit on ``train_rows``, score on ``test_rows`` outside ``reference``.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with ``recording_id`` and ``label``.
    train_rows, test_rows : array_like of bool, shape (n_rows,)
        The two sides; no recording may have rows on both (checked).
    make_pipeline : estimator or callable
        An estimator (cloned) or a callable returning a fresh one.
    label : str, default='severity'
        The class column.
    reference : array_like of bool or None, default=None
        Healthy reference rows (:func:`reference_mask`), written to the
        table's ``reference`` column for the pipeline to read and left out of
        the score.
    fit_params : dict, callable or None, default=None
        Keyword arguments of ``fit``, or ``fit_params(model, train_table)`` returning them.

    Returns
    -------
    dict
        ``accuracy`` and ``macro_f1`` of the windows; ``recording_accuracy``,
        the share of scored recordings whose verdict (:func:`recording_verdicts`,
        the class of most windows) is right; ``n_train``, ``n_test`` (scored
        rows), ``n_test_recordings``.

    Raises
    ------
    ParameterError
        If a recording is on both sides or no test row remains outside the references.
    """
    from ..io import check_recording_split

    train_rows, test_rows = np.asarray(train_rows, bool), np.asarray(test_rows, bool)
    reference = np.zeros(len(table), bool) if reference is None else np.asarray(reference, bool)
    table = table.assign(reference=reference)
    check_recording_split(table, np.flatnonzero(train_rows), np.flatnonzero(test_rows))
    scored = test_rows & ~reference
    if not scored.any():
        raise ParameterError("score_task: no test rows remain outside the reference recordings.")
    model = _new_model(make_pipeline)
    params = fit_params(model, table[train_rows]) if callable(fit_params) else (fit_params or {})
    model.fit(table[train_rows], table.loc[train_rows, label].to_numpy(), **params)
    # the reference rows ride along so that the correction sees them; only the others are scored
    pred = np.asarray(model.predict(table[test_rows]))
    keep = scored[test_rows]
    truth = table.loc[scored, label].to_numpy()
    res = evaluate_predictions(truth, pred[keep])
    # one verdict per recording, as predict gives it (a recording's windows share its class)
    ids = table.loc[scored, "recording_id"].to_numpy()
    verdicts = recording_verdicts(pred[keep], ids)
    truth_of = recording_verdicts(truth, ids)["verdict"]  # the same recordings, in the same order
    by_recording = float(np.mean(verdicts["verdict"].to_numpy() == truth_of.to_numpy()))
    return {"accuracy": res["accuracy"], "macro_f1": res["macro_f1"], "recording_accuracy": by_recording,
            "n_train": int(train_rows.sum()), "n_test": int(scored.sum()), "n_test_recordings": len(verdicts)}


def condition_tasks(table: pd.DataFrame, *, speed: bool = True, load: bool = True,
                    single_from: Sequence[str] | None = (),
                    column: str = "condition") -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """The cross-condition tasks of a table with generator-style condition labels.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table with the condition column.
    speed, load : bool, default=True
        Leave each speed part, each load part out ('speed out: speed20hz').
    single_from : sequence of str or None, default=()
        Train on each of these conditions alone and test on each other one
        ('one condition: A -> B'); None: every condition.
    column : str, default='condition'
        The condition column.

    Returns
    -------
    generator of (str, ndarray of bool, ndarray of bool)
        ``(name, train_rows, test_rows)`` for the tasks the conditions allow.
    """
    parts = condition_parts(table, column)
    cond = table[column].astype(str).to_numpy()
    for key, what, on in (("speed_part", "speed out", speed), ("load_part", "load out", load)):
        values = np.unique(parts[key])
        if not on or len(values) < 2:
            continue
        for v in values:
            test = (parts[key] == v).to_numpy()
            yield f"{what}: {v}", ~test, test
    conds = np.unique(cond)
    for a in conds if single_from is None else [str(c) for c in single_from]:
        if a not in conds:
            raise ParameterError(f"condition_tasks: single_from value {a!r} is not a condition; have {list(conds)}.")
        else:
            for b in conds:
                if a != b:
                    yield f"one condition: {a} -> {b}", cond == a, cond == b
