"""Operating-condition profiles over time: shaft speed (Hz) and load torque (N m).

A profile gives its value, its time integral and its time derivative at
any times, so that the shaft angle 2 pi * integral(speed) and the angular
acceleration enter the dynamics exactly.
"""
from __future__ import annotations

import abc
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, check_finite_scalar

__all__ = ["Constant", "Ramp", "SineRipple", "Tabulated", "profile_from_dict"]


class _Profile(abc.ABC):
    """What every profile does; a profile's own methods take these docstrings."""

    kind = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name, method in vars(cls).items():  # one description of the contract, not four copies
            base = getattr(_Profile, name, None)
            if callable(method) and not method.__doc__ and base is not None and base.__doc__:
                method.__doc__ = base.__doc__

    @abc.abstractmethod
    def value(self, t):
        """Value at times ``t``.

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        ndarray of the shape of ``t``
            Speed in Hz or load in N m.
        """

    @abc.abstractmethod
    def integral(self, t):
        """Time integral from 0 to ``t`` (for a speed, the shaft angle in revolutions).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        ndarray of the shape of ``t``
            Integral of the value over [0, t].
        """

    @abc.abstractmethod
    def derivative(self, t):
        """Time derivative at ``t`` (for a speed, the angular acceleration in Hz/s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        ndarray of the shape of ``t``
            Rate of change of the value per second.
        """

    @abc.abstractmethod
    def scaled(self, factor):
        """The same profile with its values multiplied by ``factor``.

        Parameters
        ----------
        factor : float
            Scale factor (times are not scaled).

        Returns
        -------
        profile
            A new profile of the same kind.
        """

    @abc.abstractmethod
    def label(self):
        """A short text naming the profile, used in condition names (``'30'``, ``'ramp20-40'``).

        Returns
        -------
        str
            The label.
        """

    def to_dict(self):
        """The profile as ``{'kind': ..., **parameters}`` (the input of :func:`profile_from_dict`).

        Returns
        -------
        dict
            JSON-serialisable description.
        """
        d = {"kind": self.kind}
        d.update({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()})
        return d

    def average(self, duration):
        """Time average over [0, duration]."""
        return float(self.integral(np.array([duration]))[0] / duration)

    def check_positive(self, name, duration, n=2049):
        """Raise unless the profile is > 0 over [0, duration]."""
        t = np.linspace(0.0, duration, n)
        v = self.value(t)
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{name} profile {self.to_dict()} gives non-finite values.")
        if v.min() <= 0:
            raise ParameterError(
                f"{name} must stay > 0 over the signal, but the profile {self.to_dict()} reaches "
                f"{v.min():g} at t = {t[np.argmin(v)]:.4g} s."
            )
        return self


@dataclass(frozen=True)
class Constant(_Profile):
    """A constant value.

    Parameters
    ----------
    level : float
        The value (speed in Hz or load in N m).
    """

    level: float

    kind = "constant"

    def __post_init__(self):
        check_finite_scalar("level", self.level)

    def scaled(self, factor: float) -> Constant:
        return Constant(self.level * factor)

    def label(self) -> str:
        return f"{self.level:g}"

    def value(self, t: ArrayLike) -> np.ndarray:
        return np.full(np.shape(t), float(self.level))

    def integral(self, t: ArrayLike) -> np.ndarray:
        return self.level * np.asarray(t, float)

    def derivative(self, t: ArrayLike) -> np.ndarray:
        return np.zeros(np.shape(t))


