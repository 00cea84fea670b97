"""Survivor tests for scara_drake/identification/arm_fit.py's mutation score (issue 26,
docs/mutation.md)."""
