"""The one data model of gearpipe and its on-disk dataset format.

In memory a :class:`SignalBatch` holds signals of shape
``(n_signals, n_samples)`` or ``(n_signals, n_channels, n_samples)``, the
sampling rate (``None`` when unknown), optional per-sample input-shaft speed
and once-per-revolution tach times, and a metadata table with one row per
signal.  On disk a dataset is a directory::

    manifest.json   format, version, shapes, fs, channels, units, generator config
    signals.npy     float32, memory-mappable
    meta.csv        one row per signal (REQUIRED_META columns at least)
    speed.npy       optional, float32 (n_signals, n_samples), input-shaft speed in Hz
    tach.npz        optional, ``times`` (concatenated, s) and ``offsets`` (n_signals + 1)

Writing goes to a temporary sibling directory that is renamed into place, so
an interrupted write never leaves a half-written dataset behind.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import DataFormatError
from ._validate import validate_manifest, validate_meta, validate_speed, validate_tach
from ._atomic import atomic_folder, check_folder_target, recover_folder

__all__ = ["SignalBatch", "write_dataset", "load_dataset", "check_dataset_target", "REQUIRED_META", "FORMAT_NAME", "FORMAT_VERSION"]

FORMAT_NAME = "gearpipe-dataset"
FORMAT_VERSION = 1
REQUIRED_META = (
    "signal_id",
    "recording_id",
    "fault_type",
    "severity",
    "severity_value",
    "speed_hz",
    "load",
    "mesh_hz",
    "condition",
)
_MANIFEST_KEYS = ("format", "version", "n_signals", "n_samples", "fs", "channels")


@dataclass
class SignalBatch:
    """A batch of vibration signals with their sampling rate, speed and metadata.

    Parameters
    ----------
    signals : ndarray of shape (n_signals, n_samples) or (n_signals, n_channels, n_samples)
        Vibration signals (acceleration, unit in ``units["signals"]``).
    fs : float or None
        Sampling rate in Hz; ``None`` when unknown (work in orders then).
    meta : pandas.DataFrame
        One row per signal with at least the columns of ``REQUIRED_META``.
    speed : ndarray of shape (n_signals, n_samples) or None
        Per-sample input-shaft speed in Hz.
    tach : list of ndarray or None
        Per signal, the once-per-revolution times of the input shaft in s.
    channels : list of str
        Channel names; one name for single-channel signals.
    units : dict
        Units of ``signals``, ``load`` and ``severity_value``.
    info : dict
        Free provenance, e.g. the full generator configuration of simulated data.
    """

    signals: np.ndarray
    fs: float | None
    meta: pd.DataFrame
    speed: np.ndarray | None = None
    tach: list | None = None
    channels: list = field(default_factory=lambda: ["acc"])
    units: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.validate()

    @property
    def n_signals(self) -> int:
        """Number of signals (rows of ``meta``)."""
        return self.signals.shape[0]

    @property
    def n_samples(self) -> int:
        """Samples per signal."""
        return self.signals.shape[-1]

    def validate(self, source: str = "SignalBatch") -> None:
        """Check shapes, dtypes and required columns; raise naming what is wrong.

        Parameters
        ----------
        source : str, default='SignalBatch'
            What to name in the message (a file, a loader).

        Raises
        ------
        DataFormatError
            Naming the first problem found.
        """
        sig = self.signals
        if not isinstance(sig, np.ndarray) or sig.ndim not in (2, 3):
            shape = getattr(sig, "shape", None)
            raise DataFormatError(
                f"{source}: 'signals' must be an array of shape (n_signals, n_samples) or "
                f"(n_signals, n_channels, n_samples), got shape {shape}."
            )
        if not np.issubdtype(sig.dtype, np.floating):
            raise DataFormatError(f"{source}: 'signals' must be floating point, got dtype {sig.dtype}.")
        n_ch = 1 if sig.ndim == 2 else sig.shape[1]
        if len(self.channels) != n_ch:
            raise DataFormatError(
                f"{source}: {len(self.channels)} channel names {list(self.channels)} for {n_ch} channel(s)."
            )
        if self.fs is not None and not (np.isfinite(self.fs) and self.fs > 0):
            raise DataFormatError(f"{source}: 'fs' must be a positive number of Hz or None, got {self.fs!r}.")
        if not isinstance(self.meta, pd.DataFrame):
            raise DataFormatError(f"{source}: 'meta' must be a pandas DataFrame, got {type(self.meta).__name__}.")
        missing = [c for c in REQUIRED_META if c not in self.meta.columns]
        if missing:
            raise DataFormatError(f"{source}: metadata lacks the required column(s) {missing}.")
        if len(self.meta) != sig.shape[0]:
            raise DataFormatError(
                f"{source}: metadata has {len(self.meta)} rows but there are {sig.shape[0]} signals."
            )
        if self.speed is not None:
            expected = (sig.shape[0], sig.shape[-1])
            if self.speed.shape != expected:
                raise DataFormatError(
                    f"{source}: 'speed' must have shape {expected} (n_signals, n_samples), got {self.speed.shape}."
                )
        if self.tach is not None and len(self.tach) != sig.shape[0]:
            raise DataFormatError(f"{source}: 'tach' has {len(self.tach)} entries for {sig.shape[0]} signals.")

    def subset(self, index: ArrayLike) -> SignalBatch:
        """Return the batch restricted to the signals at integer positions ``index``.

        Parameters
        ----------
        index : array_like of int or bool
            Positions, or a boolean mask of length ``n_signals``.

        Returns
        -------
        SignalBatch
            A new batch (metadata re-indexed from 0).
        """
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        return SignalBatch(
            signals=np.asarray(self.signals[index]),
            fs=self.fs,
            meta=self.meta.iloc[index].reset_index(drop=True),
            speed=None if self.speed is None else np.asarray(self.speed[index]),
            tach=None if self.tach is None else [self.tach[i] for i in index],
            channels=list(self.channels),
            units=dict(self.units),
            info=dict(self.info),
        )


def _manifest(batch):
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "n_signals": int(batch.n_signals),
        "n_samples": int(batch.n_samples),
        "n_channels": 1 if batch.signals.ndim == 2 else int(batch.signals.shape[1]),
        "fs": None if batch.fs is None else float(batch.fs),
        "channels": list(batch.channels),
        "dtype": "float32",
        "units": dict(batch.units),
        "has_speed": batch.speed is not None,
        "has_tach": batch.tach is not None,
        "info": batch.info,
    }


def _load_npy(path, mmap):
    """``np.load`` of one array, with a DataFormatError naming the file for a missing, truncated or object file."""
    if not path.is_file():
        raise DataFormatError(f"{path.parent}: missing {path.name}.")
    try:
        return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (ValueError, OSError, EOFError) as err:
        raise DataFormatError(f"{path}: cannot be read as a .npy array, the file is truncated or corrupt "
                              f"({' '.join(str(err).split())}).") from None


def release_pages(array):
    """Drop this process's resident pages of a memory-mapped ``array`` (no-op for any other array).

    A dataset read once from start to end through its memory map otherwise
    stays resident, so the memory of a streamed pass would grow with the
    dataset; the pages come back from the page cache if read again.
    """
    import mmap

    mm = getattr(array, "_mmap", None)  # numpy.memmap and its views
    if isinstance(mm, mmap.mmap) and hasattr(mmap, "MADV_DONTNEED"):
        try:
            mm.madvise(mmap.MADV_DONTNEED)
        except (OSError, ValueError):  # a closed map, or a platform without madvise
            pass


def _is_dataset(path):
    return (Path(path) / "manifest.json").is_file()


def check_dataset_target(path: str | Path, overwrite: bool = False, *, option: str = "--out") -> Path:
    """Refuse ``path`` as a dataset output before any work (see :func:`check_folder_target`).

    A non-folder at ``path`` is refused even with ``overwrite``, and so is a
    non-empty folder that is not a gearpipe dataset.

    Parameters
    ----------
    path : str or Path
        Intended dataset folder.
    overwrite : bool, default=False
        Whether an existing dataset there may be replaced.
    option : str, default='--out'
        Name of the option or parameter to quote in the message.

    Returns
    -------
    Path
        The target path.

    Raises
    ------
    FileExistsError, ParameterError
        If ``path`` cannot be written as a dataset.
    """
    return check_folder_target(path, overwrite, option=option, kind="dataset", is_kind=_is_dataset)


def write_dataset(batch: SignalBatch, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``batch`` to the directory ``path`` atomically.

    The files go to a temporary sibling directory first, which is moved to
    ``path`` only once everything is written (see :mod:`gearpipe.io._atomic`:
    exclusive unless ``overwrite``, an atomic swap otherwise, stale temporary
    folders of dead writers removed).

    Parameters
    ----------
    batch : SignalBatch
        The signals and their metadata.
    path : str or Path
        Target directory; it must not exist unless ``overwrite`` is True.
    overwrite : bool, default=False
        Replace an existing dataset at ``path`` (only once the new one is complete).

    Returns
    -------
    Path
        The dataset directory.

    Raises
    ------
    FileExistsError
        ``path`` exists (or appeared during the write) and not ``overwrite``;
        or it is a file, or a folder that is not a dataset.
    OutputError
        ``path`` cannot be written.
    """
    batch.validate()
    meta = validate_meta(batch.meta, "write_dataset: metadata")
    if batch.speed is not None:
        validate_speed(np.asarray(batch.speed), batch.n_signals, batch.n_samples, "write_dataset: speed")
    path = Path(path)
    with atomic_folder(path, overwrite=overwrite, kind="dataset", is_kind=_is_dataset) as tmp:
        np.save(tmp / "signals.npy", np.ascontiguousarray(batch.signals, dtype=np.float32))
        meta.to_csv(tmp / "meta.csv", index=False)
        if batch.speed is not None:
            np.save(tmp / "speed.npy", np.ascontiguousarray(batch.speed, dtype=np.float32))
        if batch.tach is not None:
            lengths = [len(t) for t in batch.tach]
            offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
            times = np.concatenate([np.asarray(t, float) for t in batch.tach]) if lengths else np.zeros(0)
            np.savez(tmp / "tach.npz", times=times, offsets=offsets)
        with open(tmp / "manifest.json", "w") as fh:
            json.dump(_manifest(batch), fh, indent=2, default=_json_default)
    return path


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serialisable")


