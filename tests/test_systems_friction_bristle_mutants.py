"""Survivor tests of systems/friction.py's stick-slip law (issue 26's mutation work on the
bristle added for issue 21); created empty before the first mutation run."""
