"""Transfer curves: target accuracy against the number k of labelled target samples per class."""
from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import clone

from .._validation import DataFormatError, ParameterError, check_option, ensure_int, validate_type
from ..features._warnings import OutOfRangeWarning, warn_external
from ._adapt import (
    ADAPT_METHODS,
    TARGET_SPLITS,
    UNSUPERVISED_METHODS,
    adapt,
    few_shot_capacity,
    few_shot_split,
    fit_pipeline,
)
from ._domains import select_mask

__all__ = ["transfer_curve", "summarise_curve", "plot_transfer_curve", "DEFAULT_METHODS", "CURVE_COLUMNS"]

#: Methods run by :func:`transfer_curve` when ``methods=None``, per classifier.
DEFAULT_METHODS = {
    "elm": ("source_only", "target_only", "pooled", "elm_update", "coral"),
    "mlp": ("source_only", "target_only", "pooled", "fine_tune_all", "fine_tune_head", "coral"),
}
_GENERIC_METHODS = ("source_only", "target_only", "pooled", "coral", "mmd")
_NEEDS = {"elm_update": "elm", "fine_tune_all": "mlp", "fine_tune_head": "mlp"}
#: Columns of the table returned by :func:`transfer_curve`.
CURVE_COLUMNS = ("method", "k", "seed", "target_condition", "accuracy", "macro_f1", "n_adapt", "n_test",
                 "n_unlabelled", "n_source", "classifier")
_ALL = "all"


def _mask(table, spec, name):
    if spec is None:
        return None
    if not (callable(spec) or isinstance(spec, dict)):
        raise TypeError(
            f"{name!r} must be None, a dict of column filters (e.g. {{'domain': 'sim'}}) or a callable "
            f"table -> boolean mask, got {type(spec).__name__}."
        )
    try:
        return select_mask(table, spec)
    except ParameterError as err:
        raise ParameterError(f"The {name} filter: {err}") from None


class _Collected:
    """Warnings raised inside the loops, re-issued once per distinct kind at the end."""

    def __init__(self):
        self.seen = {}

    def add(self, records):
        for w in records:
            if issubclass(w.category, OutOfRangeWarning):
                continue  # expected: target conditions lie outside the source range, that is the point
            key = (w.category, str(w.message)[:80])
            count, msg = self.seen.get(key, (0, str(w.message)))
            self.seen[key] = (count + 1, msg)

    def emit(self):
        for (category, _), (count, msg) in self.seen.items():
            times = f" (raised {count} times in the curve; first shown)" if count > 1 else ""
            warn_external(f"transfer_curve: {msg}{times}", category)


def _check_methods(methods, classifier):
    name = classifier if isinstance(classifier, str) else None
    if methods is None:
        return list(DEFAULT_METHODS.get(name, _GENERIC_METHODS))
    if isinstance(methods, str):
        methods = [methods]
    methods = list(methods)
    if not methods:
        raise ParameterError("'methods' is empty; name at least one of " + ", ".join(ADAPT_METHODS) + ".")
    for m in methods:
        validate_type("methods", m, str)
        check_option("methods", m, ADAPT_METHODS)
        need = _NEEDS.get(m)
        if need is not None and name is not None and name != need:
            raise ParameterError(
                f"Method {m!r} needs classifier={need!r}, but classifier={name!r}. Drop the method or change "
                "the classifier."
            )
    if len(set(methods)) != len(methods):
        raise ParameterError(f"'methods' lists a method twice: {methods}.")
    return methods


def _check_ks(ks):
    if np.ndim(ks) == 0:
        ks = [ks]
    ks = [ensure_int("ks", k, minimum=0) for k in ks]
    if not ks:
        raise ParameterError("'ks' is empty; give at least one number of samples per class, e.g. (0, 1, 5).")
    if len(set(ks)) != len(ks):
        raise ParameterError(f"'ks' lists a value twice: {ks}.")
    return sorted(ks)


