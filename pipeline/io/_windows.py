"""Windowing of signal batches and leak-free train/test splits.

Windows cut from one recording are strongly correlated: a random split of
windows puts near-copies of the test signals into the training set, which is
how published cross-condition benchmarks leak. Every split here works on
whole recordings (``meta['recording_id']``) and checks the result.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, ensure_int
from ._dataset import SignalBatch

__all__ = [
    "window_batch",
    "concat_batches",
    "split_by_recording",
    "split_by_condition",
    "leave_one_condition_out",
    "group_kfold",
    "check_recording_split",
]


# ------------------------------------------------------------------ windowing


def _n_windows(n_samples, length, hop):
    return 0 if n_samples < length else 1 + (n_samples - length) // hop


def window_batch(batch: SignalBatch, length: int, hop: int | None = None) -> SignalBatch:
    """Cut every signal of a batch into fixed-length windows.

    Parameters
    ----------
    batch : SignalBatch
        Signals of shape (n_signals, [n_channels,] n_samples).
    length : int
        Window length in samples.
    hop : int or None, default=None
        Step between window starts in samples; ``None`` means ``length``
        (no overlap). Samples after the last full window are dropped.

    Returns
    -------
    SignalBatch
        Signals of shape (n_windows_total, [n_channels,] length). Each row of
        ``meta`` copies its parent row (recording_id, condition, labels, ...)
        and adds ``parent_signal_id``, ``window_index`` (0, 1, ... within the
        parent) and ``start_sample`` (offset in the original recording; it
        accumulates if a batch is windowed twice). ``signal_id`` becomes
        ``'{parent}_w{index:05d}'``. ``speed`` is sliced; ``speed_hz`` and
        ``mesh_hz`` become the window means when a speed profile is present.
        ``tach`` times are kept per window and re-based to the window start.

    Raises
    ------
    ParameterError
        If ``length`` exceeds the signal length, or ``hop`` < 1, or the batch
        has tach times but no sampling rate to place them.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from gearpipe.io import SignalBatch, REQUIRED_META
    >>> meta = pd.DataFrame([dict(signal_id="r0", recording_id="r0", fault_type="healthy",
    ...     severity=0, severity_value=0.0, speed_hz=30.0, load=50.0, mesh_hz=960.0,
    ...     condition="load50")])
    >>> b = SignalBatch(np.zeros((1, 10)), fs=None, meta=meta)
    >>> w = window_batch(b, 4, hop=2)
    >>> w.signals.shape, list(w.meta["start_sample"])
    ((4, 4), [0, 2, 4, 6])
    """
    length = ensure_int("length", length, minimum=1)
    hop = length if hop is None else ensure_int("hop", hop, minimum=1)
    n_samples = batch.n_samples
    n_win = _n_windows(n_samples, length, hop)
    if n_win == 0:
        raise ParameterError(
            f"Window length {length} is longer than the signals ({n_samples} samples). "
            "Choose a shorter window."
        )
    if batch.tach is not None and batch.fs is None:
        raise ParameterError(
            "The batch has tach times (in s) but no sampling rate, so windows cannot be placed in time. "
            "Set batch.fs first."
        )
    starts = np.arange(n_win) * hop
    sig = np.asarray(batch.signals)
    view = np.lib.stride_tricks.sliding_window_view(sig, length, axis=-1)[..., ::hop, :][..., :n_win, :]
    # view: (n_signals, [n_channels,] n_win, length) -> (n_signals, n_win, [n_channels,] length)
    if sig.ndim == 3:
        view = view.transpose(0, 2, 1, 3)
    signals = np.ascontiguousarray(view.reshape((-1,) + view.shape[2:]))

    speed = None
    if batch.speed is not None:
        sp = np.asarray(batch.speed)
        sv = np.lib.stride_tricks.sliding_window_view(sp, length, axis=-1)[:, ::hop, :][:, :n_win, :]
        speed = np.ascontiguousarray(sv.reshape(-1, length))

    meta = batch.meta.reset_index(drop=True)
    rep = meta.loc[np.repeat(np.arange(len(meta)), n_win)].reset_index(drop=True)
    parent_start = (rep["start_sample"].to_numpy(dtype=np.int64) if "start_sample" in rep.columns
                    else np.zeros(len(rep), dtype=np.int64))
    parent_ids = rep["signal_id"].astype(str).to_numpy()
    window_index = np.tile(np.arange(n_win), len(meta))
    rep["parent_signal_id"] = parent_ids
    rep["window_index"] = window_index
    rep["start_sample"] = parent_start + np.tile(starts, len(meta))
    rep["signal_id"] = [f"{p}_w{i:05d}" for p, i in zip(parent_ids, window_index)]
    if speed is not None:
        new_speed = speed.mean(axis=1, dtype=np.float64)
        old_speed = rep["speed_hz"].to_numpy(dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(old_speed > 0, new_speed / old_speed, np.nan)
        rep["mesh_hz"] = rep["mesh_hz"].to_numpy(dtype=np.float64) * ratio
        rep["speed_hz"] = new_speed

    tach = None
    if batch.tach is not None:
        tach = []
        for i in range(batch.n_signals):
            times = np.asarray(batch.tach[i], dtype=np.float64)
            for s in starts:
                t0, t1 = s / batch.fs, (s + length) / batch.fs
                tach.append(times[(times >= t0) & (times < t1)] - t0)

    info = dict(batch.info)
    info["windowing"] = list(info.get("windowing", [])) + [{"length": length, "hop": hop}]
    return SignalBatch(signals=signals, fs=batch.fs, meta=rep, speed=speed, tach=tach,
                       channels=list(batch.channels), units=dict(batch.units), info=info)


def concat_batches(batches: Sequence[SignalBatch]) -> SignalBatch:
    """Stack batches with equal signal length, fs, channels and units into one.

    Parameters
    ----------
    batches : sequence of SignalBatch
        Batches with the same sampling rate, channels and samples per signal.

    Returns
    -------
    SignalBatch
        Metadata rows in order; ``info`` of the first batch.

    Raises
    ------
    ParameterError
        Naming the first batch that differs in length, fs, channels, units or
        in having speed / tach, or if ``signal_id`` values collide.
    """
    batches = list(batches)
    if not batches:
        raise ParameterError("concat_batches needs at least one batch, got none.")
    first = batches[0]
    for k, b in enumerate(batches[1:], start=1):
        checks = [
            ("signal shape", first.signals.shape[1:], b.signals.shape[1:]),
            ("fs", first.fs, b.fs),
            ("channels", list(first.channels), list(b.channels)),
            ("units", first.units, b.units),
            ("has speed", first.speed is not None, b.speed is not None),
            ("has tach", first.tach is not None, b.tach is not None),
        ]
        for what, a, c in checks:
            if a != c:
                raise ParameterError(f"Cannot concatenate: batch {k} has {what} {c!r}, batch 0 has {a!r}.")
    meta = pd.concat([b.meta for b in batches], ignore_index=True)
    dup = meta["signal_id"].astype(str).duplicated()
    if dup.any():
        raise ParameterError(
            f"Cannot concatenate: duplicate signal_id {meta['signal_id'][dup].iloc[0]!r}; ids must be unique."
        )
    return SignalBatch(
        signals=np.concatenate([np.asarray(b.signals) for b in batches]),
        fs=first.fs,
        meta=meta,
        speed=None if first.speed is None else np.concatenate([np.asarray(b.speed) for b in batches]),
        tach=None if first.tach is None else [t for b in batches for t in b.tach],
        channels=list(first.channels),
        units=dict(first.units),
        info=dict(first.info),
    )


# --------------------------------------------------------------------- splits


def _recordings(meta):
    if not isinstance(meta, pd.DataFrame):
        raise TypeError(f"'meta' must be a pandas DataFrame, got {type(meta).__name__}.")
    if "recording_id" not in meta.columns:
        raise ParameterError("'meta' lacks the 'recording_id' column needed for a leak-free split.")
    rec = meta["recording_id"]
    if rec.isna().any():
        row = int(np.flatnonzero(rec.isna().to_numpy())[0])
        raise ParameterError(f"'meta' has a missing recording_id at row {row}; every row needs one.")
    return rec.astype(str).to_numpy()


def _seed(random_state):
    """An int seed for scikit-learn from None / int / Generator (never the global RNG)."""
    rng = np.random.default_rng(random_state)
    return int(rng.integers(0, 2**31 - 1))


def _labels(meta, stratify, name="stratify"):
    """Per-row labels from a column name, a list of column names or an array."""
    if stratify is None:
        return None
    if isinstance(stratify, str):
        stratify = [stratify]
    if isinstance(stratify, (list, tuple)) and all(isinstance(s, str) for s in stratify):
        missing = [s for s in stratify if s not in meta.columns]
        if missing:
            check_option(name, missing[0], list(meta.columns))
        return meta[list(stratify)].astype(str).agg("|".join, axis=1).to_numpy()
    labels = np.asarray(stratify)
    if labels.shape != (len(meta),):
        raise ParameterError(
            f"{name!r} must be column name(s) of meta or an array of {len(meta)} labels, "
            f"got an array of shape {labels.shape}."
        )
    return labels.astype(str)


def _per_recording(rec, labels, name):
    """One label per recording; raise if a recording has several."""
    frame = pd.DataFrame({"rec": rec, "lab": labels})
    n = frame.groupby("rec", sort=False)["lab"].nunique()
    if (n > 1).any():
        bad = n.index[n > 1][0]
        raise ParameterError(
            f"Recording {bad!r} has several {name} labels "
            f"{sorted(frame.loc[frame.rec == bad, 'lab'].unique())}; stratification is by recording, "
            "so each recording needs one label."
        )
    first = frame.drop_duplicates("rec")
    return first["rec"].to_numpy(), first["lab"].to_numpy()


def check_recording_split(meta: pd.DataFrame, train_idx: ArrayLike, test_idx: ArrayLike) -> None:
    """Raise if any recording_id has rows on both sides of a split.

    Parameters
    ----------
    meta : pandas.DataFrame
        With a ``recording_id`` column.
    train_idx, test_idx : array-like of int
        Row positions in ``meta``.

    Raises
    ------
    ParameterError
        Naming the shared recording ids and how many there are.
    """
    rec = _recordings(meta)
    train_idx, test_idx = np.asarray(train_idx, dtype=np.int64), np.asarray(test_idx, dtype=np.int64)
    if np.intersect1d(train_idx, test_idx).size:
        raise ParameterError("The same row positions appear in both train and test.")
    shared = np.intersect1d(rec[train_idx], rec[test_idx])
    if shared.size:
        raise ParameterError(
            f"{shared.size} recording(s) appear in both train and test, e.g. {list(shared[:5])}; "
            "windows of one recording must stay on one side."
        )


def split_by_recording(meta: pd.DataFrame, *, test_size: float | int = 0.25,
                       random_state: int | np.random.Generator | None = None,
                       stratify: str | list[str] | ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Split rows into train and test so that each recording lies on one side.

    Parameters
    ----------
    meta : pandas.DataFrame
        One row per signal or window, with a ``recording_id`` column.
    test_size : float or int, default=0.25
        Fraction (0, 1) or number of *recordings* (not rows) to put in test.
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the shuffle.
    stratify : str, list of str, array-like or None, default=None
        Column name(s) of ``meta`` (e.g. ``'fault_type'`` or ``['fault_type',
        'severity']``) or per-row labels; the recordings of each class are
        split in proportion. Every recording must carry one label.

    Returns
    -------
    train_idx, test_idx : ndarray of int
        Sorted row positions in ``meta``.

    Raises
    ------
    ParameterError
        If there are fewer than 2 recordings, a recording has several
        stratification labels, or a class has too few recordings to split.

    See Also
    --------
    split_by_condition, group_kfold

    Examples
    --------
    >>> import pandas as pd
    >>> meta = pd.DataFrame({"recording_id": ["a", "a", "b", "b", "c", "d"]})
    >>> tr, te = split_by_recording(meta, test_size=0.5, random_state=0)
    >>> set(meta.recording_id[tr]).isdisjoint(meta.recording_id[te])
    True
    """
    from sklearn.model_selection import train_test_split

    rec = _recordings(meta)
    labels = _labels(meta, stratify)
    if labels is None:
        recs = pd.unique(rec)
        rec_labels = None
    else:
        recs, rec_labels = _per_recording(rec, labels, "stratify")
    if len(recs) < 2:
        raise ParameterError(f"A split needs at least 2 recordings, got {len(recs)} ({list(recs)}).")
    if isinstance(test_size, float):
        if not 0.0 < test_size < 1.0:
            raise ParameterError(f"'test_size' as a fraction must lie in (0, 1), got {test_size}.")
    else:
        test_size = ensure_int("test_size", test_size, minimum=1)
        if test_size >= len(recs):
            raise ParameterError(
                f"'test_size'={test_size} recordings leaves none for training; there are {len(recs)}."
            )
    try:
        train_recs, test_recs = train_test_split(
            recs, test_size=test_size, random_state=_seed(random_state), stratify=rec_labels
        )
    except ValueError as err:
        raise ParameterError(
            f"Cannot split {len(recs)} recordings with test_size={test_size} and stratify={stratify!r}: {err}"
        ) from None
    test_mask = np.isin(rec, test_recs)
    train_idx, test_idx = np.flatnonzero(~test_mask), np.flatnonzero(test_mask)
    check_recording_split(meta, train_idx, test_idx)
    return train_idx, test_idx


