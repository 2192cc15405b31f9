"""Acceptance on the seed's demonstration signals (seed 000, eq. 4): the projection removes the condition.

Damped sinusoids at 20, 40, 60 and 80 Hz (the conditions; chance 25 %) with
two amplitude levels (the severity; chance 50 %), 50 sets each, 1024 points.
Features by EMD, scaled to [0, 1] on the training folds, cross-validated by
recording (each demo signal is its own recording). The projection is linear,
so the acceptance is judged with the linear probe; the nonlinear probe (a
random forest) is reported alongside: it still reads part of the condition.
"""
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from gearpipe.features import FEATURE_NAMES, UnitRangeScaler, extract_features
from gearpipe.project import ConditionProjection, projection_diagnostics
from gearpipe.simulate import demo_signals


def _probes():
    return {
        "logreg": make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000)),
        "rf": RandomForestClassifier(n_estimators=100, random_state=0),
    }


def _report(table, probes):
    return projection_diagnostics(
        table[list(FEATURE_NAMES)].to_numpy(),
        table["severity"],
        table["condition"],
        projection=ConditionProjection(),  # the defaults: n_components='auto', 95 % of the scatter
        groups=table["recording_id"],
        preprocessor=UnitRangeScaler(),
        probes=probes,
        random_state=0,
    )


@pytest.fixture(scope="module")
def batch():
    return demo_signals(random_state=0)


@pytest.fixture(scope="module")
def emd_report(batch):
    table = extract_features(batch, method="emd", progress=False)
    return _report(table, _probes())


def test_demo_layout(batch):
    meta = batch.meta
    assert batch.signals.shape == (400, 1024)
    assert sorted(meta["condition"].unique()) == ["f20hz", "f40hz", "f60hz", "f80hz"]
    assert meta["recording_id"].is_unique


def test_condition_falls_to_chance_and_severity_is_kept(emd_report):
    print("\n" + emd_report.round(3).to_string())
    lin = emd_report.loc["logreg"]
    assert lin.loc["condition", "chance"] == 0.25
    assert lin.loc["condition", "before"] > lin.loc["condition", "chance"] + 0.2  # there is something to remove
    assert lin.loc["condition", "after"] <= lin.loc["condition", "chance"] + 0.10
    assert lin.loc["class", "before"] - lin.loc["class", "after"] < 0.05
    assert emd_report.attrs["n_components"] == [2] * 5


def test_nonlinear_probe_still_reads_some_condition(emd_report):
    """Recorded, not required: a linear projection cannot remove nonlinear condition structure."""
    rf = emd_report.loc["rf"]
    assert rf.loc["condition", "after"] < rf.loc["condition", "before"]
    assert rf.loc["condition", "after"] > rf.loc["condition", "chance"] + 0.05
    assert rf.loc["class", "after"] > 0.85


@pytest.mark.xfail(
    strict=True,
    reason="With wavelet-packet features the condition moves the features along the severity direction "
    "(cosine ~0.96 between the top nuisance direction and the class-mean difference: the band energy grows "
    "with the amplitude and falls with the frequency-set decay), so removing it costs ~20 points of severity.",
)
def test_wpt_features_keep_severity(batch):
    table = extract_features(batch, method="wpt", progress=False)
    lin = _report(table, {"logreg": _probes()["logreg"]}).loc["logreg"]
    assert lin.loc["condition", "after"] <= lin.loc["condition", "chance"] + 0.10
    assert lin.loc["class", "before"] - lin.loc["class", "after"] < 0.05
