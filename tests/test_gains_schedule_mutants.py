"""Survivor tests of the gains' stability check and the run's chunk schedule (docs/mutation.md).

Created empty before the first mutation run of ``outer_loops`` (``_loop_radius``,
``_gains_loop_radii``, ``_filters_text``, ``check_gains_stable``), ``simulation``
(``advance_times``, ``_drake_failure``, ``_arm_diverged``) and ``systems/arm_outer_loops``
(``_joint_model``, ``check_gains_stable``), so that its tests re-open only the survivors.
"""
