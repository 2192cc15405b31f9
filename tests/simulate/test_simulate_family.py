"""The model family (1-, 2-, 4-, 6-, 8-DOF), tooth friction and film damping: physics checks."""
import numpy as np
import pytest

from gearpipe.simulate import Case, GearPair, Ramp, Tabulated, make_fault, mesh_stiffness
from gearpipe.simulate import simulate_gear_vibration, simulate_reference
from gearpipe.simulate import MODELS, DriveTrain, natural_frequencies
from gearpipe.simulate._dynamics import build_system
from gearpipe.simulate._tribology import (
    Lubricant,
    contact_kinematics,
    squeeze_film_damping,
    xu_friction_coefficient,
)
from gearpipe._validation import ParameterError

FS = 20480.0


@pytest.fixture(scope="module")
def pair():
    return GearPair()


@pytest.fixture(scope="module")
def k_mean(pair):
    return float(mesh_stiffness(pair, np.linspace(0, 2 * np.pi / pair.z1, 2048, endpoint=False)).mean())


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


# --- natural frequencies ------------------------------------------------------------

def test_2dof_torsional_mode_closed_form(pair, k_mean):
    # the single non-zero torsional mode sqrt(k (rb1^2/I1 + rb2^2/I2)); the speed controller
    # adds a 20 Hz rigid-body mode and moves the mesh mode by ~3e-5
    closed = np.sqrt(k_mean * (pair.base_radius1**2 / pair.inertia1 + pair.base_radius2**2 / pair.inertia2)) / (2 * np.pi)
    f = natural_frequencies(pair, "2dof-torsion", k_mesh=k_mean)
    assert abs(f[-1] - closed) / closed < 1e-4
    free = natural_frequencies(pair, "2dof-torsion", DriveTrain(control_bandwidth_hz=1e-3), k_mesh=k_mean)
    assert free[0] < 1e-2 and abs(free[-1] - closed) / closed < 1e-9
    # and the simulated free vibration after a load step rings at it
    step = Tabulated(np.array([0.0, 0.0005, 0.00051, 1.0]), np.array([20.0, 20.0, 60.0, 60.0]))
    fs = 204800.0
    res = simulate_gear_vibration(pair, [Case(speed=30.0, load=step, damping_ratio=0.01)], fs=fs, n_samples=4096,
                                  model="2dof-torsion", n_harmonics=0, warmup=0.0, oversample=1)
    x = res.dte[0, res.t > 0.0008]
    x = x - x.mean()
    nfft = 1 << 20
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), nfft))
    f_peak = np.fft.rfftfreq(nfft, 1 / fs)[np.argmax(spec)]
    assert abs(f_peak - closed * np.sqrt(1 - 0.01**2)) / closed < 0.01


def test_8dof_adds_the_offline_bearing_modes(pair, k_mean):
    # without friction the off-line translations are two free bearing oscillators
    drive = DriveTrain(bearing_stiffness_offline=3e8)
    f6 = natural_frequencies(pair, "6dof", drive, k_mesh=k_mean)
    f8 = natural_frequencies(pair, "8dof", drive, k_mesh=k_mean)
    extra = np.sqrt(3e8 / np.array([pair.mass1, pair.mass2])) / (2 * np.pi)
    np.testing.assert_allclose(f8, np.sort(np.concatenate([f6, extra])), rtol=1e-9)


def test_rigid_bearings_give_the_4dof_frequencies(pair, k_mean):
    f4 = natural_frequencies(pair, "4dof", k_mesh=k_mean)
    f6 = natural_frequencies(pair, "6dof", DriveTrain(bearing_stiffness=1e14), k_mesh=k_mean)
    np.testing.assert_allclose(f6[:4], f4, rtol=1e-4)
    assert f6[4] > 100 * f4[-1]


# --- the models reduce to each other -------------------------------------------------

@pytest.mark.slow
def test_stiff_bearings_reproduce_the_4dof_torsional_response(pair):
    case = Case(speed=30.0, load=30.0, fault=make_fault("crack", pair, 0.5), phase=0.3)
    kw = dict(fs=FS, n_samples=128, oversample=1, warmup=0.004, record_state=True)
    r4 = simulate_gear_vibration(pair, [case], model="4dof", **kw)
    names4 = r4.info["state_names"]
    stiff = DriveTrain(bearing_stiffness=1e13)
    # the bearing modes (~4e6 rad/s) are quasi-static: a step near RK4's stability limit for them
    for model in ("6dof", "8dof"):
        res = simulate_gear_vibration(pair, [case], model=model, drive=stiff, step_factor=2.5, **kw)
        names = res.info["state_names"]
        for name in ("dtheta_motor", "dtheta_pinion", "dtheta_gear", "dtheta_load"):
            err = _rel_rms(res.state[0, names.index(name)], r4.state[0, names4.index(name)])
            assert err < 1e-3, (model, name, err)
        assert _rel_rms(res.mesh_force[0], r4.mesh_force[0]) < 1e-3


