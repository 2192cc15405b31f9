"""Domains: put feature tables (or signal batches) of several sources into one, and select from it.

A *domain* is where data come from: simulation, a test rig, a machine in
the field. :func:`combine_tables` stacks feature tables of several domains
into one table with a ``domain`` column, after checking that they hold the
same features and compatible labels; :func:`combine_batches` does the same
for signal batches. Any source and target set is then a filter on that
table (:func:`select`, :func:`select_mask`).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from .._validation import DataFormatError, ParameterError, check_option, validate_type
from ..features import CONDITION_COLUMNS, FEATURE_NAMES
from ..features._warnings import warn_external
from ..io._dataset import SignalBatch

__all__ = ["combine_tables", "combine_batches", "select", "select_mask", "DOMAIN_COLUMN"]

#: Name of the column that :func:`combine_tables` adds.
DOMAIN_COLUMN = "domain"

_ID_COLUMNS = ("recording_id", "signal_id")


def _check_dict(name, value, kind):
    validate_type(name, value, dict)
    if not value:
        raise ParameterError(f"{name!r} is empty; pass at least one {kind} as {{'domain name': {kind}}}.")
    for key in value:
        if not isinstance(key, str) or not key:
            raise TypeError(f"{name!r}: domain names must be non-empty strings, got {key!r}.")


def _ids_collide(frames):
    """Id columns whose values occur in more than one domain."""
    clashes = {}
    for col in _ID_COLUMNS:
        seen = {}
        for dom, meta in frames.items():
            if col not in meta.columns:
                continue
            for value in pd.unique(meta[col].astype(str)):
                if value in seen and seen[value] != dom:
                    clashes.setdefault(col, (value, seen[value], dom))
                    break
                seen.setdefault(value, dom)
    return clashes


def _prefixed(frames, prefix_ids, what):
    """Copies of the metadata frames with ``'{domain}:'`` before the ids, when asked or needed."""
    if prefix_ids not in (None, True, False):
        raise TypeError(f"'prefix_ids' must be None, True or False, got {prefix_ids!r}.")
    clashes = _ids_collide(frames)
    if prefix_ids is None and clashes:
        col, (value, a, b) = next(iter(clashes.items()))
        warn_external(
            f"{what}: {col} {value!r} occurs in domains {a!r} and {b!r}; the ids of every domain were prefixed "
            f"with '<domain>:' (e.g. '{a}:{value}') so that recordings of different domains stay distinct. "
            "Pass prefix_ids=True to do so silently, or give the domains distinct ids.",
            UserWarning,
        )
    if prefix_ids is False and clashes:
        col, (value, a, b) = next(iter(clashes.items()))
        raise ParameterError(
            f"{what}: {col} {value!r} occurs in domains {a!r} and {b!r}, so their recordings could not be told "
            "apart (and leak-free splits would be wrong). Pass prefix_ids=True (or None) to prefix the ids "
            "with the domain name."
        )
    do = prefix_ids is True or (prefix_ids is None and bool(clashes))
    out = {}
    for dom, meta in frames.items():
        meta = meta.copy()
        if do:
            for col in _ID_COLUMNS:
                if col in meta.columns:
                    meta[col] = dom + ":" + meta[col].astype(str)
        out[dom] = meta
    return out


def _set_domain(meta, dom, what):
    if DOMAIN_COLUMN in meta.columns:
        values = pd.unique(meta[DOMAIN_COLUMN].astype(str))
        if not (len(values) == 1 and values[0] == dom):
            raise ParameterError(
                f"{what}: table {dom!r} already has a {DOMAIN_COLUMN!r} column with value(s) {list(values)[:5]}; "
                f"drop or rename it, or use {list(values)[0]!r} as the key."
            )
    meta[DOMAIN_COLUMN] = dom
    return meta


def _check_labels(frames, label, what):
    """Raise for label columns of incompatible kinds, warn for classes present in only some domains."""
    kinds = {}
    for dom, df in frames.items():
        col = df[label]
        kinds[dom] = "numeric" if pd.api.types.is_numeric_dtype(col) else "text"
    if len(set(kinds.values())) > 1:
        listed = ", ".join(f"{d!r}: {k}" for d, k in kinds.items())
        raise ParameterError(
            f"{what}: the label column {label!r} is numeric in some domains and text in others ({listed}), so "
            "the same class would count as two. Convert it to one type in every table first."
        )
    classes = {dom: set(pd.unique(df[label].dropna()).tolist()) for dom, df in frames.items()}
    union = set().union(*classes.values())
    for dom, cls in classes.items():
        only = sorted(c for c in cls if all(c not in other for d, other in classes.items() if d != dom))
        if only and len(frames) > 1:
            warn_external(
                f"{what}: class(es) {only} of {label!r} occur only in domain {dom!r} "
                f"({len(cls)} classes there, {len(union)} in all); a model trained on another domain cannot "
                "predict them and a model trained on it has no counterpart elsewhere.",
                UserWarning,
            )


def combine_tables(tables: dict[str, pd.DataFrame], *, label: str = "severity",
                   feature_columns: Sequence[str] | None = None, prefix_ids: bool | None = None) -> pd.DataFrame:
    """Stack the feature tables of several domains into one, with a ``domain`` column.

    Parameters
    ----------
    tables : dict of str to pandas.DataFrame
        Domain name to feature table (the output of
        :func:`gearpipe.features.extract_features`), e.g.
        ``{'sim': sim_table, 'real': real_table}``.
    label : str, default='severity'
        The class column; it must be in every table.
    feature_columns : sequence of str or None, default=None
        Columns every table must hold; None means the 20
        :data:`~gearpipe.features.FEATURE_NAMES` and the condition columns
        ``speed_hz`` and ``load``.
    prefix_ids : bool or None, default=None
        Write ``'<domain>:'`` before ``recording_id`` and ``signal_id``.
        None does so only when an id occurs in two domains (with a
        warning), True always, False never (an id in two domains then
        raises: windows of two different recordings would count as one
        recording in the leak checks).

    Returns
    -------
    table : pandas.DataFrame
        All rows, domain by domain in the order of ``tables``, with a fresh
        ``RangeIndex`` and the column ``domain``. Columns that only some
        tables have are kept (missing values elsewhere). ``attrs['domains']``
        holds each domain's ``attrs['features']`` (the extraction
        settings), when present.

    Raises
    ------
    DataFormatError
        If a table lacks feature or label columns (naming the table and the
        columns).
    ParameterError
        If the label is numeric in one table and text in another, a table
        has a conflicting ``domain`` column, or ids collide with
        ``prefix_ids=False``.

    Warns
    -----
    UserWarning
        For classes present in only one domain; for tables whose features
        were extracted with different settings (decomposition method,
        number of components); when ids are prefixed because they collide.

    See Also
    --------
    combine_batches : the same for signal batches, before feature extraction.
    select : choose a source or target set from the combined table.

    Examples
    --------
    >>> import pandas as pd
    >>> a = pd.DataFrame({"x": [0.1, 0.2], "severity": [0, 1], "recording_id": ["a0", "a1"]})
    >>> b = pd.DataFrame({"x": [0.3, 0.4], "severity": [0, 1], "recording_id": ["b0", "b1"]})
    >>> combine_tables({"sim": a, "real": b}, feature_columns=["x"])["domain"].tolist()
    ['sim', 'sim', 'real', 'real']
    """
    what = "combine_tables"
    _check_dict("tables", tables, "feature table")
    required = list(FEATURE_NAMES) + list(CONDITION_COLUMNS) if feature_columns is None else list(feature_columns)
    for dom, df in tables.items():
        if not isinstance(df, pd.DataFrame):
            raise TypeError(f"{what}: table {dom!r} must be a pandas DataFrame, got {type(df).__name__}.")
        missing = [c for c in required if c not in df.columns]
        if missing:
            others = [d for d in tables if d != dom and all(c in tables[d].columns for c in missing)]
            hint = f" (domain(s) {others} have them)" if others else ""
            raise DataFormatError(
                f"{what}: table {dom!r} lacks the feature column(s) {missing}{hint}. Extract the features of "
                "every domain with the same settings."
            )
        if label not in df.columns:
            raise DataFormatError(f"{what}: table {dom!r} lacks the label column {label!r}.")
    settings = {}
    for dom, df in tables.items():
        feat = df.attrs.get("features") if isinstance(df.attrs, dict) else None
        if isinstance(feat, dict):
            settings[dom] = (feat.get("method"), feat.get("n_components"))
    if len(set(settings.values())) > 1:
        listed = ", ".join(f"{d!r}: method={m!r}, n_components={n!r}" for d, (m, n) in settings.items())
        warn_external(
            f"{what}: the tables were extracted with different settings ({listed}); their features are not "
            "comparable.",
            UserWarning,
        )
    _check_labels(tables, label, what)
    frames = _prefixed(dict(tables), prefix_ids, what)
    frames = {dom: _set_domain(df, dom, what) for dom, df in frames.items()}
    out = pd.concat(list(frames.values()), ignore_index=True)
    out.attrs = {"domains": {dom: dict(df.attrs.get("features", {})) for dom, df in tables.items()}}
    return out


def combine_batches(batches: dict[str, SignalBatch], *, prefix_ids: bool | None = None) -> SignalBatch:
    """Stack the signal batches of several domains into one, with ``domain`` in the metadata.

    Parameters
    ----------
    batches : dict of str to SignalBatch
        Domain name to batch; all must share signal length, sampling rate,
        channels and units (see :func:`gearpipe.io.concat_batches`).
    prefix_ids : bool or None, default=None
        As in :func:`combine_tables`: prefix ``recording_id`` and
        ``signal_id`` with ``'<domain>:'`` when they collide (None, with a
        warning), always (True) or never (False: a collision raises).

    Returns
    -------
    SignalBatch
        The signals in the order of ``batches``; ``meta['domain']`` names the
        domain of each; ``info['domains']`` holds each batch's ``info``.

    Raises
    ------
    ParameterError
        If the batches differ in shape, fs, channels or units (from
        :func:`gearpipe.io.concat_batches`), or ids collide with
        ``prefix_ids=False``.

    Warns
    -----
    UserWarning
        For classes of ``severity`` present in only one domain.
    """
    from ..io import SignalBatch, concat_batches

    what = "combine_batches"
    _check_dict("batches", batches, "SignalBatch")
    for dom, b in batches.items():
        if not isinstance(b, SignalBatch):
            raise TypeError(f"{what}: batch {dom!r} must be a SignalBatch, got {type(b).__name__}.")
    _check_labels({d: b.meta for d, b in batches.items()}, "severity", what)
    metas = _prefixed({d: b.meta for d, b in batches.items()}, prefix_ids, what)
    parts = []
    for dom, b in batches.items():
        meta = _set_domain(metas[dom], dom, what)
        parts.append(SignalBatch(signals=b.signals, fs=b.fs, meta=meta.reset_index(drop=True), speed=b.speed,
                                 tach=b.tach, channels=list(b.channels), units=dict(b.units), info=dict(b.info)))
    out = concat_batches(parts)
    out.info = {"domains": {dom: dict(b.info) for dom, b in batches.items()}}
    return out


def _mask_one(table, column, value):
    if column not in table.columns:
        check_option("filter column", column, list(table.columns))
    col = table[column]
    if callable(value):
        mask = np.asarray(value(col), dtype=bool)
        if mask.shape != (len(table),):
            raise ParameterError(
                f"The filter on {column!r} must return one boolean per row ({len(table)}), got shape {mask.shape}."
            )
        return mask
    values = list(value) if isinstance(value, (list, tuple, set, frozenset, np.ndarray, pd.Index)) else [value]
    if not values:
        raise ParameterError(f"The filter on {column!r} is an empty list; name at least one value.")
    present = pd.unique(col).tolist()
    absent = [v for v in values if v not in present]
    if absent:
        listed = ", ".join(repr(p) for p in present[:20])
        more = f" (and {len(present) - 20} more)" if len(present) > 20 else ""
        raise ParameterError(
            f"Invalid value for the filter on {column!r}: {absent[0]!r} does not occur in the table; "
            f"present values are {listed}{more}."
        )
    return col.isin(values).to_numpy()


def select_mask(table: pd.DataFrame, filters: dict[str, Any] | Callable[..., Any] | None = None, /,
                **columns) -> np.ndarray:
    """Boolean mask of the rows of ``table`` that pass every filter.

    Parameters
    ----------
    table : pandas.DataFrame
        A feature table (or metadata).
    filters : dict, callable or None, default=None
        A dict of filters as in ``**columns``, or a callable
        ``filters(table) -> bool array`` of one value per row. None (and no
        ``columns``) selects every row.
    **columns
        ``column=value``: the rows whose ``column`` equals ``value``; a list
        or tuple of values selects any of them; a callable gets the column
        (a Series) and returns a boolean array. All filters must hold
        (logical and).

    Returns
    -------
    mask : ndarray of bool, shape (n_rows,)

    Raises
    ------
    ParameterError
        If a column does not exist (with a close match), a value does not
        occur in the column (listing the values that do), or a callable
        returns the wrong shape.
    """
    validate_type("table", table, pd.DataFrame)
    mask = np.ones(len(table), dtype=bool)
    if filters is not None:
        if callable(filters):
            out = np.asarray(filters(table), dtype=bool)
            if out.shape != (len(table),):
                raise ParameterError(
                    f"A callable filter must return one boolean per row ({len(table)}), got shape {out.shape}."
                )
            mask &= out
        elif isinstance(filters, dict):
            for column, value in filters.items():
                mask &= _mask_one(table, column, value)
        else:
            raise TypeError(f"A filter must be a dict, a callable or None, got {type(filters).__name__}.")
    for column, value in columns.items():
        mask &= _mask_one(table, column, value)
    return mask


def select(table: pd.DataFrame, filters: dict[str, Any] | Callable[..., Any] | None = None, /,
           **columns) -> pd.DataFrame:
    """The rows of ``table`` that pass every filter (see :func:`select_mask`).

    Parameters
    ----------
    table : pandas.DataFrame
        A feature table, e.g. from :func:`combine_tables`.
    filters : dict, callable or None, default=None
        A dict of ``column: value`` filters or a callable on the table.
    **columns
        ``column=value`` filters, e.g. ``domain='sim'``,
        ``condition=['f20hz', 'f40hz']``, ``load=lambda s: s >= 50``.

    Returns
    -------
    pandas.DataFrame
        The selected rows, with the index of ``table`` kept (so that
        selections can be traced back) and its ``attrs``.

    Examples
    --------
    >>> import pandas as pd
    >>> t = pd.DataFrame({"domain": ["sim", "sim", "real"], "load": [0, 50, 50]})
    >>> select(t, domain="sim", load=lambda s: s > 10).index.tolist()
    [1]
    """
    return table.loc[select_mask(table, filters, **columns)]
