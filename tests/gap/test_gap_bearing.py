"""A hidden bearing tone named: its defect order read off the envelope spectrum, even next to a shaft harmonic.

The 'recording' is the small benchmark grid's independent simulation with a bearing tone whose defect order
lies 0.04 orders from shaft harmonic 5, inside one bin of the four-revolution envelope spectrum.  The guess
must read the order (and the resonance and level) off the recording, the calibration must keep the measured
order, and the diagnosis with the bearing tone as its candidate must name it; a recording without a bearing
defect must not be explained by one.
"""
import dataclasses

import numpy as np
import pytest

from gearpipe.gap import BearingTone, diagnose_gap
from gearpipe.gap._guesses import _envelope_line

HIDDEN = dict(order=5.04, resonance_hz=4100.0, damping=0.06, amplitude=0.2, jitter=0.01)


@pytest.fixture(scope="module")
def recording(small_batches):
    _, real_base = small_batches
    return BearingTone(**HIDDEN).apply(real_base, random_state=5)


@pytest.fixture(scope="module")
def guessed(small_batches, recording):
    return BearingTone().guess(small_batches[0], recording)


def test_guess_reads_the_defect_order_next_to_a_shaft_harmonic(guessed):
    # the envelope bin is 1/4 order wide; the line is found to about 0.01 (the simulation's
    # own shaft harmonic 5, from the tooth fault, is taken away by the difference)
    assert guessed["order"] == pytest.approx(HIDDEN["order"], abs=0.02)
    assert guessed["resonance_hz"] == pytest.approx(HIDDEN["resonance_hz"], rel=0.1)
    assert HIDDEN["amplitude"] / 1.6 < guessed["amplitude"] < HIDDEN["amplitude"] * 1.6


def test_no_bearing_line_when_the_recording_has_none(small_batches, recording):
    sim, real_base = small_batches
    # the excess the guess peaks on is the tone's; another seed of the plain design peaks elsewhere
    assert _envelope_line(sim, recording, 2.5, 19.5) == pytest.approx(HIDDEN["order"], abs=0.02)
    assert abs(_envelope_line(sim, real_base, 2.5, 19.5) - HIDDEN["order"]) > 0.05


@pytest.fixture(scope="module")
def diagnosis(small_batches, recording):
    return diagnose_gap(small_batches[0], recording, effects=[BearingTone()], budget=8, n_boot=20, random_state=3)


def test_bearing_tone_is_named_at_its_measured_order(diagnosis, guessed):
    assert diagnosis.verdict == "BearingTone", diagnosis.headline
    row = diagnosis.ranking.iloc[0]
    assert row["shrinkage_low"] > 0.8 and not row["new_gaps"] and row["auc_agrees"]
    # the measured order is kept (measured_params), the rest is fitted near the truth
    assert row["params"]["order"] == guessed["order"]
    assert row["params"]["resonance_hz"] == pytest.approx(HIDDEN["resonance_hz"], rel=0.1)


def test_a_recording_without_a_bearing_defect_is_not_explained_by_one(small_batches):
    """A sensor nonlinearity (the square-law control) gives the bearing guess a line to read; no tone explains it."""
    sim, real_base = small_batches
    x = np.asarray(real_base.signals, dtype=float)
    rms = np.sqrt(np.mean(x**2, axis=-1, keepdims=True))
    real = dataclasses.replace(real_base, signals=(x + 0.3 * x**2 / rms).astype(real_base.signals.dtype))
    d = diagnose_gap(sim, real, effects=[BearingTone()], budget=8, n_boot=20, random_state=3)
    assert d.status in ("unexplained", "no significant gap") and not d.effects, d.headline
