"""EMD, EEMD and CEEMDAN in one fixed configuration: compiled (numba) or through PyEMD.

Two back ends run the same algorithm: ``'numba'`` (the default, the
kernels of :mod:`._emd_numba`, batched over signals) and ``'pyemd'``
(EMD-signal itself, the reference). For EMD they give identical IMFs; for
EEMD and CEEMDAN the algorithm is the same but the noise is drawn
differently: the compiled back end draws trial ``i``'s noise from child
``i`` of ``SeedSequence(seed)`` (so no trial shares noise with another and
the result does not depend on how trials or signals are split over
workers), PyEMD from one ``RandomState(seed)`` stream.

Every call builds its own ``PyEMD`` objects (they keep state between calls
and must not be shared across threads) from :data:`EMD_CONFIG`, which never
changes, so components are reproducible and a manifest can record exactly
how they were made. Each signal is divided by its standard deviation before
sifting and the IMFs are multiplied back afterwards: PyEMD's stopping
thresholds (``range_thr``, ``total_power_thr``, the ``1e-10`` energy test)
are absolute, so without this the number of IMFs would depend on the units
of the signal. With it, ``emd(c * x) == c * emd(x)`` for any ``c > 0``.

Noise-assisted methods run serially (``parallel=False``): PyEMD's parallel
EEMD reuses noise realisations between worker chunks. Parallelise across
signals instead. Their library seed is derived from ``random_state`` once
per call and the same seed is used for every signal of a batch, so the
components of a signal do not depend on its position in the batch or on how
a data set is chunked.
"""
from __future__ import annotations

from importlib import metadata

import numpy as np


__all__ = ["EMD_CONFIG", "EMD_MIN_SAMPLES", "PYEMD_VERSION", "BACKENDS"]

#: Implementations of the EMD family, the default first.
BACKENDS = ("numba", "pyemd")

#: Fixed PyEMD ``EMD`` configuration used by every EMD-family method
#: (PyEMD 1.10.0 defaults, written out so that a change of library defaults
#: cannot change the components silently). Record it in run manifests.
EMD_CONFIG = {
    "spline_kind": "cubic",
    "nbsym": 2,
    "extrema_detection": "simple",
    "std_thr": 0.2,
    "svar_thr": 0.001,
    "energy_ratio_thr": 0.2,
    "total_power_thr": 0.005,
    "range_thr": 0.001,
    "MAX_ITERATION": 1000,
    "FIXE": 0,
    "FIXE_H": 0,
}

#: Shortest signal accepted by the EMD-family methods.
EMD_MIN_SAMPLES = 16

try:
    PYEMD_VERSION = metadata.version("EMD-signal")
except metadata.PackageNotFoundError:  # pragma: no cover - installed from source
    PYEMD_VERSION = None


def _new_emd():
    from PyEMD import EMD

    return EMD(**EMD_CONFIG)


def _imfs_1d(x, method, n_imfs, seed, trials, width):
    """First ``n_imfs`` IMFs of one 1-D signal (fewer if the method stops earlier)."""
    scale = np.std(x)
    s = x / scale
    if method == "emd":
        emd = _new_emd()
        emd.emd(s, max_imf=n_imfs)
        imfs, _ = emd.get_imfs_and_residue()
    elif method == "eemd":
        from PyEMD import EEMD

        eemd = EEMD(trials=trials, noise_width=width, ext_EMD=_new_emd(), parallel=False)
        eemd.noise_seed(seed)
        imfs = eemd.eemd(s, max_imf=n_imfs)
    else:
        from PyEMD import CEEMDAN

        ceemdan = CEEMDAN(trials=trials, epsilon=width, ext_EMD=_new_emd(), parallel=False, seed=seed)
        imfs = ceemdan.ceemdan(s, max_imf=n_imfs)[:-1]  # the last row is the residue
    return imfs[:n_imfs] * scale


def _config_vector():
    """:data:`EMD_CONFIG` in the order the compiled kernels read it."""
    c = EMD_CONFIG
    return np.array([c["std_thr"], c["svar_thr"], c["energy_ratio_thr"], c["total_power_thr"],
                     c["range_thr"], c["MAX_ITERATION"], c["nbsym"]], dtype=np.float64)


def trial_noise(seed, trials, n_times):
    """Standard-normal noise of the compiled EEMD/CEEMDAN, one seeded stream per trial.

    Row ``i`` comes from ``default_rng(SeedSequence(seed).spawn(trials)[i])``.

    Parameters
    ----------
    seed : int
        Library seed of the call (see ``library_seed``).
    trials : int
        Number of noise realisations.
    n_times : int
        Samples per realisation.

    Returns
    -------
    noise : ndarray of shape (trials, n_times)
    """
    children = np.random.SeedSequence(seed).spawn(trials)
    return np.stack([np.random.default_rng(c).standard_normal(n_times) for c in children])


_KERNEL_ERRORS = {
    1: "the boundary mirroring found no extremum beyond an edge",
    2: "a sifting step found extrema of one kind only",
    3: "an envelope had fewer than 3 knots",
}


def _compiled(rows, method, n_imfs, seed, trials, width):
    """Compiled IMFs of unit-variance ``rows`` (m, n) -> (n_imfs, m, n)."""
    from . import _emd_numba

    cfg = _config_vector()
    if method == "emd":
        out, _, errors = _emd_numba.emd_batch(rows, n_imfs, cfg)
    else:
        noise = trial_noise(seed, trials, rows.shape[1])
        kernel = _emd_numba.eemd_batch if method == "eemd" else _emd_numba.ceemdan_batch
        out, errors = kernel(rows, noise, width, n_imfs, cfg)
    bad = np.flatnonzero(errors)
    if bad.size:
        from .._validation import GearpipeError

        raise GearpipeError(
            f"{method.upper()} failed on signal {int(bad[0])} of the batch: "
            f"{_KERNEL_ERRORS.get(int(errors[bad[0]]), 'unknown error')} (PyEMD raises here too). "
            "Try backend='pyemd' to confirm, or another method."
        )
    return out


def emd_components(x, method, n_components, *, seed=None, trials=50, width=0.05, backend="numba"):
    """Fixed-count EMD-family components of validated float64 ``x`` (..., n_times).

    Returns an array of shape (n_components, ..., n_times). See
    ``gearpipe.decompose.decompose`` for the rule.
    """
    n_imfs = n_components - 1
    batch, n = x.shape[:-1], x.shape[-1]
    flat = x.reshape(-1, n)
    out = np.zeros((n_components, flat.shape[0], n))
    if n_imfs > 0:
        # a constant has no IMF: it all goes to the last component
        live = np.flatnonzero(np.ptp(flat, axis=1) != 0)
        if backend == "numba" and live.size:
            scale = np.std(flat[live], axis=1)
            imfs = _compiled(flat[live] / scale[:, None], method, n_imfs, seed, trials, width)
            out[:-1, live] = imfs * scale[None, :, None]
        elif backend == "pyemd":
            for j in live:
                imfs = _imfs_1d(flat[j], method, n_imfs, seed, trials, width)
                out[: imfs.shape[0], j] = imfs
    out[-1] = flat - out[:-1].sum(axis=0)
    return out.reshape((n_components,) + batch + (n,))
