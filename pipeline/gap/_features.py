"""Order-domain gap features: level-free band powers and shape statistics of a batch.

The diagnosis compares a simulation with a recording whose sensor, gain and
unit are not those of the simulator, and whose sampling rate may be unknown
(the GFD recordings).  Its features are therefore taken in **orders** of the
input shaft and made **independent of level**: every band power is relative
to the signal's total power, and the shape statistics are dimensionless.  A
batch needs either ``meta['samples_per_rev']`` (input samples per input-shaft
revolution, as the GFD importer writes) or ``fs`` with ``meta['speed_hz']``.

The speed is taken as constant per signal at that nominal value; a measured
``speed`` channel is deliberately not used, so that an unmeasured speed
fluctuation shows in the features of both sides alike (it smears the mesh
lines into their sidebands).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import signal as sps
from scipy import stats

from .._validation import ParameterError, check_finite_rows, ensure_int, validate_type
from ._measures import mesh_bands
from ..io._dataset import SignalBatch

__all__ = ["input_samples_per_rev", "mesh_order", "order_spectra", "gap_bands", "gap_features", "relative_power",
           "max_revs"]

_TINY = 1e-30
_ORDER_FLOOR = 0.5  # lowest order in the band powers (below it: drift and DC)


def input_samples_per_rev(batch):
    """Input samples per input-shaft revolution of every signal.

    Parameters
    ----------
    batch : SignalBatch
        With finite positive ``meta['samples_per_rev']``, or ``fs`` and
        ``meta['speed_hz']`` (Hz).

    Returns
    -------
    ndarray of shape (n_signals,)

    Raises
    ------
    ParameterError
        If neither is available or a value is not positive and finite.
    """
    from ..io import SignalBatch

    validate_type("batch", batch, SignalBatch)
    meta = batch.meta
    if "samples_per_rev" in meta.columns:
        spr = pd.to_numeric(meta["samples_per_rev"], errors="coerce").to_numpy(float)
        if np.all(np.isfinite(spr) & (spr > 0)):
            return spr
    if batch.fs is not None and "speed_hz" in meta.columns:
        speed = pd.to_numeric(meta["speed_hz"], errors="coerce").to_numpy(float)
        if np.all(np.isfinite(speed) & (speed > 0)):
            return float(batch.fs) / speed
    raise ParameterError(
        "The batch gives no samples per revolution: it needs a finite positive meta['samples_per_rev'] "
        f"(recordings of unknown fs) or fs with meta['speed_hz'] (fs={batch.fs}, meta columns "
        f"{list(meta.columns)[:12]})."
    )


def mesh_order(batch):
    """The mesh order z1 (teeth on the input-shaft gear) of a batch.

    From ``meta['z1']`` when present, else ``meta['mesh_hz'] / meta['speed_hz']``
    rounded to an integer; every signal must agree.

    Raises
    ------
    ParameterError
        If neither is available, or the signals disagree.
    """
    meta = batch.meta
    if "z1" in meta.columns:
        z = pd.to_numeric(meta["z1"], errors="coerce").to_numpy(float)
    elif {"mesh_hz", "speed_hz"} <= set(meta.columns):
        z = np.rint(meta["mesh_hz"].to_numpy(float) / meta["speed_hz"].to_numpy(float))
    else:
        raise ParameterError(
            "The batch does not say its mesh order: give meta['z1'] or meta['mesh_hz'] and meta['speed_hz'], "
            "or pass z1= explicitly."
        )
    z = np.unique(z[np.isfinite(z)])
    if z.size != 1 or z[0] <= 0:
        raise ParameterError(f"The batch's signals disagree on the mesh order (z1 values {z.tolist()}); pass z1=.")
    return float(z[0])


def _channel(batch, channel):
    x = np.asarray(batch.signals, dtype=float)
    if x.ndim == 3:
        n_ch = x.shape[1]
        if not -n_ch <= channel < n_ch:
            raise ParameterError(f"'channel' must index one of the batch's {n_ch} channels, got {channel}.")
        x = x[:, channel]
    check_finite_rows(x, batch.meta["signal_id"].to_numpy(), "drop or repair that record before comparing the datasets.")
    return x - x.mean(axis=-1, keepdims=True)


def order_spectra(batch: SignalBatch, *, samples_per_rev: int = 256, channel: int = 0,
                  n_revs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude order spectrum of every signal, on one shared order axis.

    Each signal is resampled to ``samples_per_rev`` samples per revolution at
    its nominal constant speed (:func:`input_samples_per_rev`, cubic
    interpolation with anti-aliasing, :func:`gearpipe.order.order_track`),
    cut to the number of whole revolutions every signal covers, and
    transformed with a Hann window (:func:`gearpipe.order.order_spectrum`).

    Parameters
    ----------
    batch : SignalBatch
        Signals of shape (n_signals, n_samples) or (n_signals, n_channels, n_samples).
    samples_per_rev : int, default=256
        Angle-domain samples per revolution; orders up to about
        ``0.4 * samples_per_rev`` are kept unattenuated.
    channel : int, default=0
        Channel of a multi-channel batch.
    n_revs : int, optional
        Whole revolutions analysed per signal; by default the most that every
        signal covers.  Give the same value to two batches to put their
        spectra on one order axis.

    Returns
    -------
    amp : ndarray of shape (n_signals, n_orders)
        Amplitude spectra (units of the signal).
    orders : ndarray of shape (n_orders,)
        Order axis (cycles per input-shaft revolution).
    """
    from ..order import order_spectrum

    samples_per_rev = ensure_int("samples_per_rev", samples_per_rev, minimum=16)
    xa = _angle_domain(_channel(batch, channel), input_samples_per_rev(batch), samples_per_rev, n_revs)
    return order_spectrum(xa, samples_per_rev)


