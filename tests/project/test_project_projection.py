"""ConditionProjection: exact removal of a linear condition shift, algebra, Pipeline use, errors."""
import doctest

import numpy as np
import pandas as pd
import pytest
import sklearn
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import Pipeline

import gearpipe.project._condition_projection as _cp
from gearpipe._validation import ParameterError
from gearpipe.features import UnitRangeScaler
from gearpipe.models import ExtremeLearningMachine
from gearpipe.project import ConditionProjection, nuisance_subspace, projection_diagnostics
from gearpipe.project._condition_projection import _splits

N_FEATURES = 6
CLASS_DIR = np.array([1.0, 0, 0, 0, 0, 0])
SHIFT_DIR = np.array([0, 1.0, 1.0, 0, 0, 0]) / np.sqrt(2)  # orthogonal to CLASS_DIR


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(3)


@pytest.fixture(scope="module")
def shifted(rng):
    """Two classes along CLASS_DIR, four conditions shifted along SHIFT_DIR, isotropic noise.

    Every cell's noise comes in +/- pairs, so the cell means are exactly the
    designed ones and the condition-mean scatter has rank 1 along SHIFT_DIR.
    """
    rows, y, c = [], [], []
    for k in range(2):
        for j, shift in enumerate([0.0, 1.5, 3.0, 4.5]):
            noise = 0.3 * rng.standard_normal((20, N_FEATURES))
            noise = np.vstack([noise, -noise])
            rows.append(2.0 * k * CLASS_DIR + shift * SHIFT_DIR + noise)
            y += [k] * 40
            c += [f"c{j}"] * 40
    return np.vstack(rows), np.array(y), np.array(c)


def _cv_accuracy(X, labels):
    return cross_val_score(LogisticRegression(max_iter=2000), X, labels, cv=5).mean()


def test_removes_a_linear_condition_shift_exactly(shifted):
    X, y, c = shifted
    proj = ConditionProjection().fit(X, y, condition=c)
    assert proj.n_components_ == 1
    np.testing.assert_allclose(np.abs(proj.nuisance_components_[0] @ SHIFT_DIR), 1.0, atol=1e-12)
    Xt = proj.transform(X)
    # along the shift every sample sits at the training mean; the class direction is untouched
    np.testing.assert_allclose(Xt @ SHIFT_DIR, np.full(len(X), proj.mean_ @ SHIFT_DIR), atol=1e-12)
    np.testing.assert_allclose(Xt @ CLASS_DIR, X @ CLASS_DIR, atol=1e-12)
    assert _cv_accuracy(X, c) > 0.9
    assert _cv_accuracy(Xt, c) <= 0.25 + 0.10
    assert _cv_accuracy(Xt, y) >= _cv_accuracy(X, y) - 0.02 and _cv_accuracy(Xt, y) > 0.95


def test_diagnostics_on_the_synthetic_shift(shifted):
    X, y, c = shifted
    report = projection_diagnostics(X, y, c, probes=("logreg",))
    lin = report.loc["logreg"]
    assert lin.loc["condition", "chance"] == 0.25 and lin.loc["class", "chance"] == 0.5
    assert lin.loc["condition", "before"] > 0.9
    assert lin.loc["condition", "after"] <= 0.35
    assert lin.loc["class", "after"] > 0.95
    assert report.attrs["n_components"] == [1] * 5
    same = ConditionProjection().diagnostics(X, y, c, probes=("logreg",))
    pd.testing.assert_frame_equal(report, same)


