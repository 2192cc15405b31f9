"""Readers for recorded vibration files: one entry point, :func:`read_signal`.

Supported formats, chosen by the file name's extension:

========================  ==============================================
``.csv``, ``.csv.gz``     pandas; columns by name or 0-based index
``.txt``, ``.txt.gz``     same as CSV (comma separated unless ``sep``)
``.mat``                  MATLAB v4/v5/v7 (:func:`scipy.io.loadmat`) and
                          v7.3 (HDF5, read with :mod:`h5py`)
``.npy``                  one array
``.npz``                  one array per key
``.wav``                  :func:`scipy.io.wavfile.read`; fs from the file
``.parquet``, ``.pq``     pandas / pyarrow
========================  ==============================================

Every reader returns float data with time on the last axis and checks that
all values are finite, naming the file, the channel and the first bad row.
"""
from __future__ import annotations

import fnmatch
import gzip
import numbers
import re
from pathlib import Path

import numpy as np
import pandas as pd

from .._validation import DataFormatError, GearpipeError, ParameterError, _suggest, check_fs, check_option

__all__ = ["read_signal", "SUPPORTED_FORMATS"]

#: Extension -> format name, in the order they are listed in error messages.
SUPPORTED_FORMATS = {
    ".csv": "csv",
    ".csv.gz": "csv",
    ".txt": "csv",
    ".txt.gz": "csv",
    ".mat": "mat",
    ".npy": "npy",
    ".npz": "npz",
    ".wav": "wav",
    ".parquet": "parquet",
    ".pq": "parquet",
}
_GLOB_CHARS = set("*?[")


def _format_of(path):
    name = path.name.lower()
    for ext in sorted(SUPPORTED_FORMATS, key=len, reverse=True):
        if name.endswith(ext):
            return SUPPORTED_FORMATS[ext]
    raise DataFormatError(
        f"{path}: unknown file format (extension {''.join(path.suffixes) or 'none'!r}). "
        f"Supported formats are {', '.join(SUPPORTED_FORMATS)}."
    )


def _listing(names, limit=40):
    names = [str(n) for n in names]
    shown = ", ".join(repr(n) for n in names[:limit])
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return f"[{shown}{more}]" if names else "none"


def _as_list(value):
    """Return (list_of_selectors or None, was_scalar)."""
    if value is None:
        return None, False
    if isinstance(value, (str, numbers.Integral)) and not isinstance(value, bool):
        return [value], True
    try:
        items = list(value)
    except TypeError:
        raise TypeError(
            f"A column or variable selector must be a name, an integer index or a list of them, "
            f"got {value!r} ({type(value).__name__})."
        ) from None
    if not items:
        raise ParameterError("An empty list of columns or variables was given; name at least one.")
    return items, False


def _check_finite(path, data, names, *, row_offset=0, row_word="sample"):
    """Raise DataFormatError at the first non-finite value of ``data`` (n_channels, n_samples)."""
    finite = np.isfinite(data)
    if finite.all():
        return
    for i, name in enumerate(names):
        bad = np.flatnonzero(~finite[i])
        if bad.size:
            row = int(bad[0])
            where = f"{row_word} {row}"
            if row_offset:
                where += f" (line {row + row_offset} of the file)"
            raise DataFormatError(
                f"{path}: column {name!r} holds a non-finite value ({data[i, row]!r}) at {where}; "
                f"{bad.size} bad value(s) in that column. Clean or interpolate the file before import."
            )


def _finish(path, data, names, mode, *, row_word="sample"):
    """Common tail: float dtype, finite check, shape by selection ``mode``.

    ``mode`` is 'scalar' (1-D), 'list' (2-D) or 'auto' (1-D when one channel).
    """
    data = np.asarray(data)
    if not np.issubdtype(data.dtype, np.floating):
        data = data.astype(np.float64)
    data = np.atleast_2d(data)
    if data.shape[-1] == 0:
        raise DataFormatError(f"{path}: no samples in the selected data {names}.")
    _check_finite(path, data, names, row_word=row_word)
    if mode == "scalar" or (mode == "auto" and data.shape[0] == 1):
        return np.ascontiguousarray(data[0]), list(names)
    return np.ascontiguousarray(data), list(names)


