"""Linearised analysis: FRFs, worst-case decoupling sweeps, sampled-data loop shaping.

Modules: :mod:`.decoupling` (App. B and G: coupled/decoupled FRFs, worst-case parameter-error
and payload sweeps), :mod:`.sweeps` (executors), :mod:`.spectral` (the report's white-noise
identification, for validation), :mod:`.loops` (section 4.2 loop shaping, tuning,
requirements), :mod:`.margins`, :mod:`.units`, :mod:`.inner_loops` (linearised decoupling
of every inner law of ch. 3 and 8) and :mod:`.state_feedback` (section 3.2, App. F:
:func:`restricted_state_feedback`). The LTI core they build on
(:class:`~scara_drake.lti.LinearModel`, linearisation, the exact sampled plant) is
:mod:`scara_drake.lti`; its main names are re-exported here.
"""

from ..lti import (
    LinearModel,
    freqs_log,
    frf,
    linearize_continuous,
    linearize_discrete,
    sampled_plant,
)
from .decoupling import (
    DEFAULT_PAYLOAD_DISTANCE,
    REPORT_CONFIGURATIONS,
    REPORT_TABLE_G1,
    REPORT_TABLE_G2,
    REPORT_TABLE_G3,
    MarginMap,
    WorstCaseResult,
    corner_margins_db,
    corner_signs,
    coupled_frf,
    decoupled_frf,
    decoupled_linear_model,
    decoupling_loss_error,
    decoupling_margins_db,
    margin_map,
    worst_case_decoupling,
    worst_case_sweep,
)
from .inner_loops import (
    InnerLoopMargins,
    inner_loop_frf,
    inner_loop_margins,
    inner_loop_model,
    simulate_state_feedback,
)
from .loops import (
    CONFIGURATIONS,
    LoopAnalysis,
    RequirementReport,
    TuneResult,
    analyze_loops,
    check_requirements,
    coupled_plant,
    decoupled_plant,
    open_loop,
    resonance_grid,
    tune,
)
from .margins import (
    LoopMargins,
    loop_margins,
    refine_crossings,
    refine_sensitivity_peak,
    refine_sensitivity_peaks,
)
from .spectral import (
    SpectralEstimate,
    estimate_decoupled_frf_by_simulation,
)
from .state_feedback import RestrictedStateFeedback, restricted_state_feedback
from .sweeps import (
    default_executor,
    map_tasks,
    processes_are_safe,
    resolve_executor,
    shutdown_default_executor,
)
from .uncertainty import worst_case_decoupling_signs, worst_case_model

__all__ = [
    "InnerLoopMargins",
    "RestrictedStateFeedback",
    "inner_loop_frf",
    "inner_loop_margins",
    "inner_loop_model",
    "restricted_state_feedback",
    "simulate_state_feedback",
    "CONFIGURATIONS",
    "DEFAULT_PAYLOAD_DISTANCE",
    "LinearModel",
    "LoopAnalysis",
    "LoopMargins",
    "MarginMap",
    "REPORT_CONFIGURATIONS",
    "REPORT_TABLE_G1",
    "REPORT_TABLE_G2",
    "REPORT_TABLE_G3",
    "RequirementReport",
    "SpectralEstimate",
    "TuneResult",
    "WorstCaseResult",
    "analyze_loops",
    "check_requirements",
    "corner_margins_db",
    "corner_signs",
    "coupled_frf",
    "coupled_plant",
    "decoupled_frf",
    "decoupled_linear_model",
    "decoupled_plant",
    "decoupling_loss_error",
    "decoupling_margins_db",
    "default_executor",
    "estimate_decoupled_frf_by_simulation",
    "freqs_log",
    "frf",
    "linearize_continuous",
    "linearize_discrete",
    "loop_margins",
    "refine_crossings",
    "refine_sensitivity_peak",
    "refine_sensitivity_peaks",
    "map_tasks",
    "margin_map",
    "open_loop",
    "resonance_grid",
    "processes_are_safe",
    "resolve_executor",
    "sampled_plant",
    "shutdown_default_executor",
    "tune",
    "worst_case_decoupling",
    "worst_case_decoupling_signs",
    "worst_case_model",
    "worst_case_sweep",
]
