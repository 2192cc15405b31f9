"""Shared validation helpers: validate once, at the public entry point.

Every helper raises (never asserts) and names the parameter, the allowed
values or range, and the value received.
"""
from __future__ import annotations

import difflib
import numbers

import numpy as np

__all__ = [
    "GearpipeError",
    "ParameterError",
    "DataFormatError",
    "OutputError",
    "as_signal",
    "check_option",
    "check_keys",
    "validate_type",
    "ensure_int",
    "check_range",
    "check_finite_scalar",
    "check_fs",
    "umask_mode",
]


class GearpipeError(Exception):
    """Base class of the errors raised by gearpipe."""


class ParameterError(GearpipeError, ValueError):
    """A parameter has a value outside what is allowed."""


class DataFormatError(GearpipeError, ValueError):
    """A file or dataset on disk does not follow the expected format."""


class OutputError(GearpipeError, OSError):
    """An output location cannot be written (not a folder, no permission, a read-only file system)."""


def _suggest(value, options):
    close = difflib.get_close_matches(str(value), [str(o) for o in options], n=1)
    return f" Did you mean {close[0]!r}?" if close else ""


def check_option(name, value, allowed):
    """Raise ParameterError unless ``value`` is one of ``allowed``."""
    allowed = list(allowed)
    if value not in allowed:
        listed = ", ".join(repr(a) for a in allowed[:-1])
        listed = f"{listed} and {allowed[-1]!r}" if len(allowed) > 1 else repr(allowed[0])
        raise ParameterError(
            f"Invalid value for the {name!r} parameter. Allowed values are {listed}, "
            f"but got {value!r} instead.{_suggest(value, allowed)}"
        )
    return value


def check_keys(name, spec, allowed):
    """Raise ParameterError unless ``spec`` is a dict whose keys are all in ``allowed`` (a misspelt option never passes)."""
    if not isinstance(spec, dict):
        raise ParameterError(f"{name!r} must be None or a dict with keys {list(allowed)}, got {spec!r}.")
    unknown = sorted(set(spec) - set(allowed))
    if unknown:
        raise ParameterError(f"Unknown {name!r} key(s) {unknown}; allowed are {list(allowed)}.")
    return spec


def validate_type(name, value, types, type_name=None):
    """Raise TypeError unless ``value`` is an instance of ``types``."""
    if not isinstance(value, types):
        type_name = type_name or (
            " or ".join(t.__name__ for t in types) if isinstance(types, tuple) else types.__name__
        )
        raise TypeError(f"{name!r} must be an instance of {type_name}, got {type(value).__name__} instead.")
    return value


def ensure_int(name, value, *, minimum=None):
    """Return ``value`` as int; raise TypeError for non-integers."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name!r} must be an integer, got {value!r} ({type(value).__name__}).")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name!r} must be at least {minimum}, got {value}.")
    return value


def check_finite_scalar(name, value):
    """Return ``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name!r} must be a real number, got {value!r} ({type(value).__name__}).")
    value = float(value)
    if not np.isfinite(value):
        raise ParameterError(f"{name!r} must be finite, got {value}.")
    return value


def check_range(name, value, low=None, high=None, *, low_inclusive=True, high_inclusive=True, unit=""):
    """Return ``value`` as float after checking it is finite and within [low, high]."""
    value = check_finite_scalar(name, value)
    unit = f" {unit}" if unit else ""
    bad_low = low is not None and (value < low if low_inclusive else value <= low)
    bad_high = high is not None and (value > high if high_inclusive else value >= high)
    if bad_low or bad_high:
        lb = "[" if low_inclusive else "("
        hb = "]" if high_inclusive else ")"
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ParameterError(
            f"{name!r} must lie in {lb}{lo}, {hi}{hb}{unit}, got {value:g}{unit}."
        )
    return value


def check_fs(fs, *, name="fs", required=True):
    """Validate a sampling rate in Hz; ``None`` is allowed when not required."""
    if fs is None:
        if required:
            raise ParameterError(
                f"{name!r} (sampling rate in Hz) is required for this step but is unknown (None). "
                "Pass it explicitly, or work in the order domain."
            )
        return None
    return check_range(name, fs, 0.0, None, low_inclusive=False, unit="Hz")


def check_finite_rows(x, signal_ids, remedy):
    """Raise a ParameterError naming the first signal (row of ``x``, any trailing axes) holding NaN or inf."""
    finite = np.isfinite(x).reshape(len(x), -1).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise ParameterError(f"Signal {signal_ids[bad]!r} holds non-finite values (NaN or inf); {remedy}")


def as_signal(x, name="x", *, min_samples=2, dtype=None):
    """Return ``x`` as a floating ndarray of shape (..., n_times), all finite.

    Raises
    ------
    ParameterError
        If ``x`` is empty, shorter than ``min_samples`` along the last axis,
        or holds NaN or inf.
    """
    arr = np.asarray(x)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name!r} must be a numeric array, got dtype {arr.dtype}.")
    if not np.issubdtype(arr.dtype, np.floating):
        arr = arr.astype(np.float64)
    if dtype is not None:
        arr = arr.astype(dtype, copy=False)
    if arr.ndim == 0:
        raise ParameterError(f"{name!r} must be at least 1-D of shape (..., n_times), got a scalar.")
    if arr.shape[-1] < min_samples:
        raise ParameterError(
            f"{name!r} is too short: {arr.shape[-1]} samples along the last axis, "
            f"at least {min_samples} needed."
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(
            f"{name!r} holds non-finite values (NaN or inf), first at index {tuple(int(i) for i in bad)}."
        )
    return arr


def umask_mode(*, directory=False):
    """The permission bits a new file (or directory) gets under the current umask (0o644/0o755 for 022).

    ``tempfile.mkstemp`` and ``mkdtemp`` create private entries (0o600, 0o700)
    whatever the umask; outputs renamed from them into place are chmod-ed to
    this, so colleagues on a shared machine can read them as with any file.
    """
    import os

    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask
