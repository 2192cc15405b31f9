"""Data-driven guesses of effects: ``Effect.guess`` and the measured per-tooth pattern of ``ToothProfileErrors``.

The 'recording' is an independent simulation (the benchmark's base: another seed of the same grid) with
profile errors of a known pattern; the guess demodulates the mesh harmonics of both sides and must find that
pattern, so that the simulation with the guessed gear matches the recording far better than with another,
random gear of the same RMS.
"""
import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone

from gearpipe._validation import ParameterError
from gearpipe.gap import (
    AdditiveNoise,
    Effect,
    ToothProfileErrors,
    gap_features,
    gap_score,
)
from gearpipe.io import REQUIRED_META, SignalBatch

Z1 = 20  # the simulator's default input gear
A_RMS, S_RMS = 0.1, 0.08
KEYS = {"amplitude_errors", "spacing_errors", "amplitude_rms", "spacing_rms"}


@pytest.fixture(scope="module")
def batches(small_batches):
    return small_batches


@pytest.fixture(scope="module")
def pattern():
    rng = np.random.default_rng(11)
    return tuple(rng.standard_normal(Z1)), tuple(rng.standard_normal(Z1))


@pytest.fixture(scope="module")
def recording(batches, pattern):
    _, real_base = batches
    A, T = pattern
    return ToothProfileErrors(A_RMS, S_RMS, amplitude_errors=A, spacing_errors=T).apply(real_base, random_state=1)


@pytest.fixture(scope="module")
def guessed(batches, recording):
    sim, _ = batches
    return ToothProfileErrors().guess(sim, recording)


def _centred(v):
    v = np.asarray(v, dtype=float)
    return v - v.mean()


def _rms(v):
    return float(np.sqrt(np.mean(np.square(v))))


def _without_fs(batch):
    """The batch as a GFD recording: fs unknown, samples per revolution and z1 in the meta."""
    meta = batch.meta.copy()
    meta["samples_per_rev"] = float(batch.fs) / meta["speed_hz"]
    meta["z1"] = Z1
    meta["speed_hz"] = np.nan
    meta["mesh_hz"] = np.nan
    return dataclasses.replace(batch, fs=None, meta=meta, speed=None, tach=None)


def _tone_batch(n_samples=4096, fs=20480.0, shaft=30.0, n=2):
    """A pure mesh tone at z1 = 20 of a 30 Hz shaft, 2 signals."""
    t = np.arange(n_samples) / fs
    signals = np.tile(np.cos(2 * np.pi * Z1 * shaft * t), (n, 1)).astype(np.float32)
    meta = pd.DataFrame({c: [0] * n for c in REQUIRED_META})
    meta["signal_id"] = [f"s{i}" for i in range(n)]
    meta["recording_id"] = [f"r{i}" for i in range(n)]
    meta["speed_hz"] = shaft
    meta["mesh_hz"] = Z1 * shaft
    return SignalBatch(signals=signals, fs=fs, meta=meta)


# ------------------------------------------------------------------ (a) the pattern is recovered
def test_guess_recovers_the_tooth_pattern(guessed, pattern):
    A, T = pattern
    assert set(guessed) == KEYS
    assert len(guessed["amplitude_errors"]) == len(guessed["spacing_errors"]) == Z1
    assert all(isinstance(v, float) for v in guessed["amplitude_errors"] + guessed["spacing_errors"])
    # measured over 5 benchmark seeds: r >= 0.97 (amplitude), >= 0.999 (timing); RMS within 10 %
    assert np.corrcoef(guessed["amplitude_errors"], _centred(A))[0, 1] > 0.9
    assert np.corrcoef(guessed["spacing_errors"], _centred(T))[0, 1] > 0.9
    assert guessed["amplitude_rms"] == pytest.approx(A_RMS, rel=0.25)
    assert guessed["spacing_rms"] == pytest.approx(S_RMS, rel=0.25)
    # the errors are centred and their RMS is the one returned
    assert abs(np.mean(guessed["amplitude_errors"])) < 1e-12
    assert _rms(guessed["amplitude_errors"]) == pytest.approx(guessed["amplitude_rms"])
    json.dumps(guessed)  # plain floats, as the calibrator's record needs


