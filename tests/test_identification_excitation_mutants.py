"""Tests for the surviving mutants of scara_drake/identification/excitation.py (issue 26,
docs/mutation.md).

They live apart from the module's main test file so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations
