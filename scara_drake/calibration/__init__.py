"""A calibrated twin of the report's robot (issue 21): unknown effects fitted to part of the
report's measurements, judged on the rest.

* :mod:`.effects`: the unknowns (amplifier Ktau2dac, Table 2.2 plant blend, first flexible
  modes, joint Coulomb and viscous friction, an optional Stribeck peak), each bounded by a
  page of the report;
* :mod:`.targets`: :data:`FIT_TARGETS`, :data:`VALIDATION_TARGETS` and the public runs
  computing them;
* :mod:`.fit`: :func:`fit` (bounded least squares on log ratios, standard errors);
* :mod:`.multistart`: :func:`fit_multistart` (the fit from seeded Latin-hypercube starts);
* :mod:`.crossval`: :func:`cross_validate` (leave-one-experiment-out, over prior weights);
* :mod:`.prediction`: :func:`posterior_covariance`, :func:`predict` (prediction intervals from
  the fit's posterior and its residual scale) and :func:`twin_prediction`, the shipped
  twin's of the held-out targets (``twin_prediction.toml``);
* :mod:`.twin`: :func:`twin_options`, the shipped fit (``twin.toml``) as build_closed_loop
  keyword arguments; :func:`twin_loop_options`, as ``analysis.open_loop``'s.
"""

from .crossval import CrossValidation, cross_validate, experiment_folds
from .effects import EFFECTS, OPTIONAL_EFFECTS, Effect, check_available, friction_available
from .fit import DEFAULT_FIT_EFFECTS, FitResult, fit, residual_table
from .multistart import fit_multistart, random_starts
from .prediction import Posterior, Prediction, posterior_covariance, predict, twin_prediction
from .targets import (
    ALL_TARGETS,
    FIT_TARGETS,
    VALIDATION_TARGETS,
    Target,
    evaluate,
    residual,
    run_j2,
    run_motion,
    settling_times,
    targets_named,
    tune_twin,
    two_link_motion,
)
from .twin import (
    TWIN_FILE,
    load_twin,
    options_for,
    twin_config,
    twin_loop_options,
    twin_options,
    twin_values,
)

__all__ = ["ALL_TARGETS", "DEFAULT_FIT_EFFECTS", "EFFECTS", "FIT_TARGETS", "OPTIONAL_EFFECTS",
           "TWIN_FILE", "VALIDATION_TARGETS", "CrossValidation", "Effect", "FitResult",
           "Posterior", "Prediction", "Target", "check_available", "cross_validate",
           "evaluate", "experiment_folds", "fit", "fit_multistart", "friction_available",
           "load_twin", "options_for", "posterior_covariance", "predict", "random_starts",
           "residual", "residual_table", "run_j2", "run_motion", "settling_times",
           "targets_named", "tune_twin", "twin_config", "twin_loop_options", "twin_options",
           "twin_prediction", "twin_values", "two_link_motion"]
