"""Working-condition projection: remove the operating condition from the features.

Seed 000, section 3.2: a projection matrix, computed from training features
labelled with class and operating condition, removes the directions along
which the condition moves the features (:class:`ConditionProjection`, by
nuisance-attribute projection, :func:`nuisance_subspace`), and
:func:`projection_diagnostics` checks that the condition can no longer be
predicted while the class still can. Two alternatives extrapolate to a
condition never trained on: :class:`ConditionRegression` removes the part of
each feature linear in speed and load, :class:`HealthyReference` expresses each
window relative to healthy reference windows of its condition, and
:class:`ConditionStableSelector` keeps the features the training conditions
move little against the classes.
"""
from ._condition_projection import PROBES, ConditionProjection, nuisance_subspace, projection_diagnostics
from ._condition_regression import ConditionRegression, HealthyReference
from ._condition_selection import ConditionStableSelector, condition_stability

__all__ = [
    "ConditionProjection",
    "ConditionRegression",
    "HealthyReference",
    "ConditionStableSelector",
    "condition_stability",
    "nuisance_subspace",
    "projection_diagnostics",
    "PROBES",
]
