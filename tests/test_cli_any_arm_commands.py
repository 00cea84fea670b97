"""Survivor tests of cli/any_arm.py's four commands (sweep, frf, simulate, tune --arm;
issue 26, docs/mutation.md): what a user gets, checked against the library on the same arm."""
