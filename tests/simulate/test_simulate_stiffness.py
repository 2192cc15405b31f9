"""Geometry and mesh stiffness of the Chaari et al. test pair (z 20/40, m 3 mm, b 23 mm)."""
import numpy as np
import pytest

from gearpipe.simulate import (
    GearPair,
    RootCrack,
    fit_fourier_series,
    fourier_series,
    make_fault,
    max_crack_depth,
    mesh_stiffness,
    mesh_tables,
    rectangular_mesh_stiffness,
    single_double_stiffness,
)
from gearpipe._validation import ParameterError


@pytest.fixture(scope="module")
def pair():
    return GearPair()


@pytest.fixture(scope="module")
def one_rev(pair):
    theta = 2 * np.pi * np.arange(pair.z1 * 512) / (pair.z1 * 512)
    return theta, mesh_stiffness(pair, theta)


def test_contact_ratio_closed_form(pair):
    m, a0 = 3e-3, np.deg2rad(20)
    rb1, rb2 = m * 20 * np.cos(a0) / 2, m * 40 * np.cos(a0) / 2
    ra1, ra2 = m * 20 / 2 + m, m * 40 / 2 + m
    a = m * (20 + 40) / 2
    eps = (np.sqrt(ra1**2 - rb1**2) + np.sqrt(ra2**2 - rb2**2) - a * np.sin(a0)) / (np.pi * m * np.cos(a0))
    assert abs(pair.contact_ratio - eps) < 1e-9
    assert 1.6 < pair.contact_ratio < 1.7


def iso_6336_mesh_stiffness(z1, z2, width_mm, eps):
    """ISO 6336-1:2006 method B: c'th = 1/q', c' = c'th CM CR CB, c_gamma_alpha = c'(0.75 eps + 0.25).

    q' = 0.04723 + 0.15551/z1 + 0.25791/z2 (no profile shift); CM = 0.8,
    CR = 1 (solid gear bodies), CB = 1 + 0.5 (1.2 - hfP/m) = 0.975 for a
    dedendum of 1.25 m and 20 deg.  Result in N/m.
    """
    q = 0.04723 + 0.15551 / z1 + 0.25791 / z2
    c_single = (1 / q) * 0.8 * 1.0 * (1 + 0.5 * (1.2 - 1.25))
    c_mesh = c_single * (0.75 * eps + 0.25)          # N / (mm um)
    return c_mesh * width_mm * 1e6


def test_mean_stiffness_matches_literature(pair, one_rev):
    _, k = one_rev
    k_mean = k.mean()
    assert 1e8 < k_mean < 1e9
    # Literature value: ISO 6336-1:2006 mesh stiffness c_gamma_alpha * b = 4.31e8 N/m for this pair.
    k_iso = iso_6336_mesh_stiffness(20, 40, 23.0, pair.contact_ratio)
    assert abs(k_iso - 4.31e8) / 4.31e8 < 0.01
    assert abs(k_mean - k_iso) / k_iso < 0.15


def test_single_double_zones(pair, one_rev):
    theta, k = one_rev
    k_single, k_double = single_double_stiffness(pair)
    assert k_double > 1.4 * k_single
    # double contact in the first (eps - 1) of each mesh period
    phase = np.mod(theta * pair.z1 / (2 * np.pi), 1)
    assert k[(phase > 0.05) & (phase < pair.contact_ratio - 1 - 0.05)].min() > k[(phase > pair.contact_ratio - 1 + 0.05) & (phase < 0.95)].max()
    rect = rectangular_mesh_stiffness(theta, pair.z1, pair.contact_ratio, k_single, k_double)
    assert abs(rect.mean() - k.mean()) / k.mean() < 0.02


def test_crack_drop_grows_strictly_with_depth(pair, one_rev):
    theta = np.linspace(0, pair.contact_ratio * 2 * np.pi / pair.z1, 600, endpoint=False)
    k = mesh_stiffness(pair, theta)
    depths = np.linspace(0, 0.95, 8) * max_crack_depth(pair)
    drops = [np.max(k - mesh_stiffness(pair, theta, fault=RootCrack(d))) for d in depths]
    assert drops[0] == pytest.approx(0, abs=1e-3 * k.mean())
    assert np.all(np.diff(drops) > 0)
    assert drops[-1] > 0.2 * k.mean()


@pytest.mark.parametrize("fault_type", ["crack", "spall", "chip"])
def test_fault_only_on_its_mesh_interval(pair, one_rev, fault_type):
    theta, k = one_rev
    kf = mesh_stiffness(pair, theta, fault=make_fault(fault_type, pair, 0.8))
    changed = np.abs(kf - k) > 1e-6 * k.mean()
    interval = theta < pair.contact_ratio * 2 * np.pi / pair.z1
    assert changed.any()
    assert not changed[~interval].any(), "a fault on tooth 0 changed the stiffness outside its contact"
    assert np.all(kf <= k + 1e-6 * k.mean())


