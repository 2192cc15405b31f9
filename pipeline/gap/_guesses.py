"""What the recording's spectra say before any calibration: the readings that start an effect's search.

Each function compares the recording with the simulation as an engineer
reads the two side by side (an excess band, an envelope line, a speed
ripple, a roll-off) and returns a value in physical units, or None when the
reading is not possible (an unknown sampling rate, no such line). They are
starts of the calibration (``Effect.guess``), never its result.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage, signal

from .._validation import ParameterError


def _channel0(batch):
    """The signals of the batch's first channel as float64, shape (n_signals, n_samples)."""
    x = np.asarray(batch.signals, dtype=float)
    return x[:, 0] if x.ndim == 3 else x


def _welch_sides(sim_batch, real_batch, resolution_hz):
    """``(fs, freqs, [psd_sim, psd_real])``: every signal's Welch PSD (channel 0) at about ``resolution_hz``.

    Segments of the power of 2 samples nearest below ``fs / resolution_hz``
    (at most the signal); None when the recording's sampling rate is unknown
    or differs from the simulation's.
    """
    fs = float(sim_batch.fs)
    if real_batch.fs is None or float(real_batch.fs) != fs:
        return None
    out = []
    for batch in (sim_batch, real_batch):
        x = _channel0(batch)
        f, p = signal.welch(x, fs=fs, nperseg=min(x.shape[-1], 1 << int(np.log2(fs / resolution_hz))), axis=-1)
        out.append(p)
    return fs, f, out


def _excess_frequency(sim_batch, real_batch, low, high):
    """Frequency in Hz where the recording's power most exceeds the simulation's, or None.

    Both mean power spectra (Welch, channel 0, about 20 Hz resolution) are
    normalised by their total power (the level and unit of a recording are
    not the simulation's); the largest log ratio, smoothed over about 5 % of
    the band's mean frequency, in ``[low, high]`` Hz is returned.  On the
    benchmark's recordings it finds a resonance of gain 3 or more within 5 %
    (4 of 6) but not a weak one, where noise between the lines wins; it is
    one start of the calibration, not its result.  None when either sampling rate
    is unknown or they differ: a guess, not a measurement.
    """
    try:
        sides = _welch_sides(sim_batch, real_batch, 20.0)
        if sides is None:
            return None
        fs, f, per_signal = sides
        spectra = [p.mean(axis=0) / p.mean(axis=0).sum() for p in per_signal]
        ratio = (spectra[1] + 1e-12) / (spectra[0] + 1e-12)
        keep = (f >= low) & (f <= min(high, 0.45 * fs))
        if not keep.any():
            return None
        width = max(1, int(0.05 * f[keep].mean() / (f[1] - f[0])))
        smooth = ndimage.uniform_filter1d(np.log(ratio), width)
        return float(f[keep][np.argmax(smooth[keep])])
    except (TypeError, ValueError, AttributeError, IndexError):
        return None


