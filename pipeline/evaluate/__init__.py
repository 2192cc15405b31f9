"""Evaluation on new operating conditions: metrics and leak-free protocols.

:func:`evaluate_predictions` gives accuracy, macro F1, the confusion matrix
and the accuracy per condition; :func:`plot_confusion_matrix` draws the
matrix; :func:`recording_verdicts` gives one verdict per recording. The protocols hold out whole conditions or a whole domain and check
that no recording has windows on both sides:
:func:`leave_one_condition_out_eval`, :func:`train_test_by_condition` and
:func:`sim_to_real_eval`; :func:`cross_validate_by_recording` forms folds of
whole recordings and says when a fold cannot test a class. Few-shot transfer curves are in
:mod:`gearpipe.transfer`. The cross-condition suite (:func:`condition_tasks`,
:func:`score_task`) sets healthy reference recordings aside at each test condition.
"""
from ._metrics import evaluate_predictions, plot_confusion_matrix, recording_verdicts
from ._protocols import (
    cross_validate_by_recording,
    leave_one_condition_out_eval,
    sim_to_real_eval,
    train_test_by_condition,
)
from ._suite import condition_parts, condition_tasks, reference_mask, score_task

__all__ = [
    "evaluate_predictions",
    "recording_verdicts",
    "plot_confusion_matrix",
    "leave_one_condition_out_eval",
    "train_test_by_condition",
    "sim_to_real_eval",
    "condition_parts",
    "condition_tasks",
    "reference_mask",
    "score_task",
    "cross_validate_by_recording",
]
