"""The gap report: the folder (Markdown, JSON, CSV, PNG), its atomic writing, the figures, the MLflow run."""
import dataclasses
import json
import shutil
import warnings

import matplotlib.image as mpimg
import mlflow
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from threadpoolctl import threadpool_limits

from gearpipe._validation import ParameterError
from gearpipe.gap import AdditiveNoise, _report, diagnose_gap
from gearpipe.gap._report import (
    log_report,
    plot_conditions,
    plot_feature_distributions,
    plot_order_spectra,
    plot_shrinkage,
    report_markdown,
    report_metrics,
    write_report,
)
from gearpipe.simulate import default_config, generate_batch
from gearpipe.tracking import Tracker

FIGURES = {"feature_distributions.png", "order_spectra.png", "shrinkage.png", "conditions.png", "classes.png"}
TABLES = {"measures.csv", "ranking.csv", "combination.csv", "features.csv", "bands.csv", "conditions.csv",
          "classes.csv", "remaining.csv"}


def _config():
    cfg = default_config()
    # 60 Hz, not 30: at 30 Hz 2048 samples hold under 3 input-shaft revolutions, too few for the order features
    cfg.update(n_samples=2048, speeds=[60.0], loads=[30.0], repetitions=6, severities=[0.0, 0.5], model="1dof",
               warmup=0.005)
    return cfg


@pytest.fixture(scope="module")
def diagnosis():
    """A simulation against a 'recording' of another seed with a hidden AdditiveNoise(snr_db=10)."""
    cfg = _config()
    sim = generate_batch(cfg, progress=False)
    real = AdditiveNoise(snr_db=10.0).apply(generate_batch(dict(cfg, seed=1), progress=False), random_state=1)
    # one BLAS thread: the many tiny logistic regressions run several times faster than with a thread pool
    with warnings.catch_warnings(), threadpool_limits(1, user_api="blas"):
        warnings.simplefilter("ignore", UserWarning)  # 6 signals per group: the low-power warning
        return diagnose_gap(sim, real, effects=["AdditiveNoise", "MainsInterference"], budget=12, n_boot=20)


@pytest.fixture(scope="module")
def report(diagnosis, tmp_path_factory):
    return write_report(diagnosis, tmp_path_factory.mktemp("report") / "gap-report", title="Test gap report")


def _unexplained(d):
    """The same diagnosis as if no effect had removed the gap (the rendering of the other branch)."""
    return dataclasses.replace(d, verdict="unexplained", status="unexplained", effects=[],
                               combination=d.combination.iloc[:0], residual_localisation=d.localisation, explained_features=d.sim_features)


def _siblings(path):
    return sorted(p.name for p in path.parent.iterdir() if p.name != path.name)


# ----------------------------------------------------------------------------- the folder
def test_fixture_finds_the_hidden_noise(diagnosis):
    assert diagnosis.verdict == "AdditiveNoise"
    assert diagnosis.measures.loc["mmd", "shrinkage"] > 0.5


def test_report_folder_layout(report):
    assert sorted(p.name for p in report.iterdir()) == ["diagnosis.json", "figures", "report.md", "tables"]
    assert {p.name for p in (report / "figures").iterdir()} == FIGURES
    assert {p.name for p in (report / "tables").iterdir()} == TABLES | {"frequency_bands.csv"}
    assert _siblings(report) == []  # no temporary folder left beside it


def test_report_md_names_verdict_effects_and_sections(report, diagnosis):
    text = (report / "report.md").read_text()
    assert text.startswith("# Test gap report\n")
    assert f"**Verdict: {diagnosis.headline}.**" in text and diagnosis.verdict in diagnosis.headline
    verdict_par = text.split("## Gap measures")[0]
    for effect in diagnosis.effects:
        assert f"**{effect['name']}**" in verdict_par
        for name, value in effect["params"].items():
            shown = format(value, ".3g") if isinstance(value, float) else str(value)
            assert f"{name} = {shown}" in verdict_par  # the calibrated parameters, in plain words
    for section in ("## Gap measures", "## Effect ranking", "## Greedy combination", "## Where the gap lies",
                    "### Features", "### Order bands", "### Conditions", "### Classes", "## What remains",
                    "## Frequency bands", "## Figures", "## Settings"):
        assert section in text
    assert f"| MMD | {diagnosis.measures.loc['mmd', 'baseline']:.4g} [" in text
    for name in FIGURES:
        assert f"](figures/{name})" in text
    top = diagnosis.localisation["features"]["feature"].iloc[0]
    assert f"`{top}`" in text.split("### Features")[1]
    for effect in diagnosis.ranking["effect"]:
        assert f"| {effect} |" in text.split("## Effect ranking")[1]


def test_json_round_trips_verdict_and_measures(report, diagnosis):
    data = json.loads((report / "diagnosis.json").read_text())
    assert data["verdict"] == diagnosis.verdict and data["explained"] is diagnosis.explained
    assert [e["name"] for e in data["effects"]] == [e["name"] for e in diagnosis.effects]
    measures = pd.DataFrame(data["measures"]).set_index("index")
    expected = diagnosis.measures
    assert list(measures.index) == list(expected.index)
    for col in expected.columns:
        np.testing.assert_allclose(measures[col].astype(float), expected[col].astype(float), rtol=1e-12)
    assert data == json.loads(json.dumps(diagnosis.to_dict(), default=str))