def test_guess_works_on_a_recording_of_unknown_fs(batches, recording, guessed):
    sim, _ = batches
    g = ToothProfileErrors().guess(sim, _without_fs(recording))
    assert set(g) == KEYS
    np.testing.assert_allclose(g["amplitude_errors"], guessed["amplitude_errors"], atol=1e-6)
    np.testing.assert_allclose(g["spacing_errors"], guessed["spacing_errors"], atol=1e-6)


def test_guess_of_a_plain_recording_is_small(batches):
    """No profile errors added: what the guess finds is the two simulations' scatter, far below 0.1."""
    g = ToothProfileErrors().guess(*batches)
    assert g["amplitude_rms"] < 0.03 and g["spacing_rms"] < 0.02


# ------------------------------------------------------------------ (b) the guessed gear closes the gap
def test_guessed_gear_matches_the_recording_far_better_than_a_random_one(batches, recording, guessed):
    sim, _ = batches
    F_real = gap_features(recording)
    baseline = gap_score(gap_features(sim), F_real)
    with_guess = gap_score(gap_features(ToothProfileErrors(**guessed).apply(sim, random_state=0)), F_real)
    random_gears = [
        gap_score(gap_features(ToothProfileErrors(A_RMS, S_RMS).apply(sim, random_state=seed)), F_real)
        for seed in range(3)
    ]
    # measured over 5 benchmark seeds: the best of 5 random gears is still 7.8 to 300 times worse
    assert min(random_gears) > 3 * with_guess
    assert with_guess < 0.1 * baseline


# ------------------------------------------------------------------ (c) explicit patterns
def test_explicit_errors_of_the_wrong_length_are_refused():
    batch = _tone_batch()
    with pytest.raises(ParameterError, match=r"'amplitude_errors' must hold one error per tooth.*z1 = 20.*19"):
        ToothProfileErrors(amplitude_errors=[0.1] * 19).apply(batch)
    with pytest.raises(ParameterError, match=r"'spacing_errors'.*z1 = 20.*21"):
        ToothProfileErrors(spacing_errors=np.zeros(21)).apply(batch)
    with pytest.raises(ParameterError, match="'spacing_errors' must hold finite values"):
        ToothProfileErrors(spacing_errors=[np.nan] * Z1).apply(batch)
    with pytest.raises(ParameterError, match="'amplitude_errors' must be a sequence of numbers"):
        ToothProfileErrors(amplitude_errors=["a"] * Z1).apply(batch)


def test_explicit_errors_scale_like_the_random_draw():
    batch = _tone_batch()
    rng = np.random.default_rng(5)
    drawn_a, drawn_t = rng.standard_normal(Z1), rng.standard_normal(Z1)  # the effect's draws for seed 5
    random = ToothProfileErrors(0.1, 0.08).apply(batch, random_state=5)
    # the same shapes given (at another scale and offset) give the same gear, bit for bit
    given = ToothProfileErrors(0.1, 0.08, amplitude_errors=tuple(3 * drawn_a + 1), spacing_errors=drawn_t)
    np.testing.assert_array_equal(given.apply(batch, random_state=99).signals, random.signals)
    # one given, the other still random, with the draw of the same seed
    half = ToothProfileErrors(0.1, 0.08, amplitude_errors=tuple(drawn_a)).apply(batch, random_state=5)
    np.testing.assert_array_equal(half.signals, random.signals)
    other = ToothProfileErrors(0.1, 0.08, amplitude_errors=tuple(drawn_a)).apply(batch, random_state=6)
    assert not np.array_equal(other.signals, random.signals)
    # an all-zero (or constant) pattern gives zero errors
    flat = ToothProfileErrors(0.1, 0.0, amplitude_errors=[0.0] * Z1).apply(batch, random_state=0)
    np.testing.assert_array_equal(flat.signals, batch.signals)
    flat = ToothProfileErrors(0.0, 0.1, spacing_errors=[2.0] * Z1).apply(batch, random_state=0)
    np.testing.assert_allclose(flat.signals, batch.signals, atol=1e-6)


# ------------------------------------------------------------------ (d) no guess
def test_base_class_makes_no_guess(batches):
    sim, real = batches
    assert AdditiveNoise().guess(sim, real) == {}

    class Plain(Effect):
        bounds = {}

        def _apply(self, x, batch, rng):
            return x

    assert Plain().guess(sim, real) == {}