def _seed_pair(seed):
    ss = np.random.SeedSequence(seed)
    a, b = ss.generate_state(2)
    return int(a) % (2**31 - 1), int(b) % (2**31 - 1)


def _targets(table, by, source_mask, target_mask, target_conditions):
    in_target = pd.unique(table.loc[target_mask, by]).tolist()
    if not in_target:
        raise ParameterError("The target filter selects no rows; the target set is empty.")
    if target_conditions is not None:
        values = [target_conditions] if isinstance(target_conditions, (str, bytes)) or np.ndim(
            target_conditions) == 0 else list(target_conditions)
        if not values:
            raise ParameterError("'target_conditions' is empty; name at least one condition, or pass None.")
        for v in values:
            if v not in in_target:
                check_option(f"target_conditions (values of {by!r} in the target set)", v, in_target)
        return values
    if source_mask is None:
        if len(in_target) < 2 and target_mask.all():
            raise ParameterError(
                f"Leave-one-condition-out needs at least 2 values of {by!r}, got {in_target}; pass a source filter."
            )
        return in_target
    in_source = set(pd.unique(table.loc[source_mask, by]).tolist())
    new = [v for v in in_target if v not in in_source]
    return new if new else [_ALL]


def _feasible_ks(table, ks, targets, target_mask, cond, label, split, gap, pool_size):
    """The ks every target can serve, those dropped (with one warning), and the smallest target capacity."""
    caps = {}
    for tc in targets:
        tgt = target_mask if tc == _ALL else target_mask & (cond == tc)
        caps[tc] = few_shot_capacity(table.loc[tgt], label=label, split=split, gap=gap)
    capacity = min(caps.values())
    if pool_size is not None:
        return ks, [], capacity  # an explicit pool: few_shot_split names what does not fit
    keep = [k for k in ks if k <= capacity]
    dropped = [k for k in ks if k > capacity]
    if dropped:
        worst = min(caps, key=caps.get)
        hint = (" (one recording per class: try split='within-recording')"
                if split == "recording" and capacity == 0 else "")
        if not keep:
            raise ParameterError(
                f"transfer_curve: no k of {ks} fits: the target {worst!r} can spare at most {capacity} labelled "
                f"window(s) per class while keeping test data{hint}. Give smaller ks, e.g. 0.")
        warn_external(
            f"transfer_curve: k = {dropped} dropped: the target {worst!r} can spare at most {capacity} labelled "
            f"window(s) per class while keeping test data ({split} split){hint}; running k = {keep}.",
            UserWarning)
    return keep, dropped, capacity


