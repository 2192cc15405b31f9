"""Importer of the SpectraQuest / NREL "Gearbox Fault Diagnosis Data" (GFD).

Layout of the folder: ``h30hz{load}.csv.gz`` (healthy) and
``b30hz{load}.csv.gz`` (broken tooth) for load = 0, 10, ..., 90 %; each file
has the header ``a1,a2,a3,a4`` (four accelerometers) and about 88k-114k rows.
The files differ in length, so whole files are truncated to the shortest
selected one unless ``window`` is given. See ``data/cards/gfd.md``.

The sampling rate is not documented. The spectra fit the 32:80 stage with the
30 Hz input shaft at about 430 samples per revolution, so ``fs`` is a
required argument that may be ``None`` (unknown); the metadata then carries
``samples_per_rev``, estimated per file from the gear-mesh peak, for work in
the order domain.
"""
from __future__ import annotations

import re
import warnings
from pathlib import Path
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .._validation import DataFormatError, ParameterError, check_fs, check_option, ensure_int
from ._dataset import REQUIRED_META, SignalBatch, check_dataset_target, write_dataset
from ._loaders import _progress, read_signal
from ._windows import concat_batches, window_batch

__all__ = ["read_gfd", "import_gfd", "estimate_samples_per_rev", "GFD_CHANNELS", "GFD_INPUT_TEETH"]

GFD_CHANNELS = ("a1", "a2", "a3", "a4")
#: Teeth of the input (pinion) gear of the 32:80 stage assumed for this rig.
GFD_INPUT_TEETH = 32
GFD_OUTPUT_TEETH = 80
#: Nominal input-shaft speed in Hz ("30hz" in the file names).
GFD_SPEED_HZ = 30.0
#: Approximate samples per input revolution reported for these recordings.
GFD_SAMPLES_PER_REV_NOMINAL = 430.0
_FILE_RE = re.compile(r"^(?P<kind>[hb])30hz(?P<load>\d+)\.csv(?:\.gz)?$")
_KINDS = {"h": ("healthy", 0), "b": ("broken_tooth", 1)}


def estimate_samples_per_rev(x: np.ndarray, *, teeth: int = GFD_INPUT_TEETH,
                             nominal: float = GFD_SAMPLES_PER_REV_NOMINAL, harmonics: tuple[int, ...] = (1, 2, 3, 4),
                             tolerance: float = 0.015) -> float:
    """Estimate samples per shaft revolution from the gear-mesh peaks.

    Parameters
    ----------
    x : ndarray of shape (n_samples,)
        A vibration signal at constant speed.
    teeth : int, default=32
        Teeth of the gear on the shaft whose revolution is wanted.
    nominal : float, default=430.0
        Starting guess of samples per revolution; each mesh harmonic is sought
        within ``tolerance`` of ``k * teeth / nominal`` cycles per sample.
    harmonics : tuple of int, default=(1, 2, 3, 4)
        Mesh harmonics used; the estimate is their median.
    tolerance : float, default=0.015
        Relative half-width of the search band (narrow enough to exclude the
        first shaft sidebands, which lie 1/teeth of the mesh order away).

    Returns
    -------
    float
        Samples per revolution (``fs / shaft_hz`` when fs is known).

    Notes
    -----
    The peak of a zero-padded Hann-windowed spectrum is refined by parabolic
    interpolation; on ~90k samples the harmonics agree to about 0.01 %.
    """
    x = np.asarray(x, dtype=np.float64)
    x = x - x.mean()
    nfft = 1 << int(np.ceil(np.log2(4 * x.size)))
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), nfft))
    freqs = np.fft.rfftfreq(nfft)
    out, weak = [], []
    for k in harmonics:
        f0 = k * teeth / nominal
        band = np.flatnonzero((freqs > f0 * (1 - tolerance)) & (freqs < f0 * (1 + tolerance)))
        if band.size < 3 or band[-1] + 1 >= spec.size:
            continue
        i = band[np.argmax(spec[band])]
        a, b, c = np.log(spec[i - 1: i + 2] + 1e-300)
        denom = a - 2 * b + c
        delta = 0.5 * (a - c) / denom if denom != 0 else 0.0
        estimate = k * teeth / ((i + delta) * (freqs[1] - freqs[0]))
        # a harmonic counts only if its peak stands 20 dB above the band's median
        (out if spec[i] > 10.0 * np.median(spec[band]) else weak).append(estimate)
    if not out and not weak:
        raise ParameterError("No mesh harmonic lies inside the spectrum; the signal is too short.")
    if not out:
        warnings.warn(
            f"No mesh harmonic of {teeth} teeth stands 20 dB above the noise near {nominal:g} samples/rev; "
            "the estimate is unreliable.", stacklevel=2)
        out = weak
    return float(np.median(out))