@pytest.mark.parametrize("model", ["2dof-torsion", "8dof"])
def test_zero_friction_is_the_frictionless_model_exactly(pair, model):
    case = Case(speed=30.0, load=20.0, fault=make_fault("spall", pair, 0.5))
    kw = dict(fs=FS, n_samples=96, model=model, warmup=0.002, substeps=4, oversample=2)
    # the numpy loop on both sides (the compiled kernel, frictionless only, agrees to rounding)
    ref = simulate_gear_vibration(pair, [case], compiled=False, **kw)
    zero = simulate_gear_vibration(pair, [case], friction=0.0, **kw)
    assert ref.friction_force is None and np.all(zero.friction_force == 0)
    compiled = simulate_gear_vibration(pair, [case], **kw)
    assert np.max(np.abs(compiled.acceleration - ref.acceleration)) <= 1e-9 * np.max(np.abs(ref.acceleration))
    for name in ("acceleration", "dte", "mesh_force"):
        np.testing.assert_array_equal(getattr(zero, name), getattr(ref, name))
    # while a real coefficient changes the response
    some = simulate_gear_vibration(pair, [case], friction=0.05, **kw)
    assert _rel_rms(some.acceleration[0], ref.acceleration[0]) > 1e-3


# --- friction -----------------------------------------------------------------------

def test_friction_reverses_at_the_pitch_point(pair):
    # slow, so the response is quasi-static; Coulomb friction mu N across the line of action
    mu, torque = 0.06, 30.0
    fs = 20480.0
    res = simulate_gear_vibration(pair, [Case(speed=10.0, load=torque)], fs=fs, n_samples=512, model="8dof",
                                  friction=mu, sensor="pinion-offline", oversample=1, warmup=0.005)
    step = 2 * np.pi / pair.z1
    u = np.mod(res.angle[0], step) / step                     # fraction of the mesh period
    s = pair.start_of_contact + pair.base_radius1 * u * step   # newer pair's contact position
    s_p = pair.base_radius1 * np.tan(pair.pressure_angle)
    eps = pair.contact_ratio
    u_p = (s_p - pair.start_of_contact) / pair.base_pitch
    # single contact between eps - 1 and 1: one pair carries the mesh force, its friction flips sign at u_p
    single = (u > eps - 1 + 0.03) & (u < 0.97) & (np.abs(u - u_p) > 0.03)
    f = res.friction_force[0][single]
    assert np.all(np.sign(f) == np.sign(s[single] - s_p))
    assert np.sum(single & (s < s_p)) > 10 and np.sum(single & (s > s_p)) > 10
    np.testing.assert_allclose(np.abs(f), mu * res.mesh_force[0][single], rtol=1e-2)
    assert abs(np.median(res.mesh_force[0]) - torque / pair.base_radius2) < 0.1 * torque / pair.base_radius2
    # a mesh-frequency excitation (512 samples are 5 mesh periods at 10 Hz): its fundamental is
    # of the order of mu F, and it drives the off-line bearing, which nothing else moves
    fm = 10.0 * pair.z1
    line = 2 * np.abs(np.mean(res.friction_force[0] * np.exp(-2j * np.pi * fm * res.t)))
    assert line > 0.3 * mu * torque / pair.base_radius2
    assert np.sqrt(np.mean(res.acceleration[0] ** 2)) > 0.1
    none = simulate_gear_vibration(pair, [Case(speed=10.0, load=torque)], fs=fs, n_samples=128, model="8dof",
                                   sensor="pinion-offline", oversample=1, warmup=0.0)
    assert np.all(none.acceleration == 0)


def test_friction_moments_dissipate_power(pair):
    # phi s omega1 - phi (L - s) omega2 = phi V_s >= 0 for the friction of either sign (He et al. 2007)
    sys = build_system(pair, "2dof-torsion", DriveTrain())
    s = np.linspace(pair.start_of_contact, pair.end_of_contact, 101)
    omega1 = 100.0
    v_s, _, _ = contact_kinematics(pair, s, omega1)
    phi = np.sign(v_s)                                          # friction on the gear follows the pinion's sliding
    q_f = phi[:, None] * (sys.h0 + s[:, None] * sys.h1)        # generalised force on (pinion, gear)
    power = q_f @ np.array([omega1, omega1 * pair.base_radius1 / pair.base_radius2])
    np.testing.assert_allclose(power, -np.abs(v_s), rtol=1e-12, atol=1e-15)


