"""Effect library: physically named post-processing components for simulated batches.

Each effect is what a real measurement chain adds to the gear-mesh vibration
that the simulator computes: the structure between mesh and sensor, noise,
speed ripple, shaft eccentricity, a bearing defect, mains pick-up and the
sensor/ADC itself, plus post-processing approximations of two in-mesh effects
(per-tooth profile errors and backlash rattle, see below).  Applied to a
:class:`~gearpipe.io.SignalBatch`, an effect returns a **new** batch; the input
is never modified.

The plug-in protocol
--------------------
An effect is a class that

* inherits :class:`Effect` (itself a :class:`sklearn.base.BaseEstimator`), so
  ``get_params`` / ``set_params`` / ``sklearn.base.clone`` work; its
  ``__init__`` only stores its keyword arguments, unchanged;
* declares a class attribute ``bounds``: a dict mapping every numeric
  parameter name to its allowed closed interval ``(low, high)``; a parameter
  may be a scalar or a sequence (one value per resonance, say) and every
  element is checked; names listed in ``integer_params`` must be integers;
* implements ``_apply(x, batch, rng)``, where ``x`` is a float64 copy of
  ``batch.signals`` of shape ``(n_signals, ..., n_samples)``, returning the new
  signals, or a tuple ``(signals, changes)`` with ``changes`` a dict of other
  :class:`SignalBatch` fields to replace (``speed``, ``tach``);
* optionally declares ``benchmark_ranges``: a dict mapping parameter names
  (keys of ``bounds``) to three ``(low, high)`` ranges, for the strengths
  1 (weak), 2 (medium) and 3 (strong), each inside ``bounds``.
  :meth:`Effect.random_instance` draws those parameters uniformly from the
  range of the asked strength (integers rounded, frequencies used as given);
  the parameters not listed keep their defaults.  Without it,
  ``random_instance`` is unavailable;
* optionally declares ``frequency_params``: a tuple of the parameter names
  given in Hz that must lie below the Nyquist frequency of the batch, so that
  a calibrator can cap their search range (at 0.45 fs);
* optionally declares ``log_params``: parameters (amplitudes, gains) whose
  lower bound is 0 but which a calibrator should search on a log scale;
* optionally declares ``fit_params``: the parameters a calibrator fits by
  default (all of ``bounds`` when absent), e.g. ``TransmissionPath`` leaves
  out ``direct_gain``, which only scales the level once ``gain`` is free;
* optionally overrides ``guess(sim_batch, real_batch)``: parameter values
  estimated from the recording; keys in ``bounds`` give the calibrator one
  more start, other keys (e.g. a measured pattern) are fixed on the effect
  while its bounded parameters are fitted.  The default returns ``{}`` (no
  guess); a guess never raises for data it cannot use but returns ``{}``,
  since it is optional help.  ``real_batch`` may have ``fs=None`` (only
  ``meta['samples_per_rev']`` known), ``sim_batch`` always has its ``fs``;
* optionally declares ``measured_params``: bounded parameters that a guess
  *measures* rather than starts: when ``guess`` returns one, the calibrator
  fixes it at the measured value and fits the others (a bearing's defect
  order, read off the envelope spectrum far more precisely than a search
  over the box finds it).

``Effect.apply(batch, *, random_state=None)`` validates the parameters against
``bounds`` (errors name the effect, the parameter, the range and the value),
draws all randomness from ``np.random.default_rng(random_state)``, keeps the
signal dtype and records the effect and its parameters in
``info["effects"]`` of the returned batch.  Decorate the class with
:func:`register_effect` to add it to :data:`EFFECTS` (it also checks
``benchmark_ranges`` and ``frequency_params``); the diagnosis looks effects up
there only, so a new effect needs no change anywhere else.

In-mesh effects: post-processing approximations
-----------------------------------------------
Per-tooth profile errors and backlash / tooth separation act inside the mesh:
they change the transmission error e(t) and the contact force, hence the whole
dynamic response.  :class:`ToothProfileErrors` and :class:`BacklashRattle`
only approximate their signatures on a finished signal: a per-tooth amplitude
and timing modulation of the signal along the shaft angle (sidebands at every
shaft order around the mesh harmonics), and impacts at tooth engagement
ringing at a structural resonance.  They do not reproduce the nonlinear
dynamics (the response of the system's modes to the changed excitation, load
dependence, the jump phenomena of contact loss).  The exact versions are
simulator options: the ``relief`` and ``backlash`` options and the fault
options of :func:`gearpipe.simulate.generate_batch`, and the in-model
candidates of :mod:`gearpipe.gap._inmodel` (:data:`IN_MODEL_EFFECTS`) apply
them by re-simulating the batch.
"""
from __future__ import annotations

import abc
import dataclasses
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import ndimage, signal
from sklearn.base import BaseEstimator

from .._docs import make_fill_doc
from .._validation import ParameterError, validate_type
from ._guesses import _clipped_and_quantised, _envelope_line, _excess_frequency, _impact_band, _roll_off, _speed_ripple
from ._demodulate import demodulated_pair, mesh_baseband, mesh_ratio, tooth_count
from ..io._dataset import SignalBatch

__all__ = [
    "Effect",
    "EFFECTS",
    "IN_MODEL_EFFECTS",
    "register_effect",
    "TransmissionPath",
    "AdditiveNoise",
    "SpeedFluctuation",
    "ShaftModulation",
    "BearingTone",
    "MainsInterference",
    "SensorBandLimit",
    "ToothProfileErrors",
    "BacklashRattle",
]

_fill_doc = make_fill_doc({
    "guess_batches": """sim_batch : SignalBatch
    The simulation the effect is to be added to.
real_batch : SignalBatch
    The recording.""",
})

EFFECTS: dict = {}
#: The in-model effects (``resimulates = True``): applied by re-simulating, see :mod:`gearpipe.gap._inmodel`.
IN_MODEL_EFFECTS: dict = {}


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: add an :class:`Effect` subclass to :data:`EFFECTS` by class name.

    An effect that re-simulates (class attribute ``resimulates = True``) goes
    to :data:`IN_MODEL_EFFECTS` instead.
    """
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise TypeError(f"register_effect expects a subclass of Effect, got {cls!r}.")
    if not isinstance(getattr(cls, "bounds", None), dict):
        raise TypeError(f"{cls.__name__} must define a class attribute 'bounds' (dict name -> (low, high)).")
    _check_benchmark_ranges(cls)
    freq = getattr(cls, "frequency_params", ())
    if isinstance(freq, str) or not all(isinstance(k, str) and k in cls.bounds for k in freq):
        raise TypeError(
            f"{cls.__name__}.frequency_params must be a tuple of parameter names in bounds "
            f"{sorted(cls.bounds)}, got {freq!r}."
        )
    (IN_MODEL_EFFECTS if getattr(cls, "resimulates", False) else EFFECTS)[cls.__name__] = cls
    return cls


def _check_benchmark_ranges(cls):
    """Check ``cls.benchmark_ranges``: name in bounds -> three (low, high) ranges inside the bounds."""
    name = cls.__name__
    ranges = getattr(cls, "benchmark_ranges", {})
    if not isinstance(ranges, dict):
        raise TypeError(f"{name}.benchmark_ranges must be a dict name -> three (low, high) ranges, got {ranges!r}.")
    for key, triple in ranges.items():
        if key not in cls.bounds:
            raise TypeError(f"{name}.benchmark_ranges names {key!r}, which is not in bounds {sorted(cls.bounds)}.")
        low_b, high_b = cls.bounds[key]
        ok = isinstance(triple, (list, tuple)) and len(triple) == 3
        ok = ok and all(isinstance(r, (list, tuple)) and len(r) == 2 for r in triple)
        if not ok:
            raise TypeError(
                f"{name}.benchmark_ranges[{key!r}] must hold three (low, high) ranges "
                f"(strengths 1, 2, 3), got {triple!r}."
            )
        for strength, (low, high) in enumerate(triple, start=1):
            if not (low_b <= low <= high <= high_b):
                raise TypeError(
                    f"{name}.benchmark_ranges[{key!r}] for strength {strength} is ({low:g}, {high:g}), "
                    f"which is not an interval inside bounds [{low_b:g}, {high_b:g}]."
                )


# ----------------------------------------------------------------------------- helpers
def _plain(value):
    """Parameters as plain Python values, so ``info`` stays JSON-writable."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _rms(x):
    return np.sqrt(np.mean(x * x, axis=-1, keepdims=True))


def _per_signal(arr, x):
    """Broadcast an array of shape (n_signals, n_samples) against ``x`` (n, ..., n_samples)."""
    arr = np.asarray(arr, dtype=float)
    return arr.reshape(arr.shape[:1] + (1,) * (x.ndim - 2) + arr.shape[1:])


