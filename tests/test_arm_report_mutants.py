"""Tests for the survivors of arm_report.py's mutation run (issue 26, docs/mutation.md).

Created empty before the module's first run, so that its tests re-open only the survivors.
"""
