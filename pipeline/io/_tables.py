"""Feature tables on disk: Parquet or CSV by extension, written atomically.

A table's ``attrs`` (the feature-extraction settings) go into the Parquet
metadata, or for CSV into a sidecar ``<name>.csv.attrs.json`` that records the
CSV's SHA-256, so a sidecar never describes another version of the table.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pandas as pd

from .._validation import DataFormatError, OutputError, ParameterError, umask_mode

__all__ = ["read_table", "write_table", "check_table_target", "TABLE_FORMATS"]

_CSV_SIDECAR = ".attrs.json"  # a CSV table's attrs (JSON) live in '<name>.csv.attrs.json'
TABLE_FORMATS = {".parquet": "parquet", ".pq": "parquet", ".csv": "csv"}


def table_format(path, *, option="--out"):
    """'parquet' or 'csv' for ``path`` by its extension; raise ParameterError otherwise."""
    suffix = Path(path).suffix.lower()
    if suffix not in TABLE_FORMATS:
        allowed = ", ".join(sorted(TABLE_FORMATS))
        raise ParameterError(
            f"{option} {str(path)!r}: unknown extension {suffix or '(none)'!r}. Allowed extensions are "
            f"{allowed} (Parquet or CSV)."
        )
    return TABLE_FORMATS[suffix]


def check_table_target(path, overwrite=False, *, option="--out"):
    """Refuse a table output before any work: unknown extension, a folder, an existing file without
    ``overwrite``, or a location that cannot be written. Returns the Path."""
    path = Path(path)
    table_format(path, option=option)
    if path.is_dir():
        raise ParameterError(f"{option} {str(path)!r} is a directory; give a file name ending in .parquet or .csv.")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass --overwrite to replace it.")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    try:  # a probe is the only reliable test (root, /proc, read-only mounts)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.probe.", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"{option} {str(path)!r}: cannot write in {parent} ({err.strerror or err}).") from None
    return path


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=repr))


def write_table(df: pd.DataFrame, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``df`` to ``path`` (Parquet or CSV by extension) atomically.

    The table goes to a temporary file in the target directory, which is
    renamed over ``path`` (``os.replace``) only once complete.

    Parameters
    ----------
    df : pandas.DataFrame
        The feature table; its ``attrs`` (extraction settings) go in a sidecar file.
    path : str or Path
        Target file; its extension picks the format.
    overwrite : bool, default=False
        Replace an existing file.

    Returns
    -------
    Path
    """
    path = check_table_target(path, overwrite)
    fmt = table_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, umask_mode())  # mkstemp is private (0o600); the table is not
    try:
        if fmt == "parquet":
            out = df.copy()
            out.attrs = _jsonable(df.attrs)
            out.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)
        side = _csv_sidecar(path) if fmt == "csv" else None
        if side is not None and df.attrs:
            # the extraction settings, which 'train' needs, beside the plain CSV; the hash ties them together
            _write_atomic(side, json.dumps({"sha256": _sha256(tmp), "attrs": _jsonable(df.attrs)}, indent=1))
        elif side is not None and side.exists():
            side.unlink()
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _csv_sidecar(path):
    return path.with_name(f"{path.name}{_CSV_SIDECAR}")


def _sha256(path):
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_atomic(path, text):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_sidecar(path):
    """The attrs stored beside a CSV table ({} without a sidecar); refuse one that belongs to another CSV."""
    side = _csv_sidecar(path)
    if not side.is_file():
        return {}
    try:
        stored = json.loads(side.read_text())
        digest, attrs = stored["sha256"], stored["attrs"]
    except (ValueError, KeyError, TypeError) as err:
        raise DataFormatError(f"{side}: not a gearpipe settings file ({err}).") from None
    if digest != _sha256(path):
        raise DataFormatError(f"{side}: the settings belong to another version of {path.name} (the hash differs); "
                              "write the table again with 'gearpipe features'.")
    return attrs


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a feature table written by :func:`write_table` (Parquet or CSV).

    Parameters
    ----------
    path : str or Path
        The table file; its suffix gives the format.

    Returns
    -------
    DataFrame
        The table, with its settings in ``attrs``.

    Raises
    ------
    FileNotFoundError, DataFormatError
        Naming the file.
    """
    path = Path(path)
    fmt = table_format(path, option="table")
    if not path.is_file():
        raise FileNotFoundError(f"Feature table {path} does not exist.")
    try:
        if fmt == "parquet":
            return pd.read_parquet(path)
        table = pd.read_csv(path, dtype={"recording_id": str, "condition": str, "signal_id": str, "fault_type": str})
    except Exception as err:
        raise DataFormatError(f"{path}: cannot be read as {fmt} ({' '.join(str(err).split())}).") from None
    table.attrs = _read_sidecar(path)
    return table
