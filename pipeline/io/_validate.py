"""The one validation layer of datasets and feature tables, used by every command.

:func:`load_dataset`, :func:`write_dataset` and :func:`read_table` call these
checks, and the learning commands add :func:`check_labels` (two classes at
least) and :func:`check_live_signals` (no dead sensor read as healthy).  Each
raises :class:`~gearpipe._validation.DataFormatError` naming the file, the
field or column, the rows and the values that are wrong.
"""
from __future__ import annotations

import numbers
import warnings

import numpy as np
import pandas as pd

from .._validation import DataFormatError, ParameterError

__all__ = [
    "validate_manifest",
    "validate_meta",
    "validate_speed",
    "validate_tach",
    "validate_table",
    "check_labels",
    "check_live_signals",
    "check_column",
]

_FLAT_RTOL = 1e-6  # a window whose std is below this fraction of the dataset's median std is "constant"


def _rows(mask, limit=5):
    idx = np.flatnonzero(np.asarray(mask))
    shown = ", ".join(str(int(i)) for i in idx[:limit])
    return f"row(s) {shown}" + (f" and {idx.size - limit} more" if idx.size > limit else "")


def _is_int(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def validate_manifest(manifest, source):
    """Check the types and values of a dataset manifest's fields; return it.

    Parameters
    ----------
    manifest : dict
        The parsed manifest.json.
    source : str
        The file, for the messages.
    """
    if not isinstance(manifest, dict):
        raise DataFormatError(f"{source}: the manifest must be a JSON object, got {type(manifest).__name__}.")
    for key in ("n_signals", "n_samples"):
        if not _is_int(manifest[key]) or manifest[key] < 1:
            raise DataFormatError(f"{source}: {key!r} must be a positive integer, got {manifest[key]!r}.")
    if not _is_int(manifest["version"]):
        raise DataFormatError(f"{source}: 'version' must be an integer, got {manifest['version']!r}.")
    fs = manifest["fs"]
    if fs is not None and (isinstance(fs, bool) or not isinstance(fs, numbers.Real)
                           or not np.isfinite(fs) or fs <= 0):
        raise DataFormatError(f"{source}: 'fs' must be a positive number of Hz or null, got {fs!r}.")
    channels = manifest["channels"]
    if not isinstance(channels, list) or not channels or not all(isinstance(c, str) for c in channels):
        raise DataFormatError(f"{source}: 'channels' must be a non-empty list of names, got {channels!r}.")
    if manifest.get("dtype", "float32") != "float32":
        raise DataFormatError(f"{source}: 'dtype' is {manifest['dtype']!r}; gearpipe datasets store float32.")
    for key in ("has_speed", "has_tach"):
        if not isinstance(manifest.get(key, False), bool):
            raise DataFormatError(f"{source}: {key!r} must be true or false, got {manifest[key]!r}.")
    for key in ("units", "info"):
        if not isinstance(manifest.get(key, {}), dict):
            raise DataFormatError(f"{source}: {key!r} must be a JSON object, got {manifest[key]!r}.")
    return manifest


def _numeric(meta, col, source):
    values = pd.to_numeric(meta[col], errors="coerce")
    bad = values.isna() & meta[col].notna()
    if bad.any():
        first = meta[col][bad].iloc[0]
        raise DataFormatError(f"{source}: column {col!r} must be numeric; {_rows(bad)} hold text such as {first!r}.")
    return values.astype(float)


def validate_meta(meta, source, *, labels=True):
    """Check a metadata or feature table's label and condition columns; return it with clean dtypes.

    Rules: ``severity`` a non-negative integer level; ``fault_type``
    'healthy' only at severity 0; one class per ``recording_id``;
    ``speed_hz`` positive and finite; ``load`` and ``severity_value``
    numeric, not negative (NaN = unknown); ``signal_id`` unique.
    Columns that are absent are not checked (the callers require theirs).

    Parameters
    ----------
    meta : pandas.DataFrame
    source : str
        The file, for the messages.
    labels : bool, default=True
        Check the label columns (``severity``, ``fault_type``, per-recording classes).

    Returns
    -------
    pandas.DataFrame
        A copy with ``severity`` as int64 and the numeric columns as float.
    """
    meta = meta.copy()
    if "signal_id" in meta:
        dup = meta["signal_id"].astype(str).duplicated(keep=False)
        if dup.any():
            raise DataFormatError(f"{source}: 'signal_id' must be unique; {_rows(dup)} repeat "
                                  f"{meta['signal_id'][dup].iloc[0]!r}.")
    for col, allow_nan, low in (("speed_hz", False, "positive"), ("load", True, "zero"),
                                ("severity_value", True, "zero"), ("mesh_hz", True, "zero")):
        if col not in meta:
            continue
        values = _numeric(meta, col, source)
        nan = values.isna()
        if nan.any() and not allow_nan:
            raise DataFormatError(f"{source}: column {col!r} must be a finite number; {_rows(nan)} are empty/NaN.")
        bad = ~nan & (~np.isfinite(values) | ((values <= 0) if low == "positive" else (values < 0)))
        if bad.any():
            want = "positive" if low == "positive" else "zero or more"
            raise DataFormatError(f"{source}: column {col!r} must be finite and {want}; {_rows(bad)} hold "
                                  f"{values[bad].iloc[0]:g}.")
        meta[col] = values
    if labels and "severity" in meta:
        sev = _numeric(meta, "severity", source)
        bad = sev.isna() | ~np.isfinite(sev) | (sev < 0) | (sev != np.round(sev))
        if bad.any():
            raise DataFormatError(f"{source}: column 'severity' must hold integer levels 0, 1, 2, ...; "
                                  f"{_rows(bad)} hold {meta['severity'][bad].iloc[0]!r}.")
        meta["severity"] = sev.astype(np.int64)
        if "fault_type" in meta:
            ft = meta["fault_type"].astype(str)
            bad = (ft.str.lower() == "healthy") & (meta["severity"] != 0)
            if bad.any():
                raise DataFormatError(f"{source}: fault_type 'healthy' must have severity 0; {_rows(bad)} have "
                                      f"severity {int(meta['severity'][bad].iloc[0])}.")
            if "recording_id" in meta:
                classes = meta.assign(_c=ft + "/" + meta["severity"].astype(str)).groupby(
                    meta["recording_id"].astype(str))["_c"].nunique()
                mixed = classes[classes > 1]
                if len(mixed):
                    rid = mixed.index[0]
                    held = sorted(set(ft[meta["recording_id"].astype(str) == rid] + "/" +
                                      meta["severity"][meta["recording_id"].astype(str) == rid].astype(str)))
                    raise DataFormatError(f"{source}: recording_id {rid!r} holds {len(held)} classes {held} "
                                          "(fault_type/severity); a recording has one class.")
    return meta


def validate_speed(speed, n_signals, n_samples, source):
    """Check a per-sample speed array: shape (n_signals, n_samples), float, finite, not negative."""
    if not np.issubdtype(speed.dtype, np.floating):
        raise DataFormatError(f"{source}: dtype is {speed.dtype}, expected floating point (Hz).")
    if speed.shape != (n_signals, n_samples):
        raise DataFormatError(f"{source}: shape {speed.shape}, expected ({n_signals}, {n_samples}).")
    bad = ~np.isfinite(speed) | (speed < 0)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise DataFormatError(f"{source}: the speed must be finite and not negative (Hz); signal {i} sample {j} "
                              f"holds {float(speed[i, j]):g}.")
    return speed


def validate_tach(times, offsets, n_signals, source):
    """Check tach times and offsets; return the per-signal list of times."""
    if not np.issubdtype(offsets.dtype, np.integer) or offsets.ndim != 1:
        raise DataFormatError(f"{source}: 'offsets' must be a 1-D integer array, got dtype {offsets.dtype}.")
    if len(offsets) != n_signals + 1:
        raise DataFormatError(f"{source}: offsets has {len(offsets)} entries, expected {n_signals + 1}.")
    if offsets[0] != 0 or np.any(np.diff(offsets) < 0) or offsets[-1] != len(times):
        raise DataFormatError(f"{source}: 'offsets' must rise from 0 to len(times)={len(times)}, got "
                              f"{offsets[:6].tolist()}{' ...' if len(offsets) > 6 else ''}.")
    if not np.issubdtype(times.dtype, np.floating) or times.ndim != 1 or not np.all(np.isfinite(times)):
        raise DataFormatError(f"{source}: 'times' must be a 1-D array of finite seconds.")
    tach = [times[offsets[i]:offsets[i + 1]] for i in range(n_signals)]
    for i, t in enumerate(tach):
        if np.any(np.diff(t) <= 0):
            raise DataFormatError(f"{source}: the tach times of signal {i} are not increasing.")
    return tach


def check_column(table, column, option, source):
    """Raise ParameterError unless ``column`` is a column of ``table`` (the option names it)."""
    if column not in table.columns:
        from .._validation import _suggest

        raise ParameterError(f"{option} {column!r}: {source} has no such column; it has "
                             f"{sorted(map(str, table.columns))}.{_suggest(column, table.columns)}")


def validate_table(table, source, *, labels=True, features=None):
    """Check a feature table: label/condition columns as :func:`validate_meta`, features finite.

    Parameters
    ----------
    table : pandas.DataFrame
    source : str
    labels : bool, default=True
        Require and check ``severity`` and ``recording_id``.
    features : sequence of str or None
        Feature columns that must be present, numeric and finite.
    """
    if len(table) == 0:
        raise DataFormatError(f"{source}: the table has no rows.")
    if labels:
        missing = [c for c in ("severity", "recording_id") if c not in table.columns]
        if missing:
            raise DataFormatError(f"{source}: missing column(s) {missing} needed for training and evaluation; "
                                  f"it has {sorted(map(str, table.columns))[:12]}.")
    attrs = table.attrs
    table = validate_meta(table, source, labels=labels)
    table.attrs = attrs
    if features is not None:
        missing = [c for c in features if c not in table.columns]
        if missing:
            raise DataFormatError(f"{source}: missing feature column(s) {missing}.")
        for col in features:
            values = _numeric(table, col, source)
            bad = ~np.isfinite(values)
            if bad.any():
                raise DataFormatError(f"{source}: feature {col!r} must be finite; {_rows(bad)} are NaN or inf.")
    return table


def check_labels(y, source, *, what="training"):
    """Raise DataFormatError unless ``y`` holds at least two classes (one class is no classification)."""
    classes = pd.unique(pd.Series(np.asarray(y)))
    if len(classes) < 2:
        only = classes.tolist()
        raise DataFormatError(f"{source}: {what} needs at least two severity classes, the data has "
                              f"{len(only)} ({only}); an accuracy on one class would be meaningless.")


def check_live_signals(signals, source, *, allow_constant=False, ids=None):
    """Refuse non-finite samples, and flag constant or near-zero windows (a dead or disconnected sensor),
    which would read as healthy.

    A window is flat when its standard deviation is 0 or below ``1e-6`` times
    the median standard deviation of the others.

    Parameters
    ----------
    signals : ndarray of shape (n_signals, ..., n_samples)
    source : str
    allow_constant : bool, default=False
        Keep flat windows (they then form a class of their own) instead of raising.
    ids : sequence or None
        Names of the signals, for the message.

    Returns
    -------
    ndarray of bool, shape (n_signals,)
        Which signals are flat (all False if it raised nothing and none is).
    """
    from ._dataset import release_pages

    n = len(signals)
    std = np.empty(n)
    # in blocks of about 2**22 samples: a memory-mapped dataset is not copied whole
    block = max(1, 2**22 // max(int(np.prod(np.shape(signals)[1:])), 1))
    for start in range(0, n, block):
        x = np.asarray(signals[start:start + block], dtype=np.float64).reshape(min(block, n - start), -1)
        bad = ~np.isfinite(x)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            name = start + i if ids is None else np.asarray(ids)[start + i]
            raise DataFormatError(f"{source}: signal {name} holds NaN or inf (first at sample {j}). "
                                  "Repair or drop it.")
        std[start:start + len(x)] = x.std(axis=1)
        release_pages(signals)  # a scan of a mapped dataset stays resident otherwise
    ref = np.median(std[std > 0]) if np.any(std > 0) else 0.0
    flat = (std == 0) | (std < _FLAT_RTOL * ref)
    if flat.any() and not allow_constant:
        names = np.arange(n) if ids is None else np.asarray(ids)
        shown = ", ".join(str(v) for v in names[flat][:5])
        more = f" and {int(flat.sum()) - 5} more" if flat.sum() > 5 else ""
        raise DataFormatError(f"{source}: {int(flat.sum())} of {n} signal(s) are constant or near zero "
                              f"({shown}{more}): a dead or disconnected sensor, whose features would read as "
                              "healthy. Remove them, or pass --allow-constant to keep them as a class of their own.")
    if flat.any():
        warnings.warn(f"{source}: keeping {int(flat.sum())} constant or near-zero signal(s) of {n} "
                      "(--allow-constant); label them as a class of their own.", RuntimeWarning, stacklevel=2)
    return flat
