"""Feature tables: windows in samples or revolutions, both feature families, settings that repeat."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.features import FEATURE_NAMES, INDICATOR_PREFIX, feature_columns, feature_table, features_from_settings
from gearpipe.simulate import default_config, generate_batch


@pytest.fixture(scope="module")
def batch():
    cfg = default_config()
    cfg.update(model="1dof", fs=10240.0, n_samples=3072, speeds=[30.0], loads=[20.0], repetitions=1,
               severities=[0.0, 0.8], warmup=0.01)
    return generate_batch(cfg, progress=False)


def test_families_and_settings(batch):
    table = feature_table(batch, features="all", window_revs=2, samples_per_rev=256, method="wpt", progress=False)
    cols = feature_columns(table)
    assert cols[:20] == list(FEATURE_NAMES)
    ind = [c for c in cols if c.startswith(INDICATOR_PREFIX)]
    assert "ind_fm4" in ind and "ind_log_sbr_mean" in ind
    # 9 revolutions at 30 Hz and 10240 Hz, one dropped at each end: 3 windows of 2 per signal
    assert table.groupby("recording_id").size().tolist() == [3, 3]
    settings = table.attrs["features"]
    assert settings["gear_teeth"] == 20 and settings["window_revs"] == 2 and settings["harmonics"][0] == 1
    again = features_from_settings(batch, settings)
    np.testing.assert_allclose(again[cols].to_numpy(), table[cols].to_numpy())
    # the crack raises the mean sideband ratio far above the healthy one
    by = table.groupby("severity")["ind_log_sbr_mean"].mean()
    assert by[1] - by[0] > 1.0


def test_the_harmonics_family_is_the_mesh_harmonic_levels_of_each_window(batch):
    from gearpipe.features import family_columns, mesh_harmonic_levels
    from gearpipe.order import angle_windows

    table = feature_table(batch, features="harmonics", window_revs=2, samples_per_rev=256, progress=False)
    h = table.attrs["features"]["harmonics"]
    cols = [f"{INDICATOR_PREFIX}mesh_level_h{k}" for k in h]
    assert feature_columns(table) == cols == family_columns(table, "harmonics")
    w = angle_windows(batch, 2, samples_per_rev=256)
    tsa = np.asarray(w.signals, float).reshape(w.n_signals, 2, 256).mean(axis=1)
    np.testing.assert_allclose(table[cols].to_numpy(), mesh_harmonic_levels(tsa, 20, harmonics=h), rtol=1e-5, atol=1e-6)
    full = feature_table(batch, features="all", window_revs=2, samples_per_rev=256, method="wpt", progress=False)
    assert family_columns(full, "harmonics") == cols and not set(cols) & set(family_columns(full, "indicators"))
    assert set(cols) <= set(family_columns(full, "all")) and set(cols) <= set(family_columns(full, "scale_free"))


def test_indicators_need_revolutions(batch):
    with pytest.raises(ParameterError, match="window_revs"):
        feature_table(batch, features="indicators", window=1024, progress=False)
    with pytest.raises(ParameterError, match="not both"):
        feature_table(batch, window=1024, window_revs=2, progress=False)
    with pytest.raises(ParameterError, match="below the first mesh order"):
        feature_table(batch, features="indicators", window_revs=2, samples_per_rev=32, progress=False)


def test_raw_statistics_of_the_same_windows(batch):
    from gearpipe.models import RAW_STAT_COLUMNS, raw_window_statistics
    from gearpipe.order import angle_windows

    table = feature_table(batch, features="sidebands", window_revs=2, samples_per_rev=256, raw_statistics=True,
                          progress=False)
    windows = angle_windows(batch, 2, samples_per_rev=256)
    np.testing.assert_allclose(table[list(RAW_STAT_COLUMNS)].to_numpy(),
                               raw_window_statistics(np.asarray(windows.signals, dtype=np.float64)))
    assert not set(RAW_STAT_COLUMNS) & set(feature_columns(table))  # not features of the pipeline


def test_the_sideband_pattern_family_is_the_sideband_ratios_of_each_mesh_harmonic(batch):
    from gearpipe.features import family_columns, sideband_ratios
    from gearpipe.order import angle_windows

    table = feature_table(batch, features="sideband_pattern", window_revs=2, samples_per_rev=256, progress=False)
    h = table.attrs["features"]["harmonics"]
    cols = [f"{INDICATOR_PREFIX}log_sbr_h{k}_s{s}" for k in h for s in (1, 2, 3)]
    assert feature_columns(table) == cols == family_columns(table, "sideband_pattern")
    w = angle_windows(batch, 2, samples_per_rev=256)
    tsa = np.asarray(w.signals, float).reshape(w.n_signals, 2, 256).mean(axis=1)
    np.testing.assert_allclose(table[cols].to_numpy(), sideband_ratios(tsa, 20, harmonics=h), rtol=1e-5, atol=1e-6)
    # the crack's once-per-revolution modulation raises the first sidebands of the higher harmonics (at the
    # first, a healthy short record's start-up leaves sidebands of its own)
    by = table.groupby("severity")[cols[::3]].mean()
    rise = by.loc[by.index.max()] - by.loc[by.index.min()]
    assert (rise.iloc[1:] > 0.5).all() and rise.mean() > 0.5
    full = feature_table(batch, features="all", window_revs=2, samples_per_rev=256, method="wpt", progress=False)
    assert family_columns(full, "sideband_pattern") == cols and not set(cols) & set(family_columns(full, "indicators"))
    assert set(cols) <= set(family_columns(full, "all")) and not set(cols) & set(family_columns(full, "scale_free"))
    # the mean ratios (the 'sidebands' family) are the means of this pattern over the harmonics
    np.testing.assert_allclose(full[cols[::3]].mean(axis=1), full[f"{INDICATOR_PREFIX}log_sbr_mean_s1"], atol=1e-5)


def test_level_drift_removed_before_the_windows_are_cut(batch):
    from gearpipe.models import RAW_STAT_COLUMNS
    from gearpipe.order import angle_windows

    kw = dict(features="indicators", window_revs=2, samples_per_rev=256, progress=False, raw_statistics=True)
    kept = feature_table(batch, **kw)
    flat = feature_table(batch, level_drift="remove", **kw)
    assert kept.attrs["features"]["level_drift"] == "keep" and flat.attrs["features"]["level_drift"] == "remove"
    # the features are those of the windows cut from the records without their drift
    w = angle_windows(batch, 2, samples_per_rev=256, level_drift="remove")
    tsa = np.asarray(w.signals, float).reshape(w.n_signals, 2, 256).mean(axis=1)
    from gearpipe.features import INDICATOR_NAMES, gear_indicators

    cols = feature_columns(flat)
    assert not np.allclose(flat[cols].to_numpy(), kept[cols].to_numpy())
    classic = [INDICATOR_PREFIX + n.lower() for n in INDICATOR_NAMES]
    np.testing.assert_allclose(flat[classic].to_numpy(), gear_indicators(tsa, 20), rtol=1e-4, atol=1e-6)
    # the plain baseline's statistics stay those of the tracked windows
    np.testing.assert_allclose(flat[list(RAW_STAT_COLUMNS)].to_numpy(), kept[list(RAW_STAT_COLUMNS)].to_numpy())
    again = features_from_settings(batch, flat.attrs["features"])
    np.testing.assert_allclose(again[cols].to_numpy(), flat[cols].to_numpy())
    with pytest.raises(ParameterError, match="revolutions"):
        feature_table(batch, window=1024, level_drift="remove", progress=False)
    with pytest.raises(ParameterError, match="level_drift"):
        feature_table(batch, window_revs=2, level_drift="flat", progress=False)