def transfer_curve(table: pd.DataFrame, *, source: dict[str, Any] | Callable[..., Any] | None = None,
                   target: dict[str, Any] | Callable[..., Any] | None = None, ks: Sequence[int] = (0, 1, 5, 10, 20),
                   methods: Sequence[str] | None = None, classifier: str | Any = "elm",
                   seeds: Sequence[int] = (0, 1, 2), target_conditions: Sequence[Any] | None = None,
                   by: str = "condition", label: str = "severity", pool_size: int | None = None,
                   pipeline_params: dict[str, Any] | None = None, method_options: dict[str, Any] | None = None,
                   progress: bool = False, split: str = "recording", gap: int = 1) -> pd.DataFrame:
    """Target accuracy against the number k of labelled target samples per class, per method.

    For every target condition and seed: the source pipeline
    (:func:`gearpipe.models.make_severity_pipeline`) is fitted on the source
    rows; the target rows are split once by :func:`few_shot_split` with an
    adaptation pool big enough for the largest k (so the test recordings
    are the same for every k and method, and the adaptation sets are
    nested); then every method of :func:`adapt` is run for every k and
    scored on the test windows.

    Parameters
    ----------
    table : pandas.DataFrame
        Feature table (e.g. :func:`combine_tables` of several domains).
    source : dict, callable or None, default=None
        Filter of the source rows (see :func:`select_mask`), e.g.
        ``{'domain': 'sim'}``. None: every row whose ``by`` differs from
        the current target condition (leave-one-condition-out; with a
        target filter, rows of other domains at that condition are left out
        too). Rows of the current target never enter the source.
    target : dict, callable or None, default=None
        Filter of the target rows, e.g. ``{'domain': 'real'}``; None: every row.
    ks : sequence of int, default=(0, 1, 5, 10, 20)
        Labelled target samples per class.
    methods : sequence of str or None, default=None
        Methods of :func:`adapt`; None: :data:`DEFAULT_METHODS` of the
        classifier.
    classifier : {'elm', 'mlp', 'logreg', 'svm', 'rf'} or estimator, default='elm'
        The classifier of the pipeline.
    seeds : sequence of int, default=(0, 1, 2)
        One run per seed: the seed draws the classifier's random state and
        the target split.
    target_conditions : sequence or None, default=None
        Values of ``by`` in the target set, each a target of its own. None:
        with ``source=None`` every value of the target set in turn; with a
        source filter, every value of the target set that does not occur in
        the source, or, if there is none (e.g. simulation to recording at
        the same conditions), the whole target set as one target ('all').
    by : str, default='condition'
        The column naming the condition ('condition', 'speed_hz', 'load').
    label : str, default='severity'
        The class column.
    pool_size : int or None, default=None
        Adaptation pool per class (:func:`few_shot_split`); None: ``max(ks)``,
        or 1 when all ks are 0 (so that 'coral' and 'mmd' have target
        windows to learn from).
    pipeline_params : dict or None, default=None
        More arguments of :func:`gearpipe.models.make_severity_pipeline`
        (``projection``, ``conditions``, ``classifier_params``, ...).
    method_options : dict or None, default=None
        Method name to a dict of options of :func:`adapt`, e.g.
        ``{'elm_update': {'lam': 10.0}, 'fine_tune_all': {'epochs': 100}}``.
    progress : bool, default=False
        Show a progress bar (tqdm) over target conditions and seeds.
    split : {'recording', 'within-recording'}, default='recording'
        How the target set is split into adaptation pool and test windows
        (:func:`few_shot_split`): whole recordings apart, or, looser, every
        recording split in time with a gap (for one recording per class
        and condition).
    gap : int, default=1
        Windows left out between pool and test ('within-recording').

    Returns
    -------
    curve : pandas.DataFrame
        One row per (method, k, seed, target_condition), columns
        :data:`CURVE_COLUMNS`: ``accuracy`` and ``macro_f1`` on the test
        windows; ``n_adapt`` labelled target samples used (0 for
        'source_only' and the unsupervised methods); ``n_test`` test
        windows; ``n_unlabelled`` unlabelled target windows used ('coral',
        'mmd'); ``n_source`` source rows. 'target_only' and 'pooled' at
        k = 0 have no model: NaN scores. 'fine_tune_*' and 'elm_update' at
        k = 0 are the source model. The unsupervised methods and
        'source_only' do not depend on k; they are fitted once per seed and
        target and repeated on every k, as flat reference lines.
        Values of ``ks`` larger than the smallest target pool (see
        :func:`few_shot_capacity`) are dropped with one warning naming
        them; ``curve.attrs['dropped_ks']`` lists them.

    Raises
    ------
    ParameterError
        For an unknown method or one that does not fit the classifier,
        repeated ks, an empty target set, source and target sharing a
        recording, and the errors of :func:`few_shot_split` (a class of the
        source missing from the target, too few target samples for max(ks)).

    Notes
    -----
    The out-of-range warnings of the scalers are silenced inside the loop:
    new conditions outside the source range are what a transfer curve is
    about. Other warnings are issued once, at the end, with their count.

    See Also
    --------
    summarise_curve, plot_transfer_curve, few_shot_split, adapt

    Examples
    --------
    Leave one condition out on the paper's demonstration signals:

    >>> from gearpipe.simulate import demo_signals
    >>> from gearpipe.features import extract_features
    >>> table = extract_features(demo_signals(n_sets=12), method="wpt", progress=False)
    >>> curve = transfer_curve(table, ks=(0, 5), methods=("source_only", "elm_update"), seeds=(0,))
    >>> curve.shape, sorted(curve.target_condition.unique())
    ((16, 11), ['f20hz', 'f40hz', 'f60hz', 'f80hz'])
    """
    from ..evaluate import evaluate_predictions
    from ..models import make_severity_pipeline

    validate_type("table", table, pd.DataFrame)
    for col in (by, label, "recording_id"):
        if col not in table.columns:
            raise DataFormatError(f"transfer_curve: the table lacks the column {col!r}.")
    ks = _check_ks(ks)
    methods = _check_methods(methods, classifier)
    seeds = [ensure_int("seeds", s, minimum=0) for s in ([seeds] if np.ndim(seeds) == 0 else seeds)]
    if not seeds:
        raise ParameterError("'seeds' is empty; give at least one seed.")
    pipeline_params = dict(pipeline_params or {})
    method_options = dict(method_options or {})
    for m in method_options:
        check_option("method_options (method names)", m, ADAPT_METHODS)
    check_option("split", split, TARGET_SPLITS)
    gap = ensure_int("gap", gap, minimum=0)
    if pool_size is not None:
        pool_size = ensure_int("pool_size", pool_size, minimum=0)
        if pool_size < max(ks):
            raise ParameterError(f"'pool_size' ({pool_size}) must be at least max(ks) ({max(ks)}).")

    table = table.reset_index(drop=True)
    source_mask = _mask(table, source, "source")
    target_mask = _mask(table, target, "target")
    if target_mask is None:
        target_mask = np.ones(len(table), dtype=bool)
    targets = _targets(table, by, source_mask, target_mask, target_conditions)
    cond = table[by].to_numpy()
    ks, dropped, capacity = _feasible_ks(table, ks, targets, target_mask, cond, label, split, gap, pool_size)
    pool = (max(ks) if max(ks) > 0 else min(1, capacity)) if pool_size is None else pool_size
    rec = table["recording_id"].astype(str).to_numpy()
    jobs = [(t, s) for t in targets for s in seeds]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc="transfer curve")
    collected = _Collected()
    rows = []
    clf_name = classifier if isinstance(classifier, str) else type(classifier).__name__
    for tc in targets:
        tgt = target_mask if tc == _ALL else target_mask & (cond == tc)
        src = (cond != tc) if source_mask is None else source_mask.copy()
        src &= ~tgt
        if not src.any():
            raise ParameterError(f"transfer_curve: the source set for target {tc!r} is empty; check the filters.")
        shared = np.intersect1d(rec[src], rec[tgt])
        if shared.size:
            raise ParameterError(
                f"transfer_curve: {shared.size} recording(s) lie in both the source and the target set of target "
                f"{tc!r}, e.g. {list(shared[:3])}; the filters must separate whole recordings."
            )
        source_table = table.loc[src].reset_index(drop=True)
        target_table = table.loc[tgt].reset_index(drop=True)
        for seed in seeds:
            model_seed, split_seed = _seed_pair(seed)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                clf = classifier
                if not isinstance(classifier, str):  # an estimator: a fresh copy per seed, seeded if it can be
                    clf = clone(classifier)
                    if "random_state" in clf.get_params():
                        clf.set_params(random_state=model_seed)
                pipe = make_severity_pipeline(clf, random_state=model_seed, **pipeline_params)
                fit_pipeline(pipe, source_table, label=label)
                classes = np.asarray(pipe.classes_).tolist()
                cache = {}
                for k in ks:
                    adapt_idx, test_idx, pool_idx = few_shot_split(
                        target_table, k, random_state=split_seed, label=label, classes=classes, pool_size=pool,
                        return_pool=True, split=split, gap=gap)
                    test = target_table.iloc[test_idx]
                    y_test = test[label].to_numpy()
                    for method in methods:
                        n_adapt = 0 if method in UNSUPERVISED_METHODS + ("source_only",) else len(adapt_idx)
                        n_unl = len(pool_idx) if method in UNSUPERVISED_METHODS else 0
                        if method in cache:
                            scores = cache[method]
                        elif method in ("target_only", "pooled") and k == 0:
                            scores = (np.nan, np.nan)
                        elif method in UNSUPERVISED_METHODS and not len(pool_idx):
                            scores = (np.nan, np.nan)  # no target window can be spared for them
                        else:
                            data = target_table.iloc[pool_idx if method in UNSUPERVISED_METHODS else adapt_idx]
                            model = adapt(pipe, source_table, data, method=method, label=label,
                                          **method_options.get(method, {}))
                            m = evaluate_predictions(y_test, model.predict(test))
                            scores = (m["accuracy"], m["macro_f1"])
                            if method in UNSUPERVISED_METHODS + ("source_only",):
                                cache[method] = scores
                        rows.append({"method": method, "k": k, "seed": seed, "target_condition": tc,
                                     "accuracy": scores[0], "macro_f1": scores[1], "n_adapt": n_adapt,
                                     "n_test": len(test_idx), "n_unlabelled": n_unl, "n_source": len(source_table),
                                     "classifier": clf_name})
            collected.add(caught)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    collected.emit()
    curve = pd.DataFrame(rows, columns=list(CURVE_COLUMNS))
    curve.attrs = {"by": by, "label": label, "pool_size": pool, "classifier": clf_name,
                   "source": repr(source), "target": repr(target), "split": split, "dropped_ks": dropped}
    return curve


