"""Condition corrections that extrapolate: linear in the physical condition, or relative to healthy references."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.project import ConditionRegression, HealthyReference


def _features(rng, speeds, classes=(0, 1, 2), n=30):
    """Feature = class offset + speed slope + noise; two features with different slopes."""
    rows, y, sp = [], [], []
    for c in classes:
        for s in speeds:
            base = np.array([c * 1.0, -c * 0.5]) + np.array([0.05, 0.02]) * s
            rows.append(base + 0.01 * rng.standard_normal((n, 2)))
            y += [c] * n
            sp += [s] * n
    return np.vstack(rows), np.array(y), np.array(sp, float)


@pytest.mark.parametrize("reference", ["within-class", "healthy"])
def test_regression_extrapolates_to_an_unseen_speed(reference):
    rng = np.random.default_rng(0)
    X, y, sp = _features(rng, [20.0, 30.0])
    reg = ConditionRegression(reference=reference).fit(X, y, conditions=sp)
    np.testing.assert_allclose(reg.coef_[0], [0.05, 0.02], atol=2e-3)
    Xt, yt, spt = _features(rng, [40.0])
    corrected = reg.transform(Xt, conditions=spt)
    train = reg.transform(X, conditions=sp)
    # at 40 Hz every class lands where it sat in training (the raw features are 0.5 and 0.2 off)
    for c in (0, 1, 2):
        np.testing.assert_allclose(corrected[yt == c].mean(0), train[y == c].mean(0), atol=0.01)
    assert np.abs(Xt[yt == 0].mean(0) - X[y == 0].mean(0)).max() > 0.1


def test_healthy_reference_uses_reference_rows_at_a_new_condition():
    rng = np.random.default_rng(1)
    X, y, sp = _features(rng, [20.0, 30.0])
    ref = HealthyReference().fit(X, y, groups=sp)
    Xt, yt, spt = _features(rng, [40.0])
    with pytest.raises(ParameterError, match="condition '40.0' was not seen in training"):
        ref.transform(Xt, groups=spt)
    flags = (yt == 0) & (np.arange(len(yt)) % 2 == 0)
    out = ref.transform(Xt, groups=spt, reference=flags)
    train = ref.transform(X, groups=sp)
    # in units of the healthy spread: the speed moved the raw features by about 50 of them
    raw_shift = (Xt[yt == 1].mean(0) - X[(y == 1) & (sp == 30)].mean(0)) / ref.scale_
    assert np.abs(raw_shift).min() > 15
    for c in (1, 2):
        np.testing.assert_allclose(out[yt == c].mean(0), train[y == c].mean(0), atol=1.5)
    # healthy rows sit at zero after the correction
    assert np.abs(out[yt == 0].mean(0)).max() < 1.5


def test_regression_ignores_the_scatter_of_a_single_set_point():
    rng = np.random.default_rng(2)
    X, y, sp = _features(rng, [30.0])
    sp = sp + 0.3 * rng.standard_normal(sp.size)  # 1 % speed scatter, no trend to learn
    reg = ConditionRegression().fit(X, y, conditions=np.c_[sp, np.full_like(sp, 20.0)])
    assert not reg.fitted_conditions_.any() and np.all(reg.coef_ == 0)


def test_a_condition_that_varies_only_between_classes_has_no_slope():
    """Each class seen at its own speed: the within-class speed spread is zero, so there is no slope to
    learn (it was a singular system before) and the features pass unchanged."""
    rng = np.random.default_rng(3)
    X = rng.standard_normal((60, 2))
    y = np.repeat([0, 1], 30)
    speed = np.repeat([20.0, 30.0], 30)
    reg = ConditionRegression().fit(X, y, conditions=speed)
    assert not reg.fitted_conditions_.any()
    np.testing.assert_allclose(reg.transform(X, conditions=speed), X)
