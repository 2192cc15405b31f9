"""Windows in shaft revolutions: order-track every signal of a batch, then cut it.

A window of a fixed number of samples covers twice the revolutions at twice
the speed, so its features describe different physics at every speed. After
computed order tracking a window of ``revs`` revolutions holds the same shaft
and mesh orders at any speed, on a run-up too.
"""
from __future__ import annotations

import numpy as np

from .._validation import ParameterError, check_finite_rows, check_option, ensure_int
from ._level import remove_level_drift
from ._resample import track_rows
from ._speed import _angle_from_tach, angle_from_speed, estimate_speed, speed_from_tach
from ..io._dataset import SignalBatch

__all__ = ["angle_windows"]

#: Where the shaft angle of a signal comes from (``'auto'`` takes the first available).
SPEED_SOURCES = ("auto", "speed", "tach", "constant", "estimate")
#: What :func:`angle_windows` does with a level that drifts along a record (see :mod:`._level`).
LEVEL_DRIFT = ("keep", "remove")


def _source(batch, speed_source):
    if speed_source != "auto":
        return speed_source
    if batch.speed is not None and batch.fs is not None:
        return "speed"
    if batch.tach is not None and batch.fs is not None:
        return "tach"
    return "constant"


def _constant_spr(batch, i):
    """Input samples per revolution of signal ``i`` at its nominal constant speed."""
    meta = batch.meta
    if "samples_per_rev" in meta.columns and np.isfinite(float(meta["samples_per_rev"].iloc[i])):
        return float(meta["samples_per_rev"].iloc[i])
    if batch.fs is not None and "speed_hz" in meta.columns:
        return float(batch.fs) / float(meta["speed_hz"].iloc[i])
    raise ParameterError(
        f"Signal {meta['signal_id'].iloc[i]!r}: no way to find the shaft angle. The batch has no speed profile, "
        "no tach and no sampling rate with meta 'speed_hz', and meta has no 'samples_per_rev'. Give one of them "
        "(e.g. 'gearpipe import --fs' or a tach channel)."
    )


def _angle_of(batch, i, source, mesh_order, speed_range):
    """Signal ``i``'s shaft angle (revolutions) at every sample, and its speed (Hz) at given angles.

    The angle is the one :func:`order_track` would form from the same source.
    """
    n, fs = batch.signals.shape[-1], batch.fs
    if source in ("speed", "tach", "estimate") and fs is None:
        raise ParameterError(f"speed_source={source!r} needs the sampling rate, but the batch has fs=None.")
    t = np.arange(n) / fs if fs is not None else None
    if source == "constant":
        spr_in = _constant_spr(batch, i)
        if spr_in < 2:
            raise ParameterError(f"'samples_per_rev_in' must be at least 2 samples per revolution, got {spr_in:g}.")
        nominal = float(fs / spr_in) if fs is not None else float(batch.meta["speed_hz"].iloc[i])
        return np.arange(n) / spr_in, lambda grid: np.full(grid.size, nominal)
    if source == "tach":
        if batch.tach is None:
            raise ParameterError("speed_source='tach', but the batch has no tach times (tach.npz).")
        pulses = np.asarray(batch.tach[i], dtype=np.float64)
        ang = _angle_from_tach(pulses, t, 1, "cubic", stacklevel=4)  # angle_from_tach's defaults
        return ang, lambda grid: np.interp(grid, ang, speed_from_tach(pulses, t))
    if source == "speed":
        if batch.speed is None:
            raise ParameterError("speed_source='speed', but the batch has no speed profile (speed.npy).")
        speed = np.asarray(batch.speed[i], dtype=np.float64)
    else:
        if mesh_order is None or speed_range is None:
            raise ParameterError("speed_source='estimate' needs mesh_order and speed_range (Hz).")
        x = np.asarray(batch.signals[i], dtype=np.float64)
        speed = estimate_speed(x if x.ndim == 1 else x[0], fs, order=mesh_order, speed_range=speed_range)
    ang = angle_from_speed(speed, fs)
    # the speed at every angle sample, read off the angle the tracking integrated
    return ang, lambda grid: np.interp(grid, ang, speed)


