"""Dynamics of the 1-DOF and 6-DOF gear models: spectra, sidebands, statics, accuracy."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.order import order_spectrum, order_track
from gearpipe.simulate import Case, GearPair, Ramp, Tabulated, make_fault, mesh_stiffness, simulate_gear_vibration, simulate_reference

FS = 20480.0


@pytest.fixture(scope="module")
def pair():
    return GearPair()


@pytest.fixture(scope="module")
def crack_series(pair):
    """6-DOF at 30 Hz, healthy and three crack depths, one batch."""
    cases = [Case(speed=30.0, load=40.0, fault=make_fault("crack", pair, f) if f else None) for f in (0, 0.25, 0.5, 0.75)]
    return simulate_gear_vibration(pair, cases, fs=FS, n_samples=4096)


def _spectrum(x):
    n = x.shape[-1]
    return np.abs(np.fft.rfft(x * np.hanning(n), axis=-1)), np.fft.rfftfreq(n, 1 / FS)


def test_spectrum_peaks_at_mesh_harmonics(crack_series, pair):
    amp, f = _spectrum(crack_series.acceleration[0])
    fm = 30.0 * pair.z1
    df = f[1]
    # local maxima, the ten largest
    peaks = np.flatnonzero((amp[1:-1] > amp[:-2]) & (amp[1:-1] > amp[2:])) + 1
    top = peaks[np.argsort(amp[peaks])[::-1][:10]]
    dist = np.abs(f[top] / fm - np.round(f[top] / fm)) * fm
    assert np.all(dist <= df), f"peaks off the mesh harmonics: {f[top]}"
    assert np.argmin(np.abs(f - fm)) in peaks


def test_crack_sidebands_grow_with_severity(crack_series, pair):
    amp, f = _spectrum(crack_series.acceleration)
    fm, fr = 30.0 * pair.z1, 30.0

    def level(freq):
        i = np.argmin(np.abs(f - freq))
        return amp[:, i - 1:i + 2].max(axis=1)

    carriers = np.mean([level(h * fm) for h in (1, 2, 3)], axis=0)
    sidebands = np.mean([level(h * fm + s * fr) for h in (1, 2, 3) for s in (-2, -1, 1, 2)], axis=0)
    ratio_db = 20 * np.log10(sidebands / carriers)
    assert np.all(np.diff(ratio_db) > 3), ratio_db
    assert ratio_db[1] - ratio_db[0] > 10


def test_chip_sidebands_grow_with_severity(pair):
    cases = [Case(speed=30.0, load=40.0, fault=make_fault("chip", pair, f) if f else None) for f in (0, 0.2, 0.5)]
    res = simulate_gear_vibration(pair, cases, fs=FS, n_samples=4096, model="1dof")
    amp, f = _spectrum(res.acceleration)
    fm = 30.0 * pair.z1
    idx = [np.argmin(np.abs(f - (fm + s * 30.0))) for s in (-1, 1)]
    sb = amp[:, idx].mean(axis=1)
    assert sb[0] < sb[1] < sb[2]


def test_run_up_order_tracked_peak_at_mesh_order(pair):
    n = 8192
    ramp = Ramp(15.0, 35.0, t_end=n / FS)
    res = simulate_gear_vibration(pair, [Case(speed=ramp, load=30.0)], fs=FS, n_samples=n)
    revs = (res.angle[0] - res.angle[0, 0]) / (2 * np.pi)
    x_ang, _ = order_track(res.acceleration[0], FS, angle=revs, samples_per_rev=256)
    amp, orders = order_spectrum(x_ang, 256)
    band = (orders > pair.z1 - 3) & (orders < pair.z1 + 3)
    sharp = (np.abs(orders - pair.z1) <= 0.5)
    i_mesh = np.argmin(np.abs(orders - pair.z1))
    assert abs(orders[band][np.argmax(amp[band])] - pair.z1) <= 0.5
    assert amp[i_mesh] > 100 * np.median(amp[(orders > 5) & (orders < 100)])
    # most of the energy around the mesh order lies within +-0.5 order of it
    assert np.sum(amp[sharp] ** 2) / np.sum(amp[band] ** 2) > 0.8
    # the plain spectrum smears the mesh over 300-700 Hz
    amp_t, f = _spectrum(res.acceleration[0])
    fm = pair.z1 * 25.0
    near = np.abs(f - fm) <= 0.5 * 25.0
    wide = np.abs(f - fm) <= 3 * 25.0
    assert np.sum(amp_t[near] ** 2) / np.sum(amp_t[wide] ** 2) < 0.5


def test_static_transmission_error_is_force_over_stiffness(pair):
    # slow shaft: far below every resonance, the response is quasi-static
    torque = 40.0
    force = torque / pair.base_radius2
    theta = np.linspace(0, 2 * np.pi / pair.z1, 2048, endpoint=False)
    k_mean = mesh_stiffness(pair, theta).mean()
    for model in ("1dof", "6dof"):
        # constant mean stiffness: nothing excites the mesh, the deflection is static at any speed
        res = simulate_gear_vibration(pair, [Case(speed=30.0, load=torque)], fs=FS, n_samples=256,
                                      model=model, n_harmonics=0)
        assert abs(res.dte[0].mean() - force / k_mean) / (force / k_mean) < 0.05
        assert abs(res.mesh_force[0].mean() - force) / force < 0.01
    # with the time-varying stiffness the deflection follows F / k(theta)
    res = simulate_gear_vibration(pair, [Case(speed=3.0, load=torque)], fs=FS, n_samples=4096, model="1dof",
                                  oversample=1)
    k_t = mesh_stiffness(pair, res.angle[0])
    rel = np.abs(res.dte[0] * k_t - force) / force
    assert np.median(rel) < 0.05


def test_natural_frequency_1dof(pair):
    # constant mean stiffness, a load step, the free vibration afterwards
    step = Tabulated(np.array([0.0, 0.002, 0.00201, 1.0]), np.array([20.0, 20.0, 60.0, 60.0]))
    zeta = 0.01
    res = simulate_gear_vibration(pair, [Case(speed=30.0, load=step, damping_ratio=zeta)], fs=204800, n_samples=8192,
                                  model="1dof", n_harmonics=0, warmup=0.0)
    theta = np.linspace(0, 2 * np.pi / pair.z1, 2048, endpoint=False)
    k_mean = mesh_stiffness(pair, theta).mean()
    fn = np.sqrt(k_mean / pair.equivalent_mass) / (2 * np.pi)
    x = res.dte[0, res.t > 0.0025]
    x = x - x.mean()
    nfft = 1 << 20
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), nfft))
    f = np.fft.rfftfreq(nfft, 1 / 204800)
    f_peak = f[np.argmax(spec)]
    assert abs(f_peak - fn * np.sqrt(1 - zeta**2)) / fn < 0.02


@pytest.mark.parametrize(
    "model, case",
    [
        ("1dof", Case(speed=30.0, load=20.0)),
        ("6dof", None),
    ],
)
def test_batched_integrator_matches_solve_ivp(pair, model, case):
    if model == "6dof":
        # a run-up already under way: a jump in angular acceleration inside the window would
        # be a discontinuous forcing, which no fixed-step scheme integrates to high order
        case = Case(speed=Ramp(25.0, 35.0, t_end=0.01, t_start=-0.01), load=30.0,
                    fault=make_fault("crack", pair, 0.5), phase=0.3)
    kw = dict(fs=FS, n_samples=128, model=model, warmup=0.003)
    ref = simulate_reference(pair, case, rtol=1e-9, **kw)
    got = simulate_gear_vibration(pair, [case], oversample=1, **kw)
    for name in ("acceleration", "dte", "mesh_force"):
        a, b = getattr(got, name)[0], getattr(ref, name)[0]
        assert np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)) < 1e-3, name


def test_batch_equals_single(pair):
    cases = [Case(speed=20.0, load=10.0), Case(speed=35.0, load=50.0, fault=make_fault("spall", pair, 0.5), phase=1.0)]
    both = simulate_gear_vibration(pair, cases, fs=FS, n_samples=512, substeps=8)
    one = simulate_gear_vibration(pair, cases[1:], fs=FS, n_samples=512, substeps=8)
    np.testing.assert_allclose(both.acceleration[1], one.acceleration[0], rtol=1e-12, atol=1e-9)


def test_backlash_separates_teeth(pair):
    # a light load and a chipped tooth: the linear model pulls the teeth together (negative force)
    case = Case(speed=60.0, load=0.5, fault=make_fault("chip", pair, 0.6), damping_ratio=0.02)
    linear = simulate_gear_vibration(pair, [case], fs=FS, n_samples=2048, model="1dof")
    b = 1e-4
    bl = simulate_gear_vibration(pair, [case], fs=FS, n_samples=2048, model="1dof", backlash=b)
    assert linear.mesh_force.min() < 0
    d, f = bl.dte[0], bl.mesh_force[0]
    # contact pushes only: front flank for d > 0, back flank for d < -b, nothing in between
    assert np.all(f[d > 0] >= 0)
    assert np.all(f[(d < 0) & (d > -b)] == 0)
    assert np.all(f[d < -b] <= 0)
    assert np.mean((d < 0) & (d > -b)) > 0.1


def test_outputs_and_tach(pair):
    res = simulate_gear_vibration(pair, [Case(speed=Ramp(20.0, 30.0, t_end=0.2), load=10.0)], fs=FS, n_samples=4096,
                                  model="1dof")
    assert res.acceleration.shape == res.dte.shape == res.mesh_force.shape == res.speed_hz.shape == (1, 4096)
    np.testing.assert_allclose(res.speed_hz[0], 20 + 50 * res.t)
    tach = res.tach[0]
    # one pulse per revolution: the angle at each pulse is a multiple of 2 pi
    ang = np.interp(tach, res.t, res.angle[0])
    np.testing.assert_allclose(np.mod(ang + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-6)
    assert np.all(np.diff(tach) > 0)


@pytest.mark.parametrize(
    "case, match",
    [
        (Case(speed=0.0), "speed must stay > 0"),
        (Case(speed=-10.0), "speed must stay > 0"),
        (Case(speed=Ramp(10.0, -5.0, t_end=0.01)), "speed must stay > 0"),
        (Case(stiffness_scale=3.0), "stiffness_scale' must lie in"),
        (Case(damping_ratio=float("nan")), "damping_ratio' must be finite"),
    ],
)
def test_bad_cases(pair, case, match):
    with pytest.raises(ParameterError, match=match):
        simulate_gear_vibration(pair, [case], fs=FS, n_samples=256)


def test_bad_options(pair):
    with pytest.raises(ParameterError, match="'model' parameter"):
        simulate_gear_vibration(pair, [Case()], fs=FS, n_samples=256, model="2dof")
    with pytest.raises(ParameterError, match="'fs'"):
        simulate_gear_vibration(pair, [Case()], fs=None, n_samples=256)
    with pytest.raises(ParameterError, match="empty"):
        simulate_gear_vibration(pair, [], fs=FS, n_samples=256)


def test_table_lookup_interpolates_linearly_around_the_period():
    from gearpipe.simulate._dynamics import _lookup

    rng = np.random.default_rng(3)
    n_tab = 64
    tables = rng.normal(size=(3, 4, n_tab))
    step = 2 * np.pi / n_tab
    # on the table's own points, half-way between, below zero, past one period, and just below 2 pi
    theta = np.array([[0.0, step, 2.5 * step, -step, 2 * np.pi + 3 * step, 2 * np.pi - 0.25 * step]] * 3)
    theta[1] += 4 * np.pi
    out = _lookup(tables, theta)
    assert out.shape == (3, 4, 6)
    t = tables
    np.testing.assert_allclose(out[:, :, 0], t[:, :, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, :, 1], t[:, :, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, :, 2], 0.5 * (t[:, :, 2] + t[:, :, 3]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, :, 3], t[:, :, -1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, :, 4], t[:, :, 3], rtol=0, atol=1e-12)
    # the wrap: three quarters of the way from the last point back to the first
    np.testing.assert_allclose(out[:, :, 5], 0.25 * t[:, :, -1] + 0.75 * t[:, :, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("model, backlash", [("1dof", 1e-5), ("1dof", None), ("6dof", None)])
def test_compiled_steps_equal_the_numpy_loop(model, backlash):
    pair = GearPair()
    cases = [Case(speed=30.0, load=20.0, fault=make_fault("crack", pair, 0.5), phase=0.3),
             Case(speed=Ramp(20.0, 30.0, t_end=0.0125), load=40.0)]
    kw = dict(fs=FS, n_samples=256, model=model, warmup=0.005, backlash=backlash)
    fast = simulate_gear_vibration(pair, cases, compiled=True, **kw)
    ref = simulate_gear_vibration(pair, cases, compiled=False, **kw)
    for name in ("acceleration", "dte", "mesh_force"):
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
