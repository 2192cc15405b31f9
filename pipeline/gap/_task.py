"""Task gap: a classifier trained on simulation, tested on held-out simulation and on recordings.

:func:`check_compatible` checks that a simulated and a recorded feature table
can be compared at all (shared classes, shared operating conditions, the same
sampling rate) and warns when a (condition, class) group is too small for a
test to have power. :func:`task_gap` trains on simulated recordings (split by
recording, so no recording has windows on both sides), and reports the drop in
accuracy from held-out simulated recordings to the recorded table.
"""
from __future__ import annotations

from typing import NamedTuple
from typing import Any

import numpy as np
import pandas as pd

from .._validation import (
    DataFormatError,
    ParameterError,
    check_fs,
    ensure_int,
    validate_type,
)
from ..features._warnings import warn_external

__all__ = ["Compatibility", "check_compatible", "task_gap"]


class Compatibility(NamedTuple):
    """Result of :func:`check_compatible`: the classes and conditions both tables hold (sorted).

    Attributes
    ----------
    classes : list
        Class labels present in both tables.
    conditions : list
        Operating conditions present in both tables.
    """

    classes: list
    conditions: list


def _sorted(values):
    values = list(values)
    try:
        return sorted(values)
    except TypeError:
        return sorted(values, key=str)


def _check_columns(table, name, columns):
    validate_type(name, table, pd.DataFrame)
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise DataFormatError(
            f"{name!r} lacks the column(s) {missing}; it has {list(table.columns)[:30]}. "
            "Pass the right column names with 'label=' and 'condition='."
        )
    if len(table) == 0:
        raise ParameterError(f"{name!r} is empty (0 rows).")


def _shared(sim_values, real_values, what, param):
    s, r = set(pd.unique(sim_values).tolist()), set(pd.unique(real_values).tolist())
    shared = s & r
    if not shared:
        hint = ""
        if {str(v) for v in s} & {str(v) for v in r}:
            hint = " Some values match as text: the two tables store the column with different types; convert one."
        raise ParameterError(
            f"The simulated and the recorded tables share no {what} (column {param!r}): "
            f"simulated has {_sorted(s)}, recorded has {_sorted(r)}. "
            f"Simulate the {what} of the recording, or relabel one table so that they match.{hint}"
        )
    return _sorted(shared)


def check_compatible(sim_table: pd.DataFrame, real_table: pd.DataFrame, *, label: str = "severity",
                     condition: str = "condition", fs_sim: float | None = None, fs_real: float | None = None,
                     min_per_group: int = 10) -> Compatibility:
    """Check that a simulated and a recorded feature table can be compared.

    Parameters
    ----------
    sim_table, real_table : pandas.DataFrame
        Feature tables of the simulated and of the recorded domain, with the
        ``label`` and ``condition`` columns.
    label : str, default='severity'
        The class column.
    condition : str, default='condition'
        The operating-condition column.
    fs_sim, fs_real : float or None, default=None
        Sampling rates in Hz of the two datasets; None when unknown.
    min_per_group : int, default=10
        Fewest samples per (condition, class) group and side below which the
        low statistical power is reported.

    Returns
    -------
    Compatibility
        Named tuple ``(classes, conditions)``: the sorted values of ``label``
        and of ``condition`` present in both tables.

    Raises
    ------
    ParameterError
        If the tables share no class or no condition (the message lists both
        sides' values), if both sampling rates are known and differ, or if a
        table is empty.
    DataFormatError
        If a table lacks the ``label`` or ``condition`` column.

    Warns
    -----
    UserWarning
        When exactly one sampling rate is known (the comparison can only be
        made in orders), and when a (condition, class) group present in both
        tables has fewer than ``min_per_group`` samples on a side (low
        statistical power), with the counts.

    Examples
    --------
    >>> import pandas as pd
    >>> sim = pd.DataFrame({"severity": [0, 1] * 10, "condition": ["a"] * 20})
    >>> real = pd.DataFrame({"severity": [0, 1, 2] * 10, "condition": ["a", "b"] * 15})
    >>> check_compatible(sim, real, min_per_group=5)
    Compatibility(classes=[0, 1], conditions=['a'])
    """
    _check_columns(sim_table, "sim_table", (label, condition))
    _check_columns(real_table, "real_table", (label, condition))
    min_per_group = ensure_int("min_per_group", min_per_group, minimum=1)
    fs_sim = check_fs(fs_sim, name="fs_sim", required=False)
    fs_real = check_fs(fs_real, name="fs_real", required=False)

    classes = _shared(sim_table[label], real_table[label], "class", label)
    conditions = _shared(sim_table[condition], real_table[condition], "operating condition", condition)

    if fs_sim is not None and fs_real is not None:
        if not np.isclose(fs_sim, fs_real, rtol=1e-9, atol=0.0):
            raise ParameterError(
                f"The sampling rates differ: fs_sim={fs_sim:g} Hz, fs_real={fs_real:g} Hz. Resample one "
                "dataset to the other's rate, or compare in the order domain (pass fs_sim=None, fs_real=None)."
            )
    elif (fs_sim is None) != (fs_real is None):
        known, unknown = ("fs_sim", "fs_real") if fs_real is None else ("fs_real", "fs_sim")
        value = fs_sim if fs_real is None else fs_real
        warn_external(
            f"Only {known}={value:g} Hz is known ({unknown} is None): the sampling rates cannot be compared, "
            "so the comparison will be in orders only (no frequency-domain measures).",
            UserWarning,
        )

    def counts(table):
        keep = table[label].isin(classes) & table[condition].isin(conditions)
        return table.loc[keep].groupby([condition, label]).size()

    cs, cr = counts(sim_table), counts(real_table)
    both = cs.index.intersection(cr.index)
    small = [(g, int(cs[g]), int(cr[g])) for g in both if min(cs[g], cr[g]) < min_per_group]
    if small:
        listed = "; ".join(f"{condition}={g[0]!r}, {label}={g[1]!r}: {ns} simulated / {nr} recorded"
                           for g, ns, nr in small[:5])
        more = f" and {len(small) - 5} more" if len(small) > 5 else ""
        warn_external(
            f"{len(small)} of the {len(both)} (condition, class) groups shared by both tables have fewer than "
            f"min_per_group={min_per_group} samples on a side ({listed}{more}): tests on these groups have low "
            "statistical power; a small gap there does not show the datasets match.",
            UserWarning,
        )
    return Compatibility(classes, conditions)


def _per_class(y_true, y_pred, classes, label):
    rows = {}
    for c in classes:
        m = y_true == c
        rows[c] = {"n": int(m.sum()), "accuracy": float(np.mean(y_pred[m] == c)) if m.any() else float("nan")}
    out = pd.DataFrame.from_dict(rows, orient="index", columns=["n", "accuracy"])
    out.index.name = label
    return out