def test_figures_are_valid_images(report):
    for name in FIGURES:
        raw = (report / "figures" / name).read_bytes()
        assert raw[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(report / "figures" / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
        assert img[..., :3].std() > 0.05  # something drawn, not a blank canvas


def test_tables_load_with_their_columns(report, diagnosis):
    t = {p.stem: pd.read_csv(p) for p in (report / "tables").glob("*.csv")}
    assert list(t["measures"].columns) == ["measure"] + list(diagnosis.measures.columns)
    assert t["measures"]["measure"].tolist() == ["mmd", "auc", "classifier"]  # two classes a side
    r = t["ranking"]
    assert {"rank", "effect", "params", "shrinkage", "shrinkage_low", "shrinkage_high", "significant",
            "shrinkage_mmd", "shrinkage_auc"} <= set(r.columns)
    assert r["effect"].tolist() == diagnosis.ranking["effect"].tolist() and r["rank"].tolist() == [1, 2]
    assert json.loads(r["params"].iloc[0]) == pytest.approx(diagnosis.ranking["params"].iloc[0])
    c = t["combination"]
    assert list(c.columns) == list(diagnosis.combination.columns) and len(c) == len(diagnosis.combination)
    f = t["features"]
    assert {"rank", "feature", "wasserstein", "wasserstein_low", "wasserstein_high", "mean_shift", "std_ratio",
            "importance", "share", "wasserstein_after"} <= set(f.columns)
    assert len(f) == diagnosis.sim_features.shape[1]
    b = t["bands"]
    assert {"band", "n_bins", "gap_db", "residual_gap_db"} <= set(b.columns) and len(b) == len(diagnosis.bands)
    assert {"band", "gap_db", "residual_gap_db"} <= set(t["frequency_bands"].columns)
    for name, key in (("conditions", "condition"), ("classes", "class")):
        assert {"rank", key, "n_sim", "n_real", "mmd", "auc", "low_power", "mmd_after", "auc_after"} <= set(
            t[name].columns)
    assert len(t["conditions"]) == 1 and sorted(t["classes"]["class"]) == [0, 1]
    rem = t["remaining"]
    assert list(rem.columns) == ["kind", "part", "before", "after", "remaining", "unit"]
    n_f, n_b = len(diagnosis.remaining["features"]), len(diagnosis.remaining["bands"])
    assert (rem["kind"] == "feature").sum() == n_f and (rem["kind"] == "band").sum() == n_b


# ----------------------------------------------------------------------------- atomic writing
def test_existing_folder_is_refused_and_kept(report, diagnosis):
    before = (report / "report.md").read_text()
    with pytest.raises(FileExistsError, match="already exists"):
        write_report(diagnosis, report)
    assert (report / "report.md").read_text() == before
    assert _siblings(report) == []


def test_overwrite_replaces_the_report(report, diagnosis, tmp_path):
    target = tmp_path / "rep"
    shutil.copytree(report, target)
    (target / "stale.txt").write_text("from an older report")
    assert write_report(diagnosis, target, overwrite=True, title="Second") == target
    assert not (target / "stale.txt").exists()
    assert (target / "report.md").read_text().startswith("# Second\n")
    assert {p.name for p in (target / "figures").iterdir()} == FIGURES
    assert _siblings(target) == []


def test_overwrite_never_replaces_a_folder_that_is_not_a_report(diagnosis, tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "precious.npy").write_text("x")
    with pytest.raises(FileExistsError, match="not a gap report"):
        write_report(diagnosis, tmp_path / "data", overwrite=True)
    assert (tmp_path / "data" / "precious.npy").read_text() == "x"


@pytest.mark.parametrize("existing", [True, False])
def test_failure_while_writing_leaves_no_trace(report, diagnosis, tmp_path, monkeypatch, existing):
    target = tmp_path / "rep"
    if existing:
        shutil.copytree(report, target)
    before = sorted(p.relative_to(target) for p in target.rglob("*")) if existing else None

    def broken(*args, **kwargs):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(_report, "plot_shrinkage", broken)
    with pytest.raises(RuntimeError, match="plotting failed"):
        write_report(diagnosis, target, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == (["rep"] if existing else [])
    if existing:
        assert sorted(p.relative_to(target) for p in target.rglob("*")) == before
        assert (target / "report.md").read_text() == (report / "report.md").read_text()


# ----------------------------------------------------------------------------- rendering
def test_unexplained_report_says_so_and_where_the_gap_lies(diagnosis):
    d = _unexplained(diagnosis)
    text = report_markdown(d)
    assert "**Verdict: unexplained.**" in text and "no effect is combined" in text
    verdict_par = text.split("## Gap measures")[0]
    top = diagnosis.ranking.iloc[0]
    assert f"The best candidate, {top['effect']}" in verdict_par
    feats = diagnosis.localisation["features"]["feature"].head(3)
    assert "The gap lies mostly in features " + ", ".join(f"`{f}`" for f in feats) in verdict_par
    assert "No effect was applied" in text
    assert "with the effects" not in text.split("## Where the gap lies")[1].split("## What remains")[0]
    ax = plot_order_spectra(d).axes[0]
    assert len(ax.get_lines()) == 2  # recorded and simulated; no 'with the effects' curve


def test_report_without_frequency_bands_or_effects(diagnosis, tmp_path):
    d = dataclasses.replace(_unexplained(diagnosis), frequency_bands=None)
    out = write_report(d, tmp_path / "rep")
    assert not (out / "tables" / "frequency_bands.csv").exists()
    assert {p.name for p in (out / "figures").iterdir()} == FIGURES
    text = (out / "report.md").read_text()
    assert "## Frequency bands" not in text and "**Verdict: unexplained.**" in text
    assert json.loads((out / "diagnosis.json").read_text())["frequency_bands"] is None


def test_plot_functions_return_figures(diagnosis):
    fig = plot_feature_distributions(diagnosis, features=["kurtosis", "floor0"])
    assert isinstance(fig, Figure) and len([a for a in fig.axes if a.get_visible()]) == 2
    assert len(plot_feature_distributions(diagnosis).axes) == 6
    spec = plot_order_spectra(diagnosis, n_highlight=3)
    assert len(spec.axes[0].get_lines()) == 3 and len(spec.legends[0].get_texts()) == 3
    shrink = plot_shrinkage(diagnosis)
    assert [t.get_text() for t in shrink.axes[0].get_yticklabels()] == diagnosis.ranking["effect"].tolist()
    assert isinstance(plot_conditions(diagnosis, by="classes"), Figure)
    with pytest.raises(ParameterError, match="not features"):
        plot_feature_distributions(diagnosis, features=["no_such_feature"])
    with pytest.raises(ParameterError):
        plot_conditions(diagnosis, by="speeds")


def test_report_metrics(diagnosis):
    m = report_metrics(diagnosis)
    assert m["mmd_residual"] == pytest.approx(diagnosis.measures.loc["mmd", "residual"])
    assert m["explained"] == 1.0 and m["n_effects"] == len(diagnosis.effects)
    assert {"mmd_baseline", "auc_baseline", "auc_residual", "mmd_shrinkage", "mmd_pvalue_residual",
            "shrinkage.AdditiveNoise", "shrinkage.MainsInterference"} <= set(m)
    assert all(np.isfinite(v) for v in m.values())


# ----------------------------------------------------------------------------- MLflow
def test_log_report_creates_one_run_with_metrics_and_artifacts(diagnosis, tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    run_id = log_report(diagnosis, Tracker(uri, "gap-test"), params={"sim": "a/b"})
    client = mlflow.MlflowClient(tracking_uri=uri)
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.info.run_name == "gap-diagnose"
    assert run.data.metrics["mmd_residual"] == pytest.approx(diagnosis.measures.loc["mmd", "residual"])
    assert run.data.metrics["explained"] == 1.0
    assert run.data.params["sim"] == "a/b" and run.data.params["measure"] == "mmd"
    assert run.data.tags["gearpipe.gap_verdict"] == diagnosis.verdict
    names = {a.path for a in client.list_artifacts(run_id)}
    assert {"report.md", "diagnosis.json", "figures", "tables"} <= names
    assert {a.path for a in client.list_artifacts(run_id, "figures")} == {f"figures/{f}" for f in FIGURES}
    assert "tables/ranking.csv" in {a.path for a in client.list_artifacts(run_id, "tables")}


def test_ranking_has_one_table_per_quantity(report, diagnosis):
    """MMD shrinkage, domain AUC, classifier gap and parameters each in their own table; identification marked."""
    from gearpipe.gap._report import _share

    ranking = (report / "report.md").read_text().split("## Effect ranking")[1].split("## Greedy combination")[0]
    for table in ("### Share of the MMD gap removed", "### Domain classifier AUC", "### Classifier gap",
                  "### Calibrated parameters"):
        assert table in ranking
    params = ranking.split("### Calibrated parameters")[1]
    named = diagnosis.effects[0]["name"]
    assert f"| {named} | snr_db |" in params and ("| identified |" in params or "**not identified**" in params)
    assert _share(1.04, 0.9, 1.1) == "1.00 (flagged: 1.04 > 1, sampling noise) [0.90, 1.00]"
    assert _share(0.5) == "0.50" and _share(np.nan) == "–"


def test_headline_says_which_resimulated_value_is_not_identified(diagnosis):
    # a relief amount on the ridge far above the static deflection must not read as a measured value
    effect = dict(diagnosis.effects[0], resimulate="a linear tip relief of 37.5 um over 2.59 mm",
                  unidentified=["amount_um"])
    d = dataclasses.replace(diagnosis, effects=[effect])
    assert "re-simulate with a linear tip relief of 37.5 um over 2.59 mm (amount_um not identified by the data)" \
        in d.headline
    d = dataclasses.replace(diagnosis, effects=[dict(effect, unidentified=[])])
    assert d.headline.endswith("re-simulate with a linear tip relief of 37.5 um over 2.59 mm")