def _scan(root):
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: GFD folder not found (expected h30hz{{load}}.csv.gz files).")
    found = {}
    for p in sorted(root.iterdir()):
        m = _FILE_RE.match(p.name)
        if m:
            key = (m["kind"], int(m["load"]))
            if key not in found or p.name.endswith(".gz"):  # prefer .csv.gz over .csv
                found[key] = p
    if not found:
        raise DataFormatError(
            f"{root}: no GFD files found; expected names like 'h30hz0.csv.gz' (healthy) and "
            "'b30hz0.csv.gz' (broken tooth)."
        )
    return found


def _channels(channels):
    if channels == "all" or channels is None:
        return list(GFD_CHANNELS)
    if isinstance(channels, str):
        channels = [channels]
    channels = list(channels)
    if not channels:
        raise ParameterError("'channels' is empty; choose among 'a1', 'a2', 'a3', 'a4' or 'all'.")
    for c in channels:
        check_option("channels", c, list(GFD_CHANNELS) + ["all"])
    if len(set(channels)) != len(channels):
        raise ParameterError(f"'channels' lists a channel twice: {channels}.")
    return channels


def _one(path, kind, load, channels, fs):
    data, _, names = read_signal(path, column=list(channels), fs=fs)
    fault_type, severity = _KINDS[kind]
    rid = f"{kind}30hz{load}"
    spr = estimate_samples_per_rev(data[0])
    meta = {
        "signal_id": rid,
        "recording_id": rid,
        "fault_type": fault_type,
        "severity": severity,
        "severity_value": np.nan,
        "speed_hz": GFD_SPEED_HZ,
        "load": float(load),
        "mesh_hz": GFD_SPEED_HZ * GFD_INPUT_TEETH,
        "condition": f"load{load}",
        "z1": float(GFD_INPUT_TEETH),
        "samples_per_rev": spr,
        "speed_hz_est": np.nan if fs is None else fs / spr,
        "source_file": path.name,
        "n_samples_file": int(data.shape[-1]),
    }
    return data, meta


