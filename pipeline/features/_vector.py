"""The 20-value feature vector of a decomposition (the method paper's §3.2).

13 time-domain parameters of component 1; amplitude-spectrum entropy,
envelope-spectrum entropy and energy of components 1 and 2; energy entropy of
all components.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._docs import fill_doc
from ._spectral import (
    _MIN_SPECTRAL_SAMPLES,
    _amplitude_entropy_kernel,
    _energy_entropy_kernel,
    _energy_kernel,
    _envelope_entropy_kernel,
    _prepare_components,
)
from ._time_domain import TIME_DOMAIN_NAMES, _out, _time_domain_kernel

__all__ = ["FEATURE_NAMES", "CONDITION_COLUMNS", "N_FEATURES", "feature_vector"]

#: Names of the 20 features, in the column order of :func:`feature_vector`.
FEATURE_NAMES = (
    *(f"c1_{name}" for name in TIME_DOMAIN_NAMES),
    "c1_spectral_entropy",
    "c1_envelope_entropy",
    "c1_energy",
    "c2_spectral_entropy",
    "c2_envelope_entropy",
    "c2_energy",
    "energy_entropy",
)
N_FEATURES = len(FEATURE_NAMES)
#: Operating-condition columns of the metadata appended next to the features.
CONDITION_COLUMNS = ("speed_hz", "load")


def _feature_kernel(c):
    """The 20 features of validated float64 components ``c`` (K, ..., n_times)."""
    c1, c2 = c[0], c[1]
    parts = [
        _time_domain_kernel(c1),
        _amplitude_entropy_kernel(c1)[..., None],
        _envelope_entropy_kernel(c1)[..., None],
        _energy_kernel(c1)[..., None],
        _amplitude_entropy_kernel(c2)[..., None],
        _envelope_entropy_kernel(c2)[..., None],
        _energy_kernel(c2)[..., None],
        _energy_entropy_kernel(c)[..., None],
    ]
    return np.concatenate(parts, axis=-1)


@fill_doc
def feature_vector(components: ArrayLike) -> np.ndarray:
    """The 20 features of decomposed signals.

    Parameters
    ----------
    %(components)s
        At least 4 samples along the last axis.

    Returns
    -------
    ndarray of shape (..., 20)
        Columns in the order of :data:`FEATURE_NAMES`, in the floating dtype
        of ``components``: the 13 time-domain parameters of component 1
        (:func:`time_domain_features`), then :func:`spectral_entropy`,
        :func:`envelope_entropy` and :func:`component_energy` of component 1,
        the same three of component 2, and :func:`energy_entropy` of all
        components. All are finite for finite input (see the notes of the
        time-domain module for constant and all-zero components).

    Raises
    ------
    ParameterError
        If ``components`` has fewer than 2 dimensions or 2 components, holds
        NaN or inf, or has fewer than 4 samples.

    See Also
    --------
    extract_features : decomposition and features of a batch of signals.
    UnitRangeScaler : scales the features to [0, 1].

    Notes
    -----
    The values are raw; the paper scales each to [0, 1] afterwards, on
    training data only (:class:`UnitRangeScaler`). No sampling rate is
    needed.

    References
    ----------
    .. [1] The method paper of gearpipe (``seeds/000_916cf3001bd7593d``),
       §3.2: "13 time domain characteristic parameters of the first
       component ... amplitude spectral entropy, envelope spectral entropy,
       and energy of the first two components, as well as the energy entropy
       of the decomposition result ... a total of 20 feature values".

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> comps = rng.standard_normal((4, 10, 256))  # 4 components of 10 signals
    >>> feature_vector(comps).shape
    (10, 20)
    """
    arr, dtype = _prepare_components(components, min_samples=_MIN_SPECTRAL_SAMPLES)
    return _out(_feature_kernel(arr), dtype)
