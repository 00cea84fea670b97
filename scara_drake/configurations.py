"""The arm configurations of the report's studies, in one place (App. B, App. G, Fig. 2.2).

Joint vectors are ``q = [shoulder, elbow, wrist]`` in rad; ``[0, 0, 0]`` is folded and
``[pi, pi, pi]`` extended (eq. 2.9). The four configurations of App. G (Tables G.1-G.3)
are also those of the loop studies (App. I); each has a short key (the loop studies, the
CLI, :mod:`scara_drake.testing`) and the label Table G.1 prints. :data:`APP_B_CONFIGURATIONS`
are the three configurations of the coupled FRFs of App. B (Fig. 2.2).
The App. G model error and gravity live beside the servo period in
:mod:`scara_drake.constants`.
"""

from __future__ import annotations

import math

__all__ = [
    "APP_B_CONFIGURATIONS",
    "CONFIGURATIONS",
    "REPORT_CONFIGURATIONS",
    "STUDY_CONFIGURATIONS",
]

_PI = math.pi

#: The four configurations of App. G / App. I: (short key, Table G.1 label, q [rad]).
STUDY_CONFIGURATIONS: tuple[tuple[str, str, tuple[float, float, float]], ...] = (
    ("extended", "extended [pi pi pi]", (_PI, _PI, _PI)),
    ("folded", "folded [0 0 0]", (0.0, 0.0, 0.0)),
    ("[90,90,-90]", "[pi/2 pi/2 -pi/2]", (_PI / 2, _PI / 2, -_PI / 2)),
    ("[45,45,45]", "[pi/4 pi/4 pi/4]", (_PI / 4, _PI / 4, _PI / 4)),
)

#: :data:`STUDY_CONFIGURATIONS` by short key (``"extended"``, ``"folded"``, ...).
CONFIGURATIONS: dict[str, tuple[float, float, float]] = {
    key: q for key, _, q in STUDY_CONFIGURATIONS}

#: :data:`STUDY_CONFIGURATIONS` by Table G.1's label (``"extended [pi pi pi]"``, ...).
REPORT_CONFIGURATIONS: dict[str, tuple[float, float, float]] = {
    label: q for _, label, q in STUDY_CONFIGURATIONS}

#: The configurations of the coupled FRFs of App. B (Fig. 2.2), by the report's label.
APP_B_CONFIGURATIONS: dict[str, tuple[float, float, float]] = {
    "folded [0, 0, 0]": (0.0, 0.0, 0.0),
    "extended [180, 180, 180] deg": (_PI, _PI, _PI),
    "[90, 90, 90] deg": (_PI / 2, _PI / 2, _PI / 2),
}
