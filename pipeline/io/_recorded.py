"""Recorded datasets: a manifest table (JSON or CSV) -> a gearpipe dataset.

A manifest has one row per file. Paths are relative to the manifest. In CSV,
list-valued fields (``channels``, ``channel_names``, ``variable``) separate
their items with ``;``, and an item made of digits is a 0-based index. In JSON
the manifest is either a list of rows or an object::

    {
      "name": "my-rig", "description": "...", "licence": "...",
      "defaults": {"fs": 25600, "z1": 32, "load_unit": "Nm", "channels": ["acc_x"]},
      "recordings": [
        {"path": "run1.csv", "speed": 30, "load": 50, "fault_type": "healthy", "severity": 0},
        {"path": "run2.mat", "variable": "*_DE_time", "tach": "tach", "pulses_per_rev": 1,
         "load": 50, "fault_type": "crack", "severity": 2, "severity_value": 1.5,
         "severity_unit": "mm"}
      ]
    }

Row fields (see ``MANIFEST_FIELDS``):

path (required)
    The file, relative to the manifest (any format of :func:`read_signal`).
channels
    Column names/indices (CSV, Parquet) or channel indices (WAV, arrays) of
    the vibration channels; default all (minus speed / tach columns).
variable
    MATLAB variable or ``.npz`` key: a name, a glob or ``re:`` regex.
channel_names
    Names stored in the dataset; default the ``channels`` entries.
fs
    Sampling rate in Hz; empty = unknown (WAV files supply their own).
speed
    Input-shaft speed: a number (constant) or the name of a speed column in the
    same file. ``speed_unit`` is ``'Hz'`` (default) or ``'rpm'``.
tach, pulses_per_rev
    Instead of ``speed``: a tachometer pulse channel and its pulses per input
    revolution (default 1). Needs ``fs``.
load, load_unit
    Load value and its unit (``'%'``, ``'Nm'``, ...); empty = unknown.
fault_type, severity (required), severity_value, severity_unit
    Labels: class name, integer severity grade, physical magnitude.
recording_id
    Default: the file name without extension. Files sharing an id are treated
    as one recording by the splits.
condition
    Default ``'speed{speed_hz:.4g}hz_load{load:.4g}'``.
z1
    Teeth of the input (pinion) gear; ``mesh_hz = speed_hz * z1``, else NaN.
time_axis, header, fs_variable
    Passed to :func:`read_signal`.
meta_*
    Any column named ``meta_xxx`` is copied to the dataset as ``xxx``.
"""
from __future__ import annotations

import json
import math
import numbers
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._validation import DataFormatError, ParameterError, _suggest, check_fs, ensure_int
from ._dataset import REQUIRED_META, SignalBatch, check_dataset_target, write_dataset
from ._validate import validate_meta
from ._loaders import _progress, read_signal
from ._windows import concat_batches, window_batch

__all__ = ["read_manifest", "read_recorded", "import_recorded", "MANIFEST_FIELDS"]

MANIFEST_FIELDS = (
    "path", "channels", "variable", "channel_names", "fs", "fs_variable", "speed", "speed_unit",
    "tach", "pulses_per_rev", "load", "load_unit", "fault_type", "severity", "severity_value",
    "severity_unit", "recording_id", "condition", "z1", "time_axis", "header",
)
_REQUIRED_FIELDS = ("path", "fault_type", "severity")
_LIST_FIELDS = ("channels", "channel_names", "variable")


def _stem(path):
    name = Path(path).name
    for ext in (".csv.gz", ".txt.gz"):
        if name.lower().endswith(ext):
            return name[: -len(ext)]
    return Path(name).stem


def _missing(value):
    if value is None:
        return True
    if isinstance(value, str):
        return value.strip() == ""
    if isinstance(value, float):
        return math.isnan(value)
    return False


def _check_conflicting_labels(rows, items):
    """The same file (and variable and channels) listed twice must carry the same class."""
    first = {}
    for row, it in zip(rows, items):
        key = (str((row.base_dir / row.text("path")).resolve()), row.text("variable"), str(row.get("channels")))
        label = (it["meta"]["fault_type"], int(it["meta"]["severity"]))
        if key in first and first[key][1] != label:
            raise row.err(f"file {row.text('path')!r} is listed again with class {label[0]}/{label[1]}, but "
                          f"{first[key][0]} gives it {first[key][1][0]}/{first[key][1][1]}; one recording has one "
                          "class.")
        first.setdefault(key, (row.label, label))


