"""Scaling to [0, 1] on training data, out-of-range reporting, the condition columns."""
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.compose import ColumnTransformer
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

from gearpipe._validation import ParameterError
from gearpipe.features import (
    CONDITION_COLUMNS,
    FEATURE_NAMES,
    ConditionAppender,
    OutOfRangeWarning,
    UnitRangeScaler,
)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(11)


@pytest.fixture(scope="module")
def table(rng):
    n = 40
    df = pd.DataFrame(rng.gamma(2.0, 3.0, (n, 20)) * rng.uniform(0.01, 100, 20), columns=list(FEATURE_NAMES))
    df["speed_hz"] = rng.choice([20.0, 25.0, 30.0], n)
    df["load"] = rng.choice([0.0, 50.0, 90.0], n)
    df["severity"] = np.where(df["c1_kurtosis"] > df["c1_kurtosis"].median(), "severe", "healthy")
    df["recording_id"] = [f"r{i % 5}" for i in range(n)]
    return df


@parametrize_with_checks([UnitRangeScaler(), UnitRangeScaler(clip=True, tol=0.1)])
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_training_data_map_to_unit_range_exactly(rng):
    X = rng.standard_normal((50, 6)) * rng.uniform(1e-3, 1e3, 6) + rng.uniform(-100, 100, 6)
    Xt = UnitRangeScaler().fit_transform(X)
    assert np.all(Xt >= 0.0) and np.all(Xt <= 1.0)
    np.testing.assert_array_equal(Xt.min(axis=0), 0.0)
    np.testing.assert_array_equal(Xt.max(axis=0), 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning on the training data
        UnitRangeScaler().fit(X).transform(X)
    np.testing.assert_allclose(UnitRangeScaler().fit(X).inverse_transform(Xt), X, rtol=1e-12, atol=1e-9)


def test_out_of_range_is_reported_not_hidden(rng):
    X = rng.uniform(0, 10, (30, 3))
    scaler = UnitRangeScaler().fit(X)
    before = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(scaler).items()}
    new = np.array([[5.0, 5.0, 5.0], [20.0, 5.0, -10.0], [5.0, 5.0, 5.0], [5.0, 5.0, 5.0]])
    with pytest.warns(OutOfRangeWarning, match=r"2 of 12 values in 2 of 3 feature\(s\).*x0: 25\.0%.*unclipped") as rec:
        Xt = scaler.transform(new)
    assert rec[0].filename == __file__  # attributed to the caller's line
    lo, hi = X.min(0), X.max(0)
    assert Xt[1, 0] == pytest.approx((20 - lo[0]) / (hi[0] - lo[0])) and Xt[1, 0] > 1
    assert Xt[1, 2] < 0
    report = scaler.out_of_range_report(new)
    assert list(report.index) == ["x0", "x1", "x2"]
    assert report.loc["x0", "n_above"] == 1 and report.loc["x2", "n_below"] == 1
    assert report.loc["x1", "fraction_out"] == 0 and report.loc["x0", "fraction_out"] == 0.25
    assert report.loc["x0", "scaled_max"] == pytest.approx(Xt[1, 0])
    # it never learns from new data
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(scaler, k), v)
    assert set(vars(scaler)) == set(before)


def test_clip_is_not_silent(rng):
    X = rng.uniform(0, 1, (20, 2))
    scaler = UnitRangeScaler(clip=True).fit(X)
    with pytest.warns(OutOfRangeWarning, match="clipped to"):
        Xt = scaler.transform([[3.0, -3.0]])
    np.testing.assert_array_equal(Xt, [[1.0, 0.0]])
    assert scaler.out_of_range_report([[3.0, -3.0]])["scaled_max"].iloc[0] > 1  # the report sees through clipping


def test_tolerance_and_constant_feature():
    X = np.array([[0.0, 2.0], [1.0, 2.0]])
    scaler = UnitRangeScaler(tol=1e-3).fit(X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scaler.transform([[1.0005, 2.0]])  # within tol
    np.testing.assert_array_equal(scaler.transform(X)[:, 1], 0.0)
    with pytest.warns(OutOfRangeWarning, match="x1"):
        scaler.transform([[0.5, 2.5]])


def test_feature_names_and_nan(table):
    scaler = UnitRangeScaler().fit(table[list(FEATURE_NAMES)])
    assert list(scaler.get_feature_names_out()) == list(FEATURE_NAMES)
    bad = table[list(FEATURE_NAMES)].copy()
    bad.iloc[3, 8] = np.nan
    with pytest.raises(ParameterError, match="NaN or inf.*'c1_kurtosis' \\(column 8\\) at row 3"):
        scaler.transform(bad)
    out = UnitRangeScaler().set_output(transform="pandas").fit_transform(table[list(FEATURE_NAMES)])
    assert list(out.columns) == list(FEATURE_NAMES)


def test_condition_appender(table):
    app = ConditionAppender().fit(table)
    Xt = app.transform(table)
    assert Xt.shape == (len(table), 22)
    assert list(app.get_feature_names_out()) == [*FEATURE_NAMES, *CONDITION_COLUMNS]
    np.testing.assert_array_equal(Xt.min(0), 0.0)
    np.testing.assert_array_equal(Xt.max(0), 1.0)
    speed = table["speed_hz"].to_numpy()
    np.testing.assert_allclose(Xt[:, 20], (speed - 20) / 10)
    out = ConditionAppender().set_output(transform="pandas").fit(table).transform(table)
    assert list(out.columns) == [*FEATURE_NAMES, "speed_hz", "load"]
    # a new operating condition is reported, with its column named
    new = table.copy()
    new["speed_hz"] = 40.0
    with pytest.warns(OutOfRangeWarning, match=r"ConditionAppender.transform.*speed_hz: 100\.0%.*max 2\b"):
        Xn = app.transform(new)
    assert np.all(Xn[:, 20] == 2.0)
    assert app.out_of_range_report(new).loc["speed_hz", "fraction_out"] == 1.0
    # no conditions: just the features
    assert ConditionAppender(condition_columns=()).fit_transform(table).shape == (len(table), 20)


def test_condition_appender_errors(table):
    with pytest.raises(ParameterError, match=r"lacks the column\(s\) \['load'\].*Did you mean"):
        ConditionAppender(condition_columns=("speed_hz", "load")).fit(table.drop(columns="load").assign(loads=1.0))
    app = ConditionAppender().fit(table)
    with pytest.raises(ParameterError, match=r"lacks the column\(s\) \['c1_rms'\]"):
        app.transform(table.drop(columns="c1_rms"))
    with pytest.raises(TypeError, match="must be a pandas DataFrame"):
        app.transform(table[list(FEATURE_NAMES)].to_numpy())
    with pytest.raises(TypeError, match=r"\['severity'\] must be numeric"):
        ConditionAppender(condition_columns=("severity",)).fit(table)
    with pytest.raises(ParameterError, match="more than once"):
        ConditionAppender(condition_columns=("c1_rms",)).fit(table)


@pytest.mark.filterwarnings("ignore::gearpipe.features.OutOfRangeWarning")
def test_composes_in_pipeline(table):
    pipe = Pipeline([("scale", ConditionAppender()), ("clf", LogisticRegression(max_iter=1000))])
    pipe.fit(table.iloc[:30], table["severity"].iloc[:30])
    assert pipe.predict(table.iloc[30:]).shape == (10,)
    cols = [*FEATURE_NAMES, *CONDITION_COLUMNS]
    ct = ColumnTransformer([("unit", UnitRangeScaler(), cols)])
    np.testing.assert_allclose(ct.fit_transform(table), ConditionAppender().fit_transform(table))
