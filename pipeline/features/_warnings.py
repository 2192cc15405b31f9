"""Warnings of the features stage, attributed to the user's line of code."""
from __future__ import annotations

import inspect
import os
import warnings

__all__ = ["OutOfRangeWarning", "warn_external"]


class OutOfRangeWarning(UserWarning):
    """New data fall outside the range a scaler was fitted on."""


def _skip_dirs():
    import sklearn

    import gearpipe

    return (
        os.path.dirname(os.path.abspath(gearpipe.__file__)) + os.sep,
        os.path.dirname(os.path.abspath(sklearn.__file__)) + os.sep,
    )


def _find_stack_level():
    """Stack level of the first frame outside gearpipe and scikit-learn.

    ``stacklevel=2`` would point into scikit-learn's ``set_output`` or
    ``Pipeline`` wrappers whenever the estimator is called through them; this
    points at the user's line instead (as ``pandas.util._exceptions.find_stack_level``).
    """
    skip = _skip_dirs()
    frame = inspect.currentframe()
    level = 0
    try:
        while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(skip):
            frame = frame.f_back
            level += 1
    finally:
        del frame
    return level


def warn_external(message, category=UserWarning):
    """``warnings.warn`` with the stack level of the caller's caller outside the package."""
    # _find_stack_level counts its own frame and this one; warnings.warn's
    # stacklevel=1 is this frame, so the counts line up.
    warnings.warn(message, category, stacklevel=max(_find_stack_level(), 2))