def task_gap(sim_table: pd.DataFrame, real_table: pd.DataFrame, make_pipeline: Any, *, label: str = "severity",
             condition: str = "condition", test_size: float | int = 0.3,
             random_state: int | np.random.Generator | None = 0, fs_sim: float | None = None,
             fs_real: float | None = None, min_per_group: int = 10) -> dict[str, Any]:
    """Accuracy of a classifier trained on simulation: on held-out simulated recordings versus on recordings.

    Parameters
    ----------
    sim_table, real_table : pandas.DataFrame
        Feature tables (same feature columns) of the simulated and of the
        recorded domain, with ``label``, ``condition`` and (simulated)
        ``recording_id`` columns.
    make_pipeline : estimator or callable
        An unfitted estimator on feature tables (cloned) or a factory
        returning one, e.g. ``lambda: make_severity_pipeline('elm', random_state=0)``.
    label : str, default='severity'
        The class column.
    condition : str, default='condition'
        The operating-condition column; gives the per-condition accuracy.
    test_size : float or int, default=0.3
        Fraction or number of simulated *recordings* held out for the
        simulated test (:func:`gearpipe.io.split_by_recording`, stratified
        by ``label``).
    random_state : None, int or numpy.random.Generator, default=0
        Seed of the simulated split (the classifier's seed is set by
        ``make_pipeline``).
    fs_sim, fs_real : float or None, default=None
        Sampling rates in Hz, passed to :func:`check_compatible`.
    min_per_group : int, default=10
        Passed to :func:`check_compatible`.

    Returns
    -------
    dict
        ``'sim_accuracy'``, ``'real_accuracy'``: accuracy on the held-out
        simulated rows and on the recorded rows; ``'gap'``: sim_accuracy -
        real_accuracy (positive when the recordings are harder);
        ``'sim_macro_f1'``, ``'real_macro_f1'``; ``'per_class'``: DataFrame
        indexed by class with ``n`` and ``accuracy`` (recall) on the recorded
        side; ``'per_condition'``: DataFrame indexed by condition with ``n``,
        ``accuracy`` and ``macro_f1`` on the recorded side; ``'classes'``,
        ``'conditions'``: the shared values (:func:`check_compatible`);
        ``'n_sim_train'``, ``'n_sim_test'``, ``'n_real'``: rows used;
        ``'sim_train_recordings'``, ``'sim_test_recordings'``: the simulated
        recording ids on each side of the split.

    Raises
    ------
    ParameterError
        As :func:`check_compatible`; or when the simulated table cannot be
        split by recording (too few recordings per class).
    DataFormatError
        If a needed column is missing.

    Warns
    -----
    UserWarning
        As :func:`check_compatible`; when rows of classes present in only one
        table are dropped (with the counts).

    See Also
    --------
    gearpipe.evaluate.sim_to_real_eval : train on all the simulation, test on the recordings.
    """
    from ..evaluate import evaluate_predictions
    from ..evaluate._protocols import _new_model
    from ..io import check_recording_split, split_by_recording
    from ..transfer import fit_pipeline

    _check_columns(sim_table, "sim_table", (label, condition, "recording_id"))
    classes, conditions = check_compatible(sim_table, real_table, label=label, condition=condition,
                                           fs_sim=fs_sim, fs_real=fs_real, min_per_group=min_per_group)
    ks, kr = sim_table[label].isin(classes), real_table[label].isin(classes)
    if not (ks.all() and kr.all()):
        only_s = _sorted(set(pd.unique(sim_table.loc[~ks, label]).tolist()))
        only_r = _sorted(set(pd.unique(real_table.loc[~kr, label]).tolist()))
        warn_external(
            f"task_gap: only the {len(classes)} shared classes {classes} are used; dropped "
            f"{int((~ks).sum())} simulated rows of class(es) {only_s} and {int((~kr).sum())} recorded rows of "
            f"class(es) {only_r} that the other table lacks.",
            UserWarning,
        )
    sim = sim_table.loc[ks.to_numpy()].reset_index(drop=True)
    real = real_table.loc[kr.to_numpy()]

    train_idx, test_idx = split_by_recording(sim, test_size=test_size, random_state=random_state, stratify=label)
    check_recording_split(sim, train_idx, test_idx)
    train, test = sim.iloc[train_idx], sim.iloc[test_idx]
    model = fit_pipeline(_new_model(make_pipeline), train, label=label)

    ys, ps = test[label].to_numpy(), np.asarray(model.predict(test))
    yr, pr = real[label].to_numpy(), np.asarray(model.predict(real))
    ev_sim = evaluate_predictions(ys, ps, labels=classes)
    ev_real = evaluate_predictions(yr, pr, conditions=real[condition].to_numpy(), labels=classes)
    rec = sim["recording_id"].astype(str).to_numpy()
    return {
        "sim_accuracy": ev_sim["accuracy"],
        "real_accuracy": ev_real["accuracy"],
        "gap": ev_sim["accuracy"] - ev_real["accuracy"],
        "sim_macro_f1": ev_sim["macro_f1"],
        "real_macro_f1": ev_real["macro_f1"],
        "per_class": _per_class(yr, pr, classes, label),
        "per_condition": ev_real["per_condition"],
        "classes": classes,
        "conditions": conditions,
        "n_sim_train": len(train),
        "n_sim_test": len(test),
        "n_real": len(real),
        "sim_train_recordings": _sorted(set(rec[train_idx])),
        "sim_test_recordings": _sorted(set(rec[test_idx])),
    }
