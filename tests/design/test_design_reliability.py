"""Monte Carlo reliability: the analytic Gaussian case, and resonance of a 1-DOF model with a Gaussian spring."""
import numpy as np
import pytest
from scipy import stats

from gearpipe._validation import ParameterError
from gearpipe.design import LumpedModel, dynamic_reliability, gear_train_model, monte_carlo_reliability, seed_pair


def test_linear_gaussian_limit_state_matches_the_closed_form():
    """g = a0 + a . X, X ~ N(mu, sigma): R = Phi(beta), and its derivatives in mu and sigma are known."""
    a0, a = 1.0, np.array([2.0, -1.0])
    mu, sd = np.array([0.3, 1.0]), np.array([0.5, 0.8])
    d = {"x1": stats.norm(mu[0], sd[0]), "x2": stats.norm(mu[1], sd[1])}
    res = monte_carlo_reliability(lambda x: a0 + a[0] * x["x1"] + a[1] * x["x2"], d, n=20000, random_state=1)
    s = np.sqrt(np.sum(a**2 * sd**2))
    beta = (a0 + a @ mu) / s
    assert abs(res.reliability - stats.norm.cdf(beta)) < 4 * res.standard_error
    assert res.standard_error == pytest.approx(np.sqrt(res.reliability * (1 - res.reliability) / 20000))
    sens = res.sensitivities.set_index("parameter")
    d_mean = stats.norm.pdf(beta) * a / s
    d_std = -stats.norm.pdf(beta) * beta * a**2 * sd / s**2
    for i, name in enumerate(("x1", "x2")):
        assert abs(sens.loc[name, "dR_dmean"] - d_mean[i]) < 4 * sens.loc[name, "dR_dmean_se"]
        assert abs(sens.loc[name, "dR_dstd"] - d_std[i]) < 4 * sens.loc[name, "dR_dstd_se"]
    r, se = res.history()
    assert r[-1] == res.reliability and se[-1] == pytest.approx(res.standard_error)


def test_resonance_reliability_of_a_single_mode_is_the_gaussian_interval():
    """f = sqrt(k/m)/2pi fails within margin M of f_e  <=>  k in (m (2 pi f_e/(1+M))^2, m (2 pi f_e/(1-M))^2)."""
    m, fe, margin = 2.0, 100.0, 0.1
    model = LumpedModel(masses=np.array([m]), patterns={"k": np.ones((1, 1))}, values={"k": 1.0})
    k_mean = m * (2 * np.pi * fe) ** 2 * 1.15          # nominal 7 % above resonance
    dist = stats.norm(k_mean, 0.1 * k_mean)
    res = dynamic_reliability(model, {"k": dist}, [fe], n=4000, margin=margin, random_state=0)
    lo, hi = m * (2 * np.pi * fe / (1 + margin)) ** 2, m * (2 * np.pi * fe / (1 - margin)) ** 2
    exact = 1 - (dist.cdf(hi) - dist.cdf(lo))
    assert abs(res.reliability - exact) < 4 * res.standard_error
    # the margin column is the paper's |f_n - f_e| / f_n
    f1 = res.samples["f1"].to_numpy()
    np.testing.assert_allclose(res.samples["Y"], np.abs(f1 - fe) / f1)
    np.testing.assert_allclose(f1, np.sqrt(res.samples["k"] / m) / (2 * np.pi))


def test_gear_train_reliability_and_errors():
    model = gear_train_model(seed_pair())
    dists = {"mesh_stiffness": stats.lognorm(0.1, scale=model.values["mesh_stiffness"])}
    res = dynamic_reliability(model, dists, [1410.0, 4230.0], n=200, random_state=0)
    assert 0 <= res.reliability <= 1 and len(res.samples) == 200
    # the same seed gives the same samples
    again = dynamic_reliability(model, dists, [1410.0, 4230.0], n=200, random_state=0)
    assert again.reliability == res.reliability
    with pytest.raises(ParameterError, match="non-positive"):
        dynamic_reliability(model, {"mesh_stiffness": stats.norm(0.0, 1.0)}, [100.0], n=10)
    with pytest.raises(ParameterError, match="parameters"):
        dynamic_reliability(model, {"mesh": dists["mesh_stiffness"]}, [100.0], n=10)
    with pytest.raises(ParameterError, match="excitation"):
        dynamic_reliability(model, dists, [-5.0], n=10)
