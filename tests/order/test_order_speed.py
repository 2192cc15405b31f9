"""Shaft speed and angle: tach, speed channel, tacholess ridge tracking."""
import warnings

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.order import angle_from_speed, angle_from_tach, estimate_speed, speed_from_tach

FS = 20_000.0
DURATION = 2.0
Z1 = 20
F0, F1 = 10.0, 40.0  # shaft speed ramp, Hz
ACC = (F1 - F0) / DURATION


def ramp_angle(t):
    """Shaft angle in revolutions of the 10 -> 40 Hz ramp."""
    return F0 * t + 0.5 * ACC * t**2


def ramp_speed(t):
    return F0 + ACC * t


def ramp_pulses(n_revs, pulses_per_rev=1):
    """Times at which ramp_angle equals k / pulses_per_rev (exact)."""
    k = np.arange(n_revs * pulses_per_rev) / pulses_per_rev
    return (-F0 + np.sqrt(F0**2 + 2 * ACC * k)) / ACC


def runup_signal(rng, sigma=1.0, t=None):
    """Phase-modulated, multi-harmonic gear-mesh-like run-up plus white noise."""
    t = np.arange(int(FS * DURATION)) / FS if t is None else t
    theta = ramp_angle(t)
    x = sum(
        a * np.cos(2 * np.pi * h * Z1 * theta + beta * np.sin(2 * np.pi * theta))
        for h, (a, beta) in enumerate(zip((1.0, 0.5, 0.3), (0.5, 0.8, 1.0)), start=1)
    )
    return x + sigma * rng.standard_normal(t.size)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="module")
def t():
    return np.arange(int(FS * DURATION)) / FS


@pytest.fixture(scope="module")
def runup(t):
    # its own generator, so the signal does not depend on which tests ran first
    return runup_signal(np.random.default_rng(20240611), sigma=1.0, t=t)


# ----------------------------------------------------------------------------
# tacholess estimate
# ----------------------------------------------------------------------------
def test_estimate_speed_runup_within_one_percent(runup, t):
    speed = estimate_speed(runup, FS, order=Z1, speed_range=(5, 50))
    rel = np.abs(speed / ramp_speed(t) - 1)
    # acceptance: median and 95th percentile within 1 %, over all samples (edges included)
    assert np.median(rel) < 0.01
    assert np.percentile(rel, 95) < 0.01
    # regression guard: over 10 seeds median ~0.03 %, p95 ~0.4 % (worst 0.7 %), max <= 3 % at the
    # outermost revolutions
    assert np.median(rel) < 0.002
    assert np.percentile(rel, 95) < 0.008
    assert rel.max() < 0.04
    assert np.percentile(rel[2000:-2000], 95) < 0.004  # without the outer 0.1 s
    assert speed.shape == t.shape and speed.dtype == np.float64


def test_estimate_speed_refinement_helps(runup, t):
    rel0 = np.abs(estimate_speed(runup, FS, order=Z1, speed_range=(5, 50), refine=0) / ramp_speed(t) - 1)
    rel2 = np.abs(estimate_speed(runup, FS, order=Z1, speed_range=(5, 50)) / ramp_speed(t) - 1)
    assert np.percentile(rel0, 95) < 0.03  # the ridge alone is already close
    assert np.percentile(rel2, 95) < np.percentile(rel0, 95)


def test_estimate_speed_batched_equals_single(rng, t):
    x = np.stack([runup_signal(rng, 0.5, t), runup_signal(rng, 2.0, t)])[:, None, :]  # (2, 1, n)
    batched = estimate_speed(x, FS, order=Z1, speed_range=(5, 50))
    assert batched.shape == x.shape
    for i in range(2):
        single = estimate_speed(x[i, 0], FS, order=Z1, speed_range=(5, 50))
        np.testing.assert_allclose(batched[i, 0], single, rtol=1e-12)


