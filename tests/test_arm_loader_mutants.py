"""Tests for the surviving mutants of scara_drake/arm/loader.py (issue 26, docs/mutation.md).

Created empty before the module's first mutation run, so that tests added here re-open only
the survivors (editing a listed test file resets every verdict of the functions it covers).
"""
