"""Dynamic reliability against resonance by Monte Carlo, with reliability sensitivities (seed paper Fig. 13).

The random model parameters (stiffnesses) are sampled from their
distributions; each sample's natural frequencies f_i are the random outputs,
and the sample is safe when every chosen mode keeps a relative margin from
every excitation frequency f_e (the seed paper's sampled value):

    Y = min_{i,e} |f_i - f_e| / f_i,    safe  <=>  g = Y - margin > 0.

The reliability R = P(g > 0) is estimated by the fraction of safe samples,
with standard error sqrt(R (1 - R) / n).  Its sensitivities to the mean and
the standard deviation of each parameter come from the same samples by the
score function (likelihood ratio): dR/dtheta = E[1{g > 0} d ln p(x; theta) /
d theta].  For a location-scale distribution with mean mu and standard
deviation sigma this is

    dR/dmu    = E[1{g > 0} (-s(x))],
    dR/dsigma = E[1{g > 0} (-(x - mu) s(x) - 1)] / sigma,

with s(x) = d ln p / dx (numerically from ``logpdf``); for a Gaussian,
(x - mu) / sigma^2 and ((x - mu)^2 / sigma^2 - 1) / sigma.  For any
distribution these are the derivatives under a shift of the distribution
(x -> x + d mu) and a stretch about its mean (x -> mu + (x - mu)(1 + d sigma /
sigma)).

References
----------
Melchers, R. E., Beck, A. T. (2018). Structural Reliability Analysis and
Prediction, 3rd ed., Wiley (Monte Carlo estimate and its variance).
Wu, Y.-T. (1994). Computational methods for efficient structural reliability
and reliability sensitivity analysis. AIAA J. 32(8), 1717-1723.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_range, ensure_int
from ._modes import LumpedModel, _check_parameters, natural_frequencies

__all__ = ["Reliability", "monte_carlo_reliability", "dynamic_reliability"]


@dataclass
class Reliability:
    """Result of :func:`monte_carlo_reliability` and :func:`dynamic_reliability`.

    Attributes
    ----------
    reliability : float
        Estimated P(g > 0).
    standard_error : float
        sqrt(R (1 - R) / n).
    n : int
        Samples.
    samples : pandas.DataFrame
        One row per sample: the parameters, ``g`` and ``safe`` (and, for
        :func:`dynamic_reliability`, ``f1, f2, ...`` in Hz and the margin ``Y``).
    sensitivities : pandas.DataFrame
        Per parameter: ``dR_dmean``, ``dR_dstd``, their standard errors, and
        the dimensionless ``std * dR_dmean`` and ``std * dR_dstd``.
    info : dict
        Settings of the estimate (for :func:`dynamic_reliability`: the
        excitation frequencies, the margin and the modes counted).
    """

    reliability: float
    standard_error: float
    n: int
    samples: pd.DataFrame
    sensitivities: pd.DataFrame
    info: dict = field(default_factory=dict)

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """Running estimate of R and its standard error after each sample, shape (n,) each."""
        safe = self.samples["safe"].to_numpy(float)
        k = np.arange(1, safe.size + 1)
        r = np.cumsum(safe) / k
        return r, np.sqrt(r * (1 - r) / k)


def _check_distributions(distributions, names=None):
    if not isinstance(distributions, dict) or not distributions:
        raise ParameterError("'distributions' must be a non-empty dict of parameter name -> scipy.stats "
                             "frozen distribution (e.g. scipy.stats.norm(mean, std)).")
    for name, d in distributions.items():
        if not all(hasattr(d, a) for a in ("rvs", "logpdf", "mean", "std")):
            raise TypeError(f"distributions[{name!r}] must be a frozen scipy.stats distribution, "
                            f"got {type(d).__name__}.")
        if not (np.isfinite(d.mean()) and np.isfinite(d.std()) and d.std() > 0):
            raise ParameterError(f"distributions[{name!r}] needs a finite mean and a positive finite "
                                 "standard deviation.")
    if names is not None:
        _check_parameters(names, list(distributions))
    return distributions


def _score(d, x):
    """d ln p(x) / dx by central differences of ``logpdf``."""
    h = 1e-5 * d.std()
    return (d.logpdf(x + h) - d.logpdf(x - h)) / (2 * h)


def monte_carlo_reliability(limit_state: Callable[..., Any], distributions: dict[str, Any], *, n: int = 2300,
                            random_state: int | np.random.Generator | None = None) -> Reliability:
    """Monte Carlo reliability P(g(X) > 0) and its sensitivities to the parameters' means and standard deviations.

    Parameters
    ----------
    limit_state : callable
        ``limit_state(samples) -> g``: ``samples`` a dict of name -> ndarray
        of shape (n,), ``g`` an ndarray of shape (n,); a sample is safe where
        g > 0.
    distributions : dict of str to scipy.stats frozen distribution
        The independent random parameters.
    n : int, default=2300
        Samples (the seed paper's N).
    random_state : int, Generator or None
        Seed.

    Returns
    -------
    Reliability
    """
    distributions = _check_distributions(distributions)
    n = ensure_int("n", n, minimum=2)
    rng = np.random.default_rng(random_state)
    x = {name: np.asarray(d.rvs(size=n, random_state=rng), float) for name, d in distributions.items()}
    out = limit_state(x)
    g, extra = (out if isinstance(out, tuple) else (out, {}))
    g = np.asarray(g, float)
    if g.shape != (n,) or not np.all(np.isfinite(g)):
        raise ParameterError(f"limit_state must return {n} finite values, got shape {g.shape}.")
    safe = g > 0
    r = float(safe.mean())
    rows = []
    for name, d in distributions.items():
        s = _score(d, x[name])
        mu, sigma = float(d.mean()), float(d.std())
        w_mean = safe * (-s)
        w_std = safe * (-(x[name] - mu) * s - 1) / sigma
        rows.append({"parameter": name, "mean": mu, "std": sigma,
                     "dR_dmean": w_mean.mean(), "dR_dmean_se": w_mean.std(ddof=1) / np.sqrt(n),
                     "dR_dstd": w_std.mean(), "dR_dstd_se": w_std.std(ddof=1) / np.sqrt(n)})
    sens = pd.DataFrame(rows)
    sens["std_x_dR_dmean"] = sens["std"] * sens["dR_dmean"]
    sens["std_x_dR_dstd"] = sens["std"] * sens["dR_dstd"]
    samples = pd.DataFrame(x)
    for k, v in extra.items():
        samples[k] = v
    samples["g"] = g
    samples["safe"] = safe
    return Reliability(reliability=r, standard_error=float(np.sqrt(r * (1 - r) / n)), n=n, samples=samples,
                       sensitivities=sens)


def dynamic_reliability(model: LumpedModel, distributions: dict[str, Any], excitation: float | ArrayLike, *,
                        n: int = 2300, margin: float = 0.1, modes: Sequence[int] | None = None,
                        random_state: int | np.random.Generator | None = None) -> Reliability:
    """Reliability against resonance of a lumped model with random stiffness parameters.

    Parameters
    ----------
    model : LumpedModel
        The model; the parameters named in ``distributions`` are random, the
        others keep their values.
    distributions : dict of str to scipy.stats frozen distribution
        Distribution of each random parameter (positive samples only).
    excitation : float or array_like of shape (n_excitations,)
        Excitation frequencies in Hz (mesh frequency and its harmonics,
        shaft frequencies).
    n : int, default=2300
        Monte Carlo samples (the seed paper's N = 2300).
    margin : float, default=0.1
        Required relative separation ``|f_i - f_e| / f_i`` of every chosen mode
        from every excitation.
    modes : sequence of int or None
        Indices of the modes that count (None: all).
    random_state : int, Generator or None
        Seed of the random numbers: None, an int or a numpy.random.Generator.

    Returns
    -------
    Reliability
        ``samples`` holds the parameters, the natural frequencies ``f1, ...``
        (Hz), the margin ``Y`` and ``g = Y - margin``.
    """
    if not isinstance(model, LumpedModel):
        raise TypeError(f"'model' must be a LumpedModel, got {type(model).__name__}.")
    _check_distributions(distributions, model)
    fe = np.atleast_1d(np.asarray(excitation, float))
    if fe.ndim != 1 or not np.all(np.isfinite(fe)) or np.any(fe <= 0):
        raise ParameterError(f"'excitation' must be positive finite frequencies in Hz, got {excitation!r}.")
    margin = check_range("margin", margin, 0, 1, high_inclusive=False)
    n_dof = len(model.masses)
    modes = np.arange(n_dof) if modes is None else np.asarray(modes, int)
    if modes.ndim != 1 or modes.size == 0 or np.any(modes < 0) or np.any(modes >= n_dof):
        raise ParameterError(f"'modes' must be indices in [0, {n_dof}), got {modes}.")

    def limit_state(x):
        for name, v in x.items():
            if np.any(v <= 0):
                raise ParameterError(f"distributions[{name!r}] gave non-positive stiffness samples "
                                     f"(min {v.min():.3g}); use a distribution on positive values (e.g. lognorm).")
        m = len(next(iter(x.values())))
        f = np.empty((m, n_dof))
        for i in range(m):
            f[i] = natural_frequencies(model.with_values(**{k: v[i] for k, v in x.items()}))
        y = np.min(np.abs(f[:, modes, None] - fe[None, None, :]) / f[:, modes, None], axis=(1, 2))
        return y - margin, {**{f"f{j + 1}": f[:, j] for j in range(n_dof)}, "Y": y}

    res = monte_carlo_reliability(limit_state, distributions, n=n, random_state=random_state)
    res.info = {"excitation_hz": fe.tolist(), "margin": margin, "modes": modes.tolist()}
    return res
