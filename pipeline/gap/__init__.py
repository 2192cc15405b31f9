"""Sim-to-real gap diagnosis: effect library, gap measures, calibration and ranking.

Effects (:data:`EFFECTS`) add what the simulator leaves out to a simulated
:class:`~gearpipe.io.SignalBatch`; in-model effects (:data:`IN_MODEL_EFFECTS`)
re-simulate it with a changed mesh or model; measures quantify how far a simulated
dataset is from a recorded one (:func:`task_gap`, after :func:`check_compatible`);
:func:`calibrate_effect`, :func:`rank_effects`
and :func:`diagnose_effects` fit each candidate effect to the recording and
say which one explains the gap, or that none does ('unexplained');
:func:`diagnose_gap` runs the whole diagnosis on two batches in the order
domain (:func:`gap_features`), locates the gap (:func:`localise_gap`) and
combines the best effects greedily.
"""
from ._calibrate import Calibration, auc_agrees, calibrate_effect, diagnose_effects, gap_score, rank_effects
from ._diagnose import GapDiagnosis, diagnose_gap, gap_feature_settings
from ._features import gap_bands, gap_features, order_spectra
from ._localise import localise_bands, localise_gap, residual_parts
from ._report import log_report, write_report
from ._space import param_space
from ._task import Compatibility, check_compatible, task_gap
from ._effects import (
    EFFECTS,
    IN_MODEL_EFFECTS,
    AdditiveNoise,
    BacklashRattle,
    BearingTone,
    Effect,
    MainsInterference,
    SensorBandLimit,
    ShaftModulation,
    SpeedFluctuation,
    ToothProfileErrors,
    TransmissionPath,
    register_effect,
)
from ._inmodel import (DynamicModel, FaultGeometry, InModelEffect, MeshBacklash, MeshDamping, MeshTipRelief,
                       MeshToothErrors, resimulate)
from ._measures import (
    DomainAUCResult,
    MMDResult,
    band_log_power_gap,
    bootstrap_ci,
    classifier_gap,
    domain_classifier_auc,
    feature_wasserstein,
    mesh_bands,
    mmd_test,
)

__all__ = [
    "Effect",
    "EFFECTS",
    "IN_MODEL_EFFECTS",
    "register_effect",
    "InModelEffect",
    "MeshTipRelief",
    "MeshToothErrors",
    "MeshBacklash",
    "MeshDamping",
    "DynamicModel",
    "FaultGeometry",
    "resimulate",
    "TransmissionPath",
    "AdditiveNoise",
    "SpeedFluctuation",
    "ShaftModulation",
    "BearingTone",
    "MainsInterference",
    "SensorBandLimit",
    "ToothProfileErrors",
    "BacklashRattle",
    "MMDResult",
    "DomainAUCResult",
    "mmd_test",
    "domain_classifier_auc",
    "feature_wasserstein",
    "mesh_bands",
    "band_log_power_gap",
    "bootstrap_ci",
    "classifier_gap",
    "Calibration",
    "auc_agrees",
    "gap_score",
    "calibrate_effect",
    "rank_effects",
    "diagnose_effects",
    "Compatibility",
    "check_compatible",
    "task_gap",
    "param_space",
    "gap_features",
    "gap_bands",
    "order_spectra",
    "localise_gap",
    "localise_bands",
    "residual_parts",
    "GapDiagnosis",
    "diagnose_gap",
    "gap_feature_settings",
    "write_report",
    "log_report",
]
