"""The search space of an effect's parameters: the unit box the calibrator moves in.

Every fitted number of an effect is one coordinate ``u`` in ``[0, 1]``:

* linear, ``low + u (high - low)``, for most parameters;
* logarithmic, ``low (high / low)**u``, when ``low > 0`` and the bounds span a
  factor of :data:`LOG_SPAN` or more (frequencies from 10 Hz to 100 kHz, a
  gain from 0.01 to 10): a linear map would spend almost the whole box on the
  top decade;
* logarithmic from ``high * 1e-4`` for parameters the effect lists in its
  optional ``log_params`` whose lower bound is 0 (amplitudes and gains: the
  bottom of the box is then effectively "off", and every decade above gets
  an equal share);
* integer (``integer_params``): the linear map over ``[low - 0.5, high + 0.5]``
  rounded, so every integer gets an equal share of the box;
* a sequence-valued parameter (several resonances of ``TransmissionPath``)
  contributes one coordinate per element, named ``frequency[0]``, ...;
* parameters listed in the effect's optional ``frequency_params`` are capped
  at :data:`NYQUIST_SHARE` times the sampling rate.
"""
from __future__ import annotations

import numbers
from typing import NamedTuple
from collections.abc import Sequence

import numpy as np

from .._validation import ParameterError, check_option
from ._effects import Effect

__all__ = ["Coordinate", "param_space", "to_params", "LOG_SPAN", "LOG_FLOOR", "NYQUIST_SHARE"]

LOG_SPAN = 100.0
LOG_FLOOR = 1e-4  # lowest value of a log_params coordinate whose bound is 0, relative to the upper bound
NYQUIST_SHARE = 0.45


class Coordinate(NamedTuple):
    """One fitted number: parameter ``name`` (element ``index`` of a sequence, or None)."""

    name: str
    index: int | None
    low: float
    high: float
    log: bool
    integer: bool

    @property
    def label(self):
        return self.name if self.index is None else f"{self.name}[{self.index}]"

    def value(self, u):
        u = float(np.clip(u, 0.0, 1.0))
        if self.integer:
            return int(np.clip(np.rint(self.low - 0.5 + u * (self.high - self.low + 1.0)), self.low, self.high))
        if self.log:
            return float(self.low * (self.high / self.low) ** u)
        return float(self.low + u * (self.high - self.low))

    def position(self, value):
        """Inverse of :meth:`value` (the box position of a parameter value)."""
        value = float(np.clip(value, self.low, self.high))
        if self.integer:
            return (value - self.low + 0.5) / (self.high - self.low + 1.0)
        if self.log:
            return float(np.log(value / self.low) / np.log(self.high / self.low))
        return (value - self.low) / (self.high - self.low) if self.high > self.low else 0.5


def _is_real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def param_space(effect: Effect, params: str | Sequence[str] | None = None, *,
                fs: float | None = None) -> list[Coordinate]:
    """The coordinates of an effect's fitted parameters.

    Parameters
    ----------
    effect : Effect
        The candidate; its current values fix the length of sequence parameters.
    params : str or sequence of str, optional
        Parameter names to fit; by default the effect's ``fit_params`` when
        it declares them, else every parameter in ``bounds``.
    fs : float, optional
        Sampling rate in Hz of the batch the effect will be applied to; caps
        the ``frequency_params``.

    Returns
    -------
    list of Coordinate

    Raises
    ------
    ParameterError
        If ``params`` names a parameter not in ``bounds``, a value is neither
        a real number nor a sequence of them, or a frequency's lower bound
        lies above the cap.
    """
    cls = type(effect)
    bounds = cls.bounds
    current = effect.get_params()
    if params is None:
        names = list(getattr(cls, "fit_params", None) or bounds)
    else:
        names = [params] if isinstance(params, str) else list(params)
        for k in names:
            check_option("params", k, list(bounds))
    freq = set(getattr(cls, "frequency_params", ()))
    space = []
    for k in names:
        low, high = float(bounds[k][0]), float(bounds[k][1])
        if k in freq and fs is not None:
            cap = NYQUIST_SHARE * float(fs)
            if cap <= low:
                raise ParameterError(
                    f"{cls.__name__}: {k!r} must lie above {low:g} Hz, but {NYQUIST_SHARE:g} fs = {cap:g} Hz "
                    "at this sampling rate; the effect cannot be fitted to this batch."
                )
            high = min(high, cap)
        integer = k in cls.integer_params
        if k in getattr(cls, "log_params", ()) and low == 0 and high > 0:
            low = high * LOG_FLOOR
        log = (not integer) and low > 0 and high / low >= LOG_SPAN
        value = current[k]
        if _is_real(value):
            space.append(Coordinate(k, None, low, high, log, integer))
        elif isinstance(value, (list, tuple, np.ndarray)) and len(value) and all(_is_real(v) for v in value):
            space += [Coordinate(k, i, low, high, log, integer) for i in range(len(value))]
        else:
            raise ParameterError(
                f"{cls.__name__}: {k!r} holds {value!r}; only real numbers or sequences of them can be fitted."
            )
    return space


def to_params(space, u):
    """Parameter values (for ``set_params``) at box position ``u`` of shape (len(space),)."""
    out = {}
    for c, ui in zip(space, np.asarray(u, dtype=float)):
        v = c.value(ui)
        if c.index is None:
            out[c.name] = v
        else:
            out.setdefault(c.name, []).append(v)
    return out
