"""Survivor tests for scara_drake/arm_loop.py's check_within_limits and
_check_move_within_limits (docs/mutation.md): created empty before their first run, so that
tests written for the survivors re-open only the survivors."""
