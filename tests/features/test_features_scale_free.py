"""The 'scale_free' family: exactly the features a gain on the signal leaves unchanged."""
import numpy as np
import pytest

from gearpipe.features import LEVEL_FEATURES, family_columns, feature_table
from gearpipe.simulate import default_config, generate_batch


@pytest.fixture(scope="module")
def tables():
    cfg = default_config()
    cfg.update(n_samples=4096, speeds=[30.0], loads=[20.0], repetitions=1, severities=[0.0, 0.5], model="1dof",
               warmup=0.005)
    batch = generate_batch(cfg, progress=False)
    louder = batch.subset(np.arange(batch.n_signals))
    louder.signals = batch.signals * 3.0  # a sensor three times as sensitive
    return (feature_table(batch, features="all", window_revs=4, progress=False),
            feature_table(louder, features="all", window_revs=4, progress=False))


def test_level_features_are_those_a_gain_changes(tables):
    quiet, loud = tables
    cols = family_columns(quiet, "all")
    # change against each column's own scale (log ratios sit near zero, so not a ratio per value)
    change = (loud[cols] - quiet[cols]).abs().max() / quiet[cols].abs().max()
    assert sorted(change.index[change > 1e-4]) == sorted(LEVEL_FEATURES)
    assert change[list(LEVEL_FEATURES)].min() > 0.5
    # 'scale_free' is 'all' without the level features and without the sideband pattern (the suite's choice)
    pattern = set(family_columns(quiet, "sideband_pattern"))
    assert set(family_columns(quiet, "scale_free")) == set(cols) - set(LEVEL_FEATURES) - pattern
    assert set(family_columns(quiet, "harmonics")) <= set(family_columns(quiet, "scale_free"))


def test_scale_free_extraction_drops_the_level_columns():
    cfg = default_config()
    cfg.update(n_samples=4096, speeds=[30.0], loads=[20.0], repetitions=1, severities=[0.0, 0.5], model="1dof",
               warmup=0.005)
    table = feature_table(generate_batch(cfg, progress=False), features="scale_free", window_revs=4, progress=False)
    assert not set(LEVEL_FEATURES) & set(table.columns)
    assert table.attrs["features"]["features"] == "scale_free"
    assert family_columns(table, "scale_free") == table.attrs["features"]["feature_names"]