def test_projection_algebra(rng):
    X = rng.uniform(0, 1, (90, 5))
    y = np.repeat([0, 1, 2], 30)
    c = np.tile(["a", "b", "c"], 30)
    proj = ConditionProjection("rank").fit(X, y, condition=c)
    P, U = proj.projection_, proj.nuisance_components_
    assert proj.n_components_ == 5  # 3 classes x (3 - 1) = 6 directions, capped by 5 features
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(U @ U.T, np.eye(proj.n_components_), atol=1e-12)
    np.testing.assert_allclose(proj.transform(proj.mean_[None]), proj.mean_[None], atol=1e-12)
    np.testing.assert_allclose(proj.explained_variance_ratio_.sum(), 1.0)
    two = ConditionProjection(2).fit(X, y, condition=c)
    np.testing.assert_allclose(two.transform(X), (X - two.mean_) @ two.projection_ + two.mean_)
    assert list(two.conditions_) == ["a", "b", "c"] and list(two.classes_) == [0, 1, 2]
    np.testing.assert_allclose(np.abs(two.nuisance_components_), np.abs(U[:2]), atol=1e-12)


def test_auto_follows_the_variance_threshold(shifted, rng):
    X, y, c = shifted
    Xn = X + 0.01 * rng.standard_normal(X.shape)  # breaks the exact rank 1
    ratios = ConditionProjection().fit(Xn, y, condition=c).explained_variance_ratio_
    assert ratios[0] > 0.99
    assert ConditionProjection().fit(Xn, y, condition=c).n_components_ == 1
    assert ConditionProjection(variance_threshold=1.0).fit(Xn, y, condition=c).n_components_ == 6
    assert ConditionProjection("rank").fit(Xn, y, condition=c).n_components_ == 6  # 2 classes x 3


def test_function_matches_the_estimator(shifted):
    X, y, c = shifted
    comps, s, mean = nuisance_subspace(X, y, c)
    proj = ConditionProjection().fit(X, y, condition=c)
    np.testing.assert_array_equal(comps, proj.nuisance_components_)
    np.testing.assert_array_equal(s, proj.singular_values_)
    np.testing.assert_array_equal(mean, proj.mean_)


def test_without_classes(shifted):
    X, _, c = shifted
    proj = ConditionProjection().fit(X, None, condition=c)
    assert proj.classes_ is None and proj.n_components_ == 1
    np.testing.assert_allclose(np.abs(proj.nuisance_components_[0] @ SHIFT_DIR), 1.0, atol=1e-12)


# ------------------------------------------------------------------ composition
def test_in_a_pipeline_with_routed_condition(shifted):
    X, y, c = shifted
    pipe = Pipeline([
        ("scale", UnitRangeScaler()),
        ("projection", ConditionProjection()),
        ("clf", ExtremeLearningMachine(n_hidden=50, random_state=0)),
    ])
    pipe.fit(X, y, projection__condition=c)
    assert pipe.named_steps["projection"].n_components_ == 1
    assert pipe.score(X, y) > 0.95  # predict needs no condition
    with pytest.raises(ParameterError, match="'condition' is required"):
        clone(pipe).fit(X, y)


def test_metadata_routing(shifted):
    X, y, c = shifted
    with sklearn.config_context(enable_metadata_routing=True):
        pipe = Pipeline([
            ("projection", ConditionProjection().set_fit_request(condition=True)),
            ("clf", LogisticRegression()),
        ])
        pipe.fit(X, y, condition=c)
    assert pipe.named_steps["projection"].n_components_ == 1


def test_dataframe_with_condition_column(shifted):
    X, y, c = shifted
    names = [f"f{i}" for i in range(N_FEATURES)]
    df = pd.DataFrame(X, columns=names).assign(condition=c)
    by_column = ConditionProjection(condition_column="condition").fit(df, y)
    by_array = ConditionProjection().fit(X, y, condition=c)
    np.testing.assert_allclose(by_column.projection_, by_array.projection_)
    assert list(by_column.feature_names_in_) == names
    assert list(by_column.get_feature_names_out()) == names
    np.testing.assert_allclose(by_column.transform(df), by_array.transform(X))
    np.testing.assert_allclose(by_column.transform(df.drop(columns="condition")), by_array.transform(X))
    with pytest.raises(ParameterError, match="both"):
        ConditionProjection(condition_column="condition").fit(df, y, condition=c)
    with pytest.raises(ParameterError, match="not in"):
        ConditionProjection(condition_column="speed").fit(df, y)