def _cubic_resample(x, pos):
    """Cubic B-spline interpolation of ``x`` (n, ..., N) at fractional sample positions.

    ``pos`` has shape (n, N) (one warp per signal, shared by its channels).
    Positions beyond the ends are mirrored.
    """
    n_samples = x.shape[-1]
    if n_samples < 4:
        raise ParameterError(f"Time warping needs at least 4 samples per signal, got {n_samples}.")
    coef = ndimage.spline_filter1d(x, order=3, axis=-1, mode="mirror")
    pos = _per_signal(pos, x)
    base = np.floor(pos)
    f = pos - base
    base = base.astype(np.int64)
    w = (
        (1 - f) ** 3 / 6,
        (3 * f**3 - 6 * f**2 + 4) / 6,
        (-3 * f**3 + 3 * f**2 + 3 * f + 1) / 6,
        f**3 / 6,
    )
    period = 2 * (n_samples - 1)
    out = np.zeros(np.broadcast_shapes(x.shape, pos.shape))
    for k, wk in zip(range(-1, 3), w):
        idx = np.mod(base + k, period)
        idx = np.where(idx > n_samples - 1, period - idx, idx)
        idx = np.broadcast_to(idx, out.shape)
        out += wk * np.take_along_axis(coef, idx, axis=-1)
    return out


def _shaft_angle(batch, name):
    """Input-shaft angle in rad, shape (n_signals, n_samples), and the mean shaft speed in Hz."""
    if batch.fs is None:
        raise ParameterError(
            f"{name} needs the shaft angle, which needs the sampling rate, but the batch has fs=None. "
            "Give the batch its sampling rate in Hz (SignalBatch.fs)."
        )
    fs = float(batch.fs)
    n = batch.n_signals
    if batch.speed is not None:
        speed = np.asarray(batch.speed, dtype=float)
    elif "speed_hz" in batch.meta.columns and np.all(np.isfinite(batch.meta["speed_hz"].to_numpy(float))):
        speed = np.repeat(batch.meta["speed_hz"].to_numpy(float)[:, None], batch.n_samples, axis=1)
    else:
        raise ParameterError(
            f"{name} needs the shaft speed: the batch has neither 'speed' nor finite meta['speed_hz']."
        )
    if np.any(speed <= 0):
        raise ParameterError(f"{name} needs a positive shaft speed; got a minimum of {speed.min():g} Hz.")
    theta = 2 * np.pi * (np.cumsum(speed, axis=1) - speed[:, :1]) / fs
    return theta.reshape(n, -1), speed.mean(axis=1)


def _resonance_sos(freq, damping, fs):
    """Band-pass biquad (unit gain, zero phase at ``freq``), RBJ cookbook, Q = 1/(2 damping)."""
    w0 = 2 * np.pi * freq / fs
    alpha = np.sin(w0) * damping  # sin(w0) / (2 Q)
    b = np.array([alpha, 0.0, -alpha])
    a = np.array([1 + alpha, -2 * np.cos(w0), 1 - alpha])
    return np.concatenate([b / a[0], a / a[0]])[None, :]


def _check_below_nyquist(effect, name, values, fs):
    for v in np.atleast_1d(values):
        if v >= fs / 2:
            raise ParameterError(
                f"{effect}: {name!r} must lie below the Nyquist frequency fs/2 = {fs / 2:g} Hz, "
                f"got {v:g} Hz. Lower it or use a batch with a higher sampling rate."
            )


def _impact_ringing(x, theta, angles, weights, resonance_hz, damping, amplitude, fs):
    """Impacts at given shaft angles, each ringing as a damped sinusoid, scaled to an RMS.

    Parameters
    ----------
    x : ndarray of shape (n_signals, ..., n_samples)
        The signals; the component is scaled to ``amplitude * rms(x)`` per signal and channel.
    theta : ndarray of shape (n_signals, n_samples)
        Input-shaft angle in rad (monotone).
    angles, weights : ndarray of shape (n_signals, n_impacts)
        Shaft angles in rad of the impacts and their (relative) strengths;
        impacts outside the record are dropped.
    resonance_hz : float
        Frequency in Hz of the excited resonance (below fs/2).
    damping : float
        Damping ratio of the resonance.
    amplitude : float
        RMS of the component relative to the RMS of ``x``.
    fs : float
        Sampling rate in Hz.

    Returns
    -------
    ndarray of the shape of ``x``
        The ringing component (shared by the channels of a signal); zero where no impact falls.
    """
    n_sig, n = theta.shape
    train = np.zeros((n_sig, n))
    for i in range(n_sig):
        pos = np.interp(angles[i], theta[i], np.arange(n), left=-1, right=n)
        idx = np.rint(pos).astype(np.int64)
        keep = (idx >= 0) & (idx < n)
        np.add.at(train[i], idx[keep], weights[i][keep])
    # damped sinusoid impulse response: two-pole resonator
    wn = 2 * np.pi * resonance_hz
    r = np.exp(-damping * wn / fs)
    wd = wn * np.sqrt(1 - damping**2) / fs
    ring = signal.lfilter([0.0, np.sin(wd)], [1.0, -2 * r * np.cos(wd), r * r], train, axis=-1)
    ring = _per_signal(ring, x) * np.ones_like(x)
    ring *= amplitude * _rms(x) / np.maximum(_rms(ring), 1e-300)
    return ring


