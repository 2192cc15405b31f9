"""The calibrator's search space: log, integer, sequence and capped coordinates."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import (
    BearingTone,
    MainsInterference,
    SensorBandLimit,
    TransmissionPath,
    param_space,
)
from gearpipe.gap._space import LOG_FLOOR, NYQUIST_SHARE, to_params


def _coord(space, label):
    return {c.label: c for c in space}[label]


def test_wide_bounds_are_logarithmic_and_frequencies_capped():
    c = _coord(param_space(BearingTone(), fs=20480.0), "resonance_hz")
    assert c.log and c.low == 10.0 and c.high == pytest.approx(NYQUIST_SHARE * 20480.0)
    assert c.value(0.0) == pytest.approx(10.0)
    assert c.value(1.0) == pytest.approx(c.high)
    assert c.value(0.5) == pytest.approx(np.sqrt(10.0 * c.high))  # the geometric mean: decades share the box
    # a narrow range stays linear
    d = _coord(param_space(BearingTone(), fs=20480.0), "damping")
    assert not d.log and d.value(0.5) == pytest.approx((0.005 + 0.3) / 2)


def test_log_params_with_zero_lower_bound_start_at_the_floor():
    c = _coord(param_space(TransmissionPath(), fs=20480.0), "gain")
    assert c.log and c.low == pytest.approx(100.0 * LOG_FLOOR)
    assert c.value(0.75) == pytest.approx(c.low * (c.high / c.low) ** 0.75)


def test_fit_params_leave_out_the_level_only_parameter():
    labels = [c.label for c in param_space(TransmissionPath(), fs=20480.0)]
    assert labels == ["frequency", "damping", "gain"]
    # asked for explicitly, it is fitted
    assert [c.label for c in param_space(TransmissionPath(), ["direct_gain"])] == ["direct_gain"]


def test_integers_get_equal_shares_of_the_box():
    c = _coord(param_space(SensorBandLimit()), "bits")
    assert c.integer
    values = [c.value(u) for u in np.linspace(0, 1, 1901)]
    assert all(isinstance(v, int) for v in values)
    counts = np.bincount(values)[6:]
    assert len(counts) == 19 and counts.min() > 0.9 * counts.max()  # 6..24, about 100 hits each


def test_sequences_get_one_coordinate_per_element():
    space = param_space(TransmissionPath(frequency=[1000.0, 3000.0], damping=0.05, gain=[2.0, 5.0]), fs=20480.0)
    assert [c.label for c in space] == ["frequency[0]", "frequency[1]", "damping", "gain[0]", "gain[1]"]
    params = to_params(space, [c.position(v) for c, v in zip(space, [1000.0, 3000.0, 0.05, 2.0, 5.0])])
    assert params["frequency"] == pytest.approx([1000.0, 3000.0])
    assert params["gain"] == pytest.approx([2.0, 5.0])
    assert params["damping"] == pytest.approx(0.05)


@pytest.mark.parametrize("u", [0.0, 0.13, 0.5, 0.91, 1.0])
def test_position_inverts_value(u):
    for c in param_space(BearingTone(), fs=12900.0):
        assert c.position(c.value(u)) == pytest.approx(u, abs=1e-9)


def test_errors():
    with pytest.raises(ParameterError, match="cannot be fitted to this batch"):
        param_space(MainsInterference(), fs=80.0)  # 0.45 * 80 Hz lies below the 40 Hz lower bound
    with pytest.raises(ParameterError, match="'params'"):
        param_space(MainsInterference(), ["frequencyy"])
