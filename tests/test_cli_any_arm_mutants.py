"""Survivor tests of scara_drake/cli/any_arm.py's mutation run (issue 26, docs/mutation.md).

Created empty before the first run so that its tests re-open only the survivors.
"""