def summarise_curve(curve: pd.DataFrame, *, by: Sequence[str] = ("method", "k"),
                    metrics: Sequence[str] = ("accuracy", "macro_f1")) -> pd.DataFrame:
    """Mean and standard deviation of a transfer curve over seeds and target conditions.

    Parameters
    ----------
    curve : pandas.DataFrame
        The output of :func:`transfer_curve`.
    by : sequence of str, default=('method', 'k')
        Columns that identify a point of the curve; add ``'target_condition'``
        to keep the targets apart.
    metrics : sequence of str, default=('accuracy', 'macro_f1')
        Columns to summarise.

    Returns
    -------
    summary : pandas.DataFrame
        One row per group of ``by`` (methods in their order in ``curve``,
        then by k), with per metric: ``<metric>_mean`` and ``<metric>_std``
        over every run (seed x target condition, ddof=1, NaN runs left
        out); ``<metric>_std_seeds``, the mean over target conditions of
        the std over seeds (the spread from the random draws); and
        ``<metric>_std_targets``, the std over target conditions of the
        seed means (the spread from the choice of target). Then ``n_runs``
        (runs with a score), ``n_seeds``, ``n_targets`` and the mean
        ``n_adapt`` and ``n_test``.

    Raises
    ------
    DataFormatError
        If a column of ``by`` or ``metrics`` is missing.
    """
    validate_type("curve", curve, pd.DataFrame)
    by = [by] if isinstance(by, str) else list(by)
    metrics = [metrics] if isinstance(metrics, str) else list(metrics)
    missing = [c for c in by + metrics if c not in curve.columns]
    if missing:
        raise DataFormatError(
            f"summarise_curve: the curve lacks the column(s) {missing}; pass transfer_curve's output.")
    has_t = "target_condition" in curve.columns and "target_condition" not in by
    has_s = "seed" in curve.columns and "seed" not in by
    out = []
    for key, grp in curve.groupby(by, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(by, key))
        for m in metrics:
            vals = grp[m].astype(float)
            row[f"{m}_mean"] = float(vals.mean()) if vals.notna().any() else np.nan
            row[f"{m}_std"] = float(vals.std(ddof=1)) if vals.notna().sum() > 1 else np.nan
            if has_t:
                per_t = grp.groupby("target_condition", sort=False)[m]
                sd_seed = per_t.std(ddof=1) if has_s else pd.Series(dtype=float)
                row[f"{m}_std_seeds"] = float(sd_seed.mean()) if sd_seed.notna().any() else np.nan
                means = per_t.mean().dropna()
                row[f"{m}_std_targets"] = float(means.std(ddof=1)) if len(means) > 1 else np.nan
        row["n_runs"] = int(grp[metrics[0]].notna().sum())
        if has_s:
            row["n_seeds"] = int(grp["seed"].nunique())
        if has_t:
            row["n_targets"] = int(grp["target_condition"].nunique())
        for c in ("n_adapt", "n_test"):
            if c in grp.columns:
                row[c] = float(grp[c].mean())
        out.append(row)
    summary = pd.DataFrame(out)
    if "k" in by and "method" in by:
        order = {m: i for i, m in enumerate(pd.unique(curve["method"]))}
        summary = summary.sort_values(["method", "k"], key=lambda s: s.map(order) if s.name == "method" else s,
                                      kind="stable").reset_index(drop=True)
    return summary