class _Row:
    """One manifest row with its label for error messages."""

    def __init__(self, fields, label, base_dir, csv_strings):
        self.label = label
        self.base_dir = base_dir
        self.csv = csv_strings
        self.raw = {k: v for k, v in fields.items() if not _missing(v)}

    def err(self, msg, cls=DataFormatError):
        return cls(f"{self.label}: {msg}")

    def get(self, key, default=None):
        return self.raw.get(key, default)

    def text(self, key, default=None):
        v = self.get(key, default)
        return None if v is None else str(v).strip()

    def number(self, key, default=None):
        v = self.get(key)
        if v is None:
            return default
        try:
            out = float(v)
        except (TypeError, ValueError):
            raise self.err(f"field {key!r} must be a number, got {v!r}.") from None
        if not math.isfinite(out):
            raise self.err(f"field {key!r} must be finite, got {v!r}.")
        return out

    def integer(self, key, default=None):
        v = self.number(key)
        if v is None:
            return default
        if v != int(v):
            raise self.err(f"field {key!r} must be an integer, got {self.get(key)!r}.")
        return int(v)

    def items(self, key):
        v = self.get(key)
        if v is None:
            return None
        if isinstance(v, str):
            parts = [p.strip() for p in v.replace("|", ";").split(";")] if self.csv else [v]
            if any(p == "" for p in parts):
                raise self.err(f"field {key!r} has an empty item in {v!r}; separate items with ';'.")
            return [int(p) if self.csv and p.isdigit() else p for p in parts]
        if isinstance(v, numbers.Integral):
            return [int(v)]
        if isinstance(v, (list, tuple)):
            if not v:
                raise self.err(f"field {key!r} is an empty list.")
            return list(v)
        raise self.err(f"field {key!r} must be a name, an index or a list, got {v!r}.")

    def selector(self, key):
        """A column/channel given by name or (CSV: digits) index."""
        v = self.get(key)
        if isinstance(v, str) and self.csv and v.strip().isdigit():
            return int(v)
        return v.strip() if isinstance(v, str) else v