# ----------------------------------------------------------------------------- base
class Effect(BaseEstimator, metaclass=abc.ABCMeta):
    """Base class of the effects; see the module docstring for the protocol.

    Attributes
    ----------
    bounds : dict
        Parameter name -> (low, high), closed interval, checked in ``apply``.
    integer_params : tuple of str
        Parameters that must be integers.
    benchmark_ranges : dict, optional
        Parameter name -> three ``(low, high)`` ranges, for the strengths 1 (weak),
        2 (medium) and 3 (strong), used by :meth:`random_instance`.
    frequency_params : tuple of str, optional
        Parameters given in Hz that must lie below the Nyquist frequency.
    measured_params : tuple of str, optional
        Bounded parameters that :meth:`guess` measures: a calibrator keeps a
        guessed value of them fixed instead of searching from it.
    local_share : float, default=0.0
        Share of every calibration's new evaluations that the calibrator
        spends last on a local (Nelder-Mead) search of the gap measure from
        the best point of the emulator's search, for an effect whose basin is
        narrower than the emulator resolves.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.simulate import demo_signals
    >>> from gearpipe.gap import AdditiveNoise
    >>> batch = demo_signals(n_sets=2)
    >>> noisy = AdditiveNoise(snr_db=10.0, colour=1.0).apply(batch, random_state=0)
    >>> noise = noisy.signals.astype(float) - batch.signals
    >>> snr = 20 * np.log10(np.sqrt((batch.signals.astype(float) ** 2).mean(-1) / (noise**2).mean(-1)))
    >>> bool(np.allclose(snr, 10.0, atol=1e-3)), noisy.info["effects"][-1]["name"]
    (True, 'AdditiveNoise')
    >>> AdditiveNoise(snr_db=100.0).apply(batch)
    Traceback (most recent call last):
    ...
    gearpipe._validation.ParameterError: AdditiveNoise: 'snr_db' must lie in [-20, 80], got 100. ...
    """

    bounds: dict = {}
    integer_params: tuple = ()
    benchmark_ranges: dict = {}
    frequency_params: tuple = ()
    measured_params: tuple = ()  # bounded parameters a guess fixes instead of starting them (see the module doc)
    resimulates: bool = False  # an in-model effect: applied by re-simulating the batch
    local_share: float = 0.0  # share of a calibration's evaluations kept for a local search at the end

    @classmethod
    def random_instance(cls, strength: int, random_state: int | np.random.Generator | None = None) -> Effect:
        """An instance with the ``benchmark_ranges`` parameters drawn for a strength.

        Every parameter listed in ``benchmark_ranges`` is drawn uniformly from its
        range for ``strength`` (integers rounded; frequency ranges are used as
        given, so check them against the batch's Nyquist frequency); the other
        parameters keep their defaults.

        Parameters
        ----------
        strength : {1, 2, 3}
            1 weak, 2 medium, 3 strong.
        random_state : None, int or numpy.random.Generator, default=None
            Seed of the draw.

        Returns
        -------
        Effect
            A new instance of ``cls``.

        Raises
        ------
        ParameterError
            If ``strength`` is not 1, 2 or 3, or the class has no ``benchmark_ranges``.

        Examples
        --------
        >>> from gearpipe.gap import AdditiveNoise
        >>> effect = AdditiveNoise.random_instance(3, random_state=0)
        >>> low, high = AdditiveNoise.benchmark_ranges["snr_db"][2]
        >>> bool(low <= effect.snr_db <= high)
        True
        >>> AdditiveNoise.random_instance(4)
        Traceback (most recent call last):
        ...
        gearpipe._validation.ParameterError: AdditiveNoise.random_instance: 'strength' must be 1 (weak), ...
        """
        name = cls.__name__
        if isinstance(strength, bool) or not isinstance(strength, numbers.Integral) or strength not in (1, 2, 3):
            raise ParameterError(
                f"{name}.random_instance: 'strength' must be 1 (weak), 2 (medium) or 3 (strong), got {strength!r}."
            )
        if not cls.benchmark_ranges:
            raise ParameterError(
                f"{name}.random_instance needs the class attribute 'benchmark_ranges' "
                "(name -> three (low, high) ranges), which this effect does not define."
            )
        rng = np.random.default_rng(random_state)
        params = {}
        for key, ranges in cls.benchmark_ranges.items():
            low, high = ranges[int(strength) - 1]
            value = float(rng.uniform(low, high))
            params[key] = round(value) if key in cls.integer_params else value
        return cls(**params)

    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """Parameter values estimated from the data; the default makes no guess.

        A calibrator calls it before fitting: keys that are in ``bounds`` give
        it one more start of its search, the other keys (e.g. a measured
        per-tooth pattern) are set on the effect and stay fixed while its
        bounded parameters are fitted.  It is optional help, so it never
        raises for data it cannot use: it returns ``{}`` then.

        Parameters
        ----------
        sim_batch : SignalBatch
            The simulation the effect is to be added to; always has ``fs``.
        real_batch : SignalBatch
            The recording; may have ``fs=None`` when only
            ``meta['samples_per_rev']`` is known.

        Returns
        -------
        dict
            Parameter name -> value, as ``set_params`` takes them; ``{}`` here.

        Examples
        --------
        >>> from gearpipe.simulate import demo_signals
        >>> from gearpipe.gap import AdditiveNoise
        >>> batch = demo_signals(n_sets=1)
        >>> AdditiveNoise().guess(batch, batch)
        {}
        """
        return {}

    def _check_params(self):
        name = type(self).__name__
        params = self.get_params()
        for key, (low, high) in self.bounds.items():
            value = params[key]
            values = np.atleast_1d(np.asarray(value, dtype=object)) if not np.isscalar(value) else [value]
            if len(values) == 0:
                raise ParameterError(f"{name}: {key!r} must hold at least one value, got {value!r}.")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, numbers.Real):
                    raise TypeError(f"{name}: {key!r} must be a real number, got {v!r} ({type(v).__name__}).")
                if key in self.integer_params and float(v) != int(v):
                    raise TypeError(f"{name}: {key!r} must be an integer, got {v!r}.")
                if not (np.isfinite(v) and low <= v <= high):
                    raise ParameterError(
                        f"{name}: {key!r} must lie in [{low:g}, {high:g}], got {float(v):g}. "
                        f"Choose a value within the bounds {name}.bounds[{key!r}]."
                    )

    def apply(self, batch: SignalBatch, *, random_state: int | np.random.Generator | None = None) -> SignalBatch:
        """Return a new batch with the effect added; ``batch`` is not modified.

        Parameters
        ----------
        batch : SignalBatch
            Signals of shape (n_signals, n_samples) or (n_signals, n_channels, n_samples).
        random_state : None, int or numpy.random.Generator, default=None
            Seed of every random draw of the effect.

        Returns
        -------
        SignalBatch
            A copy with the new signals (same dtype), possibly a new ``speed`` and
            ``tach``, and ``info["effects"]`` extended by this effect.

        Raises
        ------
        ParameterError
            If a parameter is out of its bounds, or the batch lacks what the effect needs.
        """
        from ..io import SignalBatch

        validate_type("batch", batch, SignalBatch)
        self._check_params()
        rng = np.random.default_rng(random_state)
        x = np.array(batch.signals, dtype=np.float64, copy=True)
        out = self._apply(x, batch, rng)
        changes = {}
        if isinstance(out, tuple):
            out, changes = out
        info = dict(batch.info)
        info["effects"] = list(batch.info.get("effects", [])) + [
            {"name": type(self).__name__, "params": {k: _plain(v) for k, v in self.get_params().items()}}
        ]
        fields = dict(
            signals=np.asarray(out, dtype=batch.signals.dtype),
            meta=batch.meta.copy(),
            speed=None if batch.speed is None else np.array(batch.speed, copy=True),
            tach=None if batch.tach is None else [np.array(t, copy=True) for t in batch.tach],
            channels=list(batch.channels),
            units=dict(batch.units),
            info=info,
        )
        fields.update(changes)
        return dataclasses.replace(batch, **fields)

    @abc.abstractmethod
    def _apply(self, x, batch, rng):
        """Return the changed signals (and optional batch field changes); each effect defines it."""


# ----------------------------------------------------------------------------- effects
@register_effect
class TransmissionPath(Effect):
    """Structural resonances between the gear mesh and the sensor.

    The output is ``direct_gain * x + sum_i gain_i * BP_i(x)`` where ``BP_i`` is
    a causal second-order band-pass (a structural mode) with unit gain and
    zero phase at ``frequency_i``; at a resonance the response is thus
    ``direct_gain + gain_i``.

    Parameters
    ----------
    frequency : float or sequence of float, default=3000.0
        Resonance frequencies in Hz (below fs/2).
    damping : float or sequence of float, default=0.05
        Damping ratios (Q = 1 / (2 damping)), one per resonance or one for all.
    gain : float or sequence of float, default=5.0
        Peak gain of each mode, one per resonance or one for all.
    direct_gain : float, default=1.0
        Gain of the direct (quasi-static) path.
    """

    bounds = {"frequency": (20.0, 1e5), "damping": (1e-3, 0.5), "gain": (0.0, 100.0), "direct_gain": (0.0, 10.0)}
    frequency_params = ("frequency",)
    # the shape depends on gain / direct_gain only; the overall level is the direct gain's
    fit_params = ("frequency", "damping", "gain")
    log_params = ("gain",)
    benchmark_ranges = {
        "frequency": ((1500.0, 5000.0),) * 3,
        "damping": ((0.03, 0.08),) * 3,
        "gain": ((1.0, 2.0), (3.0, 5.0), (8.0, 12.0)),
    }

    def __init__(self, frequency: float | Sequence[float] = 3000.0, damping: float | Sequence[float] = 0.05,
                 gain: float | Sequence[float] = 5.0, direct_gain: float = 1.0) -> None:
        self.frequency = frequency
        self.damping = damping
        self.gain = gain
        self.direct_gain = direct_gain

    @_fill_doc
    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """The frequency where the recording's spectrum most exceeds the simulation's, for one resonance.

        Level-free (both spectra normalised by their total power); ``{}`` for
        several resonances or when the sampling rates are unknown or differ.

        Parameters
        ----------
        %(guess_batches)s

        Returns
        -------
        dict
            ``{name: value}`` of the guessed parameter, or ``{}``.
        """
        if np.ndim(self.frequency) != 0:
            return {}
        f = _excess_frequency(sim_batch, real_batch, *self.bounds["frequency"])
        return {} if f is None else {"frequency": f}

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        if batch.fs is None:
            raise ParameterError(
                f"{name} filters in time and needs the sampling rate, but the batch has fs=None. "
                "Give the batch its sampling rate in Hz (SignalBatch.fs)."
            )
        fs = float(batch.fs)
        freq = np.atleast_1d(np.asarray(self.frequency, dtype=float))
        try:
            damp = np.broadcast_to(np.asarray(self.damping, dtype=float), freq.shape)
            gain = np.broadcast_to(np.asarray(self.gain, dtype=float), freq.shape)
        except ValueError:
            raise ParameterError(
                f"{name}: 'damping' and 'gain' must be scalars or have one value per resonance "
                f"({freq.size} frequencies), got {self.damping!r} and {self.gain!r}."
            ) from None
        _check_below_nyquist(name, "frequency", freq, fs)
        out = self.direct_gain * x
        for f, z, g in zip(freq, damp, gain):
            out = out + g * signal.sosfilt(_resonance_sos(f, z, fs), x, axis=-1)
        return out


