"""Figures that a vibration engineer would rather look at than read.

Plain functions that draw on a given matplotlib Axes (or a new one) and
return it; nothing is shown or saved here.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from .simulate._faults import RootCrack, Spall, ToothChip
from .simulate._geometry import GearPair


__all__ = ["plot_mesh_stiffness", "plot_spectrum"]


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def plot_mesh_stiffness(pair: GearPair, faults: dict[str, RootCrack | Spall | ToothChip] | None = None, *,
                        revolutions: float = 1.0, ax: Any | None = None) -> Any:
    """Mesh stiffness against pinion angle, healthy and with each fault.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    faults : dict of str to fault, optional
        Label to fault object; the healthy curve is always drawn.
    revolutions : float, default=1
        Pinion revolutions to draw.
    ax : matplotlib Axes, optional
        Axes to draw on; None makes a new figure.
    """
    from .simulate import mesh_stiffness

    ax = _axes(ax)
    theta = np.linspace(0, 2 * np.pi * revolutions, int(4096 * revolutions), endpoint=False)
    ax.plot(np.rad2deg(theta), mesh_stiffness(pair, theta) / 1e8, label="healthy", lw=1.2)
    for label, fault in (faults or {}).items():
        ax.plot(np.rad2deg(theta), mesh_stiffness(pair, theta, fault=fault) / 1e8, label=label, lw=1.0)
    ax.set_xlabel("pinion angle (deg)")
    ax.set_ylabel("mesh stiffness (1e8 N/m)")
    ax.legend(loc="lower right", fontsize="small")
    return ax


def plot_spectrum(x: np.ndarray, fs: float, *, labels: list[str] | None = None, orders_of: float | None = None,
                  max_freq: float | None = None, ax: Any | None = None) -> Any:
    """Amplitude spectra (Hann window) of one or more signals, in dB.

    Parameters
    ----------
    x : ndarray of shape (n_times,) or (n_signals, n_times)
        Acceleration signals in m/s^2.
    fs : float
        Sampling rate in Hz.
    labels : list of str, optional
        Legend entry of each signal.
    orders_of : float, optional
        Draw vertical lines at the harmonics of this frequency (e.g. the mesh frequency).
    max_freq : float, optional
        Upper frequency limit in Hz.
    ax : matplotlib Axes, optional
        Axes to draw on; None makes a new figure.

    Returns
    -------
    matplotlib Axes
        The axes drawn on.
    """
    ax = _axes(ax)
    x = np.atleast_2d(np.asarray(x, float))
    n = x.shape[-1]
    win = np.hanning(n)
    amp = 2 * np.abs(np.fft.rfft((x - x.mean(axis=-1, keepdims=True)) * win, axis=-1)) / win.sum()
    f = np.fft.rfftfreq(n, 1 / fs)
    for i, a in enumerate(amp):
        ax.plot(f, 20 * np.log10(np.maximum(a, 1e-12)), lw=0.8, label=None if labels is None else labels[i])
    if orders_of:
        for h in np.arange(orders_of, f[-1], orders_of):
            ax.axvline(h, color="0.8", lw=0.5, zorder=0)
    ax.set_xlim(0, max_freq or f[-1])
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (dB re 1 m/s^2)")
    if labels is not None:
        ax.legend(fontsize="small")
    return ax
