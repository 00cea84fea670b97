"""Tests for the surviving mutants of scara_drake/systems/_laws.py (issue 14, docs/mutation.md).

Each asserts a value derived independently (a hand computation, an analytic formula, a
physical law). They live apart from the module's main test file so that mutmut re-tests
only the survivors when tests are added here: editing a test file resets every verdict of
the functions its tests cover (a full re-run of the module).
"""
