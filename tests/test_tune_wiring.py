"""tune() of a user's own wiring function (the ``outer_loop`` callable of
build_closed_loop): the 6 dB rule of section 4.2 on a loop the library does not know.

Checked three ways: the library's PD rebuilt as a wiring function tunes to the named "pd"'s
gains to the bit; a PID with its integrator frequency in a user's own dataclass, on the
rigid loop (1/s^2 behind the hold and the delay), tunes to the scale at which an
independent python-control loop's sensitivity peak crosses 6 dB; and the refusals name
what is missing."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from pydrake.systems.primitives import Adder, LinearSystem, MatrixGain
from wiring_helpers import my_pd, pd_blocks

import scara_drake as sd
from scara_drake.analysis import CONFIGURATIONS, open_loop, tune
from scara_drake.outer_loops import OuterLoopPorts

PD = sd.REPORT_GAINS["pd"]                     # Table I.1: wd 3.2 / 1.3 / 4.0 Hz, zeta 1
TWO = {k: CONFIGURATIONS[k] for k in ("folded", "extended")}
T = 1e-3
TAU = sd.constants.COMPUTATION_DELAY_S


@dataclass(frozen=True)
class PidGains:
    """A user's gains: the PD's wd and zeta, and the integrator's corner wi [Hz]:
    ki = kp 2 pi wi [1/s^3] (wi scaled with wd keeps the loop's shape)."""

    wd_hz: tuple[float, float, float]
    wi_hz: tuple[float, float, float]
    zeta: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def ki(self) -> np.ndarray:
        return np.array([(2 * math.pi * w) ** 2 * 2 * math.pi * i
                         for w, i in zip(self.wd_hz, self.wi_hz, strict=True)])


def my_pid(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    """my_pd plus a backward-Euler integrator of the error, y = ki (x[n-1] + T e[n])."""
    pd_gains = sd.OuterLoopGains(wd_hz=gains.wd_hz, zeta=gains.zeta)
    u, qd = pd_blocks(builder, pd_gains, period, q_meas, q_ref, qd_ref, qdd_ref)
    eye, ki = np.eye(3), np.diag(gains.ki())
    err, neg = builder.AddSystem(Adder(2, 3)), builder.AddSystem(MatrixGain(-eye))
    builder.Connect(q_meas, neg.get_input_port(0))
    builder.Connect(q_ref, err.get_input_port(0))
    builder.Connect(neg.get_output_port(0), err.get_input_port(1))
    integ = builder.AddSystem(LinearSystem(eye, period * eye, ki, period * ki, period))
    builder.Connect(err.get_output_port(0), integ.get_input_port(0))
    total = builder.AddSystem(Adder(2, 3))
    builder.Connect(u, total.get_input_port(0))
    builder.Connect(integ.get_output_port(0), total.get_input_port(1))
    return OuterLoopPorts(command=total.get_output_port(0), q_fb=q_meas, qd_fb=qd, signals={})


@functools.cache
def _named_pd():
    """tune of the named pd on TWO at 8 iterations, run once for the tests that compare it."""
    return tune("pd", configurations=TWO, iterations=8)


def test_the_librarys_pd_as_a_wiring_function_tunes_to_the_named_pd():
    named = _named_pd()
    mine = tune(my_pd, base_gains=PD, tuned_fields=("wd_hz",), configurations=TWO,
                iterations=8)
    assert mine.gains.wd_hz == named.gains.wd_hz
    assert mine.gains.zeta == named.gains.zeta
    assert mine.sensitivity_peak_db == named.sensitivity_peak_db
    assert mine.crossover_hz == named.crossover_hz
    assert mine.worst_configuration == named.worst_configuration
    assert mine.outer_loop is my_pd and mine.tuned_fields == ("wd_hz",)
    # the table names the tuned field, without Table I's columns (not the report's loop)
    rows = mine.table()
    assert [r["joint"] for r in rows] == list(sd.parameters.REVOLUTE_JOINTS)
    assert [r["wd_hz"] for r in rows] == list(named.gains.wd_hz)
    assert not any(k.startswith("report_") for r in rows for k in r)


def _pid_peak_db(wd_hz: float, wi_hz: float, zeta: float = 1.0) -> float:
    """The PID's sensitivity peak on 1/s^2 behind the ZOH and the delay TAU, independently
    (python-control, the hold's exact discretisation by hand)."""
    import control

    def phi(t):
        return np.array([t * t / 2, t])

    b0, b1 = phi(T - TAU), phi(T) - phi(T - TAU)
    P = control.ss([[1.0, T, b1[0]], [0.0, 1.0, b1[1]], [0.0, 0.0, 0.0]],
                   [[b0[0]], [b0[1]], [1.0]], [[1.0, 0.0, 0.0]], [[0.0]], dt=T)
    w = 2 * math.pi * wd_hz
    kp, kd, ki = w * w, 2 * zeta * w, w * w * 2 * math.pi * wi_hz
    f = np.geomspace(0.05, 499.0, 40000)
    zs = np.exp(2j * math.pi * f * T)
    Pz = np.squeeze(P(zs))
    L = Pz * (kp + kd * (1 - 1 / zs) / T + ki * T * zs / (zs - 1))
    z = control.tf([1.0, 0.0], [1.0], dt=T)
    C = kp + kd * (z - 1) / (z * T) + ki * T * z / (z - 1)
    if np.max(np.abs(control.feedback(P * C, 1).poles())) >= 1.0:
        return math.inf                      # unstable: no peak meets the rule
    return float(np.max(20 * np.log10(np.abs(1 / (1 + L)))))


def test_a_pid_in_a_users_dataclass_tunes_to_the_independent_6_db_scale():
    base = PidGains(wd_hz=(3.2, 1.3, 4.0), wi_hz=(0.32, 0.13, 0.4))
    res = tune(my_pid, base_gains=base, tuned_fields=("wd_hz", "wi_hz"),
               configurations=TWO, flexible=False, iterations=14)
    assert isinstance(res.gains, PidGains) and res.tuned_fields == ("wd_hz", "wi_hz")
    for j in range(3):
        s = res.gains.wd_hz[j] / base.wd_hz[j]
        # both fields scaled by one factor per joint, the other joints' left alone
        assert res.gains.wi_hz[j] == pytest.approx(base.wi_hz[j] * s, rel=1e-12)
        # on the rigid loop every joint is the same 1/s^2: the rule's peak is 6 dB at the
        # tuned scale (bisection to 5.07 / 2^14 in log scale: 0.03 %), and not past it
        assert _pid_peak_db(res.gains.wd_hz[j], res.gains.wi_hz[j]) <= 6.0 + 1e-6
        assert _pid_peak_db(res.gains.wd_hz[j] * 1.002, res.gains.wi_hz[j] * 1.002) > 6.0
        assert res.sensitivity_peak_db[j] == pytest.approx(
            _pid_peak_db(res.gains.wd_hz[j], res.gains.wi_hz[j]), abs=2e-3)
    # the integrator's phase costs bandwidth: below the PD's rule on the same rigid loop
    pd = tune("pd", configurations=TWO, flexible=False, iterations=14)
    assert all(a < b for a, b in zip(res.gains.wd_hz, pd.gains.wd_hz, strict=True))


def test_named_structures_take_tuned_fields():
    """The observer-corrector with its PD's wd alone scaled: observer and corrector stay."""
    oc = sd.REPORT_GAINS["observer_corrector"]
    res = tune("observer_corrector", tuned_fields=("wd_hz",), configurations=TWO,
               iterations=6)
    assert res.gains.observer_hz == oc.observer_hz
    assert res.gains.corrector_hz == oc.corrector_hz
    assert res.gains.wd_hz != oc.wd_hz and res.tuned_fields == ("wd_hz",)
    assert max(res.sensitivity_peak_db) <= 6.0


@pytest.mark.parametrize("kw, match", [
    ({"tuned_fields": ("wd_hz",)}, "needs base_gains"),
    ({"base_gains": PD}, "needs tuned_fields"),
    ({"base_gains": PD, "tuned_fields": ("wx_hz",)}, "'wx_hz' is not a field of OuterLoopGains"),
    ({"base_gains": PD, "tuned_fields": ("lowpass_on",)},
     r"base_gains.lowpass_on must be three positive numbers .* got 'velocity'"),
    ({"base_gains": PD, "tuned_fields": ("lowpass_hz",)},
     "base_gains.lowpass_hz must be three positive numbers .* got None"),
    ({"base_gains": PD, "tuned_fields": ()}, "tuned_fields must be field names"),
    ({"base_gains": PD, "tuned_fields": (3,)}, "tuned_fields must be field names"),
    ({"base_gains": {"wd_hz": (3.2, 1.3, 4.0)}, "tuned_fields": ("wd_hz",)},
     "base_gains must be a dataclass .* got dict"),
])
def test_refusals_name_what_is_missing(kw, match):
    with pytest.raises(ValueError, match=match):
        tune(my_pd, configurations=TWO, **kw)


def test_a_bare_field_name_is_one_field_and_unknown_structures_name_the_wiring():
    res = tune(my_pd, base_gains=PD, tuned_fields="wd_hz", configurations=TWO, iterations=4)
    assert res.tuned_fields == ("wd_hz",)
    with pytest.raises(ValueError, match="or your wiring function, got 'pid'"):
        tune("pid")


def test_a_tuned_wiring_loop_is_the_open_loop_a_user_reads():
    """The result's peak and crossover are open_loop's of the tuned gains at the worst
    configuration (what a user re-reads)."""
    res = tune(my_pd, base_gains=PD, tuned_fields=("wd_hz",), configurations=TWO,
               iterations=6)
    for j in range(3):
        la = open_loop(TWO[res.worst_configuration[j]], outer_loop=my_pd, gains=res.gains)
        assert la.joints[j].sensitivity_peak_db == pytest.approx(res.sensitivity_peak_db[j],
                                                                 abs=1e-9)
        assert la.joints[j].crossover_hz == pytest.approx(res.crossover_hz[j], rel=1e-9)


class _Replaceable:
    """Gains that are no dataclass but have replace() (as OuterLoopGains has)."""

    def __init__(self, wd_hz, zeta=(1.0, 1.0, 1.0)):
        self.wd_hz, self.zeta = tuple(wd_hz), tuple(zeta)

    def replace(self, **kw):
        return _Replaceable(kw.get("wd_hz", self.wd_hz), kw.get("zeta", self.zeta))


def my_pd_of_any_gains(builder, *, gains, period, q_meas, q_ref, qd_ref, qdd_ref):
    g = sd.OuterLoopGains(wd_hz=gains.wd_hz, zeta=gains.zeta)
    return my_pd(builder, gains=g, period=period, q_meas=q_meas, q_ref=q_ref,
                 qd_ref=qd_ref, qdd_ref=qdd_ref)


def test_gains_with_a_replace_method_are_scaled_by_it():
    res = tune(my_pd_of_any_gains, base_gains=_Replaceable(PD.wd_hz), tuned_fields=("wd_hz",),
               configurations=TWO, iterations=8)
    named = _named_pd()
    assert isinstance(res.gains, _Replaceable) and res.gains.wd_hz == named.gains.wd_hz


@dataclass(frozen=True)
class _Odd:
    wd_hz: tuple = (3.2, 1.3, 4.0)
    zeta: tuple = (1.0, 1.0, 1.0)
    names: tuple = ("a", "b", "c")
    negative: tuple = (-1.0, 1.0, 1.0)
    infinite: tuple = (math.inf, 1.0, 1.0)
    pair: tuple = (1.0, 1.0)


@pytest.mark.parametrize("name, shown", [
    ("names", r"\('a', 'b', 'c'\)"), ("negative", r"\(-1.0, 1.0, 1.0\)"),
    ("infinite", r"\(inf, 1.0, 1.0\)"), ("pair", r"\(1.0, 1.0\)"), ("ki", r"\(0.0, 0.0, 0.0\)"),
])
def test_a_field_that_is_not_three_positive_frequencies_is_refused(name, shown):
    base = PD if name == "ki" else _Odd()
    with pytest.raises(ValueError, match=rf"base_gains.{name} must be three positive numbers "
                                         rf"\(one per joint\) to scale, got {shown}"):
        tune(my_pd_of_any_gains, base_gains=base, tuned_fields=(name,), configurations=TWO)


def test_the_missing_fields_refusal_names_the_function_and_an_example():
    with pytest.raises(ValueError, match=r"^tune of the wiring function 'my_pd' needs "
                                         r"tuned_fields: the names of base_gains' per-joint "
                                         r"frequencies to scale, e.g. \('wd_hz',\)$"):
        tune(my_pd, base_gains=PD, configurations=TWO)
    with pytest.raises(ValueError, match=r"^tune of the wiring function 'my_pd' needs "
                                         r"base_gains: the gains it is called with, to scale$"):
        tune(my_pd, tuned_fields=("wd_hz",), configurations=TWO)


def _result(outer_loop, gains, fields=("wd_hz",)):
    return sd.analysis.loops.TuneResult(
        outer_loop=outer_loop, gains=gains, crossover_hz=(5.0, 2.0, 7.0),
        bandwidth_hz=(9.0, 4.0, 11.0), worst_configuration=("folded", "extended", "e2"),
        sensitivity_peak_db=(5.9, 5.8, 6.0), tuned_fields=fields)


def test_the_tables_rows():
    from scara_drake.gains import TABLE_I_CROSSOVER_HZ

    g = PD.replace(wd_hz=(3.0, 1.0, 5.0))
    rows = _result("pd", g).table()
    assert rows == [dict(joint=n, wd_hz=w, report_wd_hz=r, crossover_hz=x,
                         report_crossover_hz=rx, worst_configuration=c, sensitivity_peak_db=p)
                    for n, w, r, x, rx, c, p in zip(
                        sd.parameters.REVOLUTE_JOINTS, (3.0, 1.0, 5.0), PD.wd_hz,
                        (5.0, 2.0, 7.0), TABLE_I_CROSSOVER_HZ["pd"],
                        ("folded", "extended", "e2"), (5.9, 5.8, 6.0), strict=True)]
    pid = PidGains(wd_hz=(3.0, 1.0, 5.0), wi_hz=(0.3, 0.1, 0.5))
    rows = _result(my_pid, pid, ("wd_hz", "wi_hz")).table()
    assert rows == [dict(joint=n, wd_hz=w, wi_hz=i, crossover_hz=x, worst_configuration=c,
                         sensitivity_peak_db=p)
                    for n, w, i, x, c, p in zip(
                        sd.parameters.REVOLUTE_JOINTS, (3.0, 1.0, 5.0), (0.3, 0.1, 0.5),
                        (5.0, 2.0, 7.0), ("folded", "extended", "e2"), (5.9, 5.8, 6.0),
                        strict=True)]


def test_an_arms_tune_refuses_a_wiring_function_and_tuned_fields_by_name():
    """Review 25: on an Arm, tune(my_pd, base_gains=...) was refused for its base_gains
    ("no base_gains (the equal-bandwidth rule)") without naming the function that is the
    reason, and tuned_fields (any, even a field no gains have) was silently ignored: the
    arm's equal-bandwidth rule scales one wd for every joint, nothing a user names."""
    from pathlib import Path

    from scara_drake.arm import load_arm
    arm = load_arm(Path(__file__).parents[1] / "sdf" / "two_link.sdf")
    one = {"a": (0.3, 1.0)}
    with pytest.raises(ValueError, match=r"^outer_loop 'my_pd': a wiring function's loop is "
                                         r"the SCARA's"):
        tune(my_pd, base_gains=PD, tuned_fields=("wd_hz",), plant_params=arm,
             configurations=one)
    with pytest.raises(ValueError, match=r"an Arm's tune takes no tuned_fields \(its "
                                         r"equal-bandwidth rule scales one wd for every "
                                         r"joint\), got \('wd_hz', 'bogus'\)"):
        tune("pd", tuned_fields=("wd_hz", "bogus"), plant_params=arm, configurations=one)