def _angle_domain(x, spr_in, samples_per_rev, n_revs=None):
    """Resample rows of ``x`` (n, n_samples) from ``spr_in[i]`` to ``samples_per_rev`` per revolution."""
    from ..order._resample import track_rows

    available = max_revs(x.shape[-1], spr_in)
    n_revs = available if n_revs is None else ensure_int("n_revs", n_revs, minimum=2)
    if available < 2 or n_revs > available:
        raise ParameterError(
            f"The signals are too short: {x.shape[-1]} samples at up to {spr_in.max():.4g} samples per "
            f"revolution cover {available} whole revolutions after resampling, "
            f"{'at least 2' if available < 2 else n_revs} needed."
        )
    n_out = n_revs * samples_per_rev
    # every row on its own grid, as order_track(x[i], None, samples_per_rev_in=spr_in[i]) (the splines solved at once)
    angles = np.arange(x.shape[-1]) / np.asarray(spr_in, dtype=np.float64)[:, None]
    tracked = track_rows(np.asarray(x, dtype=np.float64), angles, samples_per_rev)
    return np.stack([xa[:n_out] for xa, _ in tracked])


def max_revs(n_samples, spr_in):
    """Whole revolutions every signal of ``n_samples`` at ``spr_in`` samples per revolution covers after resampling."""
    return int(np.floor(np.min(n_samples / np.asarray(spr_in, dtype=float)))) - 1


def _band_mask(orders, spec):
    ivs = np.atleast_2d(np.asarray(spec, dtype=float))
    mask = np.zeros(orders.size, dtype=bool)
    for lo, hi in ivs:
        mask |= (orders >= lo) & (orders < hi)
    return mask


def _subtract(lo, hi, covered):
    """The parts of [lo, hi) outside the sorted intervals ``covered``."""
    out, start = [], lo
    for c_lo, c_hi in covered:
        if c_hi <= start or c_lo >= hi:
            continue
        if c_lo > start:
            out.append((start, c_lo))
        start = max(start, c_hi)
    if start < hi:
        out.append((start, hi))
    return out


