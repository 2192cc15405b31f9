"""Angle-domain resampling (computed order tracking)."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.order import estimate_speed, order_spectrum, order_track

FS = 20_000.0
DURATION = 2.0
Z1 = 20
F0, F1 = 10.0, 40.0
ACC = (F1 - F0) / DURATION
AMPS = (1.0, 0.5, 0.3)


def ramp_angle(t):
    return F0 * t + 0.5 * ACC * t**2


def ramp_speed(t):
    return F0 + ACC * t


def ramp_pulses(n_revs):
    k = np.arange(n_revs)
    return (-F0 + np.sqrt(F0**2 + 2 * ACC * k)) / ACC


def band_energy_ratio(amp, axis_values, centre, inner, outer):
    """Energy within +-inner of centre over energy within +-outer of centre."""
    e = amp.astype(np.float64) ** 2
    d = np.abs(axis_values - centre)
    return e[d <= inner].sum() / e[d <= outer].sum()


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


@pytest.fixture(scope="module")
def t():
    return np.arange(int(FS * DURATION)) / FS


@pytest.fixture(scope="module")
def runup(t):
    """x(t) = sum_h A_h cos(h z1 theta(t)) + noise, theta the shaft angle in rad."""
    theta_rad = 2 * np.pi * ramp_angle(t)
    x = sum(a * np.cos(h * Z1 * theta_rad) for h, a in enumerate(AMPS, start=1))
    return x + 0.5 * np.random.default_rng(5).standard_normal(t.size)


def _fft_ratio(x, t):
    """The same ratio on the plain FFT, bins around the mean mesh frequency, bandwidth x mean speed."""
    amp = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    freqs = np.fft.rfftfreq(x.size, 1 / FS)
    mean_speed = ramp_speed(t).mean()
    return band_energy_ratio(amp, freqs, Z1 * mean_speed, 0.5 * mean_speed, 3 * mean_speed)


@pytest.mark.parametrize("source", ["speed", "angle", "tach", "estimated"])
def test_order_tracking_makes_mesh_order_sharp(runup, t, source):
    if source == "speed":
        kwargs = dict(speed=ramp_speed(t))
    elif source == "angle":
        kwargs = dict(angle=ramp_angle(t))
    elif source == "tach":
        kwargs = dict(tach=ramp_pulses(50))
    else:
        kwargs = dict(speed=estimate_speed(runup, FS, order=Z1, speed_range=(5, 50)))
    x_angle, angle = order_track(runup, FS, samples_per_rev=256, **kwargs)
    amp, orders = order_spectrum(x_angle, 256)
    ratio_order = band_energy_ratio(amp, orders, Z1, 0.5, 3)
    ratio_fft = _fft_ratio(runup, t)
    assert ratio_order > 0.8
    assert ratio_fft < 0.3
    assert ratio_order > 3 * ratio_fft
    # the harmonics come back at their amplitudes (integer orders fall on bins)
    for h, a in enumerate(AMPS, start=1):
        assert abs(amp[np.argmin(np.abs(orders - h * Z1))] - a) < 0.05 * a + 0.02


def test_order_track_values_and_axis(t):
    x = np.cos(2 * np.pi * 7.0 * ramp_angle(t))
    x_angle, angle = order_track(x, FS, speed=ramp_speed(t), samples_per_rev=64)
    assert angle[0] == 0.0
    np.testing.assert_allclose(np.diff(angle), 1 / 64)
    assert x_angle.shape == angle.shape == (49 * 64,)  # 49.98 revolutions -> 49 whole ones
    inner = slice(64, -64)
    np.testing.assert_allclose(x_angle[inner], np.cos(2 * np.pi * 7.0 * angle[inner]), atol=1e-4)


def test_order_track_whole_revs_false_keeps_partial(t):
    x = np.cos(2 * np.pi * 7.0 * ramp_angle(t))
    x_angle, angle = order_track(x, FS, speed=ramp_speed(t), samples_per_rev=64, whole_revs=False)
    assert angle[-1] <= ramp_angle(t[-1]) and angle[-1] > 49.9


def test_cubic_beats_linear_interpolation(t):
    order = 100.0  # 1 - 4 kHz (up to fs / 5), where linear interpolation already fails
    x = np.cos(2 * np.pi * order * ramp_angle(t))
    errs = {}
    for interp in ("cubic", "linear"):
        xa, ang = order_track(x, FS, speed=ramp_speed(t), samples_per_rev=1024, interp=interp)
        errs[interp] = np.std(xa[2048:-2048] - np.cos(2 * np.pi * order * ang[2048:-2048]))
    assert errs["cubic"] < 0.1 * errs["linear"]


def test_antialias_removes_orders_above_nyquist_and_keeps_band(t):
    spr = 256  # output Nyquist: 128 orders
    above = np.cos(2 * np.pi * 200 * ramp_angle(t))
    kept = np.cos(2 * np.pi * 90 * ramp_angle(t))
    xa, _ = order_track(above, FS, speed=ramp_speed(t), samples_per_rev=spr)
    xa_off, _ = order_track(above, FS, speed=ramp_speed(t), samples_per_rev=spr, antialias=False)
    assert np.std(xa[500:-500]) < 0.02  # removed
    assert np.std(xa_off[500:-500]) > 0.5  # aliased without the filter
    xk, ang = order_track(kept, FS, speed=ramp_speed(t), samples_per_rev=spr)
    np.testing.assert_allclose(xk[500:-500], np.cos(2 * np.pi * 90 * ang[500:-500]), atol=0.01)


def test_samples_per_rev_in_without_fs():
    # constant speed, fs unknown: 430.3 input samples per revolution (as in the GFD data)
    spr_in = 430.3
    u = np.arange(int(40 * spr_in))
    x = np.cos(2 * np.pi * 32 * u / spr_in) + 0.2 * np.cos(2 * np.pi * 64 * u / spr_in)
    x_angle, angle = order_track(x, None, samples_per_rev_in=spr_in, samples_per_rev=512)
    assert x_angle.shape == (39 * 512,)
    amp, orders = order_spectrum(x_angle, 512)
    assert orders[np.argmax(amp)] == 32.0
    np.testing.assert_allclose(amp[np.argmin(np.abs(orders - 64))], 0.2, rtol=5e-3)


def test_batched_equals_single_shared_speed(rng, t):
    x = rng.standard_normal((2, 3, t.size))
    batched, angle = order_track(x, FS, speed=ramp_speed(t), samples_per_rev=128)
    assert batched.shape == (2, 3, 49 * 128)
    for i, j in np.ndindex(2, 3):
        single, angle1 = order_track(x[i, j], FS, speed=ramp_speed(t), samples_per_rev=128)
        np.testing.assert_allclose(batched[i, j], single, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(angle, angle1)


def test_batched_per_signal_speed_and_tach(rng, t):
    speeds = np.stack([ramp_speed(t), np.full(t.size, 30.0)])  # 50 and 60 revolutions
    x = np.stack([np.cos(2 * np.pi * Z1 * ramp_angle(t)), np.cos(2 * np.pi * Z1 * 30.0 * t)])
    with pytest.warns(UserWarning, match="cutting to the common 49 revolutions"):
        batched, angle = order_track(x, FS, speed=speeds, samples_per_rev=128)
    assert batched.shape == (2, 49 * 128)  # cut to the common range
    for i in range(2):
        single, _ = order_track(x[i], FS, speed=speeds[i], samples_per_rev=128)
        np.testing.assert_allclose(batched[i, :-200], single[: batched.shape[1] - 200], atol=1e-6)
        np.testing.assert_allclose(batched[i, 200:-200], np.cos(2 * np.pi * Z1 * angle[200:-200]),
                                   atol=1e-3)
    # one tach per signal, of different lengths
    tachs = [ramp_pulses(50), np.arange(60) / 30.0]
    with pytest.warns(UserWarning, match="angle ranges differ"):
        batched_t, _ = order_track(x, FS, tach=tachs, samples_per_rev=128)
    np.testing.assert_allclose(batched_t[:, 200:-200], batched[:, 200:-200], atol=1e-3)


@pytest.mark.parametrize("interp", ["cubic", "linear"])
def test_track_rows_is_order_track_one_row_at_a_time(rng, t, interp):
    # the rows' splines solved at once must change no bit of any row (the gap features rely on it)
    from gearpipe.order._resample import track_rows

    x = rng.standard_normal((5, t.size))
    # a run-up, two speeds, a late start; rows 3 and 4 repeat the angles of rows 1 and 0 (tracked together)
    angles = np.stack([ramp_angle(t), 30.0 * t, 25.0 * t + 0.3, 30.0 * t, ramp_angle(t)])
    for rows in (range(5), [1, 3], [0, 4]):  # mixed angles; every row sharing one angle
        tracked = track_rows(x[list(rows)], angles[list(rows)], 128, interp=interp)
        for (xa, ang), i in zip(tracked, rows):
            single, ang1 = order_track(x[i], None, angle=angles[i], samples_per_rev=128, interp=interp)
            np.testing.assert_array_equal(xa, single)
            np.testing.assert_array_equal(ang, ang1)
    tracked = track_rows(x, angles, 128, interp=interp)
    assert [xa.size // 128 for xa, _ in tracked] == [49, 59, 49, 59, 49]  # each row keeps its own revolutions
    # a batch with one angle per row over the same revolutions: each row as if tracked alone
    same = np.stack([ramp_angle(t), 25.0 * t])
    batched, _ = order_track(x[:2], None, angle=same, samples_per_rev=128, interp=interp)
    for i in range(2):
        single, _ = order_track(x[i], None, angle=same[i], samples_per_rev=128, interp=interp)
        np.testing.assert_array_equal(batched[i], single)


def test_dtype_kept_and_readonly_input(t):
    x = np.cos(2 * np.pi * Z1 * ramp_angle(t)).astype(np.float32)
    x.flags.writeable = False
    speed = ramp_speed(t)
    speed.flags.writeable = False
    x_angle, angle = order_track(x, FS, speed=speed, samples_per_rev=128)
    assert x_angle.dtype == np.float32
    assert angle.dtype == np.float64


def test_order_track_errors(t):
    x = np.cos(2 * np.pi * Z1 * ramp_angle(t))
    with pytest.raises(ParameterError, match="samples_per_rev_in"):
        order_track(x, None, speed=ramp_speed(t))
    with pytest.raises(ParameterError, match="samples_per_rev_in"):
        order_track(x, None, tach=ramp_pulses(50))
    with pytest.raises(ParameterError, match="exactly one"):
        order_track(x, FS)
    with pytest.raises(ParameterError, match="exactly one"):
        order_track(x, FS, speed=ramp_speed(t), angle=ramp_angle(t))
    bad_angle = ramp_angle(t).copy()
    bad_angle[1000] = bad_angle[998]
    with pytest.raises(ParameterError, match="strictly increasing"):
        order_track(x, FS, angle=bad_angle)
    with pytest.raises(ParameterError, match="strictly positive"):
        order_track(x, FS, speed=ramp_speed(t) - 20.0)
    with pytest.raises(ParameterError, match="one value per sample"):
        order_track(x, FS, speed=ramp_speed(t)[:-1])
    with pytest.raises(ParameterError, match="do not broadcast"):
        order_track(np.stack([x, x, x]), FS, speed=np.stack([ramp_speed(t)] * 2))
    with pytest.raises(ParameterError, match="at least 2 pulses"):
        order_track(x, FS, tach=[0.5])
    with pytest.raises(ParameterError, match="at least one"):
        order_track(x[:1000], FS, speed=ramp_speed(t)[:1000])
    with pytest.raises(ParameterError, match="interp"):
        order_track(x, FS, speed=ramp_speed(t), interp="quadratic")
    with pytest.raises(TypeError, match="samples_per_rev"):
        order_track(x, FS, speed=ramp_speed(t), samples_per_rev=256.5)
    with pytest.raises(ParameterError, match="samples_per_rev_in"):
        order_track(x, None, samples_per_rev_in=-4)
