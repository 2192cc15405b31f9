"""Features stage: the 20-value feature vector of a decomposition, scaled to [0, 1].

Decompose a signal (:func:`gearpipe.decompose.decompose`); take the 13
time-domain parameters of component 1, the amplitude-spectrum entropy,
envelope-spectrum entropy and energy of components 1 and 2, and the energy
entropy of all components (:func:`feature_vector`, :data:`FEATURE_NAMES`);
scale each to [0, 1] on training data (:class:`UnitRangeScaler`), with the
operating condition appended (:class:`ConditionAppender`).
A second family, the gear condition indicators of a time-synchronous
average (:func:`gear_indicators`, :data:`INDICATOR_NAMES`,
:func:`sideband_ratios`, :func:`envelope_order_bands`), describes the
gear in the angle domain.
:func:`extract_features` and :class:`FeatureExtractor` do it for a batch,
serially, in processes or on a Dask cluster.
"""
from ._extract import METHODS, FeatureExtractionError, FeatureExtractor, extract_features
from ._indicators import (
    INDICATOR_NAMES,
    FlooredAmplitudeWarning,
    envelope_band_names,
    envelope_order_bands,
    gear_indicators,
    indicator_features,
    mean_sideband_ratio_names,
    mean_sideband_ratios,
    mesh_harmonic_levels,
    mesh_level_names,
    reference_variances,
    sideband_ratio_names,
    sideband_ratios,
    tsa_components,
)
from ._settings import SETTING_KEYS, feature_settings
from ._scaling import ConditionAppender, UnitRangeScaler
from ._spectral import component_energy, energy_entropy, envelope_entropy, spectral_entropy
from ._time_domain import (
    TIME_DOMAIN_NAMES,
    clearance_factor,
    crest_factor,
    impulse_factor,
    kurtosis,
    mean_abs,
    mean_value,
    peak,
    peak_to_peak,
    rms,
    shape_factor,
    skewness,
    sqrt_amplitude,
    standard_deviation,
    time_domain_features,
)
from ._table import (
    DEFAULT_FEATURES,
    DECOMPOSE_INPUTS,
    FEATURE_FAMILIES,
    LEVEL_FEATURES,
    INDICATOR_PREFIX,
    family_columns,
    feature_columns,
    feature_table,
    features_from_settings,
    usable_harmonics,
)
from ._vector import CONDITION_COLUMNS, FEATURE_NAMES, N_FEATURES, feature_vector
from ._warnings import OutOfRangeWarning

__all__ = [
    # the vector
    "FEATURE_NAMES",
    "N_FEATURES",
    "CONDITION_COLUMNS",
    "feature_vector",
    # time domain
    "TIME_DOMAIN_NAMES",
    "time_domain_features",
    "mean_value",
    "standard_deviation",
    "rms",
    "sqrt_amplitude",
    "mean_abs",
    "peak",
    "peak_to_peak",
    "skewness",
    "kurtosis",
    "crest_factor",
    "clearance_factor",
    "shape_factor",
    "impulse_factor",
    # spectral and energy
    "spectral_entropy",
    "envelope_entropy",
    "component_energy",
    "energy_entropy",
    # gear condition indicators of the TSA
    "INDICATOR_NAMES",
    "FlooredAmplitudeWarning",
    "tsa_components",
    "gear_indicators",
    "reference_variances",
    "sideband_ratios",
    "sideband_ratio_names",
    "indicator_features",
    "mean_sideband_ratios",
    "mean_sideband_ratio_names",
    "mesh_harmonic_levels",
    "mesh_level_names",
    "envelope_order_bands",
    "envelope_band_names",
    # scaling
    "UnitRangeScaler",
    "ConditionAppender",
    "OutOfRangeWarning",
    # extraction
    "METHODS",
    "extract_features",
    "FeatureExtractor",
    "FeatureExtractionError",
    # feature tables: windows, families, settings
    "DEFAULT_FEATURES",
    "FEATURE_FAMILIES",
    "LEVEL_FEATURES",
    "DECOMPOSE_INPUTS",
    "INDICATOR_PREFIX",
    "feature_table",
    "feature_columns",
    "family_columns",
    "features_from_settings",
    "usable_harmonics",
    # settings that travel with a table and a model
    "SETTING_KEYS",
    "feature_settings",
]
