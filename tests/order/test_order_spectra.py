"""Order spectrum, envelope order spectrum and time-synchronous average."""
import doctest
import importlib

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.order import (
    envelope_order_spectrum,
    order_spectrum,
    order_track,
    time_synchronous_average,
)

SPR = 128
N_REVS = 64
Z1 = 20


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(11)


@pytest.fixture(scope="module")
def theta():
    """Angle axis in revolutions: N_REVS whole revolutions at SPR samples/rev."""
    return np.arange(SPR * N_REVS) / SPR


def test_order_spectrum_amplitude_and_axis(theta):
    x = 0.3 + 2.0 * np.cos(2 * np.pi * Z1 * theta + 0.4) + 0.5 * np.sin(2 * np.pi * 3 * theta)
    amp, orders = order_spectrum(x, SPR)
    assert amp.shape == orders.shape == (SPR * N_REVS // 2 + 1,)
    np.testing.assert_allclose(np.diff(orders), 1 / N_REVS)
    assert orders[-1] == SPR / 2
    np.testing.assert_allclose(amp[orders == Z1], 2.0, rtol=1e-10)
    np.testing.assert_allclose(amp[orders == 3], 0.5, rtol=1e-10)
    np.testing.assert_allclose(amp[0], 0.3, rtol=1e-10)


def test_order_spectrum_batched_dtype_readonly(rng, theta):
    x = rng.standard_normal((3, 2, theta.size)).astype(np.float32)
    x.flags.writeable = False
    amp, orders = order_spectrum(x, SPR)
    assert amp.shape == (3, 2, orders.size) and amp.dtype == np.float32
    for i, j in np.ndindex(3, 2):
        np.testing.assert_allclose(amp[i, j], order_spectrum(x[i, j], SPR)[0], rtol=1e-6)
    amp_b, _ = order_spectrum(x, SPR, window="boxcar")
    assert amp_b.shape == amp.shape


def test_order_spectrum_errors(theta):
    with pytest.raises(ParameterError, match="samples_per_rev"):
        order_spectrum(np.cos(theta), 0)
    with pytest.raises(ParameterError, match="window"):
        order_spectrum(np.cos(theta), SPR, window="hannn")
    with pytest.raises(ParameterError, match="non-finite"):
        order_spectrum(np.r_[np.cos(theta), np.nan], SPR)
    with pytest.raises(ParameterError, match="too short"):
        order_spectrum(np.ones(1), SPR)


def test_envelope_order_spectrum_shows_shaft_order_modulation(rng, theta):
    m = 0.4
    mesh = np.cos(2 * np.pi * Z1 * theta) + 0.3 * np.cos(2 * np.pi * 2 * Z1 * theta)
    x = (1 + m * np.cos(2 * np.pi * theta)) * mesh + 0.3 * rng.standard_normal(theta.size)
    amp, orders = envelope_order_spectrum(x, SPR, band=(Z1 - 5, Z1 + 5))
    above = orders > 0.5
    assert orders[above][np.argmax(amp[above])] == 1.0
    np.testing.assert_allclose(amp[orders == 1.0], m, rtol=0.1)
    # the plain order spectrum has no line at order 1
    plain, _ = order_spectrum(x, SPR)
    assert plain[orders == 1.0] < 0.05
    # without a band the envelope still shows order 1 first
    amp_all, _ = envelope_order_spectrum(x, SPR)
    assert orders[above][np.argmax(amp_all[above])] == 1.0


def test_envelope_order_spectrum_batched(rng, theta):
    x = rng.standard_normal((2, theta.size))
    amp, orders = envelope_order_spectrum(x, SPR, band=(10, 30))
    for i in range(2):
        np.testing.assert_allclose(amp[i], envelope_order_spectrum(x[i], SPR, band=(10, 30))[0])


def test_envelope_order_spectrum_errors(theta):
    x = np.cos(2 * np.pi * Z1 * theta)
    with pytest.raises(ParameterError, match="samples_per_rev / 2"):
        envelope_order_spectrum(x, SPR, band=(10, 80))
    with pytest.raises(ParameterError, match="samples_per_rev / 2"):
        envelope_order_spectrum(x, SPR, band=(30, 10))
    with pytest.raises(ParameterError, match="band"):
        envelope_order_spectrum(x, SPR, band=(0, 10))
    with pytest.raises(ParameterError, match="pair"):
        envelope_order_spectrum(x, SPR, band=15)


def test_tsa_reduces_noise_by_sqrt_n_revs(rng):
    n_revs, sigma = 100, 1.0
    theta = np.arange(SPR * n_revs) / SPR
    periodic = np.sin(2 * np.pi * theta) + 0.5 * np.cos(2 * np.pi * Z1 * theta)
    x = periodic + sigma * rng.standard_normal((8, theta.size))  # 8 realisations
    tsa, angle = time_synchronous_average(x, SPR)
    assert tsa.shape == (8, SPR) and angle.shape == (SPR,)
    ref = np.sin(2 * np.pi * angle) + 0.5 * np.cos(2 * np.pi * Z1 * angle)
    residual = np.std(tsa - ref)
    np.testing.assert_allclose(residual, sigma / np.sqrt(n_revs), rtol=0.1)
    # fewer revolutions average less
    tsa25, _ = time_synchronous_average(x, SPR, n_revs=25)
    np.testing.assert_allclose(np.std(tsa25 - ref), sigma / 5, rtol=0.15)


def test_tsa_phase_reference_is_angle_zero(rng):
    """After order tracking with a tach, the TSA starts at the first pulse (angle zero)."""
    fs, f0, acc = 20_000.0, 10.0, 15.0
    t = np.arange(40_000) / fs
    t0 = 0.013  # first pulse after the first sample
    theta = f0 * (t - t0) + 0.5 * acc * (t - t0) ** 2  # zero at the first pulse
    k = np.arange(60)
    pulses = t0 + (-f0 + np.sqrt(f0**2 + 2 * acc * k)) / acc
    pulses = pulses[pulses <= t[-1]]
    phase = 0.7
    x = np.cos(2 * np.pi * theta + phase) + 0.5 * rng.standard_normal(t.size)
    x_angle, angle = order_track(x, fs, tach=pulses, samples_per_rev=SPR)
    assert angle[0] == 0.0
    tsa, ang = time_synchronous_average(x_angle, SPR)
    spec = np.fft.rfft(tsa) / (SPR / 2)
    np.testing.assert_allclose(np.angle(spec[1]), phase, atol=0.05)
    np.testing.assert_allclose(np.abs(spec[1]), 1.0, atol=0.05)


def test_tsa_errors_and_integer_float(rng):
    x = rng.standard_normal(SPR * 10)
    with pytest.raises(ParameterError, match="integer number of samples per revolution"):
        time_synchronous_average(x, 430.2)
    tsa, _ = time_synchronous_average(x, float(SPR))
    assert tsa.shape == (SPR,)
    with pytest.raises(ParameterError, match="exceeds the 10 whole revolutions"):
        time_synchronous_average(x, SPR, n_revs=11)
    with pytest.raises(ParameterError, match="less than one revolution"):
        time_synchronous_average(x[: SPR - 1], SPR)
    with pytest.raises(TypeError, match="n_revs"):
        time_synchronous_average(x, SPR, n_revs=2.5)


@pytest.mark.parametrize("module", ["_speed", "_resample", "_spectra", "_level"])
def test_docstring_examples_run(module):
    mod = importlib.import_module(f"gearpipe.order.{module}")
    result = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_public_api_docstrings_have_sections():
    import gearpipe.order as po

    for name in po.__all__:
        doc = getattr(po, name).__doc__
        for section in ("Parameters", "Returns", "Raises", "Examples"):
            assert f"\n    {section}\n    ---" in doc, (name, section)
        assert "%(" not in doc, name  # every shared placeholder was filled