def test_estimate_speed_weak_fundamental_needs_harmonics(rng, t):
    theta = ramp_angle(t)
    x = 0.2 * np.cos(2 * np.pi * Z1 * theta) + np.cos(2 * np.pi * 2 * Z1 * theta)
    x = x + 0.5 * rng.standard_normal(t.size)
    speed = estimate_speed(x, FS, order=Z1, speed_range=(5, 50), n_harmonics=2)
    assert np.percentile(np.abs(speed / ramp_speed(t) - 1), 95) < 0.01


def test_estimate_speed_constant_speed_float32_readonly(rng):
    t = np.arange(20_000) / FS
    x = (np.cos(2 * np.pi * Z1 * 25.0 * t) + 0.3 * rng.standard_normal(t.size)).astype(np.float32)
    x.flags.writeable = False
    speed = estimate_speed(x, FS, order=Z1, speed_range=(10, 40))
    np.testing.assert_allclose(speed, 25.0, rtol=2e-3)


def test_estimate_speed_short_signal_warns(rng):
    x = rng.standard_normal(1000)
    with pytest.warns(UserWarning, match="shorter than the default nperseg"):
        speed = estimate_speed(x, FS, order=Z1, speed_range=(5, 50), refine=0)
    assert speed.shape == (1000,)
    assert np.all((speed >= 5) & (speed <= 50))


def test_estimate_speed_errors(runup):
    with pytest.raises(ParameterError, match="'fs'.*required"):
        estimate_speed(runup, None, order=Z1, speed_range=(5, 50))
    with pytest.raises(ParameterError, match="low < high"):
        estimate_speed(runup, FS, order=Z1, speed_range=(50, 5))
    with pytest.raises(ParameterError, match="speed_range"):
        estimate_speed(runup, FS, order=Z1, speed_range=(0, 50))
    with pytest.raises(ParameterError, match="pair"):
        estimate_speed(runup, FS, order=Z1, speed_range=10)
    with pytest.raises(ParameterError, match="Nyquist"):
        estimate_speed(runup, FS, order=Z1, speed_range=(5, 50), n_harmonics=10)
    with pytest.raises(ParameterError, match="exceeds the signal length"):
        estimate_speed(runup[:1000], FS, order=Z1, speed_range=(5, 50), nperseg=2048)
    with pytest.raises(ParameterError, match="noverlap"):
        estimate_speed(runup, FS, order=Z1, speed_range=(5, 50), nperseg=1024, noverlap=1024)
    with pytest.raises(ParameterError, match="'order'"):
        estimate_speed(runup, FS, order=0, speed_range=(5, 50))
    with pytest.raises(ParameterError, match="window"):
        estimate_speed(runup, FS, order=Z1, speed_range=(5, 50), window="hannn")


# ----------------------------------------------------------------------------
# tach
# ----------------------------------------------------------------------------
def test_speed_from_tach_reproduces_ramp(t):
    pulses = ramp_pulses(50)
    speed = speed_from_tach(pulses, t)
    inside = (t >= pulses[0]) & (t <= pulses[-1])
    np.testing.assert_allclose(speed[inside], ramp_speed(t[inside]), rtol=1e-9)
    # beyond the last pulse the speed is held
    np.testing.assert_allclose(speed[t > pulses[-1]], speed_from_tach(pulses, pulses[-1:])[0])


def test_speed_from_tach_pulses_per_rev_and_batch(t):
    pulses4 = ramp_pulses(49, pulses_per_rev=4)
    speed = speed_from_tach(pulses4, t, pulses_per_rev=4)
    inside = (t >= pulses4[0]) & (t <= pulses4[-1])
    np.testing.assert_allclose(speed[inside], ramp_speed(t[inside]), rtol=1e-9)
    ragged = [ramp_pulses(50), ramp_pulses(30)]
    batched = speed_from_tach(ragged, t)
    assert batched.shape == (2, t.size)
    np.testing.assert_allclose(batched[1], speed_from_tach(ragged[1], t))