def test_clone_and_params():
    proj = ConditionProjection(3, variance_threshold=0.8, condition_column="c")
    assert clone(proj).get_params() == {"n_components": 3, "variance_threshold": 0.8, "condition_column": "c"}


def test_group_folds_keep_recordings_together():
    X = np.zeros((60, 2))
    strat = np.tile([0, 1, 2, 3], 15)
    groups = np.repeat(np.arange(12), 5)
    for train, test in _splits(X, strat, groups, 4, 0, "test"):
        assert set(groups[train]).isdisjoint(groups[test])


# ------------------------------------------------------------------ errors
def test_single_condition_is_an_error(shifted):
    X, y, _ = shifted
    with pytest.raises(ParameterError, match="single value .* no working-condition variation"):
        ConditionProjection().fit(X, y, condition=np.full(len(y), "f20hz"))


def test_condition_confounded_with_class(shifted):
    X, y, _ = shifted
    with pytest.raises(ParameterError, match="confounded"):
        ConditionProjection().fit(X, y, condition=np.where(y == 0, "a", "b"))


def test_bad_condition_labels(shifted):
    X, y, c = shifted
    with pytest.raises(ParameterError, match="one value per sample"):
        ConditionProjection().fit(X, y, condition=c[:-1])
    missing = c.astype(object)
    missing[5] = None
    with pytest.raises(ParameterError, match="missing .* at row 5"):
        ConditionProjection().fit(X, y, condition=missing)
    with pytest.raises(ValueError, match="Unknown label type"):
        ConditionProjection().fit(X, X[:, 0], condition=c)


def test_wrong_number_of_features(shifted):
    X, y, c = shifted
    proj = ConditionProjection().fit(X, y, condition=c)
    with pytest.raises(ValueError, match="X has 5 features, but ConditionProjection is expecting 6"):
        proj.transform(X[:, :5])


def test_nan_input(shifted):
    X, y, c = shifted
    bad = X.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ConditionProjection().fit(bad, y, condition=c)
    proj = ConditionProjection().fit(X, y, condition=c)
    with pytest.raises(ValueError, match="NaN"):
        proj.transform(bad)
    with pytest.raises(ParameterError, match="NaN or inf"):
        nuisance_subspace(bad, y, c)


def test_n_components_limits(shifted):
    X, y, c = shifted
    with pytest.raises(ParameterError, match="exceeds the number of features"):
        ConditionProjection(7).fit(X, y, condition=c)
    with pytest.warns(UserWarning, match="exceeds the rank \\(1\\)"):
        proj = ConditionProjection(3).fit(X, y, condition=c)
    assert proj.n_components_ == 1
    with pytest.raises(ValueError, match="n_components"):
        ConditionProjection("all").fit(X, y, condition=c)


def test_identical_condition_means_give_the_identity(shifted):
    X, y, c = shifted
    cells = pd.DataFrame(X).groupby([y, c]).transform("mean").to_numpy()
    flat = X - cells + X.mean(0)  # every (class, condition) cell has the same mean, up to rounding
    with pytest.warns(UserWarning, match="nothing to remove"):
        proj = ConditionProjection().fit(flat, y, condition=c)
    assert proj.n_components_ == 0
    np.testing.assert_array_equal(proj.projection_, np.eye(N_FEATURES))
    np.testing.assert_allclose(proj.transform(flat), flat, atol=1e-12)


def test_diagnostics_errors(shifted):
    X, y, c = shifted
    with pytest.raises(ParameterError, match="probes"):
        projection_diagnostics(X, y, c, probes=("svm",))
    with pytest.raises(TypeError, match="ConditionProjection"):
        projection_diagnostics(X, y, c, projection=UnitRangeScaler())
    with pytest.raises(ParameterError, match="folds"):
        projection_diagnostics(X, y, c, cv=100, probes=("logreg",))


def test_doctests():
    result = doctest.testmod(_cp, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