def test_guess_returns_nothing_for_data_it_cannot_use(batches):
    sim, real = batches
    effect = ToothProfileErrors()

    def cut(batch, n):
        return dataclasses.replace(batch, signals=batch.signals[..., :n], speed=batch.speed[:, :n])

    assert effect.guess(sim, cut(real, 500)) == {}  # shorter than one revolution (~675 samples)
    assert effect.guess(cut(sim, 500), real) == {}
    no_z1 = real.meta.assign(mesh_hz=np.nan)
    # no tooth count anywhere: neither mesh_hz nor the generator's pair (which would give z1)
    assert effect.guess(sim, dataclasses.replace(real, meta=no_z1, info={})) == {}
    other_gear = real.meta.assign(z1=23)
    assert effect.guess(sim, dataclasses.replace(real, meta=other_gear)) == {}
    no_angle = dataclasses.replace(real, fs=None, speed=None)  # neither fs nor samples_per_rev
    assert effect.guess(sim, no_angle) == {}
    silent = dataclasses.replace(real, signals=np.zeros_like(real.signals))  # no mesh line to demodulate
    assert effect.guess(sim, silent) == {}
    with pytest.raises(TypeError):
        effect.guess(sim, real.signals)  # not a batch: a programming error, not data


# ------------------------------------------------------------------ (e) sklearn parameters
def test_clone_and_params_round_trip_with_patterns(guessed):
    effect = ToothProfileErrors(0.1, 0.08, amplitude_errors=guessed["amplitude_errors"],
                                spacing_errors=np.asarray(guessed["spacing_errors"]))
    params = effect.get_params()
    assert params["amplitude_errors"] is guessed["amplitude_errors"]
    twin = clone(effect)
    np.testing.assert_array_equal(twin.amplitude_errors, guessed["amplitude_errors"])
    np.testing.assert_array_equal(twin.spacing_errors, guessed["spacing_errors"])
    fresh = ToothProfileErrors().set_params(**guessed)
    assert fresh.get_params() == guessed
    assert ToothProfileErrors(**ToothProfileErrors().get_params()).get_params() == ToothProfileErrors().get_params()
    # recorded in the batch's info as plain lists (JSON-writable)
    out = fresh.apply(_tone_batch(), random_state=0)
    record = out.info["effects"][-1]["params"]
    assert record["amplitude_errors"] == list(guessed["amplitude_errors"])
    json.dumps(out.info["effects"])


def test_resonance_guesses_find_a_strong_resonance(batches):
    from gearpipe.gap import BearingTone, TransmissionPath

    sim, real_base = batches
    real = TransmissionPath(frequency=2400.0, damping=0.05, gain=10.0).apply(real_base)
    assert TransmissionPath().guess(sim, real)["frequency"] == pytest.approx(2400.0, rel=0.05)
    # several resonances, or no common sampling rate: no guess
    assert TransmissionPath(frequency=[2000.0, 4000.0], damping=0.05, gain=5.0).guess(sim, real) == {}
    no_fs = dataclasses.replace(real, fs=None, meta=real.meta.assign(samples_per_rev=sim.fs / 30.0))
    assert TransmissionPath().guess(sim, no_fs) == {}
    # the bearing's resonance and amplitude need both rates; its defect order is read in orders
    assert set(BearingTone().guess(sim, no_fs)) <= {"order"}


def test_runout_is_left_to_shaft_modulation(batches):
    """Eccentricity modulates the mesh at shaft orders 1 and 2 only: the measured tooth pattern drops
    them (they stand out of a random pattern), so tooth errors do not pass for a shaft modulation."""
    from gearpipe.gap import ShaftModulation

    sim, real_base = batches
    real = ShaftModulation(am1=0.2, am2=0.07, pm1=0.2, phase=1.0).apply(real_base, random_state=3)
    g = ToothProfileErrors().guess(sim, real)
    assert g["amplitude_rms"] < 0.03 and g["spacing_rms"] < 0.01  # 0.17 and 0.14 rad without the rule
    pattern = ToothProfileErrors._without_runout(np.cos(2 * np.pi * np.arange(Z1) / Z1) + 0.01 * np.arange(Z1) % 3)
    assert abs(np.fft.rfft(pattern)[1]) < 1e-9