#: Signals order-tracked per call: their splines are solved together (bounds the memory of one call).
_TRACK_CHUNK = 64


def _track_all(batch, source, samples_per_rev, mesh_order, speed_range):
    """Every signal on its own angle grid, as ``order_track`` one signal at a time (to the last bit).

    Returns a list of (x_angle of shape ([n_channels,] n_angles), speed in Hz at each angle sample).
    """
    out = []
    for lo in range(0, batch.n_signals, _TRACK_CHUNK):
        idx = range(lo, min(lo + _TRACK_CHUNK, batch.n_signals))
        parts = [_angle_of(batch, i, source, mesh_order, speed_range) for i in idx]
        x = np.asarray(batch.signals[lo : idx.stop], dtype=np.float64)
        check_finite_rows(x, batch.meta["signal_id"].to_numpy()[lo:], "order tracking needs every sample. "
                          "Drop or repair that record.")
        n_ch = 1 if x.ndim == 2 else x.shape[1]
        # every channel of a signal is a row at its signal's angle
        rows = x.reshape(-1, x.shape[-1])
        angles = np.repeat(np.stack([ang for ang, _ in parts]), n_ch, axis=0)
        tracked = track_rows(rows, angles, samples_per_rev)
        for j, (_, speed_at) in enumerate(parts):
            grid = tracked[j * n_ch][1]
            xa = np.stack([tracked[j * n_ch + c][0] for c in range(n_ch)]) if x.ndim == 3 else tracked[j][0]
            out.append((xa, speed_at(grid)))
    return out


