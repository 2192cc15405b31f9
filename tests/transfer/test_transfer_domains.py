"""Domains: combining tables and batches of several domains, and selecting from the result."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.features import FEATURE_NAMES
from gearpipe.simulate import demo_signals
from gearpipe.transfer import combine_batches, combine_tables, select, select_mask


@pytest.fixture
def rng():
    return np.random.default_rng(3)


def _table(rng, n=6, *, prefix="r", classes=(0, 1), condition="a"):
    t = pd.DataFrame(rng.uniform(0, 1, (n, len(FEATURE_NAMES))), columns=list(FEATURE_NAMES))
    t["speed_hz"] = 30.0
    t["load"] = 0.0
    t["signal_id"] = [f"{prefix}{i}" for i in range(n)]
    t["recording_id"] = [f"{prefix}{i // 2}" for i in range(n)]
    t["severity"] = [classes[i % len(classes)] for i in range(n)]
    t["condition"] = condition
    return t


def test_combine_tables_adds_domain_and_keeps_rows(rng):
    sim, real = _table(rng, prefix="s"), _table(rng, 4, prefix="q")
    out = combine_tables({"sim": sim, "real": real})
    assert out["domain"].tolist() == ["sim"] * 6 + ["real"] * 4
    assert list(out.index) == list(range(10))
    np.testing.assert_array_equal(out[list(FEATURE_NAMES)].to_numpy(),
                                  np.vstack([sim[list(FEATURE_NAMES)], real[list(FEATURE_NAMES)]]))
    assert out["recording_id"].tolist()[:2] == ["s0", "s0"]  # no collision: ids untouched
    assert "domain" not in sim.columns  # inputs not changed


def test_combine_tables_names_missing_feature_columns(rng):
    sim, real = _table(rng), _table(rng, prefix="q").drop(columns=["c1_rms", "energy_entropy"])
    with pytest.raises(DataFormatError, match=r"table 'real' lacks the feature column\(s\) \['c1_rms', "
                                              r"'energy_entropy'\]"):
        combine_tables({"sim": sim, "real": real})
    with pytest.raises(DataFormatError, match="lacks the label column 'grade'"):
        combine_tables({"sim": sim, "real": _table(rng, prefix="q")}, label="grade")


def test_combine_tables_warns_on_classes_in_one_domain(rng):
    sim, real = _table(rng, classes=(0, 1, 2)), _table(rng, prefix="q", classes=(0, 1))
    with pytest.warns(UserWarning, match=r"class\(es\) \[2\] of 'severity' occur only in domain 'sim'"):
        combine_tables({"sim": sim, "real": real})


def test_combine_tables_label_kinds_must_match(rng):
    sim, real = _table(rng), _table(rng, prefix="q")
    real["severity"] = real["severity"].astype(str)
    with pytest.raises(ParameterError, match="numeric in some domains and text in others"):
        combine_tables({"sim": sim, "real": real})


def test_combine_tables_prefixes_colliding_ids(rng):
    sim, real = _table(rng), _table(rng)  # same ids r0.. in both
    with pytest.warns(UserWarning, match="prefixed"):
        out = combine_tables({"sim": sim, "real": real})
    assert out["recording_id"].iloc[0] == "sim:r0" and out["recording_id"].iloc[-1] == "real:r2"
    assert out.groupby("recording_id")["domain"].nunique().max() == 1
    with pytest.raises(ParameterError, match="occurs in domains 'sim' and 'real'"):
        combine_tables({"sim": sim, "real": real}, prefix_ids=False)
    out = combine_tables({"sim": _table(rng, prefix="s"), "real": real}, prefix_ids=True)
    assert out["signal_id"].iloc[0] == "sim:s0"


def test_combine_tables_conflicting_domain_column(rng):
    sim = _table(rng)
    sim["domain"] = "rig"
    with pytest.raises(ParameterError, match="already has a 'domain' column"):
        combine_tables({"sim": sim})


def test_combine_tables_warns_on_different_extraction_settings(rng):
    sim, real = _table(rng, prefix="s"), _table(rng, prefix="q")
    sim.attrs["features"] = {"method": "emd", "n_components": 4}
    real.attrs["features"] = {"method": "wpt", "n_components": 4}
    with pytest.warns(UserWarning, match="different settings"):
        out = combine_tables({"sim": sim, "real": real})
    assert out.attrs["domains"]["real"]["method"] == "wpt"


def test_combine_batches_adds_domain_and_prefixes():
    a = demo_signals(n_sets=2, frequencies=(20.0,), random_state=0)
    b = demo_signals(n_sets=2, frequencies=(40.0,), random_state=1)  # same demo-0000i ids
    with pytest.warns(UserWarning, match="prefixed"):
        out = combine_batches({"sim": a, "real": b})
    assert out.n_signals == a.n_signals + b.n_signals
    assert out.meta["domain"].tolist() == ["sim"] * 4 + ["real"] * 4
    assert out.meta["signal_id"].is_unique
    np.testing.assert_array_equal(out.signals[4:], b.signals)
    assert set(out.info["domains"]) == {"sim", "real"}
    assert "domain" not in a.meta.columns


def test_select_filters(rng):
    t = combine_tables({"sim": _table(rng, prefix="s", condition="a"), "real": _table(rng, prefix="q", condition="b")})
    assert len(select(t, domain="sim")) == 6
    assert select(t, {"domain": ["sim", "real"], "condition": "b"}).index.tolist() == list(range(6, 12))
    assert select(t, lambda df: df["severity"] == 1)["severity"].eq(1).all()
    assert len(select(t, domain="sim", severity=lambda s: s > 0)) == 3
    assert select_mask(t).all()
    with pytest.raises(ParameterError, match=r"'lab' does not occur in the table; present values are 'sim', 'real'"):
        select(t, domain="lab")
    with pytest.raises(ParameterError, match="Did you mean 'domain'"):
        select(t, domian="sim")
    with pytest.raises(ParameterError, match="one boolean per row"):
        select(t, lambda df: [True])
