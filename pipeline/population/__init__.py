"""Traffic and fault populations over the shared FE model (issue 23).

Design (pipeline.population.design): the passages' operating conditions and the fault
conditions; passage (pipeline.population.passage): a short MBS passage and its features;
stage (pipeline.population.stage): the runner stage on Dask; statistics
(pipeline.population.statistics): normalisation, signatures, held-out POD; wheels
(pipeline.population.wheels): S1002 new and hollow-worn; units (pipeline.population.units):
which candidates carry the bearer displacement and each feature's unit. Exported lazily
(:func:`pipeline.lazy.lazy_exports`): the passage and stage modules import exudyn.
"""

from pipeline.lazy import lazy_exports

_EXPORTS = {
    "draw_passages": "design",
    "fault_conditions": "design",
    "assign": "design",
    "site_of": "design",
    "split_passages": "design",
    "STRUCTURAL_KINDS": "design",
    "HOLLOW_STEP_M": "design",
    "PassageDraw": "passage",
    "passage_config": "passage",
    "window_end_s": "passage",
    "population_mbs": "passage",
    "passage_features": "passage",
    "END_MARGIN_M": "passage",
    "contact_tables_for": "passage",
    "BEARER_FACE": "units",
    "BEARER_UNIT": "units",
    "bearer_candidates": "units",
    "feature_units": "units",
    "run_feature_units": "units",
    "feature_noise_std": "passage",
    "crossing_indicator_candidates": "passage",
    "nose_dip_place": "stage",
    "PEAK_TO_PEAK": "units",
    "BEARER_DISPLACEMENT": "units",
    "CROSSING_INDICATOR": "units",
    "transition_bearer_candidates": "units",
    "feature_kinds": "units",
    "indicator_from_features": "units",
    "indicator_from_schema": "units",
    "population_stage": "stage",
    "run_passage": "stage",
    "run_population": "stage",
    "longest_first": "stage",
    "passage_mbs": "stage",
    "passage_part": "stage",
    "passage_parts": "stage",
    "merge_parts": "stage",
    "FAULTS_PER_TASK": "stage",
    "POPULATION_STAGE": "stage",
    "crack_range": "stage",
    "SHRINKAGE_GRID": "statistics",
    "cv_shrinkage": "statistics",
    "residual_covariance": "statistics",
    "loo_calibration": "statistics",
    "Calibration": "statistics",
    "HELD_OUT_COLUMNS": "statistics",
    "covariates": "statistics",
    "fit_normalisation": "statistics",
    "population_feature_set": "statistics",
    "coefficient_of_variation": "statistics",
    "unstable_conditions": "statistics",
    "UNSTABLE_FACTOR": "statistics",
    "held_out_pod": "statistics",
    "claimed_curve": "statistics",
    "META_COLUMNS": "statistics",
    "hollow_worn": "wheels",
    "wheel_profile": "wheels",
    "HOLLOW_HALF_WIDTH_M": "wheels",
    "HOLLOW_CENTRE_M": "wheels",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
