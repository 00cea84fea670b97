"""Tests for the surviving mutants of scara_drake/vertical.py's build_vertical_loop (issue 26,
docs/mutation.md).

Kept apart from the module's other test files (created empty before the builder's first
mutmut run) so that adding tests here re-tests only the survivors.
"""
