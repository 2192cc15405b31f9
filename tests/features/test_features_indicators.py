"""Gear condition indicators of a TSA against closed forms on synthetic revolutions."""
import doctest
import inspect
import warnings

import numpy as np
import pytest

import gearpipe.features._indicators
from gearpipe._validation import ParameterError
from gearpipe.features import (
    INDICATOR_NAMES,
    FlooredAmplitudeWarning,
    envelope_band_names,
    envelope_order_bands,
    gear_indicators,
    indicator_features,
    mesh_harmonic_levels,
    mesh_level_names,
    reference_variances,
    sideband_ratio_names,
    sideband_ratios,
    tsa_components,
)

Z = 20
N = 1024
THETA = np.arange(N) / N
COL = {name: i for i, name in enumerate(INDICATOR_NAMES)}


def tone(order, amp=1.0, phase=0.0, theta=THETA):
    return amp * np.cos(2 * np.pi * order * theta + phase)


def am_mesh(m, amp=1.0, s=1, z=Z):
    """Mesh tone amplitude-modulated by shaft order ``s`` at depth ``m``: sidebands amp*m/2 each."""
    return amp * (1 + m * tone(s)) * tone(z)


@pytest.fixture
def rng():
    return np.random.default_rng(20261216)


@pytest.mark.parametrize("name", [n for n in gearpipe.features._indicators.__all__ if n[0].islower()])
def test_functions_document_their_parameters(name):
    func = getattr(gearpipe.features, name)
    doc = inspect.getdoc(func)
    assert "Parameters" in doc and "Returns" in doc and "Examples" in doc and "%(" not in doc, name
    for p in inspect.signature(func).parameters:
        assert f"{p} :" in doc, f"{name}: parameter {p!r} is not documented"