def test_xu_coefficient_vanishes_at_the_pitch_point(pair):
    lub = Lubricant()
    s_p = pair.base_radius1 * np.tan(pair.pressure_angle)
    s = np.array([pair.start_of_contact, s_p, pair.end_of_contact])
    mu = xu_friction_coefficient(pair, s, 2 * np.pi * 30, 500.0, lub)
    assert mu[1] < 1e-12 and 0.01 < mu[0] < 0.15 and 0.01 < mu[2] < 0.15
    # near the pitch point (small slide-to-roll ratio) it grows with the Hertz pressure
    near = np.array([s_p + 0.05 * (pair.end_of_contact - s_p)])
    assert xu_friction_coefficient(pair, near, 2 * np.pi * 30, 1500.0, lub)[0] > \
        1.2 * xu_friction_coefficient(pair, near, 2 * np.pi * 30, 500.0, lub)[0]
    # slide-to-roll ratio is kinematic: doubling the speed scales mu by 2^b6 (V_e^b6, b6 = -0.100601)
    np.testing.assert_allclose(xu_friction_coefficient(pair, s, 2 * np.pi * 60, 500.0, lub)[[0, 2]],
                               mu[[0, 2]] * 2**-0.100601, rtol=1e-9)


# --- film damping -------------------------------------------------------------------

def test_squeeze_film_closed_form_matches_reynolds(pair):
    # d/dx(h^3 dp/dx) = 12 eta dh/dt with h = h0 + x^2 / (2R), p(+-inf) = 0, integrated numerically
    lub = Lubricant()
    s = np.array([pair.base_radius1 * np.tan(pair.pressure_angle)])
    c = squeeze_film_damping(pair, s, 2 * np.pi * 30, np.array([400.0]), lub)[0]
    from gearpipe.simulate._tribology import film_thickness
    h0 = film_thickness(pair, s, 2 * np.pi * 30, np.array([400.0]), lub)[0]
    radius = contact_kinematics(pair, s, 1.0)[2][0]
    x = np.linspace(0, 3000 * np.sqrt(2 * radius * h0), 400001)
    h = h0 + x**2 / (2 * radius)
    dhdt = -1.0
    dpdx = 12 * lub.viscosity * dhdt * x / h**3
    # p(x) = -int_x^inf dp/dx, force = 2 int_0^inf p dx (symmetric)
    seg = 0.5 * (dpdx[1:] + dpdx[:-1]) * np.diff(x)
    p = -np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    force = 2 * np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(x)) * pair.face_width
    assert force > 0 and abs(force / (-dhdt) - c) / c < 1e-4


def test_film_damping_damps_the_mesh_resonance(pair):
    # the squeeze damping of the default oil exceeds the 2 % ratio: a smaller ring after a load step
    step = Tabulated(np.array([0.0, 0.0005, 0.00051, 1.0]), np.array([20.0, 20.0, 60.0, 60.0]))
    kw = dict(fs=FS * 4, n_samples=1024, model="1dof", warmup=0.0, oversample=1)
    ratio = simulate_gear_vibration(pair, [Case(speed=30.0, load=step, damping_ratio=0.02)], **kw)
    film = simulate_gear_vibration(pair, [Case(speed=30.0, load=step)], damping="film", **kw)
    def ring(res):
        # the free vibration near the mesh mode (6.3 kHz) after the step
        x = res.dte[0, res.t > 0.0006]
        amp = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size)))
        f = np.fft.rfftfreq(x.size, 1 / (FS * 4))
        return np.sum(amp[(f > 5000) & (f < 8000)] ** 2)

    assert ring(film) < 0.05 * ring(ratio)


# --- integrator and energy ----------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize(
    "model, extra",
    [("2dof-torsion", dict(friction=0.06, damping="film")), ("4dof", {}), ("8dof", dict(friction="xu2007"))],
)
def test_family_matches_solve_ivp(pair, model, extra):
    case = Case(speed=Ramp(25.0, 35.0, t_end=0.01, t_start=-0.01), load=30.0,
                fault=make_fault("crack", pair, 0.5), phase=0.3)
    kw = dict(fs=FS, n_samples=64, model=model, warmup=0.002, **extra)
    ref = simulate_reference(pair, case, rtol=1e-8, **kw)
    got = simulate_gear_vibration(pair, [case], oversample=1, **kw)
    for name in ("acceleration", "dte", "mesh_force", "friction_force"):
        a, b = getattr(got, name), getattr(ref, name)
        if name == "friction_force" and "friction" not in extra:
            assert a is None and b is None
            continue
        assert _rel_rms(a[0], b[0]) < 1e-3, name