def read_manifest(manifest_path: str | Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a recorded-dataset manifest (``.json`` or ``.csv``).

    Parameters
    ----------
    manifest_path : str or Path
        The manifest file; relative paths in it are taken from its folder.

    Returns
    -------
    rows : pandas.DataFrame
        One row per file with the fields as given (defaults applied), plus
        ``row_label`` (how errors refer to the row) and ``abs_path``.
    info : dict
        Top-level JSON entries other than ``defaults`` and ``recordings``
        (name, description, licence, ...).

    Raises
    ------
    DataFormatError
        For an unreadable manifest, an unknown field (with a suggestion), a
        missing required field, or a row whose file does not exist (naming
        the row and the path).
    """
    rows, info = _parse_manifest(Path(manifest_path))
    table = pd.DataFrame([{**r.raw, "row_label": r.label, "abs_path": str(_resolve(r))} for r in rows])
    return table, info


def _parse_manifest(mpath):
    if not mpath.is_file():
        raise FileNotFoundError(f"{mpath}: manifest not found.")
    base = mpath.parent
    suffix = mpath.suffix.lower()
    info = {}
    if suffix == ".json":
        try:
            doc = json.loads(mpath.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise DataFormatError(f"{mpath}: not valid JSON ({err}).") from None
        if isinstance(doc, list):
            records, defaults = doc, {}
        elif isinstance(doc, dict):
            if "recordings" not in doc:
                raise DataFormatError(f"{mpath}: a JSON manifest object needs a 'recordings' list.")
            records, defaults = doc["recordings"], doc.get("defaults", {}) or {}
            info = {k: v for k, v in doc.items() if k not in ("recordings", "defaults")}
        else:
            raise DataFormatError(f"{mpath}: a JSON manifest is a list of rows or an object with 'recordings'.")
        if not isinstance(records, list) or not all(isinstance(r, dict) for r in records):
            raise DataFormatError(f"{mpath}: 'recordings' must be a list of objects, one per file.")
        if not isinstance(defaults, dict):
            raise DataFormatError(f"{mpath}: 'defaults' must be an object of field values.")
        _check_fields(mpath, "defaults", defaults)
        rows = [
            _Row({**defaults, **rec}, f"{mpath} recordings[{i}]", base, csv_strings=False)
            for i, rec in enumerate(records)
        ]
        for r, rec in zip(rows, records):
            _check_fields(mpath, r.label, rec)
    elif suffix == ".csv":
        try:
            frame = pd.read_csv(mpath, dtype=str, keep_default_na=False, skipinitialspace=True)
        except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as err:
            raise DataFormatError(f"{mpath}: cannot parse as CSV ({err}).") from None
        frame.columns = [str(c).strip() for c in frame.columns]
        _check_fields(mpath, "header", dict.fromkeys(frame.columns))
        rows = [
            _Row(rec, f"{mpath} row {i + 1} (line {i + 2})", base, csv_strings=True)
            for i, rec in enumerate(frame.to_dict("records"))
        ]
    else:
        raise DataFormatError(
            f"{mpath}: a manifest must be .json or .csv (YAML is not supported), got {suffix or 'no extension'!r}."
        )
    if not rows:
        raise DataFormatError(f"{mpath}: the manifest lists no recordings.")
    for r in rows:
        missing = [f for f in _REQUIRED_FIELDS if r.get(f) is None]
        if missing:
            raise r.err(f"missing required field(s) {missing}.")
        path = _resolve(r)
        if not path.is_file():
            raise r.err(f"file {r.text('path')!r} not found (looked for {path}).", FileNotFoundError)
    return rows, info


def _check_fields(mpath, where, fields):
    for key in fields:
        if key in MANIFEST_FIELDS or str(key).startswith("meta_"):
            continue
        raise DataFormatError(
            f"{mpath} {where}: unknown field {key!r}.{_suggest(key, MANIFEST_FIELDS)} Known fields are "
            f"{', '.join(MANIFEST_FIELDS)}; extra columns must be named 'meta_<name>'."
        )


def _resolve(row):
    p = Path(row.text("path"))
    return p if p.is_absolute() else row.base_dir / p


# --------------------------------------------------------------------- tach


def _tach_to_speed(pulses, fs, ppr, row):
    """Per-sample speed (Hz) and once-per-revolution times (s) from a pulse train."""
    x = np.asarray(pulses, dtype=np.float64)
    lo_v, hi_v = np.percentile(x, [1, 99])
    if not hi_v > lo_v:
        raise row.err("the tach channel is flat; no pulses to count.")
    mid = 0.5 * (lo_v + hi_v)
    hi, lo = mid + 0.2 * (hi_v - lo_v), mid - 0.2 * (hi_v - lo_v)
    # hysteresis state: 1 above hi, 0 below lo, carried forward in between
    state = np.where(x >= hi, 1.0, np.where(x <= lo, 0.0, np.nan))
    filled = pd.Series(state).ffill().to_numpy()
    rising = np.flatnonzero((filled[1:] == 1) & (filled[:-1] == 0)) + 1
    if rising.size:
        below = np.flatnonzero(x < mid)
        j = below[np.searchsorted(below, rising) - 1]  # last sample below mid before each edge
        frac = (mid - x[j]) / (x[j + 1] - x[j])
        t = (j + frac) / fs
    else:
        t = np.zeros(0)
    if t.size < 2 * ppr + 1:
        raise row.err(
            f"the tach channel has {t.size} rising edges; at least {2 * ppr + 1} are needed "
            f"for {ppr} pulse(s) per revolution."
        )
    mids = 0.5 * (t[1:] + t[:-1])
    inst = 1.0 / (ppr * np.diff(t))
    n = x.size
    speed = np.interp(np.arange(n) / fs, mids, inst)
    return speed, t[::ppr].copy()


# ------------------------------------------------------------------- reading


def _read_row(row, fs_arg):
    path = _resolve(row)
    fs_text = row.text("fs")
    fs_row = None if fs_text is None or fs_text.lower() in ("unknown", "none", "null", "nan") else row.number("fs")
    if fs_row is not None:
        fs_row = check_fs(fs_row, name=f"{row.label} fs")
        if fs_arg is not None and not np.isclose(fs_row, fs_arg, rtol=1e-9, atol=0):
            raise row.err(
                f"the manifest gives fs={fs_row:g} Hz but fs={fs_arg:g} Hz was passed; the fs argument "
                "only fills rows whose fs is unknown.", ParameterError)
    fs_in = fs_row if fs_row is not None else fs_arg

    speed_val = row.get("speed")
    tach = row.selector("tach")
    if speed_val is None and tach is None:
        raise row.err("no speed given; set 'speed' (a number in Hz, or a speed column) or 'tach'.")
    if speed_val is not None and tach is not None:
        raise row.err("give either 'speed' or 'tach', not both.")
    speed_col = None
    if speed_val is not None:
        try:
            speed_const = float(speed_val)
        except (TypeError, ValueError):
            speed_const, speed_col = None, row.selector("speed")
        else:
            if not math.isfinite(speed_const) or speed_const <= 0:
                raise row.err(f"'speed' must be a positive number of Hz (or rpm), got {speed_val!r}.")
    unit = (row.text("speed_unit") or "Hz")
    if unit.lower() not in ("hz", "rpm"):
        raise row.err(f"'speed_unit' must be 'Hz' or 'rpm', got {unit!r}.", ParameterError)
    to_hz = 1.0 / 60.0 if unit.lower() == "rpm" else 1.0
    ppr = row.integer("pulses_per_rev", 1)
    if ppr < 1:
        raise row.err(f"'pulses_per_rev' must be at least 1, got {ppr}.", ParameterError)

    channels = row.items("channels")
    aux = [c for c in (speed_col, tach) if c is not None]
    variable = row.items("variable")
    if variable is not None and len(variable) == 1:
        variable = variable[0]
    header = row.text("header", "infer")
    header = {"infer": "infer", "true": True, "yes": True, "1": True,
              "false": False, "no": False, "0": False}.get(str(header).lower(), header)
    time_axis = row.integer("time_axis")
    kwargs = dict(variable=variable, header=header, time_axis=time_axis, fs_variable=row.text("fs_variable"))
    try:
        if channels is None:
            data, fs, names = read_signal(path, fs=fs_in, **kwargs)
            data = np.atleast_2d(data)
            # every channel of the file except the speed / tach columns
            aux_idx = {}
            for a in aux:
                if isinstance(a, str) and a in names:
                    aux_idx[a] = names.index(a)
                elif isinstance(a, numbers.Integral) and -len(names) <= a < len(names):
                    aux_idx[a] = int(a) % len(names)
                else:
                    raise DataFormatError(f"{path}: no column {a!r}. Available columns are {names}."
                                          f"{_suggest(a, names)}")
            aux_data = {a: data[i] for a, i in aux_idx.items()}
            keep = [i for i in range(len(names)) if i not in aux_idx.values()]
            signals, names = data[keep], [names[i] for i in keep]
            if not names:
                raise DataFormatError(f"{path}: no vibration channel left after removing {aux}.")
        else:
            data, fs, names = read_signal(path, column=list(channels) + aux, fs=fs_in, **kwargs)
            data = np.atleast_2d(data)
            k = len(channels)
            signals, names = data[:k], names[:k]
            aux_data = dict(zip(aux, data[k:]))
    except DataFormatError as err:
        raise row.err(str(err)) from None
    except ParameterError as err:
        raise row.err(str(err), ParameterError) from None

    stored = row.items("channel_names")
    if stored is not None:
        if len(stored) != signals.shape[0]:
            raise row.err(f"'channel_names' has {len(stored)} names for {signals.shape[0]} channel(s) {names}.")
        names = [str(s) for s in stored]
    elif channels is not None:
        names = [str(c) for c in channels]

    speed, tach_times = None, None
    if speed_col is not None:
        speed = aux_data[speed_col] * to_hz
        if np.any(speed <= 0):
            bad = int(np.flatnonzero(speed <= 0)[0])
            warnings.warn(f"{row.label}: speed column {speed_col!r} is <= 0 at sample {bad} "
                          f"({speed[bad]:g} Hz); the mean speed is still used.", stacklevel=3)
        speed_hz = float(np.mean(speed))
    elif tach is not None:
        if fs is None:
            raise row.err("a 'tach' channel needs the sampling rate; give 'fs' in the manifest or --fs.",
                          ParameterError)
        speed, tach_times = _tach_to_speed(aux_data[tach], fs, ppr, row)
        speed_hz = float(np.mean(speed))
    else:
        speed_hz = speed_const * to_hz

    load = row.number("load", float("nan"))
    z1 = row.integer("z1")
    if z1 is not None and z1 < 1:
        raise row.err(f"'z1' (input-gear teeth) must be a positive integer, got {z1}.", ParameterError)
    severity = row.integer("severity")
    condition = row.text("condition")
    if condition is None:
        condition = f"speed{speed_hz:.4g}hz" + ("" if math.isnan(load) else f"_load{load:.4g}")
    meta = {
        "recording_id": row.text("recording_id") or _stem(row.text("path")),
        "fault_type": row.text("fault_type"),
        "severity": severity,
        "severity_value": row.number("severity_value", float("nan")),
        "speed_hz": speed_hz,
        "load": load,
        "mesh_hz": speed_hz * z1 if z1 is not None else float("nan"),
        "condition": condition,
        "z1": float("nan") if z1 is None else float(z1),
        "source_file": row.text("path"),
        "n_samples_file": int(signals.shape[-1]),
    }
    for k, v in row.raw.items():
        if k.startswith("meta_"):
            meta[k[5:]] = v
    units = {"load": row.text("load_unit") or "", "severity_value": row.text("severity_unit") or ""}
    return dict(row=row, signals=signals, fs=fs, names=names, speed=speed, tach=tach_times,
                meta=meta, units=units)


def _agree(items, key, what):
    first = items[0]
    for it in items[1:]:
        if it[key] != first[key]:
            raise it["row"].err(
                f"{what} {it[key]!r} differs from {first[key]!r} in {first['row'].label}; "
                "all files of one dataset must share it."
            )


def read_recorded(manifest_path: str | Path, *, fs: float | None = None, window: int | None = None,
                  hop: int | None = None, progress: bool = False) -> SignalBatch:
    """Read the files listed in a manifest into one :class:`SignalBatch`.

    Parameters
    ----------
    manifest_path : str or Path
        A ``.json`` or ``.csv`` manifest (see the module notes for the fields).
    fs : float or None, default=None
        Sampling rate in Hz for rows whose fs is unknown. Rows that state an
        fs must agree with it.
    window : int or None, default=None
        Cut each file into windows of this many samples (see
        :func:`window_batch`). ``None`` keeps whole files, truncated to the
        shortest one (with a warning) when their lengths differ.
    hop : int or None, default=None
        Step between windows in samples; default ``window``.
    progress : bool, default=False
        Show a progress bar over the files (on a terminal).

    Returns
    -------
    SignalBatch
        ``fs`` is ``None`` when unknown. ``speed`` holds a per-sample profile
        when any row gives a speed column or a tach channel (constant rows
        filled), ``tach`` the once-per-revolution times when every row has a
        tach channel. ``meta`` has the REQUIRED_META columns plus ``z1``,
        ``source_file``, ``n_samples_file`` and any ``meta_*`` columns.

    Raises
    ------
    FileNotFoundError
        If the manifest or a file it lists is missing (naming the row).
    DataFormatError, ParameterError
        For bad fields or files, naming the manifest row.
    """
    fs = check_fs(fs, required=False)
    if hop is not None and window is None:
        raise ParameterError("'hop' was given without 'window'; give the window length too.")
    rows, info = _parse_manifest(Path(manifest_path))
    items = [_read_row(r, fs) for r in _progress(rows, progress, "reading files")]
    _check_conflicting_labels(rows, items)
    for it in items:
        it["n_ch"] = it["signals"].shape[0]
        it["unit_load"], it["unit_sev"] = it["units"]["load"], it["units"]["severity_value"]
    _agree(items, "fs", "sampling rate")
    _agree(items, "n_ch", "number of channels")
    _agree(items, "names", "channel names (set 'channel_names' to store common names)")
    _agree(items, "unit_load", "load unit")
    _agree(items, "unit_sev", "severity unit")
    fs_out = items[0]["fs"]

    any_speed = any(it["speed"] is not None for it in items)
    all_tach = all(it["tach"] is not None for it in items)
    if any(it["tach"] is not None for it in items) and not all_tach:
        warnings.warn(
            f"Only {sum(it['tach'] is not None for it in items)} of {len(items)} files have a tach channel; "
            "the dataset keeps their speed profiles but stores no tach times.", stacklevel=2)
    rec_ids = [it["meta"]["recording_id"] for it in items]
    counts, seen = pd.Series(rec_ids).value_counts(), {}
    for it in items:
        rid = it["meta"]["recording_id"]
        if counts[rid] > 1:
            seen[rid] = seen.get(rid, -1) + 1
            it["meta"]["signal_id"] = f"{rid}_part{seen[rid]}"
        else:
            it["meta"]["signal_id"] = rid
        if any_speed and it["speed"] is None:
            it["speed"] = np.full(it["signals"].shape[-1], it["meta"]["speed_hz"])

    units = {"signals": "", **items[0]["units"]}
    info = {"source": "recorded", "manifest": str(Path(manifest_path).resolve()), **info}
    columns = list(REQUIRED_META) + [c for c in items[0]["meta"] if c not in REQUIRED_META]

    def one(it, n=None):
        n = it["signals"].shape[-1] if n is None else n
        sig = it["signals"][:, :n]
        sig = sig[0] if it["n_ch"] == 1 else sig
        return SignalBatch(
            signals=sig[np.newaxis], fs=fs_out,
            meta=pd.DataFrame([it["meta"]]).reindex(columns=columns + [c for c in it["meta"] if c not in columns]),
            speed=None if it["speed"] is None else it["speed"][np.newaxis, :n],
            tach=[it["tach"][it["tach"] < n / fs_out]] if all_tach else None,
            channels=list(it["names"]), units=units, info=info,
        )

    if window is not None:
        window = ensure_int("window", window, minimum=1)
        parts = []
        for it in items:
            if it["signals"].shape[-1] < window:
                raise it["row"].err(
                    f"the file has {it['signals'].shape[-1]} samples, fewer than the window of {window}.",
                    ParameterError)
            parts.append(window_batch(one(it), window, hop))
        batch = concat_batches(parts)
    else:
        lengths = [it["signals"].shape[-1] for it in items]
        n = min(lengths)
        if max(lengths) != n:
            warnings.warn(
                f"The files have different lengths ({n} to {max(lengths)} samples); all are truncated to "
                f"{n} samples, dropping {sum(lengths) - n * len(lengths)} samples in total. "
                "Pass window= to keep all the data as windows.", stacklevel=2)
        batch = concat_batches([one(it, n) for it in items])
    batch.meta = batch.meta.reset_index(drop=True)
    return batch


def import_recorded(manifest_path: str | Path, out_dir: str | Path, *, fs: float | None = None,
                    window: int | None = None, hop: int | None = None, overwrite: bool = False,
                    progress: bool = False) -> Path:
    """Import a recorded dataset described by a manifest into the gearpipe format.

    Parameters
    ----------
    manifest_path : str or Path
        A ``.json`` or ``.csv`` manifest.
    out_dir : str or Path
        The dataset directory to write.
    fs : float or None, default=None
        Sampling rate in Hz for rows whose fs is unknown.
    window, hop : int or None, default=None
        Optional windowing, as in :func:`read_recorded`.
    overwrite : bool, default=False
        Replace an existing dataset at ``out_dir``.
    progress : bool, default=False
        Show a progress bar over the files (on a terminal).

    Returns
    -------
    Path
        The dataset directory. All files are read and checked before anything
        is written, and the write is atomic, so nothing is written on failure.

    See Also
    --------
    read_recorded, gearpipe.io.load_dataset
    """
    out_dir = check_dataset_target(out_dir, overwrite)  # before reading every file
    batch = read_recorded(manifest_path, fs=fs, window=window, hop=hop, progress=progress)
    validate_meta(batch.meta, f"{manifest_path} (the recordings' labels)")  # name the manifest, not the output
    return write_dataset(batch, out_dir, overwrite=overwrite)