def load_dataset(path: str | Path, *, mmap: bool = True) -> SignalBatch:
    """Load a dataset directory written by :func:`write_dataset`.

    Parameters
    ----------
    path : str or Path
        Dataset directory.
    mmap : bool, default=True
        Memory-map ``signals.npy`` (read-only) instead of reading it into memory.

    Returns
    -------
    SignalBatch

    Raises
    ------
    DataFormatError
        Naming the file and the field that is missing or inconsistent.
    """
    path = Path(path)
    recover_folder(path)
    if not path.is_dir():
        raise DataFormatError(f"{path}: not a dataset directory (it does not exist or is a file).")
    mpath = path / "manifest.json"
    if not mpath.is_file():
        raise DataFormatError(f"{path}: missing manifest.json; not a gearpipe dataset.")
    try:
        manifest = json.loads(mpath.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{mpath}: not valid JSON ({err}).") from None
    if not isinstance(manifest, dict):
        raise DataFormatError(f"{mpath}: the manifest must be a JSON object, got {type(manifest).__name__}.")
    missing = [k for k in _MANIFEST_KEYS if k not in manifest]
    if missing:
        raise DataFormatError(f"{mpath}: missing field(s) {missing}.")
    if manifest["format"] != FORMAT_NAME:
        raise DataFormatError(f"{mpath}: format is {manifest['format']!r}, expected {FORMAT_NAME!r}.")
    validate_manifest(manifest, mpath)
    if manifest["version"] > FORMAT_VERSION:
        raise DataFormatError(
            f"{mpath}: format version {manifest['version']} is newer than this gearpipe reads ({FORMAT_VERSION})."
        )
    n_sig, n_samp = manifest["n_signals"], manifest["n_samples"]
    signals = _load_npy(path / "signals.npy", mmap)
    spath = path / "signals.npy"
    if signals.dtype != np.float32:
        raise DataFormatError(f"{spath}: dtype is {signals.dtype}, expected float32.")
    if signals.ndim not in (2, 3) or signals.shape[0] != n_sig or signals.shape[-1] != n_samp:
        raise DataFormatError(
            f"{spath}: shape {signals.shape} does not match the manifest "
            f"(n_signals={n_sig}, n_samples={n_samp})."
        )
    cpath = path / "meta.csv"
    if not cpath.is_file():
        raise DataFormatError(f"{path}: missing meta.csv.")
    try:
        meta = pd.read_csv(cpath, dtype={"recording_id": str, "condition": str, "fault_type": str, "signal_id": str})
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError, ValueError) as err:
        raise DataFormatError(f"{cpath}: cannot be read as CSV ({' '.join(str(err).split())}).") from None
    missing = [c for c in REQUIRED_META if c not in meta.columns]
    if missing:
        raise DataFormatError(f"{cpath}: missing required column(s) {missing}.")
    if len(meta) != n_sig:
        raise DataFormatError(f"{cpath}: {len(meta)} rows, but the manifest says n_signals={n_sig}.")
    meta = validate_meta(meta, cpath)
    speed = None
    if (path / "speed.npy").is_file():
        speed = validate_speed(_load_npy(path / "speed.npy", mmap), n_sig, n_samp, path / "speed.npy")
    elif manifest.get("has_speed"):
        raise DataFormatError(f"{mpath}: 'has_speed' is true but {path / 'speed.npy'} is missing.")
    tach = None
    tpath = path / "tach.npz"
    if tpath.is_file():
        try:
            with np.load(tpath) as z:
                times, offsets = z["times"], z["offsets"]
        except Exception as err:  # zipfile, pickle and key errors of a corrupt archive
            raise DataFormatError(f"{tpath}: cannot be read ({type(err).__name__}: {err}).") from None
        tach = validate_tach(np.asarray(times), np.asarray(offsets), n_sig, tpath)
    elif manifest.get("has_tach"):
        raise DataFormatError(f"{mpath}: 'has_tach' is true but {tpath} is missing.")
    try:
        return SignalBatch(
            signals=signals,
            fs=manifest["fs"],
            meta=meta,
            speed=speed,
            tach=tach,
            channels=list(manifest["channels"]),
            units=dict(manifest.get("units", {})),
            info=dict(manifest.get("info", {})),
        )
    except DataFormatError as err:
        raise DataFormatError(f"{path}: {err}") from None

