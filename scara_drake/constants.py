"""The machine's fixed numbers, in one place (report sections 1, 2.1, 5.2, 7.1; Tables 2.1,
6.2; App. M). Every other module imports them from here.

Units are SI; the names of count-valued constants say so.
"""

from __future__ import annotations

import math

__all__ = [
    "APP_G_ERROR",
    "COMPUTATION_DELAY_S",
    "COUNTS_PER_RAD",
    "DAC_BITS",
    "DAC_MAX_COUNTS",
    "DAC_MIN_COUNTS",
    "ENCODER_COUNTS_PER_REV",
    "GRAVITY",
    "KTAU2DAC_CALCULATED",
    "KTAU2DAC_FINAL",
    "KTAU2DAC_MEASURED",
    "KTAU2DAC_TUNED",
    "LOOP_DELAY_S",
    "RAD_PER_COUNT",
    "SERVO_PERIOD_S",
    "SERVO_RATE_HZ",
    "VERTICAL_M_PER_COUNT",
    "VERTICAL_N_PER_DAC",
]

#: Encoder resolution of the revolute joints [counts/rev] (section 1).
ENCODER_COUNTS_PER_REV: int = 4_000_000
#: Radians per encoder count, ``2 pi / 4e6`` = 1.5708e-6 rad.
RAD_PER_COUNT: float = 2.0 * math.pi / ENCODER_COUNTS_PER_REV
#: Encoder counts per radian, ``4e6 / (2 pi)`` = 6.366e5 (+116.08 dB; section 6.1).
COUNTS_PER_RAD: float = ENCODER_COUNTS_PER_REV / (2.0 * math.pi)
#: Vertical-axis encoder resolution [m/count] (section 1, App. N).
VERTICAL_M_PER_COUNT: float = 0.444e-6
#: Vertical-axis actuator gain: 1 DAC count = 1 N (section 7.1, App. N).
VERTICAL_N_PER_DAC: float = 1.0

#: DAC word length [bit] and its two's-complement range [counts].
DAC_BITS: int = 16
DAC_MIN_COUNTS: int = -(2 ** (DAC_BITS - 1))
DAC_MAX_COUNTS: int = 2 ** (DAC_BITS - 1) - 1
#: Ktau2dac [DAC counts per N m], shoulder, elbow, wrist (eq. 2.8; Tables 2.1 and 6.2).
KTAU2DAC_CALCULATED: tuple[float, float, float] = (104.5, 256.0, 339.0)
KTAU2DAC_TUNED: tuple[float, float, float] = (118.0, 292.0, 356.0)
KTAU2DAC_MEASURED: tuple[float, float, float] = (131.0, 283.0, 408.0)
KTAU2DAC_FINAL: tuple[float, float, float] = (131.0, 283.0, 356.0)

#: Servo rate [Hz] and period [s] (section 5.2: T = 1 ms; 4 kHz possible).
SERVO_RATE_HZ: float = 1000.0
SERVO_PERIOD_S: float = 1.0 / SERVO_RATE_HZ
#: Measured loop delay Td [s] from the phase slope (App. M: 60 deg over 500 Hz -> 1/3 ms).
LOOP_DELAY_S: float = 1.0 / 3000.0
#: Computation delay Tc [s]: App. M measures Td = 1/3 ms from the phase slope of the
#: (4 kHz, App. H) spectra; with Td = Tc + Ts/2 and Ts = 0.25 ms this is Tc = 5/24 ms. Our
#: assumption: the same Tc at 1 kHz, where the ZOH then adds its own Ts/2 = 0.5 ms.
COMPUTATION_DELAY_S: float = LOOP_DELAY_S - 0.5 / 4000.0

#: The model error of App. G the decoupling must survive: 7 % of every inertial parameter
#: (Table G.1; the worst-case 8 dB margin of section 4.1).
APP_G_ERROR: float = 0.07
#: Gravitational acceleration [m/s^2] (section 7.1: m g = 20.5 * 9.81; Drake's default).
GRAVITY: float = 9.81
#: The initial mass estimate [kg] of the vertical MRAC that gives section 7.3's 6 mm max
#: error (the report omits it; studies.vertical and the ``vertical`` command start there).
SECTION_7_3_INITIAL_MASS_KG: float = 17.0
