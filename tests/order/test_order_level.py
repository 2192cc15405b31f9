"""A level drifting along a record: its RMS over one revolution, and the windows without it."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.features import sideband_ratios
from gearpipe.io import SignalBatch
from gearpipe.order import angle_windows, remove_level_drift, revolution_rms

FS = 8192.0
Z = 20
SPR = 128


def _meta(speed_hz):
    return pd.DataFrame({"signal_id": ["s0"], "recording_id": ["s0"], "fault_type": "healthy", "severity": 0,
                         "severity_value": 0.0, "speed_hz": speed_hz, "load": 10.0, "mesh_hz": Z * speed_hz,
                         "condition": "c"})


def _runup(n_samples=16384, f0=10.0, f1=30.0):
    """A mesh tone (order 20) on a linear run-up, with its speed profile."""
    t = np.arange(n_samples) / FS
    speed = f0 + (f1 - f0) * t / t[-1]
    angle = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2) / FS])
    return np.sin(2 * np.pi * Z * angle), speed


def _tsa(w, revs):
    return np.asarray(w, float).reshape(len(w), revs, -1).mean(axis=1)


def test_a_once_per_revolution_pattern_has_a_constant_level_and_keeps_its_ratios():
    theta = np.arange(12 * SPR) / SPR
    # a local tooth fault's pattern: a mesh tone modulated once per revolution
    x = np.cos(2 * np.pi * Z * theta) * (1 + 0.3 * np.exp(-((theta % 1 - 0.5) / 0.05) ** 2))
    level = revolution_rms(x, SPR)
    inner = level[SPR:-SPR]
    np.testing.assert_allclose(inner, np.sqrt(np.mean(x ** 2)), rtol=1e-9)
    y = remove_level_drift(x, SPR)[SPR:-SPR].reshape(1, -1)
    before = sideband_ratios(_tsa(x[SPR:-SPR].reshape(1, -1), 10), Z, harmonics=(1,), sidebands=(1, 2, 3))
    after = sideband_ratios(_tsa(y, 10), Z, harmonics=(1,), sidebands=(1, 2, 3))
    np.testing.assert_allclose(after, before, atol=1e-9)


def test_a_rising_level_no_longer_reads_as_shaft_sidebands():
    theta = np.arange(10 * SPR) / SPR
    x = np.cos(2 * np.pi * Z * theta) * (1 + 0.1 * theta)  # a healthy tone whose response grows, as on a run-up
    window = slice(3 * SPR, 7 * SPR)  # 4 revolutions inside the record
    raw = sideband_ratios(_tsa(x[None, window], 4), Z, harmonics=(1,), sidebands=(1,))[0, 0]
    flat = sideband_ratios(_tsa(remove_level_drift(x, SPR)[None, window], 4), Z, harmonics=(1,), sidebands=(1,))[0, 0]
    # the growth over 4 revolutions wraps into a step in the TSA: a first shaft sideband of about 2 %
    assert raw > -2.0
    assert flat < raw - 1.0  # at least ten times smaller once the drift is removed


def test_axis_and_bad_input():
    x = np.random.default_rng(0).standard_normal((3, 4 * SPR))
    np.testing.assert_allclose(revolution_rms(x.T, SPR, axis=0).T, revolution_rms(x, SPR))
    with pytest.raises(ParameterError, match="at least one revolution"):
        revolution_rms(x[:, : SPR // 2], SPR)
    silent = np.zeros(2 * SPR)
    np.testing.assert_array_equal(remove_level_drift(silent, SPR), silent)  # nothing to divide: left as it is


def test_runup_windows_without_the_drift():
    x, speed = _runup()
    ramp = 1.0 + 2.0 * np.arange(x.size) / x.size  # the response triples along the run-up
    batch = SignalBatch((x * ramp)[None].astype(np.float32), fs=FS, meta=_meta(float(speed.mean())),
                        speed=speed[None].astype(np.float32), units={"signals": "m/s^2", "load": "N m"})
    kept = angle_windows(batch, 4, samples_per_rev=SPR)
    flat = angle_windows(batch, 4, samples_per_rev=SPR, level_drift="remove")
    assert flat.signals.shape == kept.signals.shape and flat.units == {"signals": "1", "load": "N m"}
    assert flat.info["angle_windows"]["level_drift"] == "remove"
    rms = np.sqrt(np.mean(np.asarray(flat.signals, float) ** 2, axis=-1))
    np.testing.assert_allclose(rms, 1.0, atol=0.02)  # every window at one level, the first as the last
    kept_rms = np.sqrt(np.mean(np.asarray(kept.signals, float) ** 2, axis=-1))
    assert kept_rms[-1] > 1.5 * kept_rms[0]
    sb_kept = sideband_ratios(_tsa(kept.signals, 4), Z, harmonics=(1,), sidebands=(1,))
    sb_flat = sideband_ratios(_tsa(flat.signals, 4), Z, harmonics=(1,), sidebands=(1,))
    assert np.all(sb_flat < sb_kept - 0.5)
    with pytest.raises(ParameterError, match="level_drift"):
        angle_windows(batch, 4, samples_per_rev=SPR, level_drift="flatten")
