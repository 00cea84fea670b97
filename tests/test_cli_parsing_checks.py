"""Survivor tests of cli/parsing.py's mutation run (issue 26): the parser classes."""