def test_energy_is_conserved_undamped_and_unforced(pair, k_mean):
    # 8-DOF, every damper off, constant mesh stiffness, constant speed; after a load step the
    # load torque is constant (a conservative force): T + V - f.q stays constant
    drive = DriveTrain(shaft_damping_ratio=0.0, bearing_damping_ratio=0.0, control_damping_ratio=0.0)
    step = Tabulated(np.array([0.0, 0.0003, 0.00031, 1.0]), np.array([10.0, 10.0, 40.0, 40.0]))
    res = simulate_gear_vibration(pair, [Case(speed=30.0, load=step, damping_ratio=0.0)], fs=FS * 2, n_samples=256,
                                  model="8dof", drive=drive, n_harmonics=0, warmup=0.0, oversample=1,
                                  record_state=True)
    sys = build_system(pair, "8dof", drive)
    d = sys.g.size
    q, v = res.state[0, :d], res.state[0, d:]
    k = mesh_stiffness(pair, 0.0, n_harmonics=0)
    after = res.t > 0.0005
    q, v = q[:, after], v[:, after]
    f = 40.0 * sys.w_load
    kinetic = 0.5 * np.einsum("i,it->t", sys.mass, v**2)
    potential = 0.5 * np.einsum("it,ij,jt->t", q, sys.K0, q) + 0.5 * k * (sys.g @ q) ** 2 - f @ q
    energy = kinetic + potential
    assert kinetic.max() > 0.1 * (energy.max() - potential.min())  # it does vibrate
    assert (energy.max() - energy.min()) / kinetic.max() < 1e-8  # 8e-11 measured; 0.5 with the dampers on


# --- options ------------------------------------------------------------------------

def test_every_model_runs_and_reports_its_state(pair):
    for model in MODELS:
        res = simulate_gear_vibration(pair, [Case(speed=30.0, load=20.0)], fs=FS, n_samples=32, model=model,
                                      warmup=0.001, substeps=2, oversample=1, record_state=True)
        n_dof = {"1dof": 1, "2dof-torsion": 2, "4dof": 4, "6dof": 6, "8dof": 8}[model]
        assert res.state.shape == (1, 2 * n_dof, 32) and len(res.info["state_names"]) == 2 * n_dof
        assert np.all(np.isfinite(res.acceleration))
    assert build_system(pair, "8dof", DriveTrain()).g.size == 8


def test_bad_family_options(pair):
    kw = dict(fs=FS, n_samples=32)
    with pytest.raises(ParameterError, match="'friction'"):
        simulate_gear_vibration(pair, [Case()], friction="benedict", **kw)
    with pytest.raises(ParameterError, match="'friction' must lie in"):
        simulate_gear_vibration(pair, [Case()], friction=-0.1, **kw)
    with pytest.raises(ParameterError, match="'damping' parameter"):
        simulate_gear_vibration(pair, [Case()], damping="rayleigh", **kw)
    with pytest.raises(ParameterError, match="need the tooth pairs"):
        simulate_gear_vibration(pair, [Case()], friction=0.05, n_harmonics=0, **kw)
    with pytest.raises(ParameterError, match="'sensor' parameter"):
        simulate_gear_vibration(pair, [Case()], model="6dof", sensor="pinion-offline", **kw)


def test_generator_and_cli_take_every_model(tmp_path):
    from gearpipe.cli import _simulate
    from gearpipe.simulate import generate_batch, load_config

    assert _simulate.MODELS == MODELS
    config = load_config(model="8dof", fs=8192.0, n_samples=64, fault_types=["crack"], severities=[0.0, 0.5],
                         speeds=[30.0], loads=[20.0], repetitions=1, warmup=0.002, oversample=1,
                         friction=0.05, sensor="gear-offline")
    batch = generate_batch(config, progress=False)
    assert batch.channels == ["acc_gear-offline_bearing"] and batch.signals.shape == (2, 64)
    assert batch.info["generator"]["friction"] == 0.05
    with pytest.raises(ParameterError, match="'model' parameter"):
        load_config(model="3dof")
    with pytest.raises(ParameterError, match="'friction'"):
        load_config(friction="dry")