@dataclass(frozen=True)
class Ramp(_Profile):
    """Linear change from ``start`` to ``end`` over [t_start, t_end], constant outside.

    A run-up has end > start, a coast-down end < start.

    Parameters
    ----------
    start : float
        Value up to ``t_start``.
    end : float
        Value from ``t_end`` on.
    t_end : float
        End of the ramp in s.
    t_start : float, default=0
        Start of the ramp in s.
    """

    start: float
    end: float
    t_end: float
    t_start: float = 0.0

    kind = "ramp"

    def __post_init__(self):
        for n in ("start", "end", "t_end", "t_start"):
            check_finite_scalar(n, getattr(self, n))
        if self.t_end <= self.t_start:
            raise ParameterError(f"Ramp needs t_end > t_start, got t_start={self.t_start}, t_end={self.t_end}.")

    def scaled(self, factor: float) -> Ramp:
        return Ramp(self.start * factor, self.end * factor, self.t_end, self.t_start)

    def label(self) -> str:
        return f"ramp{self.start:g}-{self.end:g}"

    @property
    def _rate(self):
        return (self.end - self.start) / (self.t_end - self.t_start)

    def value(self, t: ArrayLike) -> np.ndarray:
        tc = np.clip(np.asarray(t, float), self.t_start, self.t_end)
        return self.start + self._rate * (tc - self.t_start)

    def integral(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        tc = np.clip(t, self.t_start, self.t_end)
        before = self.start * np.minimum(t, self.t_start)
        during = self.start * (tc - self.t_start) + 0.5 * self._rate * (tc - self.t_start) ** 2
        after = self.end * np.maximum(t - self.t_end, 0.0)
        return before + during + after

    def derivative(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        return np.where((t >= self.t_start) & (t < self.t_end), self._rate, 0.0)


@dataclass(frozen=True)
class SineRipple(_Profile):
    """A sinusoidal ripple: mean + amplitude * sin(2 pi frequency t + phase).

    Parameters
    ----------
    mean : float
        Mean value.
    amplitude : float
        Ripple amplitude, in the unit of the value.
    frequency : float
        Ripple frequency in Hz (> 0).
    phase : float, default=0
        Phase at t = 0 in rad.
    """

    mean: float
    amplitude: float
    frequency: float
    phase: float = 0.0

    kind = "sine"

    def __post_init__(self):
        for n in ("mean", "amplitude", "frequency", "phase"):
            check_finite_scalar(n, getattr(self, n))
        if self.frequency <= 0:
            raise ParameterError(f"SineRipple frequency must be > 0 Hz, got {self.frequency}.")

    def scaled(self, factor: float) -> SineRipple:
        return SineRipple(self.mean * factor, self.amplitude * factor, self.frequency, self.phase)

    def label(self) -> str:
        return f"{self.mean:g}ripple{self.amplitude:g}at{self.frequency:g}"

    def value(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        return self.mean + self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def integral(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        w = 2 * np.pi * self.frequency
        return self.mean * t - self.amplitude / w * (np.cos(w * t + self.phase) - np.cos(self.phase))

    def derivative(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        w = 2 * np.pi * self.frequency
        return self.amplitude * w * np.cos(w * t + self.phase)


@dataclass(frozen=True, eq=False)
class Tabulated(_Profile):
    """A user array: values at increasing times, linear in between, held at the ends.

    Parameters
    ----------
    times : array_like of shape (n_knots,)
        Strictly increasing times in s.
    values : array_like of shape (n_knots,)
        Value at each time.
    """

    times: np.ndarray
    values: np.ndarray

    kind = "tabulated"

    def __post_init__(self):
        t = as_signal(self.times, "times").astype(float)
        v = as_signal(self.values, "values").astype(float)
        if t.ndim != 1 or v.shape != t.shape:
            raise ParameterError(f"times and values must be 1-D of equal length, got {t.shape} and {v.shape}.")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("times of a tabulated profile must increase strictly.")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)
        # exact integral of the piecewise-linear curve at the knots
        seg = 0.5 * (v[1:] + v[:-1]) * np.diff(t)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def scaled(self, factor: float) -> Tabulated:
        return Tabulated(self.times, self.values * factor)

    def label(self) -> str:
        return f"table{self.values.mean():.3g}"

    def value(self, t: ArrayLike) -> np.ndarray:
        return np.interp(np.asarray(t, float), self.times, self.values)

    def _antiderivative(self, t):
        """Integral from the first knot, the curve held constant outside the knots."""
        tk, vk = self.times, self.values
        tc = np.clip(t, tk[0], tk[-1])
        i = np.clip(np.searchsorted(tk, tc, side="right") - 1, 0, len(tk) - 2)
        dt = tc - tk[i]
        slope = (vk[i + 1] - vk[i]) / (tk[i + 1] - tk[i])
        inside = self._cum[i] + vk[i] * dt + 0.5 * slope * dt**2
        return inside + vk[0] * np.minimum(t - tk[0], 0) + vk[-1] * np.maximum(t - tk[-1], 0)

    def integral(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        return self._antiderivative(t) - self._antiderivative(np.zeros(1))[0]

    def derivative(self, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        tk, vk = self.times, self.values
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
        slope = (vk[i + 1] - vk[i]) / (tk[i + 1] - tk[i])
        return np.where((t >= tk[0]) & (t < tk[-1]), slope, 0.0)


_KINDS = {"constant": Constant, "ramp": Ramp, "sine": SineRipple, "tabulated": Tabulated}


def profile_from_dict(
    d: dict[str, Any] | float | Constant | Ramp | SineRipple | Tabulated,
) -> Constant | Ramp | SineRipple | Tabulated:
    """Build a profile from ``{'kind': ..., **params}`` (the inverse of ``to_dict``).

    Parameters
    ----------
    d : dict, float or profile
        A profile's ``to_dict()``; a number is a :class:`Constant`; a profile is returned as is.

    Returns
    -------
    profile
        :class:`Constant`, :class:`Ramp`, :class:`SineRipple` or :class:`Tabulated`.
    """
    if isinstance(d, _Profile):
        return d
    if isinstance(d, (int, float)) and not isinstance(d, bool):
        return Constant(float(d))
    if not isinstance(d, dict) or "kind" not in d:
        raise ParameterError(f"A profile must be a number or a dict with a 'kind' among {sorted(_KINDS)}, got {d!r}.")
    d = dict(d)
    kind = d.pop("kind")
    if kind not in _KINDS:
        raise ParameterError(f"Unknown profile kind {kind!r}; allowed are {sorted(_KINDS)}.")
    try:
        return _KINDS[kind](**d)
    except TypeError as err:
        raise ParameterError(f"Bad parameters for a {kind!r} profile: {err}.") from None