def angle_windows(batch: SignalBatch, revs: int, *, hop: int | None = None, samples_per_rev: int = 256,
                  speed_source: str = "auto", edge_revs: int = 1, mesh_order: float | None = None,
                  speed_range: tuple[float, float] | None = None, level_drift: str = "keep") -> SignalBatch:
    """Order-track every signal of a batch and cut it into windows of whole revolutions.

    Parameters
    ----------
    batch : SignalBatch
        Signals in time, shape (n_signals, [n_channels,] n_samples).
    revs : int
        Window length in input-shaft revolutions.
    hop : int or None, default=None
        Step between window starts in revolutions; None means ``revs``.
    samples_per_rev : int, default=256
        Angle-domain samples per revolution; orders up to about
        ``0.4 * samples_per_rev`` pass the anti-alias filter. Keep it below
        the slowest signal's input samples per revolution, so that every
        speed holds the same orders.
    speed_source : {'auto', 'speed', 'tach', 'constant', 'estimate'}, default='auto'
        The shaft angle from the speed profile (``batch.speed``), the tach
        pulses, the nominal constant speed (``meta['samples_per_rev']`` or
        ``fs / meta['speed_hz']``), or a tacholess estimate from the ridge of
        ``mesh_order`` within ``speed_range`` (Hz). 'auto' takes the first of
        speed, tach, constant that the batch holds.
    edge_revs : int, default=1
        Whole revolutions dropped at each end of every tracked signal: there
        the anti-alias filter of the order tracking runs off the record (and
        a simulation's start-up transient lingers), which raises the shaft
        sidebands of the first and last revolution.
    mesh_order, speed_range : float and (float, float), optional
        For ``speed_source='estimate'`` (see :func:`estimate_speed`).
    level_drift : {'keep', 'remove'}, default='keep'
        'remove' divides every tracked signal by its RMS over the surrounding
        revolution (:func:`gearpipe.order.remove_level_drift`, on the whole
        record before it is cut, so the windows are dimensionless): a run-up's
        growing response no longer wraps into shaft-order sidebands in a
        window's TSA, and every once-per-revolution pattern stays.

    Returns
    -------
    SignalBatch
        Windows of shape (n_windows, [n_channels,] revs * samples_per_rev),
        ``fs=None`` (the axis is angle), ``speed`` the input-shaft speed (Hz)
        at every angle sample; ``meta`` as :func:`gearpipe.io.window_batch`
        (``speed_hz`` and ``mesh_hz`` the window means), plus
        ``samples_per_rev`` and ``start_rev``. Each window starts on a
        once-per-revolution reference, so its time-synchronous average is
        ``signals.reshape(n, revs, samples_per_rev).mean(1)``.

    Raises
    ------
    ParameterError
        If a signal has no source of its shaft angle, or covers fewer than
        ``revs`` whole revolutions.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from gearpipe.io import SignalBatch
    >>> meta = pd.DataFrame([dict(signal_id="r0", recording_id="r0", fault_type="healthy", severity=0,
    ...     severity_value=0.0, speed_hz=25.0, load=10.0, mesh_hz=500.0, condition="c")])
    >>> x = np.sin(2 * np.pi * 20 * np.arange(4096) / 409.6)[None].astype(np.float32)
    >>> w = angle_windows(SignalBatch(x, fs=10240.0, meta=meta), 2, samples_per_rev=128)
    >>> w.signals.shape, list(w.meta["start_rev"])
    ((3, 256), [1, 3, 5])
    """
    from ..io import SignalBatch, concat_batches, window_batch

    revs = ensure_int("revs", revs, minimum=1)
    hop = revs if hop is None else ensure_int("hop", hop, minimum=1)
    samples_per_rev = ensure_int("samples_per_rev", samples_per_rev, minimum=8)
    check_option("speed_source", speed_source, SPEED_SOURCES)
    source = _source(batch, speed_source)
    edge_revs = ensure_int("edge_revs", edge_revs, minimum=0)
    check_option("level_drift", level_drift, LEVEL_DRIFT)
    tracked = []
    for xa, sp in _track_all(batch, source, samples_per_rev, mesh_order, speed_range):
        if level_drift == "remove" and xa.shape[-1] >= samples_per_rev:  # a shorter record fails below, by name
            xa = remove_level_drift(xa, samples_per_rev)
        n_whole = xa.shape[-1] // samples_per_rev
        a, b = edge_revs * samples_per_rev, max(n_whole - edge_revs, edge_revs) * samples_per_rev
        tracked.append((xa[..., a:b], sp[a:b]))
    lengths = np.array([xa.shape[-1] // samples_per_rev * samples_per_rev for xa, _ in tracked])
    short = np.flatnonzero(lengths < revs * samples_per_rev)
    if short.size:
        i = int(short[0])
        raise ParameterError(
            f"Signal {batch.meta['signal_id'].iloc[i]!r} covers {lengths[i] // samples_per_rev} whole "
            f"revolution(s) after order tracking (less {edge_revs} at each end), fewer than a window of "
            f"revs={revs}. Choose fewer revolutions, or longer signals."
        )
    meta = batch.meta.reset_index(drop=True)
    # a level divided out leaves dimensionless signals
    units = dict(batch.units) if level_drift == "keep" else dict(batch.units, signals="1")
    parts = []
    for n in np.unique(lengths):
        rows = np.flatnonzero(lengths == n)
        sub = SignalBatch(
            signals=np.stack([tracked[i][0][..., :n] for i in rows]).astype(np.float32),
            fs=None, meta=meta.loc[rows].reset_index(drop=True),
            speed=np.stack([tracked[i][1][:n] for i in rows]).astype(np.float32),
            channels=list(batch.channels), units=units, info=dict(batch.info))
        parts.append(window_batch(sub, revs * samples_per_rev, hop * samples_per_rev))
    out = concat_batches(parts)
    order = np.argsort(out.meta["signal_id"].astype(str).to_numpy(), kind="stable")
    out = SignalBatch(signals=out.signals[order], fs=None, meta=out.meta.loc[order].reset_index(drop=True),
                      speed=out.speed[order], channels=out.channels, units=out.units, info=dict(out.info))
    out.meta["samples_per_rev"] = float(samples_per_rev)
    out.meta["start_rev"] = out.meta["start_sample"] // samples_per_rev + edge_revs
    out.info["angle_windows"] = {"revs": revs, "hop": hop, "samples_per_rev": samples_per_rev,
                                 "speed_source": source, "edge_revs": edge_revs, "level_drift": level_drift}
    return out
