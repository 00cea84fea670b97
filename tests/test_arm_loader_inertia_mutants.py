"""Survivor tests for scara_drake/arm/loader.py's refusal of an <inertial> that leaves out
ixx / iyy / izz (_unwritten_moments, _check_link; docs/mutation.md): created empty before
its first run, so that tests written for the survivors re-open only the survivors."""