def split_by_condition(meta: pd.DataFrame, test_conditions: Any, *, column: str = "condition",
                       shared: str = "raise") -> tuple[np.ndarray, np.ndarray]:
    """Hold out whole operating conditions as the test set.

    Parameters
    ----------
    meta : pandas.DataFrame
        With a ``recording_id`` column and ``column``.
    test_conditions : scalar or list
        The value(s) of ``column`` that form the test set, e.g.
        ``['load50']``, or ``[50, 60]`` with ``column='load'``.
    column : str, default='condition'
        The metadata column that names the operating condition.
    shared : {'raise', 'drop'}, default='raise'
        What to do when a recording has rows in both a test and a train
        condition (e.g. windows of a run-up binned by speed): raise, or drop
        its rows from train.

    Returns
    -------
    train_idx, test_idx : ndarray of int
        Sorted row positions in ``meta``.

    Raises
    ------
    ParameterError
        If a requested condition is absent (listing those present), all rows
        fall in test, or a recording spans both sides and ``shared='raise'``.

    See Also
    --------
    leave_one_condition_out, split_by_recording
    """
    check_option("shared", shared, ["raise", "drop"])
    rec = _recordings(meta)
    if column not in meta.columns:
        check_option("column", column, list(meta.columns))
    values = meta[column]
    if isinstance(test_conditions, (str, bytes)) or np.ndim(test_conditions) == 0:
        test_conditions = [test_conditions]
    test_conditions = list(test_conditions)
    if not test_conditions:
        raise ParameterError("'test_conditions' is empty; name at least one condition to hold out.")
    present = list(pd.unique(values))
    for c in test_conditions:
        if c not in present:
            check_option(f"test_conditions (values of {column!r})", c, present)
    test_mask = values.isin(test_conditions).to_numpy()
    if test_mask.all():
        raise ParameterError(f"Every row has {column!r} in {test_conditions}; nothing is left for training.")
    shared_recs = np.intersect1d(rec[test_mask], rec[~test_mask])
    train_mask = ~test_mask
    if shared_recs.size:
        if shared == "raise":
            raise ParameterError(
                f"{shared_recs.size} recording(s) have rows in both a test and a train condition, e.g. "
                f"{list(shared_recs[:5])}. Pass shared='drop' to drop their rows from train."
            )
        train_mask &= ~np.isin(rec, shared_recs)
    train_idx, test_idx = np.flatnonzero(train_mask), np.flatnonzero(test_mask)
    check_recording_split(meta, train_idx, test_idx)
    return train_idx, test_idx