def test_speed_ripple_guess_reads_the_ripple_off_the_first_mesh_harmonic(batches):
    """Phase demodulation of mesh harmonic 1: a 4 % ripple at 20 Hz (four cycles a record) read back."""
    from gearpipe.gap import SpeedFluctuation

    sim, real_base = batches
    real = SpeedFluctuation(ripple_amplitude=0.04, ripple_hz=20.0).apply(real_base, random_state=2)
    g = SpeedFluctuation().guess(sim, real)
    assert g["ripple_hz"] == pytest.approx(20.0, rel=0.05)
    assert g["ripple_amplitude"] == pytest.approx(0.04, rel=0.15)
    no_fs = dataclasses.replace(real, fs=None, meta=real.meta.assign(samples_per_rev=sim.fs / 30.0))
    assert SpeedFluctuation().guess(sim, no_fs) == {}


def test_band_limit_guess_finds_the_roll_off(batches):
    from gearpipe.gap import SensorBandLimit

    sim, real_base = batches
    real = SensorBandLimit(cutoff=0.4, clip_level=1.0, bits=16).apply(real_base)
    assert SensorBandLimit().guess(sim, real)["cutoff"] == pytest.approx(0.4, rel=0.08)
    assert SensorBandLimit().guess(sim, real_base) == {}  # another seed of the same design: no roll-off


def test_band_limit_guess_reads_clip_level_and_bits_off_the_samples(batches):
    """Clipped: the range and the grid give clip level and bits.  Far inside the range (a low cutoff): only the
    step is known, and the guessed pair puts the samples on the recording's grid exactly."""
    from gearpipe.gap import SensorBandLimit

    sim, real_base = batches
    clipped = SensorBandLimit(cutoff=1.0, clip_level=0.6, bits=11).apply(real_base)
    g = SensorBandLimit().guess(sim, clipped)
    assert g["bits"] == 11 and g["clip_level"] == pytest.approx(0.6, rel=0.1)
    truth = SensorBandLimit(cutoff=0.18, clip_level=0.45, bits=7)
    inside = truth.apply(real_base)
    assert np.max(np.abs(inside.signals)) < 0.2 * np.max(np.abs(real_base.signals))  # never clipped
    g = SensorBandLimit().guess(sim, inside)
    assert 6 <= g["bits"] and g["clip_level"] <= 1.0
    step = 2 * g["clip_level"] / (2 ** g["bits"] - 1)
    assert step == pytest.approx(2 * 0.45 / (2**7 - 1), rel=0.1)  # the grid's step relative to the peak
    assert "bits" not in SensorBandLimit().guess(sim, real_base)  # float samples lie on no grid


def test_refined_tooth_pattern_of_strong_errors(batches):
    """Strong errors (0.25 amplitude, 0.2 rad timing): one refinement against the simulation with the first
    estimate takes out the demodulation's systematic error (pattern seed 11: amplitude r 0.979 and RMS 13 %
    high without it, 0.996 and 6 % with it)."""
    sim, real_base = batches
    rng = np.random.default_rng(11)
    A, T = rng.standard_normal(Z1), rng.standard_normal(Z1)
    real = ToothProfileErrors(0.25, 0.2, amplitude_errors=tuple(A), spacing_errors=tuple(T)).apply(
        real_base, random_state=1)
    g = ToothProfileErrors().guess(sim, real)
    assert np.corrcoef(g["amplitude_errors"], A)[0, 1] > 0.993
    assert g["amplitude_rms"] == pytest.approx(0.25, rel=0.09)
    assert np.corrcoef(g["spacing_errors"], T)[0, 1] > 0.995


def test_shaft_modulation_guess_reads_depths_and_phase_off_the_mesh(batches):
    """Orders 1 and 2 of the demodulated first mesh harmonic give the depths and their common phase (the
    search alone ended half a turn off in phase on a strong benchmark case); no modulation, small depths."""
    from gearpipe.gap import ShaftModulation

    sim, real_base = batches
    real = ShaftModulation(am1=0.3, am2=0.1, pm1=0.4, phase=2.5).apply(real_base, random_state=1)
    g = ShaftModulation().guess(sim, real)
    assert set(g) == {"am1", "am2", "pm1", "pm2", "phase"}
    assert g["am1"] == pytest.approx(0.3, abs=0.02) and g["am2"] == pytest.approx(0.1, abs=0.02)
    assert g["pm1"] == pytest.approx(0.4, abs=0.03) and g["pm2"] < 0.03
    assert g["phase"] == pytest.approx(2.5, abs=0.1)
    plain = ShaftModulation().guess(sim, real_base)
    assert max(plain[k] for k in ("am1", "am2", "pm1", "pm2")) < 0.03
    assert ShaftModulation().guess(sim, dataclasses.replace(real_base, fs=None, speed=None)) == {}
