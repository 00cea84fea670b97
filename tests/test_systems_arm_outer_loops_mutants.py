"""Survivor tests for scara_drake/systems/arm_outer_loops.py's mutation score (issue 26,
docs/mutation.md)."""