def gap_bands(z1: float, *, n_harmonics: int = 3, sideband_orders: Sequence[int] = (1, 2, 3), width: float = 0.5,
              top: float = 102.4, n_floor_bands: int = 6) -> dict[str, Any]:
    """The order bands of :func:`gap_features`, for :func:`~gearpipe.gap.band_log_power_gap`.

    Parameters
    ----------
    z1 : float
        Mesh order.
    n_harmonics, sideband_orders, width
        As in :func:`gap_features`.
    top : float, default=102.4
        Highest order (``0.4 * samples_per_rev``).
    n_floor_bands
        As in :func:`gap_features`.

    Returns
    -------
    dict
        ``'mesh{h}'`` -> (low, high); ``'mesh{h}_sb{k}'`` -> the two sideband
        intervals; ``'floor{j}'`` -> the intervals of log-spaced band j from
        order 0.5 to ``top`` not covered by a mesh or sideband band.

    Raises
    ------
    ParameterError
        If the highest mesh sideband lies above ``top``.
    """
    n_harmonics = ensure_int("n_harmonics", n_harmonics, minimum=1)
    n_floor_bands = ensure_int("n_floor_bands", n_floor_bands, minimum=1)
    if n_harmonics * z1 + max(sideband_orders, default=0) + width > top:
        raise ParameterError(
            f"Mesh harmonic {n_harmonics} (order {n_harmonics * z1:g}) with its sidebands lies above the highest "
            f"order kept, {top:g}; raise samples_per_rev or lower n_harmonics."
        )
    raw = mesh_bands(z1, n_harmonics=n_harmonics, sideband_orders=tuple(sideband_orders), width=width)
    bands, covered = {}, []
    for h in range(1, n_harmonics + 1):
        bands[f"mesh{h}"] = raw[f"mesh{h}"]
        covered.append(raw[f"mesh{h}"])
        for k in sideband_orders:
            pair = [raw[f"mesh{h}-sb{k:g}"], raw[f"mesh{h}+sb{k:g}"]]
            bands[f"mesh{h}_sb{k:g}"] = pair
            covered += pair
    covered.sort()
    edges = np.geomspace(_ORDER_FLOOR, top, n_floor_bands + 1)
    for j, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        bands[f"floor{j}"] = _subtract(float(lo), float(hi), covered)
    return bands


def relative_power(amp, orders, top):
    """Power spectra of amplitude spectra ``amp`` (n, n_orders), each divided by its power from order 0.5 to ``top``."""
    power = np.asarray(amp, dtype=float) ** 2
    used = (orders >= _ORDER_FLOOR) & (orders < top)
    return power / (power[:, used].sum(axis=1, keepdims=True) + _TINY)


