"""adapt: each method's contract, and the gains it must give on domains with a known shift.

The synthetic feature tables: 20 features, two classes whose means differ
by 1 in the first four features, noise 0.6 (the best accuracy is about
95 %). The target is the source after a known map of the features: a shift
by the class-mean difference (class 0 of the target sits where class 1 of
the source does: source-only accuracy near 50 %), or a per-feature gain and
offset (a covariance shift, as from another transmission path).
"""
import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone

from gearpipe._validation import ParameterError
from gearpipe.features import FEATURE_NAMES
from gearpipe.models import make_severity_pipeline
from gearpipe.transfer import (
    ADAPT_METHODS,
    adapt,
    coral_transform,
    few_shot_split,
    fit_pipeline,
    linear_mmd,
    mean_shift_transform,
)

pytestmark = pytest.mark.filterwarnings("ignore::gearpipe.features.OutOfRangeWarning")

D = len(FEATURE_NAMES)
DELTA = np.r_[np.ones(4), np.zeros(D - 4)]


def _table(rng, n_per_class, *, gain=None, offset=None, prefix="s", conditions=("a",), windows=1):
    X, y, rec, cond = [], [], [], []
    for c in (0, 1):
        for r in range(n_per_class):
            for _ in range(windows):
                X.append(0.6 * rng.standard_normal(D) + c * DELTA)
                y.append(c)
                rec.append(f"{prefix}{c}-{r}")
                cond.append(conditions[r % len(conditions)])
    X = np.asarray(X)
    if gain is not None:
        X = X * gain
    if offset is not None:
        X = X + offset
    t = pd.DataFrame(X, columns=list(FEATURE_NAMES))
    t["speed_hz"] = [30.0 + 10 * conditions.index(c) for c in cond]
    t["load"] = 0.0
    t["signal_id"] = [f"{r}-{i}" for i, r in enumerate(rec)]
    t["recording_id"] = rec
    t["severity"] = y
    t["condition"] = cond
    return t


@pytest.fixture(scope="module")
def domains():
    rng = np.random.default_rng(0)
    source = _table(rng, 100)
    shifted = _table(rng, 100, offset=DELTA, prefix="t", conditions=("b",))
    gain = np.r_[np.full(10, 3.0), np.full(D - 10, 0.5)]
    recoloured = _table(rng, 100, gain=gain, offset=0.5, prefix="u", conditions=("b",))
    return source, shifted, recoloured


def _acc(model, table, idx):
    test = table.iloc[idx]
    return float(np.mean(model.predict(test) == test["severity"].to_numpy()))


def _fitted(classifier, source, **params):
    pipe = make_severity_pipeline(classifier, projection=False, conditions=False, random_state=0, **params)
    return fit_pipeline(pipe, source)


@pytest.fixture(scope="module")
def elm(domains):
    return _fitted("elm", domains[0])


@pytest.fixture(scope="module")
def mlp(domains):
    return _fitted("mlp", domains[0], classifier_params={"max_epochs": 60, "patience": 10})


def test_source_only_is_the_pipeline(domains, elm):
    source, shifted, _ = domains
    assert adapt(elm, source, shifted.iloc[:0], method="source_only") is elm


def test_elm_update_with_huge_lam_equals_source_only(domains, elm):
    source, shifted, _ = domains
    adapt_idx, test_idx = few_shot_split(shifted, 10, random_state=0)
    updated = adapt(elm, source, shifted.iloc[adapt_idx], method="elm_update", lam=1e12)
    test = shifted.iloc[test_idx]
    np.testing.assert_array_equal(updated.predict(test), elm.predict(test))
    np.testing.assert_allclose(updated[-1].output_weights_, elm[-1].output_weights_, rtol=1e-6, atol=1e-8)
    assert updated is not elm and updated[-1] is not elm[-1]


def test_elm_update_improves_on_shifted_target(domains, elm):
    source, shifted, _ = domains
    adapt_idx, test_idx = few_shot_split(shifted, 10, random_state=0)
    before = _acc(elm, shifted, test_idx)
    after = _acc(adapt(elm, source, shifted.iloc[adapt_idx], method="elm_update", lam=1.0), shifted, test_idx)
    assert before < 0.65
    assert after > before + 0.15


@pytest.mark.parametrize("method", ["fine_tune_all", "fine_tune_head"])
def test_fine_tune_changes_model_and_improves_target(domains, mlp, method):
    source, shifted, _ = domains
    adapt_idx, test_idx = few_shot_split(shifted, 10, random_state=0)
    before_weights = [p.detach().clone() for p in mlp[-1].module_.parameters()]
    tuned = adapt(mlp, source, shifted.iloc[adapt_idx], method=method, epochs=50, lr=1e-2)
    # the source model is untouched, the tuned copy differs
    for p, q in zip(mlp[-1].module_.parameters(), before_weights):
        assert np.array_equal(p.detach().numpy(), q.numpy())
    new = list(tuned[-1].module_.parameters())
    assert not np.allclose(new[-1].detach().numpy(), before_weights[-1].numpy())
    if method == "fine_tune_head":  # hidden layers frozen
        np.testing.assert_array_equal(new[0].detach().numpy(), before_weights[0].numpy())
    before, after = _acc(mlp, shifted, test_idx), _acc(tuned, shifted, test_idx)
    assert before < 0.65
    assert after > before + 0.15


