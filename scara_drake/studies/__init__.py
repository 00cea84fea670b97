"""The report's simulation studies, reproduced, one module per chapter or appendix.

Each study runs the closed loops and returns a :class:`Study` (a table with the report's
value beside ours, plus the time series behind it), so that scripts, the ``scara-drake
report`` job and tests share one implementation. Modules:

* :mod:`.study` -- the :class:`Study` table every study returns;
* :mod:`.model` -- ch. 2: the model identified by the report's routes (Tables 2.1, 2.2,
  section 2.4's resonances);
* :mod:`.decoupling` -- App. G: Tables G.1-G.3 and the margin map beyond them;
* :mod:`.loop_shaping` -- ch. 4 and App. I: Table 4.1, Fig. 4.2, Tables I.1-I.3;
* :mod:`.time_domain` -- ch. 6 and App. J: Tables 6.4 and J.2;
* :mod:`.vertical` -- ch. 7 and App. N: section 7.3, Figs. 7.3, 7.4, Table 7.1, pick and
  move;
* :mod:`.identification` -- section 6.3 and App. K: Tables 6.3, K.1-K.3 with identified
  models, the accuracy of least squares (eq. 2.5);
* :mod:`.inner_laws` -- ch. 3 and 8: every inner law at equal bandwidth
  (:func:`compare_controllers`);
* :mod:`.worst_case` -- beyond App. G: the worst model-error corner in the time domain;
* :mod:`.plotting` -- :func:`new_figure` and the ``plot_*`` figures.

Every name of the former single module ``scara_drake.studies`` is importable from here.
:func:`worst_case_model` lives in the analysis layer
(:mod:`scara_drake.analysis.uncertainty`) and is re-exported.
"""

from ..analysis.uncertainty import worst_case_decoupling_signs, worst_case_model
from ._worst_case_result import _signs_text as _signs_text  # report.py's time-domain notes
from .decoupling import decoupling_beyond_the_report, tables_g
from .identification import (
    REPORT_TABLE_6_3,
    REPORT_TABLE_6_3_MOTIONS,
    identification_accuracy,
    table_6_3_identification,
    table_6_4_identification,
)
from .inner_laws import COMPARISON_GAINS, CONTROLLERS, compare_controllers
from .loop_shaping import REPORT_TABLE_4_1, fig_4_2, table_4_1, tables_i
from .model import (
    flexible_model_comparison,
    identify_routes,
    table_2_1_identification,
    table_2_2_identification,
)
from .plotting import (
    new_figure,
    plot_fig_4_2,
    plot_fig_7_3,
    plot_fig_7_4,
    plot_identification_accuracy,
)
from .study import Study
from .time_domain import REPORT_TABLE_6_4, REPORT_TABLE_J_2, table_6_4, table_j2
from .twin import twin_prediction, twin_validation  # noqa: F401  (issue 21; not former names)
from .vertical import (
    FIG_7_3_CASES,
    REPORT_SECTION_7_3,
    REPORT_TABLE_7_1,
    SECTION_7_3_INITIAL_MASS_KG,
    STRIBECK,
    TABLE_7_1_MOTIONS,
    chapter_7,
    fig_7_3,
    fig_7_4,
    persistence_of_excitation,
    pick_and_move,
    section_7_3,
    table_7_1,
)
from .worst_case import TimeDomainWorstCase, time_domain_worst_case

__all__ = [
    "COMPARISON_GAINS",
    "CONTROLLERS",
    "FIG_7_3_CASES",
    "REPORT_SECTION_7_3",
    "REPORT_TABLE_4_1",
    "REPORT_TABLE_6_3",
    "REPORT_TABLE_6_3_MOTIONS",
    "REPORT_TABLE_6_4",
    "REPORT_TABLE_7_1",
    "REPORT_TABLE_J_2",
    "SECTION_7_3_INITIAL_MASS_KG",
    "STRIBECK",
    "Study",
    "TABLE_7_1_MOTIONS",
    "TimeDomainWorstCase",
    "chapter_7",
    "compare_controllers",
    "decoupling_beyond_the_report",
    "fig_4_2",
    "fig_7_3",
    "fig_7_4",
    "flexible_model_comparison",
    "identification_accuracy",
    "identify_routes",
    "new_figure",
    "persistence_of_excitation",
    "pick_and_move",
    "plot_fig_4_2",
    "plot_fig_7_3",
    "plot_fig_7_4",
    "plot_identification_accuracy",
    "section_7_3",
    "table_2_1_identification",
    "table_2_2_identification",
    "table_4_1",
    "table_6_3_identification",
    "table_6_4",
    "table_6_4_identification",
    "table_7_1",
    "table_j2",
    "tables_g",
    "tables_i",
    "time_domain_worst_case",
    "worst_case_decoupling_signs",
    "worst_case_model",
]