def _impact_band(sim_batch, real_batch, order, low, high):
    """Centre in Hz and power share of the band whose power the recording modulates at ``order``, or None.

    Impacts at a defect order ring a resonance: the power of that band, and
    of no other as strongly, rises and falls once per impact.  Every signal's
    short-time spectrogram (channel 0, about 160 Hz bins, hop 1/16 of the
    segment), divided by its total power (level-free), gives per frequency
    bin the magnitude of its Fourier coefficient along time at the defect
    frequency ``order * meta['speed_hz']`` (the cyclic power at that
    cyclic frequency: the spectral correlation of cyclostationary analysis);
    averaged per side, the recording's excess over the simulation, smoothed
    over three bins, peaks at the resonance.  The plain power excess peaks
    instead where the two sides' mesh resonances differ by their scatter,
    and the log ratio where neither has power (below the mesh frequency); on
    the benchmark's bearing tones this found the resonance within 3 % in 6 of
    6 cases (the power excess alone in 6 of 6 at 24 signals a side, but not at
    12, and the log ratio in 2 of 6).  The share is the
    positive part of the recording's excess of level-free power within 30 %
    of that frequency.  None when either sampling rate or speed is unknown or
    the rates differ.

    Returns
    -------
    (float, float) or None
        ``(frequency_hz, share)``, share in [0, 0.99].

    References
    ----------
    .. [1] Antoni, J. (2009). Cyclostationarity by examples. Mechanical
       Systems and Signal Processing, 23(4), 987-1036.
    """
    try:
        fs = float(sim_batch.fs)
        if real_batch.fs is None or float(real_batch.fs) != fs:
            return None
        cyclic, power = [], []
        for batch in (sim_batch, real_batch):
            x = _channel0(batch)
            speed = batch.meta["speed_hz"].to_numpy(float)
            if not np.all(np.isfinite(speed) & (speed > 0)):
                return None
            nperseg = min(x.shape[-1], 1 << int(np.log2(fs / 160.0)))
            f, t, Z = signal.stft(x, fs=fs, nperseg=nperseg, noverlap=nperseg - max(1, nperseg // 16),
                                  boundary=None, padded=False, axis=-1)
            P = np.abs(Z) ** 2
            P /= P.sum(axis=(1, 2), keepdims=True) + 1e-300
            phase = np.exp(-2j * np.pi * (order * speed)[:, None] * t[None, :])
            cyclic.append(np.abs(np.einsum("nft,nt->nf", P, phase)).mean(axis=0))
            power.append(P.sum(axis=-1).mean(axis=0))
        excess = ndimage.uniform_filter1d(cyclic[1] - cyclic[0], 3)
        keep = (f >= low) & (f <= min(high, 0.45 * fs))
        if not keep.any():
            return None
        freq = float(f[keep][np.argmax(excess[keep])])
        near = (f > 0.7 * freq) & (f < 1.3 * freq)
        share = float(np.clip(power[1][near] - power[0][near], 0.0, None).sum())
        return freq, min(share, 0.99)
    except (TypeError, ValueError, AttributeError, IndexError, KeyError):
        return None


def _envelope_line(sim_batch, real_batch, low, high, pad=16):
    """Order in ``[low, high]`` of the envelope line the recording has and the simulation lacks, or None.

    The Hilbert envelope of every signal (channel 0) is resampled to the
    angle domain at its nominal constant speed, its Hann-windowed order
    spectrum zero-padded ``pad`` times, its power divided by the squared
    envelope mean (level-free, as the ``env_*`` gap features) and averaged
    per side; the order where the recording's average most exceeds the
    simulation's, refined by a parabola through the three bins around the
    peak, is returned.  The difference, not the recording alone, because a
    bearing defect order often lies within a bin of a shaft harmonic that
    both sides carry (a local tooth fault modulates the mesh once per
    revolution).  Averaged over 24 signals of four revolutions, it gave the
    hidden defect order of the benchmark's bearing tones within 0.005 orders
    (6 of 6), well inside the 0.25-order bin.  Works without ``fs`` on the
    recording (``meta['samples_per_rev']``).

    References
    ----------
    .. [1] Randall, R. B., Antoni, J. (2011). Rolling element bearing
       diagnostics: a tutorial. Mechanical Systems and Signal Processing,
       25(2), 485-520 (envelope analysis).
    """
    from ._features import _angle_domain, _channel, input_samples_per_rev, max_revs

    try:
        spr_in = [input_samples_per_rev(b) for b in (sim_batch, real_batch)]
        n_revs = min(max_revs(b.n_samples, s) for b, s in zip((sim_batch, real_batch), spr_in))
        spr = max(32, int(2 ** np.ceil(np.log2(2.5 * high))))  # orders up to 0.4 spr > high
        if n_revs < 2:
            return None
        spectra = []
        for batch, s in zip((sim_batch, real_batch), spr_in):
            env = np.abs(signal.hilbert(_channel(batch, 0), axis=-1))
            ea = _angle_domain(env, s, spr, n_revs)
            mean = ea.mean(axis=1, keepdims=True) + 1e-300
            n = ea.shape[1] * pad
            spec = np.fft.rfft((ea - mean) * np.hanning(ea.shape[1]), n=n, axis=1)
            spectra.append((np.abs(spec) ** 2 / mean**2).mean(axis=0))
        orders = np.fft.rfftfreq(n, 1.0 / spr)
        excess = spectra[1] - spectra[0]
        idx = np.flatnonzero((orders >= low) & (orders <= high))
        if idx.size < 3:
            return None
        k = int(idx[np.argmax(excess[idx])])
        if 0 < k < len(orders) - 1:  # the vertex of the parabola through the peak and its neighbours
            a, b, c = excess[k - 1], excess[k], excess[k + 1]
            den = a - 2 * b + c
            shift = 0.5 * (a - c) / den if den < 0 else 0.0
            return float(np.clip(orders[k] + np.clip(shift, -0.5, 0.5) * (orders[1] - orders[0]), low, high))
        return float(orders[k])
    except (ParameterError, TypeError, ValueError, AttributeError, IndexError, KeyError):
        return None


def _speed_ripple(sim_batch, real_batch, low, high, pad=16):
    """Frequency in Hz and peak relative amplitude of the speed ripple the recording has and the simulation lacks.

    A speed ripple frequency-modulates every order line alike.  The first
    mesh harmonic of every signal (channel 0, band-pass of one mesh
    frequency around it, zero phase) is phase-demodulated (analytic signal,
    unwrapped phase with its linear trend removed; the ends, an eighth of
    the record, dropped for the filter's transients); the derivative of the
    residual phase over the mean phase rate is the relative speed deviation
    ``u(t)``.  Its Hann-windowed amplitude spectrum, zero-padded ``pad``
    times, is averaged in power per side; the recording's largest excess
    between ``low`` (at least two cycles per record) and ``high`` (at most
    half the mesh frequency) gives the ripple frequency and, as the square
    root of the excess, its amplitude.  The first harmonic, not the strongest:
    at harmonic 11 of the benchmark's 1-DOF grid a ripple of 5 % swings the
    line by more than half the band, and the demodulated phase is wrong.  On
    the benchmark's hidden ripples (5-40 Hz, 1-10 %) it gave the frequency
    and the amplitude within 1 % in 5 of 6 cases (a ripple of 1.6 cycles per
    record was out of reach; the calibration found it from there).  None when either sampling rate
    is unknown or they differ, or the mesh frequency is unknown.

    Returns
    -------
    (float, float) or None
        ``(ripple_hz, ripple_amplitude)``.

    References
    ----------
    .. [1] McFadden, P. D. (1986). Detecting fatigue cracks in gears by
       amplitude and phase demodulation of the meshing vibration. Journal of
       Vibration, Acoustics, Stress, and Reliability in Design, 108(2), 165-170.
    """
    try:
        fs = float(sim_batch.fs)
        if real_batch.fs is None or float(real_batch.fs) != fs:
            return None
        fm = float(np.median(sim_batch.meta["mesh_hz"].to_numpy(float)))
        if not (np.isfinite(fm) and 0 < 1.5 * fm < 0.45 * fs):
            return None
        sos = signal.butter(4, [0.5 * fm, 1.5 * fm], btype="bandpass", fs=fs, output="sos")
        spectra = []
        for batch in (sim_batch, real_batch):
            x = _channel0(batch)
            phase = np.unwrap(np.angle(signal.hilbert(signal.sosfiltfilt(sos, x, axis=-1), axis=-1)), axis=-1)
            edge = x.shape[-1] // 16
            phase = phase[:, edge:x.shape[-1] - edge]
            t = np.arange(phase.shape[1]) / fs
            design = np.vstack([t, np.ones_like(t)]).T
            coef, *_ = np.linalg.lstsq(design, phase.T, rcond=None)
            u = np.gradient(phase - (design @ coef).T, axis=-1) * fs / coef[0][:, None]  # rate in rad/s
            window = np.hanning(u.shape[1])
            spec = np.fft.rfft(u * window, n=pad * u.shape[1], axis=1) * (2.0 / window.sum())
            spectra.append((np.abs(spec) ** 2).mean(axis=0))
        freqs = np.fft.rfftfreq(pad * u.shape[1], 1.0 / fs)
        excess = spectra[1] - spectra[0]
        keep = np.flatnonzero((freqs >= max(low, 2.0 * fs / u.shape[1])) & (freqs <= min(high, 0.5 * fm)))
        if keep.size == 0:
            return None
        k = int(keep[np.argmax(excess[keep])])
        if excess[k] <= 0:
            return None
        return float(freqs[k]), float(np.sqrt(excess[k]))
    except (TypeError, ValueError, AttributeError, IndexError, KeyError, np.linalg.LinAlgError):
        return None


def _roll_off(sim_batch, real_batch, drop_db=3.0):
    """Cutoff, as a share of the Nyquist frequency, above which the recording's spectrum stays below the simulation's.

    Both sides' Welch spectra (channel 0, 256-sample segments), each signal
    divided by its total power, are averaged; their ratio in dB, relative to
    its median from 2 % to 10 % of fs (the pass band), first falls ``drop_db``
    below and stays there over the next half octave at the returned
    frequency: an anti-alias low-pass is -3 dB at its cutoff.  On the benchmark's hidden band limits
    it gave the cutoff within 4 % in 5 of 6 cases and 14 % high in the sixth
    (strength 3, where 7-bit quantisation noise fills the stop band).
    None when the recording does not roll off, or the sampling rates are
    unknown or differ.
    """
    try:
        sides = _welch_sides(sim_batch, real_batch, float(sim_batch.fs) / 256)
        if sides is None:
            return None
        fs, f, per_signal = sides
        spectra = [(p / (p.sum(axis=-1, keepdims=True) + 1e-300)).mean(axis=0) for p in per_signal]
        db = 10 * np.log10((spectra[1] + 1e-300) / (spectra[0] + 1e-300))
        db -= np.median(db[(f > 0.02 * fs) & (f < 0.1 * fs)])
        db = ndimage.uniform_filter1d(db, 3)  # the two sides' mesh resonances differ by their scatter
        below = db < -drop_db
        for k in np.flatnonzero(below & (f > 0.02 * fs)):
            # a roll-off stays down over the next half octave (a dip between two sides' resonances does not)
            if below[(f >= f[k]) & (f <= min(1.4 * f[k], 0.5 * fs))].all():
                cutoff = float(f[k] / (fs / 2))
                return cutoff if cutoff < 0.99 else None
        return None
    except (TypeError, ValueError, AttributeError, IndexError):
        return None


def _clipped_and_quantised(sim_batch, real_batch, min_share=0.8):
    """``(clip_level, bits)`` read off the recording's samples, or ``(None, None)``.

    A quantised signal's values lie on a grid of step ``q = 2 L / (2**bits - 1)``
    around 0, ``L`` the ADC range; ``L = clip_level * peak`` of the signal
    before the chain, here the median peak of the simulation (channel 0;
    another seed of the same design).  Read where most recorded signals lie
    on one grid (float samples do not).  A clipped signal sits at ``±L`` in
    several samples on both sides: where most do, ``L`` is their peak and
    ``bits`` follows.  Where they do not (an anti-alias filter may leave the
    signal far inside the range), only ``q / peak`` is known and every pair
    with that step gives the same samples: the largest ``bits`` with a clip
    level up to 1 is returned (the least clipping).
    """
    x_real, x_sim = _channel0(real_batch), _channel0(sim_batch)
    sim_peak = float(np.median(np.max(np.abs(x_sim), axis=-1)))
    peak = np.max(np.abs(x_real), axis=-1)
    steps = [q for q in map(_grid_step, x_real, peak) if q is not None]
    if sim_peak <= 0 or len(steps) < min_share * len(x_real):
        return None, None
    ratio = float(np.median(steps)) / sim_peak
    tol = 1e-9 * np.maximum(peak, 1e-300)
    clipped = (np.sum(x_real >= (peak - tol)[:, None], axis=-1) >= 3) & (np.sum(x_real <= -(peak - tol)[:, None],
                                                                               axis=-1) >= 3)
    if clipped.mean() >= min_share:
        clip_level = float(np.median(peak[clipped])) / sim_peak
        bits = int(round(np.log2(2 * clip_level / ratio + 1)))
        return clip_level, bits
    bits = int(np.floor(np.log2(2 / ratio + 1)))
    return ratio * (2**bits - 1) / 2, bits


def _grid_step(row, top):
    """Step ``q`` of the grid ``(k + 1/2) q`` of a quantiser symmetric about 0 that holds every sample, or None.

    The smallest difference of two values starts it; refined by least squares
    on the samples near 0 and then on all (samples stored in float32 are off
    the grid by their rounding, which the smallest difference alone would
    multiply by ``k``).
    """
    d = np.diff(np.unique(row))
    if not d.size or d.min() <= 1e-7 * top:
        return None
    q = float(d.min())
    for limit in (20.0, np.inf):
        near = np.abs(row) < limit * q
        if near.any():  # k + 1/2 is never 0
            k = np.rint(row[near] / q - 0.5) + 0.5
            q = float(np.dot(k, row[near]) / np.dot(k, k))
    k = np.rint(row / q - 0.5) + 0.5
    return q if np.abs(row - k * q).max() < 0.02 * q else None