def plot_transfer_curve(summary: pd.DataFrame, ax: Any | None = None, *, metric: str = "accuracy",
                        chance: float | None = None, dodge: float = 0.12) -> Any:
    """Accuracy (or another metric) against k, one line per method, error bars one std.

    Parameters
    ----------
    summary : pandas.DataFrame
        The output of :func:`summarise_curve` (a raw :func:`transfer_curve`
        table is summarised first).
    ax : matplotlib Axes or None, default=None
        Where to draw; None makes a new figure.
    metric : str, default='accuracy'
        The metric to draw (``<metric>_mean`` and ``<metric>_std``).
    chance : float or None, default=None
        Draw a dashed horizontal line at this chance level.
    dodge : float, default=0.12
        Horizontal offset between the methods' markers, in units of k, so
        that overlapping error bars stay readable (0 for none).

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax``; ``ax.containers`` holds one errorbar
        container per method, labelled with the method's name.

    Raises
    ------
    DataFormatError
        If the summary lacks ``method``, ``k`` or the metric's columns.
    """
    import matplotlib.pyplot as plt

    validate_type("summary", summary, pd.DataFrame)
    if f"{metric}_mean" not in summary.columns and metric in summary.columns and "seed" in summary.columns:
        summary = summarise_curve(summary, metrics=(metric,))
    need = ["method", "k", f"{metric}_mean", f"{metric}_std"]
    missing = [c for c in need if c not in summary.columns]
    if missing:
        raise DataFormatError(f"plot_transfer_curve: the summary lacks the column(s) {missing}; pass summarise_curve's "
                              "output.")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    groups = list(summary.groupby("method", sort=False))
    for i, (method, grp) in enumerate(groups):
        grp = grp.sort_values("k")
        grp = grp[grp[f"{metric}_mean"].notna()]
        shift = (i - (len(groups) - 1) / 2) * float(dodge)
        ax.errorbar(grp["k"].to_numpy(dtype=float) + shift, grp[f"{metric}_mean"],
                    yerr=grp[f"{metric}_std"].fillna(0.0), marker="o", ms=4, capsize=3, label=str(method))
    ks = sorted(pd.unique(summary["k"]))
    ax.set_xticks(ks)
    if chance is not None:
        ax.axhline(chance, color="0.5", ls="--", lw=1, label="chance")
    ax.set_xlabel("labelled target samples per class, k")
    ax.set_ylabel(metric.replace("_", " "))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return ax.figure
