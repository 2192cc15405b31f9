"""Tip relief, damping models, speed ripple and tacholess speed on simulated signals."""
import numpy as np
import pytest

from gearpipe.order import estimate_speed
from gearpipe.simulate import Case, GearPair, Ramp, SineRipple, TipRelief, mesh_tables, simulate_gear_vibration

FS = 20480.0


@pytest.fixture(scope="module")
def pair():
    return GearPair()


def test_tip_relief_enters_the_profile_deviation(pair):
    relief = TipRelief(amount=10e-6, length=1.5e-3, kind="parabolic")
    tab = mesh_tables(pair, relief=relief, n_per_mesh=256)
    assert tab[2:].max() == pytest.approx(10e-6, rel=0.05)
    # the deviation is zero in the middle of a pair's contact
    mid = (pair.start_of_contact + pair.end_of_contact) / 2
    assert relief.deviation(pair, np.array([mid]))[0] == 0
    assert relief.deviation(pair, np.array([pair.end_of_contact]))[0] == pytest.approx(10e-6)


def test_tip_relief_smooths_the_loaded_transmission_error(pair):
    # relief about the deflection under load softens the single/double-pair steps (seed 000 section 4)
    torque = 120.0
    cases = [Case(speed=10.0, load=torque)] + [
        Case(speed=10.0, load=torque, relief=TipRelief(amount=a, length=3e-3, kind="linear")) for a in (3e-6, 5e-6)]
    res = simulate_gear_vibration(pair, cases, fs=FS, n_samples=2048, model="1dof", backlash=1e-4)
    fluct = res.dte.std(axis=1)
    # measured: 0.80 and 0.70 of the unmodified fluctuation
    assert fluct[2] < fluct[1] < 0.9 * fluct[0]
    assert fluct[2] < 0.8 * fluct[0]


def test_stiffness_proportional_damping_is_damped(pair):
    base = simulate_gear_vibration(pair, [Case(speed=30.0, load=30.0, damping_ratio=0.02)], fs=FS, n_samples=1024,
                                   model="1dof")
    more = simulate_gear_vibration(pair, [Case(speed=30.0, load=30.0, damping_ratio=0.2)], fs=FS, n_samples=1024,
                                   model="1dof", damping="proportional")
    assert np.isfinite(more.acceleration).all()
    assert more.acceleration.std() < base.acceleration.std()


def test_speed_ripple_profile(pair):
    ripple = SineRipple(mean=30.0, amplitude=1.5, frequency=5.0)
    res = simulate_gear_vibration(pair, [Case(speed=ripple, load=20.0)], fs=FS / 2, n_samples=2048, model="1dof",
                                  oversample=1)
    assert res.speed_hz.max() == pytest.approx(31.5, abs=0.01)
    assert res.speed_hz.min() == pytest.approx(28.5, abs=0.01)
    rev = np.diff(res.tach[0])
    assert rev.max() > rev.min() * 1.05


def test_tacholess_speed_on_a_simulated_ramp(pair):
    fs, n = FS / 2, 5120
    ramp = Ramp(15.0, 35.0, t_end=n / fs)
    # the default anti-aliased output: raw samples alias the flat mass line over the mesh ridge
    res = simulate_gear_vibration(pair, [Case(speed=ramp, load=30.0)], fs=fs, n_samples=n, model="1dof")
    est = estimate_speed(res.acceleration[0], fs, order=pair.z1, speed_range=(10.0, 40.0))
    true = res.speed_hz[0]
    inner = slice(int(0.05 * fs), n - int(0.05 * fs))
    rel = np.abs(est[inner] - true[inner]) / true[inner]
    assert np.median(rel) < 0.01
    assert np.quantile(rel, 0.95) < 0.01