def _merge_fs(path, file_fs, fs):
    """Reconcile the sampling rate stored in a file with the one given by the user."""
    fs = check_fs(fs, required=False)
    if file_fs is None:
        return fs
    file_fs = float(file_fs)
    if fs is not None and not np.isclose(fs, file_fs, rtol=1e-9, atol=0):
        raise ParameterError(
            f"{path}: the file states fs={file_fs:g} Hz but fs={fs:g} Hz was given. "
            "Drop the fs argument to use the file's value, or fix the file."
        )
    return file_fs


# --------------------------------------------------------------------------- CSV


def _open_text(path):
    if path.name.lower().endswith(".gz"):
        return gzip.open(path, "rt", newline="")
    return open(path, newline="")


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_csv(path, column, *, header, sep):
    check_option("header", header, ["infer", True, False])
    try:
        with _open_text(path) as fh:
            first = fh.readline()
    except (OSError, EOFError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{path}: cannot read as text ({err}).") from None
    if not first.strip():
        raise DataFormatError(f"{path}: the file is empty or starts with a blank line.")
    fields = [f.strip().strip('"').strip("'") for f in first.rstrip("\r\n").split(sep)]
    if header == "infer":
        has_header = not all(_is_number(f) for f in fields if f != "")
    else:
        has_header = bool(header)
    names = fields if has_header else [f"col{i}" for i in range(len(fields))]

    selectors, _ = _as_list(column)
    if selectors is None:
        idx = list(range(len(names)))
    else:
        idx = []
        for sel in selectors:
            if isinstance(sel, numbers.Integral) and not isinstance(sel, bool):
                if not -len(names) <= sel < len(names):
                    raise DataFormatError(
                        f"{path}: column index {sel} is out of range; the file has {len(names)} "
                        f"column(s): {_listing(names)}."
                    )
                idx.append(int(sel) % len(names))
            elif isinstance(sel, str) and sel in names:
                idx.append(names.index(sel))
            elif isinstance(sel, str) and not has_header:
                raise DataFormatError(
                    f"{path}: column {sel!r} requested by name, but the file has no header row. "
                    f"Refer to its {len(names)} column(s) by 0-based index instead."
                )
            else:
                raise DataFormatError(
                    f"{path}: no column {sel!r}. Available columns are {_listing(names)}."
                    f"{_suggest(sel, names)}"
                )
    try:
        frame = pd.read_csv(
            path, sep=sep, header=0 if has_header else None, usecols=idx, low_memory=False,
            skipinitialspace=True,
        )
    except (ValueError, pd.errors.ParserError, OSError, EOFError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{path}: cannot parse as CSV ({err}).") from None
    # usecols returns columns in file order; restore the requested order.
    frame.columns = range(frame.shape[1])
    order = {c: k for k, c in enumerate(sorted(set(idx)))}
    cols = []
    offset = 2 if has_header else 1  # 0-based data row -> 1-based file line
    for i in idx:
        raw = frame[order[i]]
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise DataFormatError(
                f"{path}: column {names[i]!r} holds a non-finite or non-numeric value "
                f"({raw.iloc[row]!r}) at row {row} (line {row + offset} of the file); "
                f"{int(bad.sum())} bad value(s) in that column. Clean or interpolate the file before import."
            )
        cols.append(values)
    return np.vstack(cols), [names[i] for i in idx], "row"


# ------------------------------------------------------------------------ Parquet


def _read_parquet(path, column):
    import pyarrow.parquet as pq

    try:
        names = list(pq.read_schema(path).names)
    except Exception as err:  # pyarrow raises several types for corrupt files
        raise DataFormatError(f"{path}: cannot read as Parquet ({err}).") from None
    names = [n for n in names if not n.startswith("__index_level_")]
    selectors, _ = _as_list(column)
    if selectors is None:
        chosen = names
    else:
        chosen = []
        for sel in selectors:
            if isinstance(sel, numbers.Integral) and not isinstance(sel, bool):
                if not -len(names) <= sel < len(names):
                    raise DataFormatError(
                        f"{path}: column index {sel} is out of range; the file has {len(names)} "
                        f"column(s): {_listing(names)}."
                    )
                chosen.append(names[sel])
            elif sel in names:
                chosen.append(sel)
            else:
                raise DataFormatError(
                    f"{path}: no column {sel!r}. Available columns are {_listing(names)}.{_suggest(sel, names)}"
                )
    frame = pd.read_parquet(path, columns=list(dict.fromkeys(chosen)))
    cols = []
    for name in chosen:
        raw = frame[name]
        if not (pd.api.types.is_numeric_dtype(raw) or pd.api.types.is_bool_dtype(raw)):
            raise DataFormatError(f"{path}: column {name!r} is not numeric (dtype {raw.dtype}).")
        cols.append(raw.to_numpy(dtype=np.float64, na_value=np.nan))
    return np.vstack(cols), chosen, "row"


# ------------------------------------------------------------- arrays (npy/npz/mat)


def _orient(path, arr, label, time_axis):
    """Return ``arr`` as (n_channels, n_samples) following ``time_axis``."""
    arr = np.asarray(arr)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise DataFormatError(f"{path}: {label} is not numeric (dtype {arr.dtype}).")
    if np.iscomplexobj(arr):
        raise DataFormatError(f"{path}: {label} is complex; vibration signals must be real.")
    if arr.ndim == 0:
        raise DataFormatError(f"{path}: {label} is a scalar, not a signal.")
    if arr.ndim == 1:
        return arr[np.newaxis, :]
    arr = np.squeeze(arr) if arr.ndim > 2 else arr
    if arr.ndim == 1:
        return arr[np.newaxis, :]
    if arr.ndim != 2:
        raise DataFormatError(
            f"{path}: {label} has shape {arr.shape}; only 1-D and 2-D arrays are signals."
        )
    if time_axis is None:
        time_axis = 0 if arr.shape[0] > arr.shape[1] else 1
    check_option("time_axis", time_axis, [None, 0, 1, -1])
    return arr.T if time_axis == 0 else arr


def _select_rows(path, arr2d, column, base_names, label):
    selectors, _ = _as_list(column)
    if selectors is None:
        return arr2d, list(base_names)
    rows = []
    for sel in selectors:
        if isinstance(sel, numbers.Integral) and not isinstance(sel, bool) and -len(base_names) <= sel < len(base_names):
            rows.append(int(sel) % len(base_names))
        elif isinstance(sel, str) and sel in base_names:
            rows.append(base_names.index(sel))
        else:
            raise DataFormatError(
                f"{path}: no channel {sel!r} in {label}; it has {len(base_names)} channel(s): "
                f"{_listing(base_names)} (or 0-based indices)."
            )
    return arr2d[rows], [base_names[r] for r in rows]


def _match_names(path, selector, available, kind):
    """Resolve an exact name, a glob or a ``re:`` regex to exactly one available name."""
    if selector in available:
        return selector
    if not isinstance(selector, str):
        raise TypeError(f"A {kind} must be given by name (str), got {selector!r}.")
    if selector.startswith("re:"):
        try:
            pattern = re.compile(selector[3:])
        except re.error as err:
            raise ParameterError(f"Invalid regular expression {selector[3:]!r} for the {kind}: {err}.") from None
        hits = [n for n in available if pattern.search(n)]
    elif _GLOB_CHARS & set(selector):
        hits = fnmatch.filter(available, selector)
    else:
        hits = []
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise DataFormatError(
            f"{path}: the {kind} pattern {selector!r} matches {len(hits)} names {_listing(hits)}; "
            "give a pattern that matches exactly one, or list them."
        )
    raise DataFormatError(
        f"{path}: no {kind} {selector!r}. Available {kind}s are {_listing(available)}."
        f"{_suggest(selector, available)} Patterns may be globs ('*_DE_time') or regular "
        "expressions prefixed with 're:'."
    )


def _read_named(path, container_label, available, getter, variable, column, time_axis):
    """Shared logic of npz and mat: pick variable(s), orient, pick columns."""
    selectors, _ = _as_list(variable)
    if selectors is None:
        if len(available) != 1:
            raise DataFormatError(
                f"{path}: holds {len(available)} {container_label}s {_listing(available)}; "
                f"say which one with variable=..."
            )
        selectors = [available[0]]
    names_found = [_match_names(path, s, available, container_label) for s in selectors]
    if len(names_found) == 1:
        name = names_found[0]
        arr = _orient(path, getter(name), f"{container_label} {name!r}", time_axis)
        base = [name] if arr.shape[0] == 1 else [f"{name}[{i}]" for i in range(arr.shape[0])]
        return _select_rows(path, arr, column, base, f"{container_label} {name!r}")
    rows = []
    for name in names_found:
        arr = _orient(path, getter(name), f"{container_label} {name!r}", time_axis)
        if column is not None:
            if not isinstance(column, numbers.Integral) or isinstance(column, bool):
                raise ParameterError(
                    "With several variables, 'column' must be one integer index that picks the same "
                    f"column of each, got {column!r}."
                )
            arr, _ = _select_rows(path, arr, column, [f"{name}[{i}]" for i in range(arr.shape[0])],
                                  f"{container_label} {name!r}")
        if arr.shape[0] != 1:
            raise DataFormatError(
                f"{path}: {container_label} {name!r} has {arr.shape[0]} channels; when several "
                f"{container_label}s are listed each must be a vector (or select one column)."
            )
        rows.append(arr[0])
    lengths = {len(r) for r in rows}
    if len(lengths) > 1:
        raise DataFormatError(
            f"{path}: the {container_label}s {names_found} have different lengths "
            f"{[len(r) for r in rows]}; they cannot be channels of one signal."
        )
    return np.vstack(rows), names_found


def _read_scalar_fs(path, getter, available, fs_variable, kind):
    if fs_variable is None:
        return None
    name = _match_names(path, fs_variable, available, kind)
    value = np.asarray(getter(name)).squeeze()
    if value.size != 1 or not np.issubdtype(value.dtype, np.number):
        raise DataFormatError(f"{path}: {kind} {name!r} should hold the sampling rate as one number, "
                              f"got shape {np.shape(value)}.")
    return float(value)


def _read_npy(path, column, time_axis):
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as err:
        raise DataFormatError(f"{path}: cannot read as .npy ({err}).") from None
    arr = _orient(path, arr, "the array", time_axis)
    base = [f"ch{i}" for i in range(arr.shape[0])]
    return _select_rows(path, arr, column, base, "the array")


def _read_npz(path, variable, column, time_axis, fs_variable):
    try:
        with np.load(path, allow_pickle=False) as z:
            store = {k: z[k] for k in z.files}
    except (ValueError, OSError) as err:
        raise DataFormatError(f"{path}: cannot read as .npz ({err}).") from None
    fs_name = None
    if fs_variable is not None:
        fs_name = _match_names(path, fs_variable, list(store), "key")
    available = [k for k in store if k != fs_name]
    file_fs = _read_scalar_fs(path, store.__getitem__, list(store), fs_variable, "key")
    data, names = _read_named(path, "key", available, store.__getitem__, variable, column, time_axis)
    return data, names, file_fs


# MATLAB -------------------------------------------------------------------------

_MAT_NUMERIC = {"double", "single", "int8", "int16", "int32", "int64",
                "uint8", "uint16", "uint32", "uint64", "logical"}


def _is_hdf5(path):
    import h5py

    try:
        return h5py.is_hdf5(path)
    except OSError:
        return False


def _read_mat(path, variable, column, time_axis, fs_variable):
    if _is_hdf5(path):
        return _read_mat73(path, variable, column, time_axis, fs_variable)
    import scipy.io

    try:
        info = scipy.io.whosmat(path)
    except NotImplementedError:  # v7.3 without a recognisable HDF5 signature
        return _read_mat73(path, variable, column, time_axis, fs_variable)
    except (ValueError, OSError, TypeError) as err:
        raise DataFormatError(f"{path}: cannot read as a MATLAB file ({err}).") from None
    top = {name: cls for name, _shape, cls in info}
    struct_names = [n for n, c in top.items() if c == "struct"]
    cache = {}

    def load(name):
        if name not in cache:
            cache.update(scipy.io.loadmat(path, variable_names=[name], simplify_cells=True))
        return cache[name]

    available = [n for n, c in top.items() if c in _MAT_NUMERIC]
    # struct fields, one level deep, as 'struct.field'
    for sname in struct_names:
        value = load(sname)
        if isinstance(value, dict):
            for field, fv in value.items():
                if isinstance(fv, (np.ndarray, numbers.Number)) and np.asarray(fv).dtype != object:
                    available.append(f"{sname}.{field}")

    def getter(name):
        parts = name.split(".")
        value = load(parts[0])
        for p in parts[1:]:
            value = value[p]
        return np.asarray(value)

    file_fs = _read_scalar_fs(path, getter, available, fs_variable, "variable")
    if fs_variable is not None:
        fs_name = _match_names(path, fs_variable, available, "variable")
        available = [n for n in available if n != fs_name]
    data, names = _read_named(path, "variable", available, getter, variable, column, time_axis)
    return data, names, file_fs


def _read_mat73(path, variable, column, time_axis, fs_variable):
    import h5py

    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise DataFormatError(f"{path}: cannot read as a MATLAB v7.3 (HDF5) file ({err}).") from None
    with fh:
        available = []

        def visit(name, obj):
            if any(part.startswith("#") for part in name.split("/")):
                return
            if isinstance(obj, h5py.Dataset):
                cls = obj.attrs.get("MATLAB_class", b"double")
                cls = cls.decode() if isinstance(cls, bytes) else str(cls)
                if cls in _MAT_NUMERIC and np.issubdtype(obj.dtype, np.number):
                    available.append(name.replace("/", "."))

        fh.visititems(visit)

        def getter(name):
            # MATLAB writes column-major: an (n, 1) MATLAB vector is stored as (1, n).
            return np.asarray(fh[name.replace(".", "/")][()]).T

        file_fs = _read_scalar_fs(path, getter, available, fs_variable, "variable")
        if fs_variable is not None:
            fs_name = _match_names(path, fs_variable, available, "variable")
            available = [n for n in available if n != fs_name]
        data, names = _read_named(path, "variable", available, getter, variable, column, time_axis)
    return data, names, file_fs


# --------------------------------------------------------------------------- WAV


def _read_wav(path, column):
    import scipy.io.wavfile

    try:
        rate, raw = scipy.io.wavfile.read(path)
    except (ValueError, OSError) as err:
        raise DataFormatError(f"{path}: cannot read as WAV ({err}).") from None
    raw = np.asarray(raw)
    if raw.dtype == np.uint8:
        data = (raw.astype(np.float64) - 128.0) / 128.0
    elif np.issubdtype(raw.dtype, np.integer):
        data = raw.astype(np.float64) / float(2 ** (8 * raw.dtype.itemsize - 1))
    else:
        data = raw
    data = data.reshape(len(data), -1).T
    base = [f"ch{i}" for i in range(data.shape[0])]
    data, names = _select_rows(path, data, column, base, "the WAV file")
    return data, names, float(rate)


def _progress(iterable, enabled, desc, total=None):
    """Wrap ``iterable`` in a tqdm bar on stderr when ``enabled`` (hidden when not a terminal)."""
    if not enabled:
        return iterable
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a declared dependency
        return iterable
    return tqdm(iterable, desc=desc, unit="file", total=total, disable=None, leave=False)


# ----------------------------------------------------------------------- entry


def read_signal(path: str | Path, *, column: str | int | list[str | int] | None = None,
                variable: str | list[str] | None = None, fs: float | None = None, header: str | bool = "infer",
                sep: str = ",", time_axis: int | None = None,
                fs_variable: str | None = None) -> tuple[np.ndarray, float | None, list[str]]:
    """Read one recorded vibration file.

    Parameters
    ----------
    path : str or Path
        The file; its format follows from the extension (see ``SUPPORTED_FORMATS``).
    column : str, int, list of str or int, or None, default=None
        Channel(s) to read. For CSV and Parquet a column name or 0-based index;
        for WAV, ``.npy`` and a 2-D MATLAB/``.npz`` variable a 0-based channel
        index (or the names ``'ch0'``, ``'var[1]'`` reported as channel names).
        ``None`` reads every channel. A scalar returns a 1-D array, a list a
        2-D array.
    variable : str, list of str or None, default=None
        The MATLAB variable or ``.npz`` key. An exact name, a struct field as
        ``'struct.field'``, a glob (``'*_DE_time'``) or a regular expression
        prefixed with ``'re:'``; a pattern must match exactly one name. A list
        stacks several vectors as channels. ``None`` is allowed when the file
        holds a single numeric variable.
    fs : float or None, default=None
        Sampling rate in Hz, if known. Files that store a rate (WAV, or a
        ``fs_variable``) must agree with it.
    header : {'infer', True, False}, default='infer'
        CSV only: whether the first line holds column names. ``'infer'``
        treats the first line as a header unless every field is a number.
    sep : str, default=','
        CSV only: the field separator.
    time_axis : {None, 0, 1}, default=None
        Arrays only (``.npy``, ``.npz``, ``.mat``): the axis of a 2-D array
        that runs over time. ``None`` takes the longer axis (the last on a tie).
    fs_variable : str or None, default=None
        MATLAB/``.npz`` only: the name of a scalar variable that holds the
        sampling rate in Hz.

    Returns
    -------
    data : ndarray of shape (n_samples,) or (n_channels, n_samples)
        The signal, floating point, time on the last axis. Integer WAV PCM is
        scaled to [-1, 1).
    fs : float or None
        Sampling rate in Hz: from the file if it stores one, else ``fs``.
    channel_names : list of str
        One name per channel.

    Raises
    ------
    DataFormatError
        For an unknown extension (listing the supported formats), a missing
        column or variable (listing the available ones), non-numeric or
        non-finite values (naming the column and the first bad row), or an
        unreadable file.
    FileNotFoundError
        If ``path`` does not exist.
    ParameterError
        If ``fs`` disagrees with the rate stored in the file.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> p = os.path.join(d, "x.csv")
    >>> _ = open(p, "w").write("a1,a2\\n1,2\\n3,4\\n5,6\\n")
    >>> data, fs, names = read_signal(p, column="a2")
    >>> data, fs, names
    (array([2., 4., 6.]), None, ['a2'])
    """
    path = Path(path)
    fmt = _format_of(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file.")
    if not path.is_file():
        raise DataFormatError(f"{path}: is a directory, not a file.")
    if variable is not None and fmt not in ("mat", "npz"):
        raise ParameterError(
            f"{path}: 'variable' selects a MATLAB variable or an .npz key, but this is a {fmt} file; "
            "use 'column' instead."
        )
    if column is not None:
        mode = "scalar" if _as_list(column)[1] else "list"
    elif variable is not None and not _as_list(variable)[1]:
        mode = "list"
    else:
        mode = "auto"
    file_fs, row_word = None, "sample"
    try:
        if fmt == "csv":
            data, names, row_word = _read_csv(path, column, header=header, sep=sep)
        elif fmt == "parquet":
            data, names, row_word = _read_parquet(path, column)
        elif fmt == "npy":
            data, names = _read_npy(path, column, time_axis)
        elif fmt == "npz":
            data, names, file_fs = _read_npz(path, variable, column, time_axis, fs_variable)
        elif fmt == "mat":
            data, names, file_fs = _read_mat(path, variable, column, time_axis, fs_variable)
        else:  # wav
            data, names, file_fs = _read_wav(path, column)
        data, names = _finish(path, data, names, mode, row_word=row_word)
    except (GearpipeError, TypeError, MemoryError):
        raise
    except Exception as err:  # a corrupt file makes the third-party readers raise almost anything
        raise DataFormatError(f"{path}: cannot read as {fmt}, the file is corrupt or truncated "
                              f"({type(err).__name__}: {err}).") from None
    return data, _merge_fs(path, file_fs, fs), names
