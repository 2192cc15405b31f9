"""few_shot_split: exactly k per class, from a few recordings, never a recording on both sides."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.transfer import few_shot_split


def _windows(counts_per_class, *, label="severity"):
    """A target table of recordings with given numbers of windows: {class: [windows of rec 0, rec 1, ...]}."""
    rows = []
    for c, counts in counts_per_class.items():
        for r, n in enumerate(counts):
            for w in range(n):
                rows.append({"recording_id": f"c{c}-r{r}", "window_index": w, label: c, "x": float(len(rows))})
    return pd.DataFrame(rows)


@pytest.fixture
def target():
    # 3 classes, 8 recordings each of 1 to 5 windows
    rng = np.random.default_rng(0)
    return _windows({c: list(rng.integers(1, 6, 8)) for c in (0, 1, 2)})


@pytest.mark.parametrize("k", [0, 1, 5, 10])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_k_and_no_leak(target, k, seed):
    adapt_idx, test_idx, pool_idx = few_shot_split(target, k, random_state=seed, return_pool=True)
    counts = target.iloc[adapt_idx]["severity"].value_counts()
    assert len(adapt_idx) == 3 * k
    assert (counts == k).all() if k else counts.empty
    rec = target["recording_id"]
    assert set(rec.iloc[adapt_idx]).isdisjoint(rec.iloc[test_idx])
    assert set(rec.iloc[pool_idx]).isdisjoint(rec.iloc[test_idx])
    assert set(adapt_idx) <= set(pool_idx)
    # every window of every recording is in the pool or in the test set, never both
    assert sorted(np.concatenate([pool_idx, test_idx])) == list(range(len(target)))
    # each class keeps test recordings
    assert set(target.iloc[test_idx]["severity"]) == {0, 1, 2}


def test_pool_is_the_fewest_recordings_holding_k(target):
    _, _, pool_idx = few_shot_split(target, 4, random_state=0, return_pool=True)
    pool = target.iloc[pool_idx]
    for _, grp in pool.groupby("severity"):
        sizes = grp.groupby("recording_id").size()
        assert sizes.sum() >= 4
        assert sizes.sum() - sizes.max() < 4  # taken one by one until 4 windows are held: no spare recording


def test_fixed_pool_keeps_test_and_nests_adaptation(target):
    splits = {k: few_shot_split(target, k, random_state=5, pool_size=10) for k in (0, 1, 5, 10)}
    tests = {k: tuple(t) for k, (_, t) in splits.items()}
    assert len(set(tests.values())) == 1
    assert set(splits[1][0]) <= set(splits[5][0]) <= set(splits[10][0])


def test_reproducible_and_seed_dependent(target):
    a = few_shot_split(target, 3, random_state=1)
    b = few_shot_split(target, 3, random_state=1)
    c = few_shot_split(target, 3, random_state=2)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.array_equal(a[0], c[0])
    g = few_shot_split(target, 3, random_state=np.random.default_rng(1))
    assert len(g[0]) == 9


def test_keeps_a_test_recording_when_the_pool_would_take_all():
    t = _windows({0: [1, 10], 1: [1, 10]})
    for seed in range(6):
        adapt_idx, test_idx = few_shot_split(t, 5, random_state=seed)
        assert len(adapt_idx) == 10
        assert set(t.iloc[test_idx]["recording_id"]) == {"c0-r0", "c1-r0"}


def test_empty_target_raises():
    with pytest.raises(ParameterError, match="the target set is empty"):
        few_shot_split(_windows({0: [2]}).iloc[:0], 1)


def test_too_large_k_names_class_k_and_count():
    t = _windows({0: [3, 3, 3], 1: [2, 2]})
    with pytest.raises(ParameterError, match=r"k=5 labelled sample\(s\) per class requested, but class 1 has only 4 "
                                             r"sample\(s\) in the target set in 2 recording\(s\)"):
        few_shot_split(t, 5, random_state=0)
    few_shot_split(t, 2, random_state=0)  # 2 fit while one recording stays for the test
    with pytest.raises(ParameterError, match=r"pool_size=3"):
        few_shot_split(t, 1, pool_size=3, random_state=0)


def test_missing_class_raises_and_extra_class_warns():
    t = _windows({0: [2, 2], 1: [2, 2]})
    with pytest.raises(ParameterError, match=r"class\(es\) \[2\] of 'severity' are missing from the target set"):
        few_shot_split(t, 1, classes=[0, 1, 2])
    few_shot_split(t, 0, pool_size=0, classes=[0, 1, 2])  # k = 0 needs nothing per class
    with pytest.warns(UserWarning, match=r"class\(es\) \[1\].*left out"):
        adapt_idx, test_idx = few_shot_split(t, 1, classes=[0], random_state=0)
    assert set(t.iloc[np.concatenate([adapt_idx, test_idx])]["severity"]) == {0}


def test_other_errors(target):
    with pytest.raises(ParameterError, match="at least 0"):
        few_shot_split(target, -1)
    with pytest.raises(TypeError, match="must be an integer"):
        few_shot_split(target, 1.5)
    with pytest.raises(ParameterError, match="must be at least k"):
        few_shot_split(target, 3, pool_size=2)
    with pytest.raises(DataFormatError, match="lacks the label column 'grade'"):
        few_shot_split(target, 1, label="grade")
    bad = _windows({0: [2, 2], 1: [2, 2]})
    bad.loc[0, "severity"] = 1  # recording c0-r0 now has two labels
    with pytest.raises(ParameterError, match="c0-r0' has several 'severity' labels"):
        few_shot_split(bad, 1)


def test_custom_group_column():
    t = _windows({0: [2, 2, 2], 1: [2, 2, 2]}).rename(columns={"recording_id": "run"})
    adapt_idx, test_idx = few_shot_split(t, 2, group="run", random_state=0)
    assert set(t.run.iloc[adapt_idx]).isdisjoint(t.run.iloc[test_idx])


def test_within_recording_split_in_time_with_a_gap():
    # one recording per class, as many public data sets have: the recording split cannot work
    t = _windows({0: [12], 1: [12]}).sample(frac=1.0, random_state=0).reset_index(drop=True)
    with pytest.raises(ParameterError, match="has only 12 sample"):
        few_shot_split(t, 3, random_state=0)
    adapt_idx, test_idx, pool_idx = few_shot_split(t, 3, pool_size=5, random_state=0, return_pool=True,
                                                   split="within-recording", gap=2)
    assert len(adapt_idx) == 6 and set(adapt_idx) <= set(pool_idx)
    for c in (0, 1):
        pool_w = t.iloc[pool_idx].query("severity == @c")["window_index"]
        test_w = t.iloc[test_idx].query("severity == @c")["window_index"]
        assert sorted(pool_w) == [0, 1, 2, 3, 4]          # the first windows in time
        assert sorted(test_w) == list(range(7, 12))        # after a gap of 2 windows
    with pytest.raises(ParameterError, match="after a gap of 2 window"):
        few_shot_split(t, 10, random_state=0, split="within-recording", gap=2)
