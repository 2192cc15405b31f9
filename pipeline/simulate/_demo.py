"""The demonstration signals of the method paper (seed 000, eq. 4).

Damped sinusoids y(t) = A exp(-lambda w_n t) sin(w_n sqrt(1 - lambda^2) t),
w_n = 2 pi f_n, plus white noise n(t); the frequency f_n plays the operating
condition and the amplitude (or the damping) the fault severity.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .._validation import check_range, ensure_int
from ..io import SignalBatch

__all__ = ["demo_signals"]


def demo_signals(
    *,
    frequencies: Sequence[float] = (20.0, 40.0, 60.0, 80.0),
    amplitudes: Sequence[float] = (1.0, 2.0),
    damping: float = 0.02,
    n_sets: int = 50,
    n_samples: int = 1024,
    fs: float = 1024.0,
    noise: float = 0.2,
    scatter: float = 0.05,
    random_state: int | np.random.Generator | None = 0,
) -> SignalBatch:
    """Damped sinusoids plus noise, one class per amplitude and one condition per frequency.

    Parameters
    ----------
    frequencies : sequence of float, default=(20, 40, 60, 80)
        Natural frequencies f_n in Hz (the operating conditions).
    amplitudes : sequence of float, default=(1, 2)
        Amplitudes A; level i (from 0) is severity i.
    damping : float, default=0.02
        Damping ratio lambda.
    n_sets : int, default=50
        Signals per frequency and amplitude.
    n_samples : int, default=1024
        Points per signal.
    fs : float, default=1024
        Sampling rate in Hz.
    noise : float, default=0.2
        Standard deviation of the white noise n(t).
    scatter : float, default=0.05
        Relative standard deviation of A and f_n between sets.
    random_state : int, Generator or None, default=0
        Seed of the random numbers: None, an int or a numpy.random.Generator.

    Returns
    -------
    SignalBatch
        ``n_sets * len(frequencies) * len(amplitudes)`` signals; meta column
        ``speed_hz`` holds f_n (the condition), ``severity`` the amplitude level.
    """
    n_sets = ensure_int("n_sets", n_sets, minimum=1)
    n_samples = ensure_int("n_samples", n_samples, minimum=8)
    fs = check_range("fs", fs, 0, None, low_inclusive=False, unit="Hz")
    damping = check_range("damping", damping, 0, 1, high_inclusive=False)
    noise = check_range("noise", noise, 0, None)
    scatter = check_range("scatter", scatter, 0, 0.5)
    for f in frequencies:
        check_range("frequencies", f, 0, fs / 2, low_inclusive=False, high_inclusive=False, unit="Hz")
    rng = np.random.default_rng(random_state)
    t = np.arange(n_samples) / fs
    rows, signals = [], []
    for f in frequencies:
        for level, amp in enumerate(amplitudes):
            for k in range(n_sets):
                a = amp * (1 + scatter * rng.standard_normal())
                wn = 2 * np.pi * f * (1 + scatter * rng.standard_normal())
                y = a * np.exp(-damping * wn * t) * np.sin(wn * np.sqrt(1 - damping**2) * t)
                signals.append(y + noise * rng.standard_normal(n_samples))
                i = len(rows)
                rows.append({
                    "signal_id": f"demo-{i:05d}",
                    "recording_id": f"demo-{i:05d}",
                    "fault_type": "healthy" if level == 0 else "demo",
                    "severity": level,
                    "severity_value": amp,
                    "speed_hz": float(f),
                    "load": 0.0,
                    "mesh_hz": np.nan,
                    "condition": f"f{f:g}hz",
                })
    return SignalBatch(
        signals=np.asarray(signals, dtype=np.float32),
        fs=fs,
        meta=pd.DataFrame(rows),
        channels=["demo"],
        units={"signals": "a.u.", "load": "none", "severity_value": "amplitude (a.u.)", "speed": "Hz"},
        info={"generator": {"kind": "demo_signals", "frequencies": list(map(float, frequencies)),
                            "amplitudes": list(map(float, amplitudes)), "damping": damping, "n_sets": n_sets,
                            "n_samples": n_samples, "fs": fs, "noise": noise, "scatter": scatter,
                            "random_state": random_state if isinstance(random_state, (int, type(None))) else "generator"}},
    )
