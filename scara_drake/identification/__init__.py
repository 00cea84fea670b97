"""Identification: from measured data to the model the decoupler needs.

The report identifies the SCARA three ways, all here, working on users' data and on our
simulated robot alike:

* base parameters a1..a6 (eq. 2.4) by least squares on a run (eq. 2.5,
  :func:`estimate_base_parameters`) along an optimised periodic excitation
  (:func:`excitation_trajectory`, Swevers 1997), or from clamped-joint spectra
  (section 2.3, eqs. 2.6-2.7, :func:`fit_spectra`);
* the drives' Ktau2dac from a static push test (App. D, eq. 2.8,
  :func:`estimate_ktau2dac`) and the loop delay from the phase slope (App. M,
  :func:`estimate_delay`);
* the decoupled dynamics by closed-loop identification with noise between PD and
  decoupler (section 4.1, eqs. 4.1-4.3, :func:`closed_loop_frf`,
  :func:`identify_closed_loop`).

:mod:`.experiments` runs the report's experiments on the simulated robot; :mod:`.io`
reads CSV files; :func:`parameters_from_bps` turns an identified a1..a6 into a
:class:`~scara_drake.parameters.ScaraParameters` for the decoupler.
"""

from .arm_fit import (
    ArmBaseParameterEstimate,
    ArmExcitation,
    arm_excitation_trajectory,
    estimate_arm_base_parameters,
)
from .closed_loop import (
    ClosedLoopFRF,
    closed_loop_frf,
    identify_closed_loop,
)
from .delay import (
    DelayEstimate,
    estimate_delay,
)
from .excitation import (
    ExcitationLimits,
    FourierExcitation,
    excitation_trajectory,
    scaled_condition_number,
)
from .experiments import (
    ExcitationRun,
    clamped_inertia,
    simulate_clamped_spectrum,
    simulate_excitation_run,
    simulate_push_test,
)
from .flexible_fit import (
    FlexibleModelCheck,
    check_flexible_model,
    fit_flexible_model,
    scan_first_mode,
)
from .io import (
    RUN_CSV_COLUMNS,
    SPECTRA_CSV_COLUMNS,
    load_run_csv,
    load_spectra_csv,
)
from .ktau import (
    Ktau2dacEstimate,
    estimate_ktau2dac,
    ktau2dac_from_datasheet,
)
from .least_squares import (
    BaseParameterEstimate,
    estimate_base_parameters,
)
from .model import (
    BPS_NAMES,
    TABLE_2_2_SOLIDEDGE,
    TABLE_2_2_SPECTRA_FIT,
    TABLE_K4_OLD,
    parameters_from_bps,
    prototype1_parameters,
    spectra_fit_parameters,
)
from .spectra import (
    REPORT_SPECTRA_CONFIGURATIONS,
    InertiaFit,
    SpectraFit,
    SpectrumMeasurement,
    fit_spectra,
    frf_from_magnitude_phase,
    inertia_from_frf,
    report_eq_2_7,
    velocity_to_position_frf,
)

__all__ = [
    "ArmBaseParameterEstimate",
    "ArmExcitation",
    "arm_excitation_trajectory",
    "estimate_arm_base_parameters",
    "BPS_NAMES",
    "BaseParameterEstimate",
    "ClosedLoopFRF",
    "DelayEstimate",
    "ExcitationLimits",
    "ExcitationRun",
    "FlexibleModelCheck",
    "FourierExcitation",
    "InertiaFit",
    "Ktau2dacEstimate",
    "REPORT_SPECTRA_CONFIGURATIONS",
    "RUN_CSV_COLUMNS",
    "SPECTRA_CSV_COLUMNS",
    "SpectraFit",
    "SpectrumMeasurement",
    "TABLE_2_2_SOLIDEDGE",
    "TABLE_2_2_SPECTRA_FIT",
    "TABLE_K4_OLD",
    "check_flexible_model",
    "clamped_inertia",
    "closed_loop_frf",
    "estimate_base_parameters",
    "estimate_delay",
    "estimate_ktau2dac",
    "excitation_trajectory",
    "fit_flexible_model",
    "fit_spectra",
    "frf_from_magnitude_phase",
    "identify_closed_loop",
    "inertia_from_frf",
    "ktau2dac_from_datasheet",
    "load_run_csv",
    "load_spectra_csv",
    "parameters_from_bps",
    "prototype1_parameters",
    "report_eq_2_7",
    "scaled_condition_number",
    "scan_first_mode",
    "simulate_clamped_spectrum",
    "simulate_excitation_run",
    "simulate_push_test",
    "spectra_fit_parameters",
    "velocity_to_position_frf",
]
