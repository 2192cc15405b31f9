"""Spectrum entropies, energy and energy entropy."""
import inspect

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.features import component_energy, energy_entropy, envelope_entropy, spectral_entropy

N = 1024


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


@pytest.fixture(scope="module")
def t():
    return np.arange(N) / N


def test_white_noise_near_maximum(rng):
    x = rng.standard_normal((20, N))
    h = spectral_entropy(x)
    assert np.all(h > 0.9) and np.all(h <= 1.0)
    assert np.all(envelope_entropy(x) > 0.85)


def test_pure_tone_low(t):
    for f in (50, 50.37, 50.5, 7.25, 300.9):
        tone = np.sin(2 * np.pi * f * t)
        # the Hann window keeps a tone low wherever it falls between bins
        assert float(spectral_entropy(tone)) < 0.25, f
    tone = np.sin(2 * np.pi * 50 * t)
    assert float(spectral_entropy(tone, window="boxcar")) < 1e-9  # one line
    # leakage of the rectangular window between bins: why Hann is the default
    assert float(spectral_entropy(np.sin(2 * np.pi * 50.5 * t), window="boxcar")) > 0.5
    # an unmodulated tone has a flat envelope: its spectrum is round-off, counted as zero
    assert float(envelope_entropy(tone)) == 0.0


def test_bad_window():
    with pytest.raises(ParameterError, match="'window'.*'hann' and 'boxcar'.*'han'.*Did you mean 'hann'"):
        spectral_entropy(np.ones(16), window="han")


def test_envelope_of_am_signal(t, rng):
    am = (1 + 0.8 * np.cos(2 * np.pi * 5 * t)) * np.sin(2 * np.pi * 200 * t)
    assert float(envelope_entropy(am)) < 0.25
    assert float(envelope_entropy(am, window="boxcar")) < 1e-9  # one modulation line
    noisy = am + 0.5 * rng.standard_normal(N)
    assert float(envelope_entropy(noisy)) > 0.8


def test_no_sampling_rate_needed():
    for f in (spectral_entropy, envelope_entropy, component_energy, energy_entropy):
        assert "fs" not in inspect.signature(f).parameters


def test_scale_and_offset_invariance(rng):
    x = rng.standard_normal(N)
    h = float(spectral_entropy(x))
    assert float(spectral_entropy(1e-150 * x)) == pytest.approx(h, rel=1e-12)
    assert float(spectral_entropy(x + 5.0)) == pytest.approx(h, rel=1e-9)  # the DC bin is left out


def test_batched_equals_per_signal_and_axis(rng):
    x = rng.standard_normal((4, 3, 300))
    for f in (spectral_entropy, envelope_entropy, component_energy):
        b = f(x)
        assert b.shape == (4, 3)
        for i in range(4):
            for j in range(3):
                assert b[i, j] == f(x[i, j])
        np.testing.assert_array_equal(f(np.moveaxis(x, -1, 0), axis=0), b)


def test_degenerate_spectra_are_zero():
    assert float(spectral_entropy(np.zeros(64))) == 0.0
    assert float(spectral_entropy(np.full(64, 3.0))) == 0.0
    assert float(envelope_entropy(np.zeros(64))) == 0.0


def test_too_short_and_non_finite():
    with pytest.raises(ParameterError, match="too short: 3 samples.*at least 4"):
        spectral_entropy(np.ones(3))
    x = np.ones(16)
    x[2] = np.nan
    with pytest.raises(ParameterError, match="non-finite"):
        envelope_entropy(x)


def test_energy_is_sum_of_squares(rng):
    x = rng.standard_normal((3, 100))
    np.testing.assert_allclose(component_energy(x), (x**2).sum(-1), rtol=1e-13)
    assert float(component_energy(np.full(10, 2.0))) == 40.0  # not divided by the length


def test_energy_entropy_maximal_for_equal_energies(rng):
    signs = rng.choice([-1.0, 1.0], size=(4, 200))
    assert float(energy_entropy(signs)) == pytest.approx(1.0, abs=1e-15)
    lopsided = signs * np.array([1.0, 0.5, 0.2, 0.1])[:, None]
    assert float(energy_entropy(lopsided)) < 1.0
    for _ in range(20):
        comps = rng.standard_normal((4, 200)) * rng.uniform(0.01, 3, (4, 1))
        assert 0.0 <= float(energy_entropy(comps)) < float(energy_entropy(signs))
    one = np.zeros((4, 200))
    one[2] = signs[2]
    assert float(energy_entropy(one)) == 0.0
    assert float(energy_entropy(np.zeros((3, 50)))) == 0.0


def test_energy_entropy_batch_and_errors(rng):
    c = rng.standard_normal((3, 5, 64))
    e = energy_entropy(c)
    assert e.shape == (5,)
    for j in range(5):
        assert e[j] == energy_entropy(c[:, j])
    with pytest.raises(ParameterError, match="at least 2 components"):
        energy_entropy(np.ones((1, 64)))
    with pytest.raises(ParameterError, match="at least 2 dimensions"):
        energy_entropy(np.ones(64))