def read_gfd(root: str | Path, *, fs: float | None, channels: str | Sequence[str] = ("a1",),
             loads: Sequence[int] | None = None, faults: Sequence[str] = ("healthy", "broken_tooth"),
             window: int | None = None, hop: int | None = None, progress: bool = False) -> SignalBatch:
    """Read the GFD recordings into one :class:`SignalBatch`.

    Parameters
    ----------
    root : str or Path
        The folder holding ``h30hz{load}.csv.gz`` and ``b30hz{load}.csv.gz``.
    fs : float or None
        Sampling rate in Hz. Required, but may be ``None``: the rate is not
        documented for this data (see the dataset card), and with ``None`` the
        dataset's fs is unknown and work proceeds in orders using
        ``meta['samples_per_rev']``.
    channels : str or sequence of str, default=('a1',)
        Accelerometers among ``'a1'..'a4'``, or ``'all'``. One channel gives
        signals of shape (n_signals, n_samples), several
        (n_signals, n_channels, n_samples).
    loads : sequence of int or None, default=None
        Loads in percent (0, 10, ..., 90); ``None`` takes all present.
    faults : sequence of {'healthy', 'broken_tooth'}, default=both
        Which classes to read.
    window : int or None, default=None
        Cut each file into windows of this many samples. ``None`` keeps whole
        files truncated to the shortest selected one (with a warning).
    hop : int or None, default=None
        Step between windows; default ``window``.
    progress : bool, default=False
        Show a progress bar over the files (on a terminal).

    Returns
    -------
    SignalBatch
        Metadata: ``recording_id`` like ``'h30hz50'``, ``fault_type``
        ``'healthy'`` / ``'broken_tooth'``, ``severity`` 0 / 1,
        ``severity_value`` NaN (not measured), ``speed_hz`` 30 (nominal),
        ``load`` in % (``units['load'] == '%'``), ``mesh_hz`` 960 (32 teeth x
        30 Hz), ``condition`` like ``'load50'``, ``z1`` 32,
        ``samples_per_rev`` (estimated from the mesh peaks of the first
        channel; it grows from about 430.2 at 0 % to 432.3 at 90 % load, i.e.
        the shaft slows by about 0.5 % under load), ``speed_hz_est``
        (``fs / samples_per_rev``, NaN when fs is unknown), ``source_file``
        and ``n_samples_file`` (the file's length before truncation).

    Raises
    ------
    FileNotFoundError
        If ``root`` does not exist.
    ParameterError
        If a requested load or channel is not available (listing what is).

    Examples
    --------
    >>> batch = read_gfd("/path/to/gfd", fs=None, loads=[0], window=4096)  # doctest: +SKIP
    """
    fs = check_fs(fs, required=False)
    chans = _channels(channels)
    found = _scan(root)
    faults = [faults] if isinstance(faults, str) else list(faults)
    for f in faults:
        check_option("faults", f, ["healthy", "broken_tooth"])
    kinds = [k for k, (name, _) in _KINDS.items() if name in faults]
    present = sorted({load for (_, load) in found})
    if loads is None:
        loads = present
    else:
        loads = [loads] if np.ndim(loads) == 0 else list(loads)
        loads = [int(v) if isinstance(v, (float, np.floating)) and float(v).is_integer() else v for v in loads]
        loads = [ensure_int("loads", v) for v in loads]
        for v in loads:
            if v not in present:
                check_option("loads", v, present)
    if hop is not None and window is None:
        raise ParameterError("'hop' was given without 'window'; give the window length too.")
    keys = [(k, load) for k in kinds for load in loads]
    missing = [f"{k}30hz{load}" for (k, load) in keys if (k, load) not in found]
    if missing:
        raise DataFormatError(f"{Path(root)}: the files for {missing} are missing.")

    rows = [_one(found[key], *key, chans, fs) for key in _progress(keys, progress, "reading GFD files")]
    units = {"signals": "", "load": "%", "severity_value": ""}
    info = {
        "source": "gfd",
        "dataset": "NREL / SpectraQuest Gearbox Fault Diagnosis Data",
        "root": str(Path(root).resolve()),
        "fs_note": ("sampling rate undocumented; " + ("given by the user" if fs is not None else "unknown")),
        "assumed_teeth": [GFD_INPUT_TEETH, GFD_OUTPUT_TEETH],
        "nominal_samples_per_rev": GFD_SAMPLES_PER_REV_NOMINAL,
        "card": "data/cards/gfd.md",
    }
    columns = list(REQUIRED_META) + [c for c in rows[0][1] if c not in REQUIRED_META]

    def batch_of(data, meta, n=None):
        data = data if n is None else data[:, :n]
        sig = data[0] if len(chans) == 1 else data
        return SignalBatch(signals=sig[np.newaxis], fs=fs, meta=pd.DataFrame([meta], columns=columns),
                           channels=list(chans), units=units, info=info)

    if window is not None:
        window = ensure_int("window", window, minimum=1)
        short = [m["recording_id"] for d, m in rows if d.shape[-1] < window]
        if short:
            raise ParameterError(f"window={window} is longer than the recording(s) {short}.")
        return concat_batches([window_batch(batch_of(d, m), window, hop) for d, m in rows])
    lengths = [d.shape[-1] for d, _ in rows]
    n = min(lengths)
    if max(lengths) != n:
        warnings.warn(
            f"The GFD files have different lengths ({n} to {max(lengths)} samples); all are truncated to "
            f"{n} samples, dropping {sum(lengths) - n * len(lengths)} samples in total. "
            "Pass window= to keep all the data as windows.", stacklevel=2)
    return concat_batches([batch_of(d, m, n) for d, m in rows])


def import_gfd(root: str | Path, out_dir: str | Path, *, fs: float | None, channels: str | Sequence[str] = ("a1",),
               loads: Sequence[int] | None = None, faults: Sequence[str] = ("healthy", "broken_tooth"),
               window: int | None = None, hop: int | None = None, overwrite: bool = False,
               progress: bool = False) -> Path:
    """Import the GFD recordings into a gearpipe dataset directory.

    Parameters
    ----------
    root : str or Path
        The GFD folder.
    out_dir : str or Path
        The dataset directory to write (atomically).
    fs : float or None
        Sampling rate in Hz, or ``None`` when unknown (see :func:`read_gfd`).
    channels, loads, faults, window, hop
        As in :func:`read_gfd`.
    overwrite : bool, default=False
        Replace an existing dataset at ``out_dir``.
    progress : bool, default=False
        As in :func:`read_gfd`.

    Returns
    -------
    Path
        The dataset directory.
    """
    out_dir = check_dataset_target(out_dir, overwrite)  # before reading every file
    batch = read_gfd(root, fs=fs, channels=channels, loads=loads, faults=faults, window=window, hop=hop,
                     progress=progress)
    return write_dataset(batch, out_dir, overwrite=overwrite)
