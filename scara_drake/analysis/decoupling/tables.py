"""The report's App. G tables and the payload distance of App. G.2 (eqs. G.1-G.3).

Velocity amplitudes [dB] at 10 Hz of the worst corner; see :mod:`scara_drake.analysis.decoupling`
for the conventions (``Gij`` is input i to output j).
"""

from __future__ import annotations

import math

from ...configurations import REPORT_CONFIGURATIONS as _REPORT_CONFIGURATIONS

PI = math.pi

#: The four configurations of Table G.1 (q = [shoulder, elbow, wrist] in rad): a view of
#: :data:`scara_drake.configurations.REPORT_CONFIGURATIONS`.
REPORT_CONFIGURATIONS = _REPORT_CONFIGURATIONS

#: Table G.1 (input to shoulder, worst case, velocity amplitude [dB] at 10 Hz):
#: (error, configuration name) -> (G11, G12, G13).
REPORT_TABLE_G1: dict[tuple[float, str], tuple[float, float, float]] = {
    (0.20, "extended [pi pi pi]"): (-39.0, -37.0, -34.0),
    (0.10, "extended [pi pi pi]"): (-37.0, -43.0, -41.0),
    (0.07, "extended [pi pi pi]"): (-37.0, -47.0, -45.0),
    (0.05, "extended [pi pi pi]"): (-37.0, -90.0, -62.0),
    (0.07, "folded [0 0 0]"): (-38.0, -94.0, -49.0),
    (0.07, "[pi/2 pi/2 -pi/2]"): (-37.0, -68.0, -45.0),
    (0.07, "[pi/4 pi/4 pi/4]"): (-37.0, -62.0, -87.0),
}

#: Table G.2 (extended, 7 %, worst case): input index (0-based: 1 elbow, 2 wrist) ->
#: (Gi1, Gi2, Gi3) [dB] velocity amplitudes at 10 Hz.
REPORT_TABLE_G2: dict[int, tuple[float, float, float]] = {
    1: (-88.0, -36.0, -51.0),
    2: (-118.0, -71.0, -37.0),
}

#: Table G.3 (payload 0.5 kg unknown to the decoupler, 5 % error, extended, worst case):
#: input index (0-based) -> (Gi1, Gi2, Gi3) [dB].
REPORT_TABLE_G3: dict[int, tuple[float, float, float]] = {
    0: (-37.0, -56.0, -37.0),
    1: (-77.0, -37.0, -39.0),
    2: (-111.0, -71.0, -40.0),
}

#: Payload distance from the wrist axis [m] used for App. G.2: the end-effector point R3.
DEFAULT_PAYLOAD_DISTANCE = 0.25

