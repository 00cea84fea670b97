"""Tests written for the surviving mutants of identification/flexible_fit.py
(docs/mutation.md)."""