def test_doctests():
    res = doctest.testmod(gearpipe.features._indicators, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0


# ---------------------------------------------------------------------------- components


def test_components_split_exactly():
    shaft = tone(3, 0.3)                       # a shaft order: in d and r
    mesh = tone(Z, 2.0) + tone(2 * Z, 0.5, 0.4)
    sbs = tone(Z - 1, 0.2) + tone(2 * Z + 1, 0.1, 1.0)
    x = 0.7 + shaft + mesh + sbs               # with a mean, which belongs to y
    y, d, r = tsa_components(x, Z)
    np.testing.assert_allclose(y, 0.7 + mesh + sbs, atol=1e-12)
    np.testing.assert_allclose(d, shaft, atol=1e-12)
    np.testing.assert_allclose(r, shaft + sbs, atol=1e-12)
    np.testing.assert_allclose(y + d, x, atol=1e-12)


def test_components_more_sidebands():
    x = tone(Z) + tone(Z + 2, 0.3) + tone(Z - 3, 0.1)
    _, d1, _ = tsa_components(x, Z, n_sidebands=1)
    _, d3, _ = tsa_components(x, Z, n_sidebands=3)
    np.testing.assert_allclose(d1, tone(Z + 2, 0.3) + tone(Z - 3, 0.1), atol=1e-12)
    np.testing.assert_allclose(d3, 0.0, atol=1e-12)


# ---------------------------------------------------------------------------- indicators


def test_fm0_closed_forms():
    # one mesh harmonic: peak-to-peak 2A over A
    assert gear_indicators(tone(Z, 3.0), Z)[COL["FM0"]] == pytest.approx(2.0, rel=1e-9)
    # cos u + cos 2u: max 2 (u = 0), min -9/8 (cos u = -1/4): FM0 = 3.125 / 2
    n = 8192
    theta = np.arange(n) / n
    x = tone(Z, 1.0, theta=theta) + tone(2 * Z, 1.0, theta=theta)
    assert gear_indicators(x, Z)[COL["FM0"]] == pytest.approx(3.125 / 2, rel=1e-4)
    # content off the mesh harmonics raises FM0 (numerator only)
    assert gear_indicators(tone(Z) + tone(3, 0.5), Z)[COL["FM0"]] > 2.2


def test_difference_moments_of_a_sinusoid():
    # d = a shaft-order sinusoid: kurtosis 3/2, 6th moment 5/2, 8th 35/8 (normalised)
    x = tone(Z) + tone(2 * Z, 0.4) + tone(5, 0.3)
    ind = gear_indicators(x, Z)
    assert ind[COL["FM4"]] == pytest.approx(1.5, rel=1e-9)
    assert ind[COL["M6A"]] == pytest.approx(2.5, rel=1e-9)
    assert ind[COL["M8A"]] == pytest.approx(35 / 8, rel=1e-9)


def test_pure_mesh_gives_documented_flat_values():
    x = am_mesh(0.3) + tone(2 * Z, 0.5)
    ind = gear_indicators(x, Z)
    assert np.all(np.isfinite(ind))
    # d is zero: the Gaussian values by convention, ER zero
    np.testing.assert_allclose(ind[[COL["FM4"], COL["M6A"], COL["M8A"]]], [3.0, 15.0, 105.0])
    assert ind[COL["ER"]] < 1e-12


def test_gaussian_noise_gives_gaussian_moments(rng):
    n = 8192
    theta = np.arange(n) / n
    x = tone(Z, 1.0, theta=theta) + tone(2 * Z, 0.5, theta=theta) + 0.3 * rng.standard_normal((6, n))
    ind = gear_indicators(x, Z).mean(axis=0)
    assert ind[COL["FM4"]] == pytest.approx(3.0, abs=0.15)
    assert ind[COL["NA4"]] == pytest.approx(3.0, abs=0.15)
    assert ind[COL["M6A"]] == pytest.approx(15.0, abs=2.5)
    assert ind[COL["M8A"]] == pytest.approx(105.0, abs=35.0)


def test_impulse_on_one_tooth_raises_fm4_na4_nb4(rng):
    base = tone(Z) + tone(2 * Z, 0.5) + 0.05 * rng.standard_normal(N)
    healthy = gear_indicators(base, Z)
    # one tooth (N / z = 51 samples) meshes with a changed amplitude: a local fault
    # modulating the mesh once per revolution
    k = np.arange(N)
    local = 1.0 * np.exp(-(((k - 300) / 12.0) ** 2))
    faulty = gear_indicators(base + local * tone(Z), Z)
    for name in ("FM4", "NA4", "NB4"):
        assert healthy[COL[name]] < 3.5, name
        assert faulty[COL[name]] > 6.0, name


def test_nb4_of_am_tone_is_kurtosis_of_sinusoidal_envelope():
    # envelope A (1 + m cos theta): kurtosis of a sinusoid, 3/2
    assert gear_indicators(am_mesh(0.4), Z)[COL["NB4"]] == pytest.approx(1.5, rel=1e-6)
    # a band narrower than the modulation order leaves a flat envelope: Gaussian value
    x = am_mesh(0.4, s=3)
    assert gear_indicators(x, Z, band=2)[COL["NB4"]] == pytest.approx(3.0)
    assert gear_indicators(x, Z, band=3)[COL["NB4"]] == pytest.approx(1.5, rel=1e-6)


def test_energy_ratio_closed_form_and_growth(rng):
    # d = c cos(5 theta), y = A cos(z theta): ER = c / A
    assert gear_indicators(tone(Z, 2.0) + tone(5, 0.5), Z)[COL["ER"]] == pytest.approx(0.25, rel=1e-9)
    noise = rng.standard_normal(N)
    er = [gear_indicators(tone(Z) + s * noise, Z)[COL["ER"]] for s in (0.0, 0.05, 0.2, 0.8)]
    assert er[0] < 1e-12
    assert np.all(np.diff(er) > 0)
    # white noise sigma: d holds (nearly) all of its power, y mostly the tone
    assert er[2] == pytest.approx(0.2 / np.sqrt(0.5 + 0.04 * 3 / (N // 2)), rel=0.15)


@pytest.mark.parametrize("m", [0.1, 0.5])
def test_sideband_level_factor_and_index_of_am_tone(m):
    a = 2.0
    ind = gear_indicators(am_mesh(m, amp=a), Z)
    assert ind[COL["SI"]] == pytest.approx(a * m / 2, rel=1e-9)
    rms = a * np.sqrt((1 + m**2 / 2) / 2)
    assert ind[COL["SLF"]] == pytest.approx(a * m / rms, rel=1e-9)


def test_level_free_except_sideband_index(rng):
    x = am_mesh(0.3) + tone(2 * Z, 0.4) + 0.1 * rng.standard_normal(N)
    one, ten = gear_indicators(x, Z), gear_indicators(10 * x, Z)
    free = [COL[n] for n in INDICATOR_NAMES if n != "SI"]
    np.testing.assert_allclose(ten[free], one[free], rtol=1e-9)
    assert ten[COL["SI"]] == pytest.approx(10 * one[COL["SI"]])


def test_na4_reference_variance_is_trend_aware(rng):
    healthy = tone(Z) + 0.1 * rng.standard_normal((5, N))
    ref = reference_variances(healthy, Z).mean(axis=0)
    assert ref.shape == (2,)
    own = gear_indicators(healthy, Z)
    same = gear_indicators(healthy, Z, reference_variance=reference_variances(healthy, Z))
    np.testing.assert_allclose(same, own, rtol=1e-9)
    # a residual twice the healthy level: the kurtosis stays, the trend form rises 2**4-fold
    worse = tone(Z) + 0.2 * rng.standard_normal(N)
    kurt = gear_indicators(worse, Z)[COL["NA4"]]
    trend = gear_indicators(worse, Z, reference_variance=ref)[COL["NA4"]]
    assert kurt == pytest.approx(3.0, abs=0.5)
    assert trend == pytest.approx(16 * 3.0, rel=0.25)
    assert trend / kurt == pytest.approx(reference_variances(worse, Z)[0] ** 2 / ref[0] ** 2, rel=1e-9)


def test_na4_run_mode_uses_running_mean_variance(rng):
    run = tone(Z) + np.array([0.1, 0.1, 0.3])[:, None] * rng.standard_normal((3, N))
    var = reference_variances(run, Z)
    na4 = gear_indicators(run, Z, reference_variance="run")[:, COL["NA4"]]
    own = gear_indicators(run, Z)[:, COL["NA4"]]
    assert na4[0] == pytest.approx(own[0])
    assert na4[2] == pytest.approx(own[2] * var[2, 0] ** 2 / var[:, 0].mean() ** 2, rel=1e-9)
    assert na4[2] > 2 * own[2]


# ---------------------------------------------------------------------------- sideband ratios


def test_sideband_ratios_equal_log_depth():
    m1, m2 = 0.2, 0.05
    carrier = tone(Z) + tone(2 * Z, 0.5, 0.3)
    x = (1 + m1 * tone(1) + m2 * tone(2, 1.0, 0.7)) * carrier
    out = sideband_ratios(x, Z, harmonics=(1, 2), sidebands=(1, 2, 3))
    names = sideband_ratio_names((1, 2), (1, 2, 3))
    assert out.shape == (6,) and len(names) == 6
    got = dict(zip(names, out))
    for k in (1, 2):
        assert got[f"log_sbr_h{k}_s1"] == pytest.approx(np.log10(m1), abs=1e-9)
        assert got[f"log_sbr_h{k}_s2"] == pytest.approx(np.log10(m2), abs=1e-9)
        # no sideband at 3: the documented floor, finite
        assert -8 < got[f"log_sbr_h{k}_s3"] < -5


def test_sideband_ratios_missing_mesh_harmonic_warns_and_stays_finite():
    x = am_mesh(0.2)                                  # no second harmonic at all
    with pytest.warns(FlooredAmplitudeWarning, match="mesh-harmonic amplitude"):
        out = sideband_ratios(x, Z, harmonics=(1, 2), sidebands=(1,))
    assert np.all(np.isfinite(out))
    assert out[0] == pytest.approx(np.log10(0.2))


def test_mesh_harmonic_levels_are_the_harmonic_amplitudes_over_the_rms(rng):
    amps = np.array([1.0, 0.3, 0.05])
    x = sum(tone(k * Z, a, 0.4 * k) for k, a in zip((1, 2, 3), amps)) + 2.0  # the mean does not count
    rms = np.sqrt((amps**2).sum() / 2)
    out = mesh_harmonic_levels(x, Z, harmonics=(1, 2, 3, 4))
    assert mesh_level_names((1, 2, 3, 4)) == tuple(f"mesh_level_h{k}" for k in (1, 2, 3, 4))
    np.testing.assert_allclose(out[:3], np.log10(amps / rms), atol=1e-9)
    assert -7 < out[3] < -5  # no 4th harmonic: the floor, finite
    # a gain cancels; batches and the axis work
    np.testing.assert_allclose(mesh_harmonic_levels(7.5 * x, Z, harmonics=(1, 2, 3)), out[:3], atol=1e-9)
    batch = np.stack([x, 3 * x])
    np.testing.assert_allclose(mesh_harmonic_levels(batch.T, Z, harmonics=(1, 2, 3), axis=0), [out[:3]] * 2, atol=1e-9)
    assert np.all(mesh_harmonic_levels(np.zeros(N), Z) == 0)
    with pytest.raises(ParameterError, match="Nyquist"):
        mesh_harmonic_levels(x, Z, harmonics=(N // (2 * Z) + 1,))


def test_indicator_features_is_the_family_in_one_table(rng):
    x = am_mesh(0.2) + tone(2 * Z, 0.5) + 0.05 * rng.standard_normal((3, N))
    values, names = indicator_features(x, Z, harmonics=(1, 2), sidebands=(1, 2))
    assert values.shape == (3, len(names)) and names[: len(INDICATOR_NAMES)] == INDICATOR_NAMES
    np.testing.assert_array_equal(values[:, : len(INDICATOR_NAMES)], gear_indicators(x, Z))
    np.testing.assert_array_equal(values[:, len(INDICATOR_NAMES):], sideband_ratios(x, Z, harmonics=(1, 2), sidebands=(1, 2)))


# ---------------------------------------------------------------------------- envelope bands


def test_envelope_order_bands_peak_at_impulse_order(rng):
    spr, revs, order = 128, 32, 3.57
    theta = np.arange(spr * revs) / spr
    phase = (theta * order) % 1.0
    impacts = np.exp(-((np.minimum(phase, 1 - phase)) / 0.03) ** 2)     # impulse train at `order`
    x = (1 + 2.0 * impacts) * np.cos(2 * np.pi * 40 * theta) + 0.05 * rng.standard_normal(theta.size)
    orders = (1.0, 2.0, order, 5.0, 2 * order)
    out = envelope_order_bands(x, spr, orders, band=(30, 50))
    assert out.shape == (5,) and envelope_band_names(orders)[2] == "env_o3.57"
    assert out[2] > 0.5 and out[4] > 0.2
    assert np.all(out[[0, 1, 3]] < 0.1)
    np.testing.assert_allclose(envelope_order_bands(7 * x, spr, orders, band=(30, 50)), out, rtol=1e-6)


def test_envelope_order_bands_errors():
    x = np.cos(2 * np.pi * 10 * np.arange(64 * 4) / 64)
    with pytest.raises(ParameterError, match="holds no bin"):
        envelope_order_bands(x, 64, (3.1,), half_width=0.1)
    with pytest.raises(ParameterError, match="Nyquist"):
        envelope_order_bands(x, 64, (31.8,))


# ---------------------------------------------------------------------------- contracts


def test_batched_equals_per_row_and_axis(rng):
    x = tone(Z) + am_mesh(0.2) + 0.2 * rng.standard_normal((2, 3, N))
    funcs = [
        lambda v, **kw: gear_indicators(v, Z, **kw),
        lambda v, **kw: sideband_ratios(v, Z, **kw),
        lambda v, **kw: reference_variances(v, Z, **kw),
    ]
    for f in funcs:
        batched = f(x)
        assert batched.shape[:2] == (2, 3)
        for i in range(2):
            for j in range(3):
                np.testing.assert_allclose(batched[i, j], f(x[i, j]), rtol=1e-12)
        np.testing.assert_allclose(f(np.moveaxis(x, -1, 0), axis=0), batched, rtol=1e-12)
    y, d, r = tsa_components(np.moveaxis(x, -1, 1), Z, axis=1)
    assert y.shape == (2, N, 3)
    np.testing.assert_allclose(np.moveaxis(d, 1, -1), tsa_components(x, Z)[1], atol=1e-12)
    spr = 64
    xa = rng.standard_normal((2, spr * 8)) * (1 + np.cos(2 * np.pi * 2 * np.arange(spr * 8) / spr))
    eb = envelope_order_bands(xa, spr, (2.0, 4.0))
    np.testing.assert_allclose(eb[1], envelope_order_bands(xa[1], spr, (2.0, 4.0)), rtol=1e-6)
    np.testing.assert_allclose(envelope_order_bands(xa.T, spr, (2.0, 4.0), axis=0), eb, rtol=1e-6)


def test_dtype_and_readonly():
    x = am_mesh(0.2).astype(np.float32)
    x.setflags(write=False)
    assert gear_indicators(x, Z).dtype == np.float32
    assert sideband_ratios(x, Z, harmonics=(1,)).dtype == np.float32
    assert all(v.dtype == np.float32 for v in tsa_components(x, Z))


def test_degenerate_signals_stay_finite():
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # an all-zero TSA is not a wrong z
        zero = gear_indicators(np.zeros(N), Z)
        sbr = sideband_ratios(np.zeros(N), Z)
    assert np.all(np.isfinite(zero)) and np.all(np.isfinite(sbr))
    np.testing.assert_allclose(zero[[COL["FM0"], COL["ER"], COL["SLF"], COL["SI"]]], 0.0)
    with pytest.warns(FlooredAmplitudeWarning, match="sum of mesh amplitudes"):
        wrong_z = gear_indicators(tone(7), Z)          # no mesh at order 20
    assert np.all(np.isfinite(wrong_z))


def test_errors_name_the_parameter():
    x = am_mesh(0.2)
    with pytest.raises(ParameterError, match="Nyquist"):
        gear_indicators(x[:32], Z)
    with pytest.raises(ParameterError, match="n_sidebands"):
        tsa_components(x, Z, n_sidebands=10)
    with pytest.raises(ParameterError, match="band"):
        gear_indicators(x, Z, band=Z)
    with pytest.raises(ParameterError, match="reference_variance"):
        gear_indicators(x, Z, reference_variance=1.0)
    with pytest.raises(ParameterError, match="positive"):
        gear_indicators(x, Z, reference_variance=(1.0, 0.0))
    with pytest.raises(ParameterError, match="single record"):
        gear_indicators(x, Z, reference_variance="run")
    with pytest.raises(ParameterError, match="Did you|'run'"):
        gear_indicators(x, Z, reference_variance="runs")
    with pytest.raises(ParameterError, match="Nyquist"):
        sideband_ratios(x[:128], Z, harmonics=(1, 2, 3, 4))
    with pytest.raises(ParameterError, match="z / 2"):
        sideband_ratios(x, Z, sidebands=(1, 10))
    with pytest.raises(TypeError, match="'z'"):
        gear_indicators(x, 20.0)
    with pytest.raises(ParameterError, match="non-finite"):
        gear_indicators(np.r_[x[:-1], np.nan], Z)


# ---------------------------------------------------------------------------- simulated cracks


@pytest.fixture(scope="module")
def cracked_pinion_tsa():
    """1-DOF pair at 30 Hz, pinion root crack at 0, 40, 70 and 100 % of the largest depth.

    fs = 7680 Hz is 256 samples per pinion revolution, so what the
    acquisition aliases lands on whole orders; 12 revolutions are averaged.
    """
    from gearpipe.order import order_track, time_synchronous_average
    from gearpipe.simulate import Case, GearPair, make_fault, simulate_gear_vibration

    pair = GearPair()
    cases = [Case(speed=30.0, load=20.0, fault=make_fault("crack", pair, f) if f else None) for f in (0, 0.4, 0.7, 1.0)]
    vib = simulate_gear_vibration(pair, cases, fs=7680.0, n_samples=3072, model="1dof", oversample=2, step_factor=1.0)
    x_angle = order_track(vib.acceleration, vib.fs, speed=vib.speed_hz, samples_per_rev=256)
    x_angle = x_angle[0] if isinstance(x_angle, tuple) else x_angle
    tsa, _ = time_synchronous_average(x_angle, 256)
    return tsa, pair.z1


@pytest.mark.slow
def test_simulated_crack_raises_indicators_with_severity(cracked_pinion_tsa):
    tsa, z = cracked_pinion_tsa
    ind = gear_indicators(tsa, z)
    for name in ("FM0", "FM4", "M6A", "NA4", "NB4", "ER", "SLF", "SI"):
        assert np.all(np.diff(ind[:, COL[name]]) > 0), (name, ind[:, COL[name]])
    assert ind[-1, COL["FM4"]] > 2 * ind[0, COL["FM4"]]
    assert ind[-1, COL["NA4"]] > 3 * ind[0, COL["NA4"]]
    # trend-aware NA4 against the healthy record's residual variance rises faster still
    trend = gear_indicators(tsa, z, reference_variance=reference_variances(tsa[:1], z)[0])[:, COL["NA4"]]
    assert np.all(np.diff(trend) > 0) and trend[-1] > 2 * ind[-1, COL["NA4"]]


@pytest.mark.slow
def test_simulated_crack_sideband_ratios_separate_severities(cracked_pinion_tsa):
    tsa, z = cracked_pinion_tsa
    sbr = sideband_ratios(tsa, z)
    # every (harmonic, sideband) ratio rises by more than 0.2 decades per severity step
    assert np.all(np.diff(sbr, axis=0) > 0.2), np.round(sbr, 2)
