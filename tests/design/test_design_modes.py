"""Natural frequencies, sensitivities (analytic against finite differences) and model correction."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.design import (LumpedModel, correct_model, gear_train_model, modal_sensitivity, natural_frequencies,
                             seed_pair)
from gearpipe.simulate import DriveTrain


@pytest.fixture(scope="module")
def model():
    return gear_train_model(seed_pair())


def test_two_mass_frequency_is_the_closed_form():
    """Two masses on a spring between them and one to ground: the 2x2 eigenproblem by hand."""
    m1, m2, k1, k2 = 2.0, 3.0, 5e4, 2e4
    m = LumpedModel(masses=np.array([m1, m2]),
                    patterns={"ground": np.array([[1.0, 0], [0, 0]]), "link": np.array([[1.0, -1], [-1, 1]])},
                    values={"ground": k1, "link": k2})
    a, b, c = m1 * m2, -(m1 * k2 + m2 * (k1 + k2)), k1 * k2
    lam = np.sort(np.roots([a, b, c]))
    np.testing.assert_allclose(natural_frequencies(m), np.sqrt(lam) / (2 * np.pi), rtol=1e-12)


def test_mesh_mode_of_the_gear_train(model):
    """With rigid bearings and soft shafts one mode is the mesh mode sqrt(k_m / m_e) of the 1-DOF model."""
    pair = seed_pair()
    stiff = gear_train_model(pair, DriveTrain(bearing_stiffness=1e13, shaft_stiffness1=1.0, shaft_stiffness2=1.0))
    f = natural_frequencies(stiff)
    expected = np.sqrt(stiff.values["mesh_stiffness"] / pair.equivalent_mass) / (2 * np.pi)
    assert np.min(np.abs(f / expected - 1)) < 1e-4
    assert np.all(np.diff(natural_frequencies(model)) > 0)


def test_analytic_sensitivity_matches_finite_differences(model):
    s_an = modal_sensitivity(model)
    s_fd = modal_sensitivity(model, method="finite_difference")
    scale = np.abs(s_an).max(axis=0)
    np.testing.assert_allclose(s_an / scale, s_fd / scale, atol=1e-5)
    # Rayleigh: stiffening never lowers a frequency; each frequency is homogeneous of degree 1/2 in all k
    assert np.all(s_an >= -1e-12 * scale)
    rel = modal_sensitivity(model, relative=True)
    np.testing.assert_allclose(rel.sum(axis=1), 0.5, rtol=1e-9)


def test_correction_recovers_perturbed_stiffnesses_within_1_percent(model):
    truth = {"bearing_stiffness1": 1.3, "bearing_stiffness2": 0.75, "mesh_stiffness": 0.85, "shaft_stiffness1": 1.2}
    true_model = model.with_values(**{p: model.values[p] * r for p, r in truth.items()})
    measured = natural_frequencies(true_model)
    bounds = {p: (model.values[p] / 3, model.values[p] * 3) for p in truth}
    res = correct_model(model, measured, list(truth), bounds, n_starts=2)
    for p, r in truth.items():
        assert res.values[p] == pytest.approx(model.values[p] * r, rel=0.01)
    assert np.abs(res.residual).max() < 1e-6
    np.testing.assert_allclose(res.table["ratio"], list(truth.values()), rtol=0.01)


def test_correction_errors(model):
    with pytest.raises(ParameterError, match="identified"):
        correct_model(model, [100.0], ["mesh_stiffness", "bearing_stiffness1"], {})
    with pytest.raises(ParameterError, match="bounds"):
        correct_model(model, [100.0, 200.0], ["mesh_stiffness"], {})
    with pytest.raises(ParameterError, match="parameters"):
        modal_sensitivity(model, ["mesh"])
    free = LumpedModel(masses=np.ones(2), patterns={"link": np.array([[1.0, -1], [-1, 1]])}, values={"link": 1.0})
    with pytest.raises(ParameterError, match="rigid-body"):
        natural_frequencies(free)


def test_particle_swarm_as_the_paper(model):
    """The paper's swarm (eq. 13 inertia) finds a bowl's minimum and a single corrected stiffness."""
    from gearpipe.design import particle_swarm

    res = particle_swarm(lambda x: float(np.sum((x - [0.3, -0.2]) ** 2)), np.array([-1.0, -1.0]), np.array([1.0, 1.0]),
                         n_particles=20, n_iterations=60)
    np.testing.assert_allclose(res.x, [0.3, -0.2], atol=1e-3)
    true_model = model.with_values(mesh_stiffness=model.values["mesh_stiffness"] * 0.8)
    measured = natural_frequencies(true_model)
    k = model.values["mesh_stiffness"]
    c = correct_model(model, measured, ["mesh_stiffness"], {"mesh_stiffness": (k / 3, k * 3)}, method="pso",
                      n_particles=10, n_iterations=40)
    assert c.values["mesh_stiffness"] == pytest.approx(0.8 * k, rel=0.01)
    assert c.nfev == 10 * 41
