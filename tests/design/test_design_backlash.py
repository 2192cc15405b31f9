"""Backlash oscillator (Kahraman & Singh 1990): the seed paper's Fig. 11 sequence, Lyapunov sign, Poincare counts."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.design import BacklashOscillator, bifurcation, count_poincare_points, lyapunov_max

# one value in each regime of the default model's diagram (seed Fig. 11: period 1, period 2, chaos,
# the wide period-3 window)
OMEGA = np.array([0.60, 0.70, 1.00, 1.47])


@pytest.fixture(scope="module")
def scan():
    return bifurcation(BacklashOscillator(), "frequency", OMEGA, n_transient=200, n_points=36, steps_per_period=64,
                       return_lyapunov=True)


def test_period_sequence_1_2_chaos_3(scan):
    points, _ = scan
    periods = count_poincare_points(points, max_period=12)
    np.testing.assert_array_equal(periods, [1, 2, 0, 3])
    # the chaotic value visits many distinct points, the periodic ones exactly their period
    distinct = [len(np.unique(np.round(p[:, 0], 3))) for p in points]
    assert distinct[0] == 1 and distinct[1] == 2 and distinct[3] == 3 and distinct[2] >= 30


def test_lyapunov_negative_when_periodic_positive_when_chaotic(scan):
    _, lam = scan
    assert np.all(lam[[0, 1, 3]] < -0.01)
    assert lam[2] > 0.02


def test_lyapunov_max_matches_the_exponent_of_the_bifurcation_run():
    lam = lyapunov_max(BacklashOscillator(), "frequency", [0.6, 1.0], n_transient=10, n_periods=10,
                       steps_per_period=64)
    _, lam2 = bifurcation(BacklashOscillator(), "frequency", [0.6, 1.0], n_transient=10, n_points=10,
                          steps_per_period=64, return_lyapunov=True)
    np.testing.assert_allclose(lam, lam2, rtol=1e-12)


def test_linear_limit_matches_the_closed_form_response():
    """Far from the backlash (large mean load) the motion is the linear forced response."""
    model = BacklashOscillator(zeta=0.05, mean_force=5.0, alternating_force=0.1, forcing="force")
    om = 0.8
    pts = bifurcation(model, "frequency", [om], n_transient=60, n_points=4, steps_per_period=128)[0]
    # x = 1 + F_m + Re(F_a e^{i om t} / (1 - om^2 + 2 i zeta om)) at t = 2 pi j / om
    expected = 1 + 5.0 + (0.1 / (1 - om**2 + 2j * 0.05 * om)).real
    np.testing.assert_allclose(pts[:, 0], expected, rtol=1e-6)
    # always in contact, the orbit contracts at exactly -zeta
    lam = lyapunov_max(model, "frequency", [om], n_transient=10, n_periods=40, steps_per_period=64)
    assert lam[0] == pytest.approx(-0.05, rel=0.02)


def test_count_and_errors():
    t = np.arange(24)
    two = np.stack([np.where(t % 2, 1.0, -1.0), np.zeros(24)], axis=-1)
    assert count_poincare_points(two, max_period=6) == 2
    with pytest.raises(ParameterError, match="parameter"):
        bifurcation(BacklashOscillator(), "omega", [1.0])
    with pytest.raises(ParameterError, match="frequency"):
        bifurcation(BacklashOscillator(), "frequency", [-1.0])
    with pytest.raises(ParameterError, match="at least"):
        count_poincare_points(two[:5], max_period=6)