def test_angle_from_tach_exact_at_pulses_and_close_between(t):
    pulses = ramp_pulses(50)
    for method, tol in (("cubic", 1e-5), ("pchip", 2e-3), ("linear", 2e-2)):
        angle = angle_from_tach(pulses, pulses, method=method)
        np.testing.assert_allclose(angle, np.arange(50), atol=1e-12)
        inside = (t >= pulses[0]) & (t <= pulses[-1])
        angle_t = angle_from_tach(pulses, t[inside], method=method)
        assert np.max(np.abs(angle_t - ramp_angle(t[inside]))) < tol, method


def test_angle_from_tach_extrapolates_and_warns():
    pulses = 0.5 + np.arange(5) / 25.0  # 25 Hz from t = 0.5 s
    t = np.linspace(0.0, 0.8, 81)
    with pytest.warns(UserWarning, match="before the first tach pulse"):
        angle = angle_from_tach(pulses, t)
    np.testing.assert_allclose(angle, 25.0 * (t - 0.5), atol=1e-12)
    assert np.all(np.diff(angle) > 0)


def test_angle_from_tach_cubic_falls_back_to_pchip():
    # a sudden 10x slow-down makes the cubic spline overshoot backwards
    pulses = np.r_[np.arange(10) * 0.01, 0.09 + np.arange(1, 6) * 0.1]
    t = np.linspace(0, pulses[-1], 5000)
    with pytest.warns(UserWarning, match="not monotonic"):
        angle = angle_from_tach(pulses, t)
    assert np.all(np.diff(angle) > 0)
    np.testing.assert_allclose(angle, angle_from_tach(pulses, t, method="pchip"))


def test_angle_from_tach_no_warning_within_one_period():
    pulses = 0.01 + np.arange(10) / 25.0
    t = np.arange(0, 0.4, 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        angle_from_tach(pulses, t)


def test_angle_from_speed_ramp(t):
    angle = angle_from_speed(ramp_speed(t), FS)
    np.testing.assert_allclose(angle, ramp_angle(t), atol=1e-9)
    angle0 = angle_from_speed(np.full((3, 10), 25.0), FS, initial_angle=2.0)
    assert angle0.shape == (3, 10)
    np.testing.assert_allclose(angle0[:, 0], 2.0)


def test_tach_and_speed_errors(t):
    with pytest.raises(ParameterError, match="at least 2 pulses"):
        speed_from_tach([0.1], t)
    with pytest.raises(ParameterError, match="at least 2 pulses"):
        angle_from_tach(np.array([]), t)
    with pytest.raises(ParameterError, match="at least 2 pulses"):
        speed_from_tach(0.1, t)
    with pytest.raises(ParameterError, match="strictly increasing"):
        speed_from_tach([0.1, 0.3, 0.2], t)
    with pytest.raises(ParameterError, match=r"tach_times\[1\]"):
        speed_from_tach([np.array([0.1, 0.2, 0.3]), np.array([0.2, 0.2])], t)
    with pytest.raises(ParameterError, match="do not broadcast"):
        speed_from_tach(np.tile(ramp_pulses(10), (3, 1)), np.tile(t, (2, 1)))
    with pytest.raises(ParameterError, match="strictly positive"):
        angle_from_speed(np.r_[10.0, 0.0, 10.0], FS)
    with pytest.raises(ParameterError, match="strictly positive"):
        angle_from_speed(-ramp_speed(t), FS)
    with pytest.raises(ParameterError, match="'fs'"):
        angle_from_speed(ramp_speed(t), None)
    with pytest.raises(ParameterError, match="method"):
        angle_from_tach(ramp_pulses(10), t, method="spline")
    with pytest.raises(TypeError, match="pulses_per_rev"):
        speed_from_tach(ramp_pulses(10), t, pulses_per_rev=1.5)
