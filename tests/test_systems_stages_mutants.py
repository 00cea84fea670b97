"""Survivor tests for scara_drake/systems/stages.py's mutation score (issue 26,
docs/mutation.md)."""