@register_effect
class AdditiveNoise(Effect):
    """Additive coloured Gaussian noise at a set signal-to-noise ratio.

    The noise power spectral density falls as ``1 / f**colour`` (0 white,
    1 pink, 2 brown) and its RMS is ``rms(x) / 10**(snr_db / 20)`` for every
    signal (and channel), so the SNR is exact per signal.

    Parameters
    ----------
    snr_db : float, default=20.0
        Signal-to-noise ratio in dB relative to the signal RMS.
    colour : float, default=0.0
        Spectral exponent of the noise PSD.
    """

    bounds = {"snr_db": (-20.0, 80.0), "colour": (0.0, 2.0)}
    benchmark_ranges = {
        "snr_db": ((20.0, 25.0), (10.0, 15.0), (0.0, 5.0)),
        "colour": ((0.0, 1.0),) * 3,
    }

    def __init__(self, snr_db: float = 20.0, colour: float = 0.0) -> None:
        self.snr_db = snr_db
        self.colour = colour

    def _apply(self, x, batch, rng):
        n = x.shape[-1]
        spec = rng.standard_normal(x.shape[:-1] + (n // 2 + 1,)) + 1j * rng.standard_normal(
            x.shape[:-1] + (n // 2 + 1,)
        )
        k = np.arange(n // 2 + 1, dtype=float)
        shape = np.zeros_like(k)
        shape[1:] = k[1:] ** (-self.colour / 2.0)
        noise = np.fft.irfft(spec * shape, n=n, axis=-1)
        noise -= noise.mean(axis=-1, keepdims=True)
        noise *= (_rms(x) / 10 ** (self.snr_db / 20.0)) / np.maximum(_rms(noise), 1e-300)
        return x + noise


@register_effect
class SpeedFluctuation(Effect):
    """Speed ripple and slow random speed drift, by time-warping the signal.

    The relative speed deviation is
    ``u(t) = ripple_amplitude * sin(2 pi ripple_hz t + phi) + w(t)``, with a
    random phase ``phi`` per signal and ``w`` a zero-mean random walk whose
    standard deviation grows as ``walk_std * sqrt(t / 1 s)``.  The signal is
    resampled (cubic B-spline) at ``t' = t + delta(t)`` with
    ``delta = integral of u``, so every order component of frequency
    ``f`` becomes ``f * (1 + u(t))``.  ``speed`` is updated to
    ``speed(t') * (1 + u(t))`` and ``tach`` to the warped revolution times
    when the batch has them.

    Parameters
    ----------
    ripple_amplitude : float, default=0.02
        Peak speed ripple as a fraction of the mean speed.
    ripple_hz : float, default=1.0
        Ripple frequency in Hz.
    walk_std : float, default=0.0
        Random-walk standard deviation of the relative speed after 1 s.
    """

    bounds = {"ripple_amplitude": (0.0, 0.3), "ripple_hz": (0.0, 1000.0), "walk_std": (0.0, 0.2)}
    frequency_params = ("ripple_hz",)
    log_params = ("ripple_hz",)
    benchmark_ranges = {
        "ripple_amplitude": ((0.01, 0.02), (0.03, 0.05), (0.07, 0.1)),
        "ripple_hz": ((5.0, 40.0),) * 3,
    }

    def __init__(self, ripple_amplitude: float = 0.02, ripple_hz: float = 1.0, walk_std: float = 0.0) -> None:
        self.ripple_amplitude = ripple_amplitude
        self.ripple_hz = ripple_hz
        self.walk_std = walk_std

    @_fill_doc
    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """The ripple's frequency and amplitude, from the phase demodulation of the first mesh harmonic.

        See :func:`_speed_ripple`; ``{}`` when the sampling rates or the mesh
        frequency are unknown, or the recording shows no excess.  The search
        of the box alone ended at a third of the ripple frequency with a
        random walk it did not have (0.66 of the gap removed, the domain
        classifier unconvinced).

        Parameters
        ----------
        %(guess_batches)s

        Returns
        -------
        dict
            ``{'ripple_hz': ..., 'ripple_amplitude': ...}``, or ``{}``.
        """
        found = _speed_ripple(sim_batch, real_batch, *self.bounds["ripple_hz"])
        if found is None:
            return {}
        freq, amp = found
        return {"ripple_hz": freq, "ripple_amplitude": float(min(amp, self.bounds["ripple_amplitude"][1]))}

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        if batch.fs is None:
            raise ParameterError(
                f"{name} warps time and needs the sampling rate, but the batch has fs=None. "
                "Give the batch its sampling rate in Hz (SignalBatch.fs)."
            )
        fs = float(batch.fs)
        n_sig, n = x.shape[0], x.shape[-1]
        t = np.arange(n) / fs
        phi = rng.uniform(0, 2 * np.pi, size=(n_sig, 1))
        u = self.ripple_amplitude * np.sin(2 * np.pi * self.ripple_hz * t + phi)
        if self.walk_std > 0:
            w = np.cumsum(rng.standard_normal((n_sig, n)), axis=1) * self.walk_std / np.sqrt(fs)
            u = u + (w - w.mean(axis=1, keepdims=True))
        if np.any(1 + u <= 0.05):
            raise ParameterError(
                f"{name}: the speed would drop to {100 * (1 + u.min()):.1f} % of its mean "
                f"(ripple_amplitude={self.ripple_amplitude:g}, walk_std={self.walk_std:g}); "
                "lower walk_std or ripple_amplitude."
            )
        delta = (np.cumsum(u, axis=1) - u[:, :1]) / fs  # seconds
        delta -= delta.mean(axis=1, keepdims=True)
        warped = t + delta  # seconds, monotone
        out = _cubic_resample(x, warped * fs)
        changes = {}
        if batch.speed is not None:
            sp = np.asarray(batch.speed, dtype=float)
            new_speed = np.stack([np.interp(warped[i], t, sp[i]) for i in range(n_sig)]) * (1 + u)
            changes["speed"] = new_speed.astype(batch.speed.dtype)
        if batch.tach is not None:
            changes["tach"] = [np.interp(np.asarray(tk, float), warped[i], t) for i, tk in enumerate(batch.tach)]
        return out, changes


@register_effect
class ShaftModulation(Effect):
    """Shaft eccentricity / misalignment: amplitude and phase modulation at shaft orders 1 and 2.

    ``y(t) = (1 + am1 cos(theta + phase) + am2 cos(2 theta + phase)) * x(t + tau(t))``
    with ``theta`` the input-shaft angle and ``tau`` a time shift chosen so that
    the mesh component (order z1 = mesh_hz / speed_hz of the metadata) carries a
    phase modulation of peak ``pm1`` rad at shaft order 1 and ``pm2`` rad at
    order 2.  AM of depth m gives sidebands at +-1 shaft order of m/2 relative
    to the mesh line; PM of index beta gives J1(beta)/J0(beta).

    Parameters
    ----------
    am1, am2 : float, default=0.1, 0.0
        Amplitude modulation depths at shaft orders 1 and 2.
    pm1, pm2 : float, default=0.0, 0.0
        Peak mesh-phase deviation in rad at shaft orders 1 and 2.
    phase : float, default=0.0
        Angle of the eccentricity relative to the shaft zero, in rad.
    """

    bounds = {
        "am1": (0.0, 1.0),
        "am2": (0.0, 1.0),
        "pm1": (0.0, np.pi),
        "pm2": (0.0, np.pi),
        "phase": (0.0, 2 * np.pi),
    }
    benchmark_ranges = {
        "am1": ((0.05, 0.1), (0.15, 0.25), (0.35, 0.5)),
        "am2": ((0.0, 0.05), (0.05, 0.1), (0.1, 0.2)),
        "pm1": ((0.05, 0.1), (0.15, 0.3), (0.4, 0.6)),
        "phase": ((0.0, 2 * np.pi),) * 3,
    }

    def __init__(self, am1: float = 0.1, am2: float = 0.0, pm1: float = 0.0, pm2: float = 0.0,
                 phase: float = 0.0) -> None:
        self.am1 = am1
        self.am2 = am2
        self.pm1 = pm1
        self.pm2 = pm2
        self.phase = phase

    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """The recording's shaft modulation relative to the simulation, by mesh demodulation.

        The first mesh harmonic of both batches is demodulated as in
        :meth:`ToothProfileErrors.guess` (steps 1-3: synchronous averages in
        the input-shaft angle, the band of orders ``z1 -+ z1/2`` shifted to
        order 0, the ratio ``R(theta)`` of the recording's common modulation
        to the simulation's).  Shaft orders 1 and 2 of ``|R| - 1`` are
        ``am1 exp(i phase)`` and ``am2 exp(i phase)``, those of ``angle R``
        are ``pm1 exp(i phase)`` and ``pm2 exp(i phase)``; the depths are
        their moduli and ``phase`` the angle of their sum.  The search over
        the box alone stopped in the basin of the phase half a turn away
        (strength 3: 0.58 of the gap removed); the guess starts it in the
        right one.

        Parameters
        ----------
        sim_batch : SignalBatch
            The simulation the effect is to be added to.
        real_batch : SignalBatch
            The recording; both need ``meta['z1']`` (or ``mesh_hz`` and
            ``speed_hz``), the same single z1.

        Returns
        -------
        dict
            ``am1``, ``am2``, ``pm1``, ``pm2`` and ``phase`` (floats clipped
            into ``bounds``, am1 + am2 at most 1); ``{}`` when the batches
            cannot be demodulated (see :meth:`ToothProfileErrors.guess`).
        """
        demodulated = demodulated_pair(sim_batch, real_batch, type(self).__name__, 1)
        if demodulated is None:
            return {}
        _, _, _, sim_bb, real_bb, groups = demodulated
        with np.errstate(all="ignore"):
            ratio = mesh_ratio(sim_bb, real_bb, groups, 1)[0][0]
            n = ratio.size
            am = 2 * np.fft.rfft(np.abs(ratio) - 1)[1:3] / n
            pm = 2 * np.fft.rfft(np.unwrap(np.angle(ratio)))[1:3] / n
        if not (np.all(np.isfinite(am)) and np.all(np.isfinite(pm))):
            return {}
        depths = np.abs(np.r_[am, pm])
        if depths[0] + depths[1] > 1.0:
            depths[:2] /= depths[0] + depths[1]
        out = {k: float(np.clip(v, *self.bounds[k])) for k, v in zip(("am1", "am2", "pm1", "pm2"), depths)}
        out["phase"] = float(np.mod(np.angle(np.sum(am) + np.sum(pm)), 2 * np.pi))
        return out

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        if self.am1 + self.am2 > 1.0:
            raise ParameterError(
                f"{name}: am1 + am2 must not exceed 1 (the envelope would change sign), "
                f"got {self.am1:g} + {self.am2:g}."
            )
        theta, _ = _shaft_angle(batch, name)
        out = x
        if self.pm1 > 0 or self.pm2 > 0:
            mesh = batch.meta["mesh_hz"].to_numpy(float) if "mesh_hz" in batch.meta.columns else None
            if mesh is None or not np.all(np.isfinite(mesh) & (mesh > 0)):
                raise ParameterError(f"{name}: phase modulation needs a positive, finite meta['mesh_hz'].")
            tau = (
                self.pm1 * np.cos(theta + self.phase) + self.pm2 * np.cos(2 * theta + self.phase)
            ) / (2 * np.pi * mesh[:, None])
            n = x.shape[-1]
            out = _cubic_resample(x, np.arange(n) + tau * float(batch.fs))
        env = 1 + self.am1 * np.cos(theta + self.phase) + self.am2 * np.cos(2 * theta + self.phase)
        return out * _per_signal(env, x)


@register_effect
class BearingTone(Effect):
    """A localised bearing defect: impulses at a shaft order exciting a resonance.

    Impulses fall at shaft angles ``2 pi k / order`` (with a random start and a
    random slip of ``jitter`` times the spacing), each ringing as a damped
    sinusoid at ``resonance_hz``.  The bearing component is scaled to an RMS of
    ``amplitude * rms(x)`` per signal.  Its envelope spectrum peaks at
    ``order`` (times the shaft speed).

    Parameters
    ----------
    order : float, default=3.57
        Defect frequency as an order of the input shaft (e.g. BPFO / f_shaft).
    resonance_hz : float, default=4000.0
        Frequency in Hz of the resonance the impacts excite (below fs/2).
    damping : float, default=0.05
        Damping ratio of that resonance.
    amplitude : float, default=0.3
        RMS of the bearing component relative to the signal RMS.
    jitter : float, default=0.01
        Standard deviation of the impulse slip, as a fraction of the spacing.
    """

    bounds = {
        "order": (0.5, 50.0),
        "resonance_hz": (10.0, 1e5),
        "damping": (0.005, 0.3),
        "amplitude": (0.0, 10.0),
        "jitter": (0.0, 0.2),
    }
    frequency_params = ("resonance_hz",)
    log_params = ("amplitude",)
    # the envelope line gives the defect order within about 0.1 %; a search over the box does not find a
    # basin that narrow (1 % off, the comb of the impacts sits in other order bands: a quarter of the gap stays)
    measured_params = ("order",)
    benchmark_ranges = {
        "order": ((3.0, 6.0),) * 3,
        "resonance_hz": ((2000.0, 5000.0),) * 3,
        "damping": ((0.03, 0.08),) * 3,
        "amplitude": ((0.1, 0.2), (0.3, 0.5), (0.8, 1.2)),
        "jitter": ((0.005, 0.02),) * 3,
    }

    def __init__(self, order: float = 3.57, resonance_hz: float = 4000.0, damping: float = 0.05, amplitude: float = 0.3,
                 jitter: float = 0.01) -> None:
        self.order = order
        self.resonance_hz = resonance_hz
        self.damping = damping
        self.amplitude = amplitude
        self.jitter = jitter

    @_fill_doc
    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """Defect order, resonance and amplitude as an engineer reads them off the recording.

        * ``order``: the envelope order line the recording has and the
          simulation lacks (:func:`_envelope_line`), searched from order 2.5
          (below it sit the shaft modulation's lines) to half an order below
          the mesh order; found even when it lies within a bin of a shaft
          harmonic.  It is a measurement (``measured_params``): the
          calibrator keeps it and fits the rest, because the gap of a
          bearing tone 1 % off its defect order is still a quarter of the
          whole (the impacts' comb of order harmonics lands in other bands).
        * ``resonance_hz``: the centre of the band whose power the
          recording modulates at that defect order more than the simulation
          does (:func:`_impact_band`, both sampling rates and speeds known).
        * ``amplitude``: from the share ``s`` of the recording's power in
          that excess, ``sqrt(s / (1 - s))`` (the bearing component's RMS
          relative to the rest).

        Each is left out when the data do not give it; ``{}`` when none.

        Parameters
        ----------
        %(guess_batches)s

        Returns
        -------
        dict
            ``{name: value}`` of the guessed parameters, or ``{}``.
        """
        out = {}
        try:
            z1 = float(np.median(tooth_count(sim_batch, type(self).__name__)))
        except ParameterError:
            z1 = None
        low, high = self.bounds["order"]
        if z1 is not None and max(low, 2.5) < min(high, z1 - 0.5):
            order = _envelope_line(sim_batch, real_batch, max(low, 2.5), min(high, z1 - 0.5))
            if order is not None:
                out["order"] = order
        band = None if "order" not in out else _impact_band(sim_batch, real_batch, out["order"],
                                                             *self.bounds["resonance_hz"])
        if band is not None:
            freq, share = band
            out["resonance_hz"] = freq
            amp = float(np.sqrt(share / (1.0 - share)))
            a_low, a_high = self.bounds["amplitude"]
            if amp > 0:
                out["amplitude"] = float(np.clip(amp, a_low, a_high))
        return out

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        theta, _ = _shaft_angle(batch, name)
        fs = float(batch.fs)
        _check_below_nyquist(name, "resonance_hz", self.resonance_hz, fs)
        n_sig = theta.shape[0]
        spacing = 2 * np.pi / self.order
        n_imp = int(np.ceil(theta[:, -1].max() / spacing)) + 2
        start = rng.uniform(0, spacing, size=(n_sig, 1))
        slip = rng.standard_normal((n_sig, n_imp)) * self.jitter * spacing
        angles = start + spacing * np.arange(n_imp)[None, :] + slip
        ring = _impact_ringing(
            x, theta, angles, np.ones_like(angles), self.resonance_hz, self.damping, self.amplitude, fs
        )
        return x + ring


@register_effect
class MainsInterference(Effect):
    """Electrical mains pick-up: a line at ``frequency`` Hz and its harmonics.

    Harmonic h has amplitude ``amplitude * harmonic_decay**(h - 1) * rms(x)``
    and a random phase per signal.

    Parameters
    ----------
    frequency : float, default=50.0
        Mains frequency in Hz (50 or 60 nominal).
    amplitude : float, default=0.1
        Peak amplitude of the fundamental relative to the signal RMS.
    n_harmonics : int, default=3
        Number of lines (the fundamental included).
    harmonic_decay : float, default=0.5
        Amplitude ratio between successive harmonics.
    """

    bounds = {"frequency": (40.0, 70.0), "amplitude": (0.0, 10.0), "n_harmonics": (1, 20), "harmonic_decay": (0.0, 1.0)}
    integer_params = ("n_harmonics",)
    frequency_params = ("frequency",)
    log_params = ("amplitude",)
    benchmark_ranges = {
        "frequency": ((49.5, 50.5),) * 3,
        "amplitude": ((0.05, 0.1), (0.2, 0.4), (0.8, 1.5)),
        "n_harmonics": ((1, 5),) * 3,
        "harmonic_decay": ((0.3, 0.7),) * 3,
    }

    def __init__(self, frequency: float = 50.0, amplitude: float = 0.1, n_harmonics: int = 3,
                 harmonic_decay: float = 0.5) -> None:
        self.frequency = frequency
        self.amplitude = amplitude
        self.n_harmonics = n_harmonics
        self.harmonic_decay = harmonic_decay

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        if batch.fs is None:
            raise ParameterError(
                f"{name} adds lines in Hz and needs the sampling rate, but the batch has fs=None. "
                "Give the batch its sampling rate in Hz (SignalBatch.fs)."
            )
        fs = float(batch.fs)
        t = np.arange(x.shape[-1]) / fs
        rms = _rms(x)
        out = x.copy()
        for h in range(1, int(self.n_harmonics) + 1):
            fh = h * self.frequency
            if fh >= fs / 2:
                break
            phi = rng.uniform(0, 2 * np.pi, size=x.shape[:-1] + (1,))
            out += self.amplitude * self.harmonic_decay ** (h - 1) * rms * np.cos(2 * np.pi * fh * t + phi)
        return out


@register_effect
class SensorBandLimit(Effect):
    """Sensor and acquisition chain: anti-alias low-pass, clipping, quantisation.

    In that order: a causal Butterworth low-pass of order ``filter_order`` at
    ``cutoff * fs / 2`` (skipped when ``cutoff == 1``), clipping at
    ``clip_level * max|x|`` per signal (the ADC range), and a uniform quantiser
    with ``2**bits`` levels spanning that range.

    Parameters
    ----------
    cutoff : float, default=0.8
        Low-pass cutoff as a fraction of the Nyquist frequency.
    clip_level : float, default=1.0
        Clipping level relative to the signal peak (1 = the range just fits).
    bits : int, default=16
        ADC resolution in bits.
    filter_order : int, default=8
        Order of the Butterworth anti-alias filter.
    """

    # bits from 6: a coarser quantiser adds what is indistinguishable from white noise (AdditiveNoise models
    # that), and no vibration acquisition chain has fewer effective bits
    bounds = {"cutoff": (0.01, 1.0), "clip_level": (0.01, 1.0), "bits": (6, 24), "filter_order": (1, 16)}
    integer_params = ("bits", "filter_order")
    measured_params = ("bits",)  # read off the grid of the recorded samples exactly (see guess)
    benchmark_ranges = {
        "cutoff": ((0.5, 0.6), (0.3, 0.4), (0.15, 0.25)),
        "clip_level": ((0.8, 0.95), (0.5, 0.7), (0.3, 0.45)),
        "bits": ((14, 16), (10, 12), (6, 8)),
    }

    def __init__(self, cutoff: float = 0.8, clip_level: float = 1.0, bits: int = 16, filter_order: int = 8) -> None:
        self.cutoff = cutoff
        self.clip_level = clip_level
        self.bits = bits
        self.filter_order = filter_order

    @_fill_doc
    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """The anti-alias cutoff, clip level and ADC bits, as the recording shows them.

        The cutoff where the recording's spectrum rolls off against the
        simulation's (:func:`_roll_off`; not where the rates are unknown or
        differ); the clip level where the recording's signals sit at their
        range on both sides, and the bits where their samples lie on the
        quantiser's grid (:func:`_clipped_and_quantised`; the bits are then
        measured, not fitted).  The search of the box alone ended 0.32 of the
        gap short on the benchmark's medium case (cutoff 0.39 of Nyquist);
        started at the roll-off it recovered cutoff, clip level and bits, but
        not at strength 3 (7 bits at a clip level of 0.45, the low-pass leaving
        the signal far inside the range), where quantisation noise fills the
        stop band.

        Parameters
        ----------
        %(guess_batches)s

        Returns
        -------
        dict
            Any of ``'cutoff'``, ``'clip_level'`` and ``'bits'``; ``{}`` when none is read.
        """
        out = {}
        cutoff = _roll_off(sim_batch, real_batch)
        if cutoff is not None:
            out["cutoff"] = float(max(cutoff, self.bounds["cutoff"][0]))
        clip_level, bits = _clipped_and_quantised(sim_batch, real_batch)
        if clip_level is not None:
            out["clip_level"] = float(np.clip(clip_level, *self.bounds["clip_level"]))
        if bits is not None and self.bounds["bits"][0] <= bits <= self.bounds["bits"][1]:
            out["bits"] = int(bits)
        return out

    def _apply(self, x, batch, rng):
        peak = np.max(np.abs(x), axis=-1, keepdims=True)
        y = x
        if self.cutoff < 1.0:
            sos = signal.butter(int(self.filter_order), self.cutoff, btype="low", output="sos")
            y = signal.sosfilt(sos, y, axis=-1)
        level = self.clip_level * peak
        safe = np.where(level > 0, level, 1.0)
        y = np.clip(y, -safe, safe)
        n_levels = 2 ** int(self.bits)
        step = 2 * safe / (n_levels - 1)
        q = np.clip(np.rint((y + safe) / step), 0, n_levels - 1)
        y = q * step - safe
        return np.where(level > 0, y, 0.0)


@register_effect
class ToothProfileErrors(Effect):
    """Random per-tooth manufacturing errors of the input gear (post-processing approximation).

    Each of the z1 teeth of the input gear (``meta['z1']``, else
    ``mesh_hz / speed_hz`` rounded) gets an amplitude error ``a_j`` and a
    timing (spacing) error ``tau_j`` in rad of mesh phase, drawn once per call
    (one gear: all signals with the same z1 share the errors).  Each set of z1
    errors is centred and scaled to an RMS of exactly ``amplitude_rms`` and
    ``spacing_rms``; amplitude errors below -0.9 are then raised to -0.9 (a
    tooth keeps at least 10 % of its amplitude, which matters only near the
    upper bound of ``amplitude_rms``).  Tooth ``j`` meshes over the tooth
    coordinate ``u = theta * z1 / (2 pi)`` in ``[j, j + 1)``, with ``theta`` the
    input-shaft angle; its errors sit at the centre ``u = j + 1/2`` and are
    interpolated between neighbouring tooth centres by a raised cosine
    (smooth, periodic over one revolution, never beyond the two teeth's
    values), giving ``a(theta)`` and ``tau(theta)``.  The output is

    ``y(t) = (1 + a(theta(t))) * x(t + tau(theta(t)) / (2 pi z1 f_shaft))``

    with ``f_shaft`` the mean shaft speed of the signal in Hz, so the mesh
    component is amplitude-modulated by ``a`` and its phase shifted by ``tau``
    (harmonic h of the mesh by ``h tau``).  ``a`` and ``tau`` are
    once-per-revolution patterns with energy at the shaft orders k = 1 .. z1,
    so the mesh harmonics get sidebands at every shaft order (not only 1 and 2,
    as with :class:`ShaftModulation`).  For small errors the sidebands around
    the mesh fundamental carry about ``0.75 * (amplitude_rms**2 + spacing_rms**2)``
    of its power (the raised-cosine patterns keep on average 3/4 of the mean
    square of the tooth errors) and the signal RMS is unchanged to first order
    (``a`` averages to exactly zero over a revolution).

    This only approximates profile errors on a finished signal: the exact
    version changes the transmission error inside the mesh, see the
    ``relief`` option and the fault options of
    :func:`gearpipe.simulate.generate_batch`.

    A real gear has one fixed error pattern: ``amplitude_errors`` and
    ``spacing_errors`` fix the *shape* of the pattern (one error per tooth,
    tooth 0 first, tooth 0 meshing from the signal start), which is centred
    and scaled to ``amplitude_rms`` / ``spacing_rms`` exactly as a random draw
    is, so the RMS values stay the scale a calibrator fits.  :meth:`guess`
    measures both patterns from a recording.

    Parameters
    ----------
    amplitude_rms : float, default=0.05
        RMS of the relative amplitude errors of the teeth.
    spacing_rms : float, default=0.05
        RMS of the timing (spacing) errors of the teeth, in rad of mesh phase
        (2 pi is one tooth pitch).
    amplitude_errors : sequence of float of length z1, optional
        Shape of the amplitude errors, tooth 0 first (any scale and offset:
        only the centred shape is used; all equal gives zero errors).  None
        (default): drawn at random at every ``apply``.  Not fitted (not in
        ``bounds``).
    spacing_errors : sequence of float of length z1, optional
        The same for the timing errors.
    """

    bounds = {"amplitude_rms": (0.0, 0.5), "spacing_rms": (0.0, 1.0)}
    benchmark_ranges = {
        "amplitude_rms": ((0.02, 0.05), (0.08, 0.15), (0.2, 0.3)),
        "spacing_rms": ((0.01, 0.03), (0.05, 0.1), (0.15, 0.25)),
    }

    def __init__(self, amplitude_rms: float = 0.05, spacing_rms: float = 0.05,
                 amplitude_errors: Sequence[float] | None = None,
                 spacing_errors: Sequence[float] | None = None) -> None:
        self.amplitude_rms = amplitude_rms
        self.spacing_rms = spacing_rms
        self.amplitude_errors = amplitude_errors
        self.spacing_errors = spacing_errors

    @staticmethod
    def _errors(rng, z1, rms, shape=None):
        """z1 per-tooth errors, centred and scaled to an RMS of ``rms``.

        Drawn from ``rng``, or of the given ``shape`` (float array of shape
        (z1,)); the draw is made either way, so fixing one pattern leaves the
        random draw of the other as it was.
        """
        e = rng.standard_normal(z1)
        if shape is not None:
            e = shape - shape.mean()
            ms = np.mean(e * e)
            return e * (rms / np.sqrt(ms)) if ms > 0 else np.zeros(z1)
        e -= e.mean()
        return e * (rms / np.sqrt(np.mean(e * e)))

    def _shape(self, key, z1):
        """The given pattern ``key`` as a float array of shape (z1,), or None when it is drawn."""
        value = getattr(self, key)
        if value is None:
            return None
        name = type(self).__name__
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{name}: {key!r} must be a sequence of numbers (one error per tooth) or None, got {value!r}."
            ) from None
        if arr.ndim != 1 or arr.size != z1:
            got = f"{arr.size} values" if arr.ndim == 1 else f"an array of shape {arr.shape}"
            raise ParameterError(
                f"{name}: {key!r} must hold one error per tooth of the input gear, z1 = {z1}, but has {got}; "
                f"give {z1} values (tooth 0 first) or None for a random draw."
            )
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"{name}: {key!r} must hold finite values, got {value!r}.")
        return arr

    @staticmethod
    def _interpolate(values, u):
        """Raised-cosine periodic interpolation of ``values`` (at u = j + 1/2) at tooth coordinates ``u``."""
        z1 = len(values)
        s = u - 0.5
        j = np.floor(s)
        w = (1 - np.cos(np.pi * (s - j))) / 2
        j = np.mod(j.astype(np.int64), z1)
        return values[j] * (1 - w) + values[np.mod(j + 1, z1)] * w

    # guess: at most this many mesh harmonics, and only those whose phase-modulation index h * spacing_rms
    # stays below this (rad): beyond it the band of +-z1/2 orders truncates the phase modulation and the
    # truncation leaks into the amplitude estimate (both found on benchmark-like simulations)
    _GUESS_HARMONICS = 5
    _GUESS_MAX_INDEX = 0.75

    def guess(self, sim_batch: SignalBatch, real_batch: SignalBatch) -> dict[str, Any]:
        """The recording's per-tooth errors relative to the simulation, by mesh-harmonic demodulation.

        McFadden's amplitude and phase demodulation of the meshing vibration
        [1]_, done on both batches and compared:

        1. every signal (channel 0) is resampled to the input-shaft angle at
           its nominal constant speed (:func:`~gearpipe.gap.gap_features`'s
           angle domain, ``S`` samples per revolution: the largest multiple of
           ``2 z1`` not above the input samples per revolution, so that tooth
           centres fall on samples) and averaged synchronously over its
           revolutions; the angle origin is the signal start, as in ``apply``;
        2. mesh harmonic h is band-passed in the order domain (orders
           ``h z1 -+ z1/2``, the edge bins at half weight) and shifted to order
           0: ``d_i(theta) = A_i(theta) exp(i phi_i(theta))``, whose mean is the
           mesh line ``m_i``;
        3. per (``meta['condition']``, ``meta['severity']``) group present on
           both sides (the columns each meta holds; all signals when none is
           shared) the common modulation ``M = sum conj(m_i) d_i / sum |m_i|**2``
           is taken on each side (signals keep their own mesh phase, which the
           simulator draws at random), and the ratio ``R = M_real / M_sim``
           gives the amplitude error ``|R| - 1`` and the timing error
           ``unwrap(angle R) / h``; groups are combined weighted by the
           smaller side's number of signals;
        4. the harmonics are combined with inverse-variance weights (variance
           from the scatter of the signals about ``M``; the timing estimate of
           harmonic h has ``h**2`` less), using harmonics 1 to
           ``min(5, 0.75 / spacing_rms)`` with ``spacing_rms`` estimated first
           from harmonics 1 and 2, and only those whose band lies below order
           ``0.4 S``;
        5. the errors are read at the tooth centres ``u = j + 1/2`` and
           corrected for the low-pass of the band and of the raised-cosine
           interpolation, ``sinc(2 k / z1) / (1 - 4 k**2 / z1**2)`` at shaft
           order k (1 at k = 0, 1/2 at z1/2), in the DFT over the teeth; then
           centred;
        6. the estimate is refined once: the simulation with the estimated
           errors is measured against the recording as in steps 1-5, and the
           residual pattern is added (amplitudes as ``(1 + a)(1 + r) - 1``,
           timings as ``tau + r``), which takes out what the demodulation
           gets wrong systematically (the band's truncation of a strong phase
           modulation, the interpolation's gain): the amplitude errors of
           the benchmark's strength 3 tooth errors correlate with the hidden
           ones at r = 0.9965 after it against 0.991 before, and the domain
           classifier's AUC excess removed at the hidden RMS values rises
           from 0.29 to 0.74 (a pattern that correlates at 0.99 with the
           recording's is a gear the classifier still tells apart).

        Parameters
        ----------
        sim_batch : SignalBatch
            The simulation the effect is to be added to (``fs`` and
            ``meta['speed_hz']``, or ``meta['samples_per_rev']``).
        real_batch : SignalBatch
            The recording; ``fs`` may be None when ``meta['samples_per_rev']``
            is given.  Both need ``meta['z1']`` (or ``mesh_hz`` and
            ``speed_hz``), the same single z1.

        Returns
        -------
        dict
            ``'amplitude_errors'`` (tuple of z1 floats, relative amplitude),
            ``'spacing_errors'`` (tuple of z1 floats, rad of mesh phase), both
            tooth 0 first and centred, and their RMS values
            ``'amplitude_rms'``, ``'spacing_rms'`` (floats clipped into
            ``bounds``).  ``{}`` when z1 or the samples per revolution cannot
            be found, the batches disagree on z1, the signals are too short
            (the angle domain needs 2 whole revolutions after its margin,
            about 3 revolutions of signal), the angle resolution cannot hold
            the first mesh harmonic's band, or the mesh line is absent.

        Notes
        -----
        On 12 signals of about 6 revolutions a side (``model='1dof'``, two
        classes), with errors of RMS 0.1 and 0.08 rad, the guessed patterns
        correlate with the true ones at r = 0.98 to 0.995 (amplitude) and
        0.999 (timing); the RMS values lie within 15 % (amplitude, biased up
        by the scatter, about 0.013 on a recording without errors) and 3 %
        (timing).  Timing errors of 0.5 rad or more leak into the amplitude
        estimate (only harmonic 1 is usable and its phase modulation spreads
        beyond the band).  The recordings must share the angle origin of the
        pattern (a gear whose record starts at another tooth in every signal
        averages out); the simulation need not (its mesh phase is taken out
        per signal).

        References
        ----------
        .. [1] McFadden, P. D. (1986). Detecting fatigue cracks in gears by
           amplitude and phase demodulation of the meshing vibration. Journal of
           Vibration, Acoustics, Stress, and Reliability in Design, 108(2), 165-170.
        """
        demodulated = demodulated_pair(sim_batch, real_batch, type(self).__name__, self._GUESS_HARMONICS)
        if demodulated is None:
            return {}
        z1, spr, n_max, sim_bb, real_bb, groups = demodulated
        first = self._measured_patterns(sim_bb, real_bb, groups, z1, n_max)
        if first is None:
            return {}
        amp, tau = first
        # step 6: the residual pattern of the simulation with the first estimate, added to it
        try:
            estimate = type(self)(amplitude_rms=float(np.sqrt(np.mean(amp * amp))),
                                  spacing_rms=float(np.sqrt(np.mean(tau * tau))),
                                  amplitude_errors=tuple(amp), spacing_errors=tuple(tau))
            sim_bb1 = mesh_baseband(estimate.apply(sim_batch, random_state=0), z1, spr, n_max)
            residual = self._measured_patterns(sim_bb1, real_bb, groups, z1, n_max)
        except (ParameterError, ValueError, TypeError):  # e.g. timing errors the effect refuses: keep step 5's
            residual = None
        if residual is not None:
            amp = (1 + np.maximum(amp - amp.mean(), -0.9)) * (1 + residual[0]) - 1
            amp, tau = amp - amp.mean(), tau + residual[1] - np.mean(tau + residual[1])
        (a_low, a_high), (s_low, s_high) = self.bounds["amplitude_rms"], self.bounds["spacing_rms"]
        return {
            "amplitude_errors": tuple(float(v) for v in amp),
            "spacing_errors": tuple(float(v) for v in tau),
            "amplitude_rms": float(np.clip(np.sqrt(np.mean(amp * amp)), a_low, a_high)),
            "spacing_rms": float(np.clip(np.sqrt(np.mean(tau * tau)), s_low, s_high)),
        }

    def _measured_patterns(self, sim_bb, real_bb, groups, z1, n_max):
        """Steps 3-5 of ``guess``: the per-tooth (amplitude, timing) patterns without runout, or None if not finite."""
        with np.errstate(all="ignore"):
            _, tau = self._tooth_patterns(sim_bb, real_bb, groups, z1, min(2, n_max))
            tau_rms = np.sqrt(np.mean(tau * tau))
            if not np.isfinite(tau_rms):
                return None
            n_harm = int(np.clip(np.floor(self._GUESS_MAX_INDEX / max(tau_rms, 1e-12)), 1, n_max))
            amp, tau = self._tooth_patterns(sim_bb, real_bb, groups, z1, n_harm)
        if not (np.all(np.isfinite(amp)) and np.all(np.isfinite(tau))):
            return None
        return self._without_runout(amp), self._without_runout(tau)

    @staticmethod
    def _without_runout(values, orders=(1, 2), factor=10.0):
        """The per-tooth pattern without shaft orders 1 and 2 where they stand out of it.

        Eccentricity and misalignment (:class:`ShaftModulation`) modulate the
        mesh once and twice per revolution: a measured pattern whose power at
        those orders exceeds ``factor`` times the median power of the higher
        orders is runout, not random tooth errors (a random pattern spreads its
        power evenly over the orders: it exceeds 10 times the median with a
        chance of about 0.1 % per order), and those orders are removed.
        """
        z1 = len(values)
        spec = np.fft.rfft(values)
        power = np.abs(spec) ** 2
        rest = power[max(orders) + 1: z1 // 2]
        if rest.size == 0:
            return values
        for k in orders:
            if power[k] > factor * np.median(rest):
                spec[k] = 0.0
        return np.fft.irfft(spec, n=z1)

    def _tooth_patterns(self, sim_bb, real_bb, groups, z1, n_harmonics):
        """Per-tooth amplitude and timing errors, float arrays of shape (z1,), centred (steps 3-5 of ``guess``)."""
        ratio, var = mesh_ratio(sim_bb, real_bb, groups, n_harmonics)
        h = np.arange(1, n_harmonics + 1)
        amp = np.abs(ratio) - 1
        tau = np.unwrap(np.angle(ratio), axis=-1) / h[:, None]
        amp = np.sum(amp / var[:, None], axis=0) / np.sum(1 / var)
        tau = np.sum(tau * (h**2 / var)[:, None], axis=0) / np.sum(h**2 / var)
        spr = amp.size
        centres = (2 * np.arange(z1) + 1) * (spr // (2 * z1))
        k = np.abs(np.fft.fftfreq(z1, 1 / z1)) / z1  # shaft order / z1 of each DFT bin over the teeth
        gain = np.where(np.isclose(k, 0.5), 0.5, np.sinc(2 * k) / np.where(np.isclose(k, 0.5), 1.0, 1 - 4 * k**2))
        out = []
        for pattern in (amp[centres], tau[centres]):
            pattern = np.real(np.fft.ifft(np.fft.fft(pattern) / gain))
            out.append(pattern - pattern.mean())
        return tuple(out)

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        theta, speed = _shaft_angle(batch, name)
        z = tooth_count(batch, name)
        fs = float(batch.fs)
        n = x.shape[-1]
        a = np.zeros(theta.shape)
        tau = np.zeros(theta.shape)
        for z1 in np.unique(z):
            z1 = int(z1)
            amp_err = np.maximum(self._errors(rng, z1, self.amplitude_rms, self._shape("amplitude_errors", z1)),
                                 -0.9)
            time_err = self._errors(rng, z1, self.spacing_rms, self._shape("spacing_errors", z1))
            rows = z == z1
            u = theta[rows] * z1 / (2 * np.pi)
            a[rows] = self._interpolate(amp_err, u)
            tau[rows] = self._interpolate(time_err, u)
        out = x
        if self.spacing_rms > 0:
            pos = np.arange(n) + tau / (2 * np.pi * z[:, None] * speed[:, None]) * fs
            if np.any(np.diff(pos, axis=1) <= 0.05):
                raise ParameterError(
                    f"{name}: spacing_rms={self.spacing_rms:g} rad makes the timing errors change faster "
                    "than the teeth turn (time would run backwards); lower spacing_rms."
                )
            out = _cubic_resample(x, pos)
        if self.amplitude_rms > 0:
            out = out * _per_signal(1 + a, x)
        return out


@register_effect
class BacklashRattle(Effect):
    """Backlash / tooth separation at light load: rattle impacts at tooth engagement (approximation).

    Impacts fall at the tooth engagements, shaft angles ``2 pi k / z1`` (z1 from
    ``meta['z1']``, else ``mesh_hz / speed_hz`` rounded), each with probability
    ``rate``, a random slip of ``jitter`` times the tooth spacing and a
    lognormal strength (``exp(N(0, amplitude_spread**2))``), drawn per signal.
    Each impact rings as a damped sinusoid at ``resonance_hz`` (as in
    :class:`BearingTone`) and the rattle component is scaled to an RMS of
    ``amplitude * rms(x)`` per signal, so ``rate`` changes how the energy is
    spread over the engagements, not its total.  Its envelope spectrum peaks at
    the mesh order z1 (times the shaft speed) and its harmonics.

    This only approximates backlash on a finished signal: the exact version
    (contact loss in the mesh, with its nonlinear dynamics) is the ``backlash``
    option of :func:`gearpipe.simulate.generate_batch`.

    Parameters
    ----------
    amplitude : float, default=0.3
        RMS of the rattle component relative to the signal RMS.
    rate : float, default=0.5
        Probability that a given tooth engagement rattles.
    amplitude_spread : float, default=0.5
        Standard deviation of the log impact strength (0: all impacts equal).
    resonance_hz : float, default=3000.0
        Frequency in Hz of the resonance the impacts excite (below fs/2).
    damping : float, default=0.05
        Damping ratio of that resonance.
    jitter : float, default=0.02
        Standard deviation of the impact slip, as a fraction of the tooth spacing.
    """

    bounds = {
        "amplitude": (0.0, 10.0),
        "rate": (0.01, 1.0),
        "amplitude_spread": (0.0, 2.0),
        "resonance_hz": (10.0, 1e5),
        "damping": (0.005, 0.3),
        "jitter": (0.0, 0.2),
    }
    frequency_params = ("resonance_hz",)
    log_params = ("amplitude",)
    benchmark_ranges = {
        "amplitude": ((0.1, 0.2), (0.3, 0.5), (0.8, 1.2)),
        "rate": ((0.2, 1.0),) * 3,
        "amplitude_spread": ((0.3, 0.8),) * 3,
        "resonance_hz": ((2000.0, 5000.0),) * 3,
        "damping": ((0.03, 0.08),) * 3,
    }

    def __init__(self, amplitude: float = 0.3, rate: float = 0.5, amplitude_spread: float = 0.5,
                 resonance_hz: float = 3000.0, damping: float = 0.05, jitter: float = 0.02) -> None:
        self.amplitude = amplitude
        self.rate = rate
        self.amplitude_spread = amplitude_spread
        self.resonance_hz = resonance_hz
        self.damping = damping
        self.jitter = jitter

    def _apply(self, x, batch, rng):
        name = type(self).__name__
        theta, _ = _shaft_angle(batch, name)
        z = tooth_count(batch, name)
        fs = float(batch.fs)
        _check_below_nyquist(name, "resonance_hz", self.resonance_hz, fs)
        n_sig = theta.shape[0]
        spacing = 2 * np.pi / z[:, None]
        n_imp = int(np.ceil((theta[:, -1] / spacing[:, 0]).max())) + 2
        strength = rng.lognormal(0.0, self.amplitude_spread, size=(n_sig, n_imp))
        rattles = rng.random((n_sig, n_imp)) < self.rate
        slip = rng.standard_normal((n_sig, n_imp)) * self.jitter * spacing
        angles = spacing * np.arange(n_imp)[None, :] + slip
        ring = _impact_ringing(
            x, theta, angles, strength * rattles, self.resonance_hz, self.damping, self.amplitude, fs
        )
        return x + ring
