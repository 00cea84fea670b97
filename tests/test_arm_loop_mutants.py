"""Survivor tests for scara_drake/arm_loop.py's mutation score (issue 26, docs/mutation.md)."""