def test_supervised_methods_with_k_zero(domains, elm, mlp):
    source, shifted, _ = domains
    empty = shifted.iloc[:0]
    assert adapt(elm, source, empty, method="elm_update") is elm
    assert adapt(mlp, source, empty, method="fine_tune_all") is mlp
    for method in ("target_only", "pooled"):
        with pytest.raises(ParameterError, match="needs labelled adaptation samples"):
            adapt(elm, source, empty, method=method)


def test_coral_improves_k0_on_covariance_shift(domains):
    source, _, recoloured = domains
    _, test_idx, pool_idx = few_shot_split(recoloured, 0, pool_size=20, random_state=0, return_pool=True)
    for classifier in ("logreg", "elm"):
        pipe = _fitted(classifier, source)
        before = _acc(pipe, recoloured, test_idx)
        coral = adapt(pipe, source, recoloured.iloc[pool_idx], method="coral")
        after = _acc(coral, recoloured, test_idx)
        assert after > before + 0.08, (classifier, before, after)
    # the feature step is the source one: nothing was fitted on target windows
    np.testing.assert_array_equal(coral[0].feature_scaler_.data_min_, pipe[0].feature_scaler_.data_min_)


def test_mmd_mean_shift_improves_on_shift(domains):
    source, shifted, _ = domains
    _, test_idx, pool_idx = few_shot_split(shifted, 0, pool_size=20, random_state=0, return_pool=True)
    pipe = _fitted("logreg", source)
    after = _acc(adapt(pipe, source, shifted.iloc[pool_idx], method="mmd"), shifted, test_idx)
    assert after > _acc(pipe, shifted, test_idx) + 0.2


def test_coral_transform_matches_target_moments():
    rng = np.random.default_rng(1)
    Xs = rng.standard_normal((2000, 3)) @ np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 0.2]])
    Xt = rng.standard_normal((2000, 3)) @ np.array([[2.0, 0, 0], [0.3, 0.5, 0], [0, 0.1, 1.0]]) + [1, -2, 0]
    Z = coral_transform(Xs, Xt, eps=1e-9)
    np.testing.assert_allclose(np.cov(Z, rowvar=False), np.cov(Xt, rowvar=False), atol=1e-6)
    np.testing.assert_allclose(Z.mean(0), Xt.mean(0), atol=1e-9)
    Z2 = coral_transform(Xs, Xt, eps=1e-9, align_mean=False)
    np.testing.assert_allclose(np.cov(Z2, rowvar=False), np.cov(Xt, rowvar=False), atol=1e-6)
    assert linear_mmd(mean_shift_transform(Xs, Xt), Xt) < 1e-20
    assert linear_mmd(Xs, Xt) == pytest.approx(5.0, abs=0.2)
    with pytest.raises(ParameterError, match="has 3 features but 'Xt' has 2"):
        coral_transform(Xs, Xt[:, :2])
    with pytest.raises(ParameterError, match="at least 2 source and 2 target rows"):
        coral_transform(Xs, Xt[:1])


def test_target_only_single_condition_switches_projection_off():
    rng = np.random.default_rng(2)
    source = _table(rng, 30, conditions=("a", "c"))
    target = _table(rng, 30, offset=DELTA, prefix="t", conditions=("b",))
    pipe = fit_pipeline(make_severity_pipeline("logreg", projection="nap", conditions=True, select="none",
                                               random_state=0), source)
    assert pipe[0].projection_ is not None
    adapt_idx, test_idx = few_shot_split(target, 5, random_state=0)
    with pytest.warns(UserWarning, match=r"come from 1 condition\(s\) in 'condition'; it is switched off"):
        model = adapt(pipe, source, target.iloc[adapt_idx], method="target_only")
    assert model[0].projection_ is None and pipe[0].projection_ is not None
    assert model[0].feature_scaler_.data_min_.tolist() == \
        target.iloc[adapt_idx][list(FEATURE_NAMES)].min().tolist()  # fitted on the k samples only
    assert _acc(model, target, test_idx) > 0.7  # 5 samples per class in 20 dimensions
    pooled = adapt(pipe, source, target.iloc[adapt_idx], method="pooled")
    assert pooled[0].projection_ is not None  # source + target: 3 conditions


def test_wrong_classifier_and_options(domains, elm, mlp):
    source, shifted, _ = domains
    rows = shifted.iloc[:4]
    with pytest.raises(TypeError, match="needs a MLPClassifierTorch"):
        adapt(elm, source, rows, method="fine_tune_all")
    with pytest.raises(TypeError, match="needs a ExtremeLearningMachine"):
        adapt(mlp, source, rows, method="elm_update")
    with pytest.raises(ParameterError, match=r"does not take the option\(s\) \['epochs'\]; its options are 'lam'"):
        adapt(elm, source, rows, method="elm_update", epochs=3)
    with pytest.raises(ParameterError, match="Allowed values are 'source_only'.*Did you mean 'coral'"):
        adapt(elm, source, rows, method="corall")
    with pytest.raises(ParameterError, match="'lam' must lie in"):
        adapt(elm, source, rows, method="elm_update", lam=-1.0)
    with pytest.raises(ParameterError, match="at least 2 unlabelled target rows"):
        adapt(elm, source, rows.iloc[:1], method="coral")
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        adapt(clone(elm), source, rows, method="elm_update")
    assert set(ADAPT_METHODS) >= {"source_only", "target_only", "fine_tune_all", "fine_tune_head", "elm_update",
                                  "coral", "mmd"}

