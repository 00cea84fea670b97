"""Survivor tests for scara_drake/identification/experiments.py's mutation score (issue 26,
docs/mutation.md)."""