def leave_one_condition_out(meta: pd.DataFrame, *, column: str = "condition",
                            shared: str = "raise") -> Iterator[tuple[Any, np.ndarray, np.ndarray]]:
    """Iterate over leave-one-condition-out splits.

    Parameters
    ----------
    meta : pandas.DataFrame
        With a ``recording_id`` column and ``column``.
    column : str, default='condition'
        The metadata column naming the condition.
    shared : {'raise', 'drop'}, default='raise'
        See :func:`split_by_condition`.

    Yields
    ------
    condition : object
        The held-out value of ``column``, in order of first appearance.
    train_idx, test_idx : ndarray of int
        Row positions in ``meta``.
    """
    if column not in meta.columns:
        check_option("column", column, list(meta.columns))
    present = list(pd.unique(meta[column]))
    if len(present) < 2:
        raise ParameterError(f"Leave-one-condition-out needs at least 2 values of {column!r}, got {present}.")
    for value in present:
        train_idx, test_idx = split_by_condition(meta, [value], column=column, shared=shared)
        yield value, train_idx, test_idx


def group_kfold(meta: pd.DataFrame, n_splits: int = 5, *, stratify: str | list[str] | ArrayLike | None = None,
                shuffle: bool = False,
                random_state: int | np.random.Generator | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """K-fold cross-validation grouped by recording (scikit-learn's GroupKFold).

    Parameters
    ----------
    meta : pandas.DataFrame
        With a ``recording_id`` column.
    n_splits : int, default=5
        Number of folds; at most the number of recordings.
    stratify : str, list of str, array-like or None, default=None
        Labels to balance across folds (uses ``StratifiedGroupKFold``).
    shuffle : bool, default=False
        Shuffle recordings before forming folds.
    random_state : None, int or numpy.random.Generator, default=None
        Used when ``shuffle`` is True.

    Yields
    ------
    train_idx, test_idx : ndarray of int

    Notes
    -----
    To cross-validate a scikit-learn estimator directly, pass
    ``groups=meta['recording_id']`` and ``cv=GroupKFold(n_splits)`` to
    :func:`sklearn.model_selection.cross_validate`; this function does the
    same and checks every fold for leakage.
    """
    from sklearn.model_selection import GroupKFold, StratifiedGroupKFold

    rec = _recordings(meta)
    n_splits = ensure_int("n_splits", n_splits, minimum=2)
    n_rec = len(pd.unique(rec))
    if n_splits > n_rec:
        raise ParameterError(f"'n_splits'={n_splits} exceeds the number of recordings ({n_rec}).")
    # shuffle/random_state only when asked: GroupKFold takes them from scikit-learn 1.6 on.
    kw = {"shuffle": True, "random_state": _seed(random_state)} if shuffle else {}
    labels = _labels(meta, stratify)
    if labels is None:
        cv, y = GroupKFold(n_splits=n_splits, **kw), None
    else:
        _per_recording(rec, labels, "stratify")
        cv, y = StratifiedGroupKFold(n_splits=n_splits, **kw), labels
    for train_idx, test_idx in cv.split(np.zeros(len(rec)), y, groups=rec):
        check_recording_split(meta, train_idx, test_idx)
        yield np.sort(train_idx), np.sort(test_idx)