def test_broken_tooth_loses_contact_on_its_interval(pair, one_rev):
    theta, k = one_rev
    kb = mesh_stiffness(pair, theta, fault=make_fault("chip", pair, 1.0))
    interval = theta < pair.contact_ratio * 2 * np.pi / pair.z1
    assert np.array_equal(kb[~interval], k[~interval])
    # single-contact part of tooth 0's interval: nothing carries the load
    assert kb[interval].min() == 0


def test_fourier_series_of_potential_energy_curve(pair):
    n = 4096
    theta = np.arange(n) * (2 * np.pi / pair.z1) / n
    k = mesh_stiffness(pair, theta)
    errors = {}
    for h in (10, 30, 50):
        kf = mesh_stiffness(pair, theta, n_harmonics=h)
        errors[h] = np.sqrt(np.mean((kf - k) ** 2)) / np.sqrt(np.mean(k**2))
    assert errors[10] > errors[30] > errors[50]
    # The raw curve steps as pairs enter and leave; Gibbs limits any 30-harmonic series.
    assert errors[30] < 0.03
    assert errors[50] < 0.021
    # With the extended-contact transition the dynamics uses, 30 harmonics reach < 2 %.
    tab = mesh_tables(pair, n_per_mesh=512, transition=0.02)
    ks = (tab[0] + tab[1])[:512]
    coeffs = fit_fourier_series(ks, 30)
    kfs = fourier_series(2 * np.pi * np.arange(512) / 512, coeffs)
    assert np.sqrt(np.mean((kfs - ks) ** 2)) / np.sqrt(np.mean(ks**2)) < 0.02


def test_fourier_series_is_exact_for_a_trigonometric_curve():
    phase = 2 * np.pi * np.arange(256) / 256
    curve = 3.0 + 0.5 * np.cos(phase) - 0.25 * np.sin(3 * phase)
    coeffs = fit_fourier_series(curve, 4)
    np.testing.assert_allclose(coeffs[:7], [3.0, 0.5, 0, 0, 0, 0, -0.25], atol=1e-12)
    np.testing.assert_allclose(fourier_series(phase, coeffs), curve, atol=1e-12)


def test_tables_match_direct_evaluation(pair, one_rev):
    theta, k = one_rev
    tab = mesh_tables(pair, n_per_mesh=512)
    np.testing.assert_allclose(tab[0] + tab[1], k, rtol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"z1": 8}, "'z1' must be at least 12"),
        ({"module": -1e-3}, "'module' must lie in"),
        ({"poisson": 0.7}, "'poisson' must lie in"),
        ({"youngs_modulus": float("nan")}, "'youngs_modulus' must be finite"),
        ({"z1": 12, "z2": 12, "pressure_angle_deg": 14}, "interferes|Contact ratio"),
    ],
)
def test_bad_geometry(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        GearPair(**kwargs)


def test_contact_ratio_outside_model():
    with pytest.raises(ParameterError, match="Contact ratio .* outside what the model supports"):
        GearPair(z1=80, z2=200, pressure_angle_deg=14)


def test_bad_fault(pair):
    with pytest.raises(ParameterError, match="'depth' must lie in"):
        mesh_stiffness(pair, [0.1], fault=RootCrack(1.0))
    with pytest.raises(ParameterError, match="'size_fraction' must lie in"):
        make_fault("crack", pair, 1.5)
    with pytest.raises(ParameterError, match="Allowed values are .*'crack'.*but got 'crak'.*Did you mean 'crack'"):
        make_fault("crak", pair, 0.5)


def test_tables_of_a_faulty_pair_reuse_the_cached_curves_unchanged(pair):
    # the tooth-pair curves are cached across tables (a re-simulation with another relief needs them again):
    # the cached tables equal a direct evaluation, the second call is served from the cache, and the
    # cached curve cannot be written through a table
    from gearpipe.simulate import TipRelief, tooth_pair_stiffness
    from gearpipe.simulate._mesh_stiffness import _pair_curve

    crack = RootCrack(depth=0.5 * max_crack_depth(pair))
    relief = TipRelief(amount=5e-6, length=1e-3)
    first = mesh_tables(pair, fault=crack, relief=relief, n_per_mesh=64)
    hits = _pair_curve.cache_info().hits
    second = mesh_tables(pair, fault=crack, relief=TipRelief(amount=8e-6, length=1e-3), n_per_mesh=64)
    assert _pair_curve.cache_info().hits == hits + 2  # the healthy and the cracked curve
    local = np.arange(128) * (2 * np.pi / pair.z1) / 64
    np.testing.assert_array_equal(first[0][:64], tooth_pair_stiffness(pair, local, fault=crack)[:64])
    np.testing.assert_array_equal(first[0][64:128], tooth_pair_stiffness(pair, local)[:64])
    np.testing.assert_array_equal(first[:2], second[:2])  # the relief changes e, not the stiffness rows
    assert not np.array_equal(first[2:], second[2:])
    with pytest.raises(ValueError, match="read-only"):
        _pair_curve(pair, 64, None)[0] = 0.0
