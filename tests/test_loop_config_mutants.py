"""Tests written for the surviving mutants of loop_config.py (docs/mutation.md, issue 26).

Created empty before the module's first mutation run, so that run's score is the suite's
own; the tests below came after it.
"""
