"""Survivor tests for scara_drake/arm/model.py's mutation score (issue 26, docs/mutation.md)."""
