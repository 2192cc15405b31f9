"""Tests of the Decomposer transformer, including scikit-learn's estimator checks."""
import pickle

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer
from sklearn.utils.estimator_checks import check_estimator, parametrize_with_checks

from gearpipe._validation import ParameterError
from gearpipe.decompose import Decomposer, decompose

N_TIMES = 256

# scikit-learn's checks feed arrays with 1 to 10 columns (= samples per
# signal). The EMD family and LMD need at least 16 samples, so fit rejects
# those arrays with sklearn's own "Found array with 3 feature(s) ... while a
# minimum of 16 is required" error and these checks cannot pass. 'wpt' with
# n_components=2 needs 2 samples and passes every check. The same contracts
# are tested on 256-sample signals below.
_NEED_16 = "sklearn's check data has < 16 samples per signal; the method needs >= 16"
SHORT_DATA_CHECKS = {
    name: _NEED_16
    for name in [
        "check_dict_unchanged", "check_dont_overwrite_parameters", "check_dtype_object",
        "check_estimators_dtypes", "check_estimators_fit_returns_self",
        "check_estimators_nan_inf", "check_estimators_overwrite_params",
        "check_estimators_pickle", "check_f_contiguous_array_estimator", "check_fit2d_1sample",
        "check_fit2d_predict1d", "check_fit_check_is_fitted", "check_fit_idempotent",
        "check_fit_score_takes_y", "check_methods_sample_order_invariance",
        "check_methods_subset_invariance", "check_n_features_in",
        "check_n_features_in_after_fitting", "check_pipeline_consistency",
        "check_positive_only_tag_during_fit", "check_readonly_memmap_input",
        "check_transformer_data_not_an_array", "check_transformer_general",
        "check_transformer_preserve_dtypes",
    ]
}


@pytest.mark.filterwarnings("ignore:Wavelet packet level:UserWarning")  # tiny check data
@parametrize_with_checks([Decomposer(method="wpt", n_components=2)])
def test_sklearn_compatible_wpt(estimator, check):
    check(estimator)


@pytest.mark.parametrize(
    "estimator",
    [Decomposer(), Decomposer(method="lmd"), Decomposer(method="eemd", method_options={"trials": 2})],
    ids=["emd", "lmd", "eemd"],
)
def test_sklearn_compatible_min_length(estimator):
    """All checks pass except those whose data is too short, and those fail for that reason."""
    results = check_estimator(estimator, expected_failed_checks=SHORT_DATA_CHECKS, on_skip=None)
    assert not [r["check_name"] for r in results if r["status"] == "failed"]
    for r in results:
        if r["check_name"] in SHORT_DATA_CHECKS:
            assert r["status"] == "xfail", r["check_name"]
            err, chain = r["exception"], ""
            while err is not None:
                chain, err = chain + str(err), err.__cause__ or err.__context__
            assert "while a minimum of 16 is required by Decomposer" in chain, r["check_name"]


@pytest.fixture(scope="module")
def X():
    rng = np.random.default_rng(11)
    t = np.arange(N_TIMES) / 1024.0
    tones = np.sin(2 * np.pi * rng.uniform(50, 300, (6, 1)) * t)
    return tones + 0.2 * rng.standard_normal((6, N_TIMES))


PARAMS = [
    dict(method="emd"),
    dict(method="lmd", n_components=3),
    dict(method="wpt", n_components=8),
    dict(method="eemd", random_state=4, method_options={"trials": 3}),
    dict(method="ceemdan", random_state=4, method_options={"trials": 3}),
]


@pytest.mark.parametrize("params", PARAMS, ids=lambda p: p["method"])
def test_transform_matches_decompose(params, X):
    dec = Decomposer(**params).fit(X)
    Xt = dec.transform(X)
    k = dec.n_components_
    assert Xt.shape == (X.shape[0], k * N_TIMES) and Xt.dtype == np.float64
    comps = decompose(X, params["method"], n_components=k,
                      random_state=params.get("random_state"), **params.get("method_options", {}))
    np.testing.assert_array_equal(dec.unflatten(Xt), comps.transpose(1, 0, 2))
    np.testing.assert_array_equal(Xt.reshape(X.shape[0], k, N_TIMES), comps.transpose(1, 0, 2))
    np.testing.assert_allclose(dec.inverse_transform(Xt), X, atol=1e-12)


@pytest.mark.parametrize("params", PARAMS, ids=lambda p: p["method"])
def test_estimator_contracts(params, X):
    dec = Decomposer(**params)
    assert dec.get_params()["method"] == params["method"]
    Xt = dec.fit_transform(X)
    before = dict(dec.__dict__)
    np.testing.assert_array_equal(dec.transform(X), Xt)       # deterministic
    assert dec.__dict__.keys() == before.keys()
    np.testing.assert_array_equal(dec.transform(X[[3, 1]]), Xt[[3, 1]])  # subset/order
    again = pickle.loads(pickle.dumps(dec))
    np.testing.assert_array_equal(again.transform(X), Xt)
    np.testing.assert_array_equal(clone(dec).fit_transform(X), Xt)
    ro = X.copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(dec.transform(ro), Xt)
    with pytest.raises(ValueError, match="features"):
        dec.transform(X[:, :-1])


def test_random_state_none_and_generator(X):
    dec = Decomposer(method="eemd", method_options={"trials": 2}).fit(X)
    np.testing.assert_array_equal(dec.transform(X[:2]), dec.transform(X[:2]))
    gen = Decomposer(method="eemd", random_state=np.random.default_rng(0),
                     method_options={"trials": 2}).fit(X)
    assert isinstance(gen.seed_, int)
    assert Decomposer(method="emd").fit(X).seed_ is None


def test_in_pipeline(X):
    pipe = make_pipeline(Decomposer(method="wpt", n_components=4),
                         FunctionTransformer(lambda z: z.reshape(len(z), 4, -1).var(axis=-1)))
    assert pipe.fit_transform(X).shape == (X.shape[0], 4)


def test_fit_validates(X):
    with pytest.raises(ParameterError, match="'method'"):
        Decomposer(method="hht").fit(X)
    with pytest.raises(ParameterError, match="power of two"):
        Decomposer(method="wpt", n_components=3).fit(X)
    with pytest.raises(ParameterError, match="unexpected option 'trails'"):
        Decomposer(method="eemd", method_options={"trails": 3}).fit(X)
    with pytest.raises(TypeError, match="'method_options'"):
        Decomposer(method_options=[("trials", 3)]).fit(X)
    with pytest.raises(ValueError, match="minimum of 16 is required"):
        Decomposer().fit(X[:, :10])
    with pytest.raises(NotFittedError):
        Decomposer().transform(X)
    with pytest.raises(ParameterError, match="n_components \\* n_times"):
        Decomposer().fit(X).unflatten(np.zeros((2, 5)))