def gap_features(batch: SignalBatch, *, z1: float | None = None, n_harmonics: int = 3,
                 sideband_orders: Sequence[int] = (1, 2, 3), width: float = 0.5, samples_per_rev: int = 256,
                 n_floor_bands: int = 6, channel: int = 0, n_revs: int | None = None) -> pd.DataFrame:
    """Level-free order-domain features of every signal, for gap measures and calibration.

    Parameters
    ----------
    batch : SignalBatch
        See :func:`order_spectra`; fs may be None when ``meta['samples_per_rev']`` is given.
    z1 : float, optional
        Mesh order; by default :func:`mesh_order` of the batch.
    n_harmonics : int, default=3
        Mesh harmonics ``h * z1`` with bands of their own.
    sideband_orders : sequence of int, default=(1, 2, 3)
        Shaft-order spacings of the sideband features (both sides summed).
    width : float, default=0.5
        Half-width of the mesh and sideband bands, in orders.
    samples_per_rev : int, default=256
        Angle-domain resolution; the highest order used is ``0.4 * samples_per_rev``.
    n_floor_bands : int, default=6
        Log-spaced bands of the broadband floor (every bin outside the mesh
        and sideband bands) from order 0.5 to the highest order; they carry
        resonance regions, noise, low-order lines and the anti-alias roll-off.
    channel : int, default=0
        Channel of a multi-channel batch.
    n_revs : int, optional
        Revolutions analysed per signal (see :func:`order_spectra`).

    Returns
    -------
    pandas.DataFrame of shape (n_signals, n_features)
        Columns, all dimensionless:

        * ``mesh{h}``: power of mesh harmonic h, dB re the total power
          (orders 0.5 to the highest order);
        * ``mesh{h}_sb{k}``: power of the sidebands at ``h z1 -+ k``, dB re
          the mesh-harmonic power (modulation depth);
        * ``floor{j}``: floor power in band j, dB re the total power;
        * ``env_shaft1``, ``env_shaft2``, ``env_mesh``: envelope order
          spectrum at shaft orders 1, 2 and at ``z1``, dB re the envelope's mean;
        * ``env_floor``: mean envelope power between orders 2.5 and ``z1 - 0.5``
          away from integer orders, dB re the envelope's mean (a bearing
          tone at a non-integer order raises it);
        * ``kurtosis``, ``crest_factor``, ``skewness`` of the time signal.

    Raises
    ------
    ParameterError
        If the batch gives no samples per revolution or mesh order, the
        signals are too short, or the mesh harmonics lie above the highest order.
    """
    z1 = mesh_order(batch) if z1 is None else float(z1)
    top = 0.4 * ensure_int("samples_per_rev", samples_per_rev, minimum=16)
    bands = gap_bands(z1, n_harmonics=n_harmonics, sideband_orders=sideband_orders, width=width, top=top,
                      n_floor_bands=n_floor_bands)
    from ..order import order_spectrum

    x = _channel(batch, channel)
    env = np.abs(sps.hilbert(x, axis=-1))
    # the signal and its envelope tracked in one call: each envelope row shares its signal's grid
    spr_in = np.asarray(input_samples_per_rev(batch), dtype=float)
    both = _angle_domain(np.concatenate([x, env]), np.concatenate([spr_in, spr_in]), samples_per_rev, n_revs)
    amp, orders = order_spectrum(both[: len(x)], samples_per_rev)
    power = relative_power(amp, orders, top)
    cols = {}
    for name, spec in bands.items():
        m = _band_mask(orders, spec)
        if not m.any():
            raise ParameterError(
                f"Band {name!r} holds no bin: the signals are too short ({orders[1]:.3g} orders per bin); "
                "lower n_floor_bands or use longer signals."
            )
        p = power[:, m].sum(axis=1) + _TINY
        if "_sb" in name:  # sidebands relative to their mesh line: a modulation depth
            p = p / (10 ** (cols[name.split("_")[0]] / 10))
        cols[name] = 10 * np.log10(p)
    cols.update(_envelope_features(both[len(x):], samples_per_rev, z1, width))
    rms = np.sqrt((x**2).mean(axis=-1)) + _TINY
    cols["kurtosis"] = stats.kurtosis(x, axis=-1, fisher=False)
    cols["crest_factor"] = np.abs(x).max(axis=-1) / rms
    cols["skewness"] = stats.skew(x, axis=-1)
    return pd.DataFrame(cols, index=batch.meta.index)


def _envelope_features(ea, samples_per_rev, z1, width):
    """Envelope-order features of the tracked envelopes ``ea`` (n_signals, n_angles)."""
    from ..order import order_spectrum

    mean = ea.mean(axis=1) + _TINY
    amp, orders = order_spectrum(ea - mean[:, None], samples_per_rev)
    p = amp**2 / (mean[:, None] ** 2)

    def at(order):
        return 10 * np.log10(p[:, _band_mask(orders, (order - width, order + width))].sum(axis=1) + _TINY)

    off_integer = np.abs(orders - np.rint(orders)) > 0.25
    m = (orders >= 2.5) & (orders < z1 - width) & off_integer
    env_floor = 10 * np.log10(p[:, m].mean(axis=1) + _TINY) if m.any() else np.full(len(p), np.nan)
    return {"env_shaft1": at(1.0), "env_shaft2": at(2.0), "env_mesh": at(z1), "env_floor": env_floor}
