"""Tests for the surviving mutants of the rest of scara_drake/cli/shared.py (issue 26,
docs/mutation.md): its output helpers and the arm's common inputs (the argument types are
tests/test_cli_shared_mutants.py's).

Kept apart from the CLI's other test files (created empty before the first mutmut run of
these functions) so that adding tests here re-tests only the survivors.
"""
