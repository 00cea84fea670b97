"""The wires' effects of the twin (calibration/effects.py ``wire_<joint>``, section 2.1):
their bound is section 6.1's 4 dB, options_for builds the plant's JointStiffness, and on
the twin the wire of a joint acts on the motion that moves it only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake import build_closed_loop, calibration, simulate
from scara_drake.calibration import DEFAULT_FIT_EFFECTS, EFFECTS, OPTIONAL_EFFECTS, twin_values
from scara_drake.calibration.effects import MIN_DIAGONAL_INERTIA, SPECTRA_4DB_SPRING_RATIO
from scara_drake.calibration.targets import Target, run_motion
from scara_drake.calibration.twin import options_for
from scara_drake.configurations import CONFIGURATIONS
from scara_drake.constants import COUNTS_PER_RAD
from scara_drake.dynamics import mass_matrix
from scara_drake.gains import FINAL_GAINS
from scara_drake.identification.model import spectra_fit_parameters
from scara_drake.parameters import REVOLUTE_JOINTS
from scara_drake.studies.twin import _wire_note
from scara_drake.systems.stiffness import JointStiffness


@pytest.mark.parametrize("name", REVOLUTE_JOINTS)
def test_a_wire_at_its_bound_lifts_the_spectrum_4_db_at_1_hz(name):
    # the decoupled plant of joint j with its wire: the loop commands accelerations, the
    # plant sees M_hat^-1 (tau_w): 1 / (s^2 + k (M_hat^-1)_jj). At the bound it rises 4 dB
    # over 1 / s^2 at 1 Hz (section 6.1) in the worst of section 4.2's configurations and
    # at most 4 dB in the others; a bound on 1 / M_jj instead (review 21) fails this.
    e = EFFECTS[f"wire_{name}"]
    assert (e.start, e.low, e.log, e.group, e.unit) == (0.0, 0.0, False, "wires", "N m/rad")
    assert e.source == "sections 2.1 (the wires and stoppers), 2.2, 6.1 (4 dB from 1 Hz)"
    assert f"wire_{name}" in OPTIONAL_EFFECTS and f"wire_{name}" not in DEFAULT_FIT_EFFECTS
    j, w = REVOLUTE_JOINTS.index(name), 2 * math.pi
    a = spectra_fit_parameters().bps()
    lifts = []
    for q in CONFIGURATIONS.values():
        inv = np.linalg.inv(mass_matrix(np.asarray(q, dtype=float), a))[j, j]
        lifts.append(20 * math.log10(abs(1 / (-w ** 2 + e.high * inv)) / abs(1 / -w ** 2)))
    assert max(lifts) == pytest.approx(4.0, abs=1e-9) and min(lifts) > 0.0
    # and the corner sqrt(k (M_hat^-1)_jj) stays at 0.61 Hz (tune_twin's argument)
    inv_max = max(np.linalg.inv(mass_matrix(np.asarray(q, dtype=float), a))[j, j]
                  for q in CONFIGURATIONS.values())
    assert math.sqrt(e.high * inv_max) / (2 * math.pi) == pytest.approx(0.6075, abs=1e-4)
    assert e.high < SPECTRA_4DB_SPRING_RATIO * w ** 2 * MIN_DIAGONAL_INERTIA[name] + 1e-12


def test_options_for_puts_the_wires_into_the_plant_and_none_without():
    assert options_for({})["joint_stiffness"] is None
    got = options_for({"wire_elbow": 0.05, "wire_wrist": 0.01})["joint_stiffness"]
    assert got == JointStiffness((0.0, 0.05, 0.01))      # neutral: the motion's start
    with pytest.raises(ValueError, match="'wire_shoulder'.*non-negative"):
        options_for({"wire_shoulder": -0.1})


def test_on_the_twin_a_wire_changes_the_motion_of_its_joint_only():
    # motion 1 moves the shoulder alone: the elbow's wire torque changes by k (q_e - q0_e)
    # with q_e off its start by the disturbance only (<= 200 counts), so motion 1 is the
    # twin's to 1 %; the shoulder's own wire of the same k changes it by far more
    base = twin_values()
    ref = run_motion(1, base).metrics()
    elbow = run_motion(1, {**base, "wire_elbow": 0.1}).metrics()
    shoulder = run_motion(1, {**base, "wire_shoulder": 0.1}).metrics()
    for j in REVOLUTE_JOINTS:
        assert elbow[j]["max_error_counts"] == pytest.approx(ref[j]["max_error_counts"],
                                                             rel=0.01)
    assert shoulder["shoulder"]["max_error_counts"] > 1.3 * ref["shoulder"]["max_error_counts"]


def _settling(name: str, report: float) -> Target:
    motion, joint = name.split(".")[1], name.split(".")[2]
    return Target(name, report, "s", f"table_6_4.{motion}", f"{joint}.settling")


def _k_static(joint: str, t: float, q_end, dq: float) -> float:
    # written out: the decoupler commands M_hat u, so at rest the PD's kp e balances
    # M_hat^-1 times the wire's torque k dq on its joint: e0 = (M_hat^-1)_jj k dq / kp,
    # which decays as exp(-t ki / kp) to 50 counts (M_hat the spectra fit at q_end)
    j = REVOLUTE_JOINTS.index(joint)
    kp, ki = (2 * math.pi * FINAL_GAINS.wd_hz[j]) ** 2, FINAL_GAINS.ki[j]
    m_inv = np.linalg.inv(mass_matrix(np.asarray(q_end, dtype=float),
                                      spectra_fit_parameters().bps()))[j, j]
    return kp * (50.0 / COUNTS_PER_RAD) * math.exp(t * ki / kp) / (m_inv * dq)


WIRES = {"wire_shoulder": 0.04, "wire_elbow": 0.03, "wire_wrist": 0.01}
EXTENDED, FOLDED = (math.pi,) * 3, (0.0, 0.0, 0.0)


def test_the_wire_note_of_a_joint_that_does_not_move():
    note = _wire_note(_settling("table_6_4.m6.shoulder.settling", 0.092), "shoulder", WIRES)
    assert "does not move" in note and "N m/rad" not in note


def test_the_wire_note_when_motion_1_forbids_the_stiffness_it_needs():
    # m7 and m8 move the shoulder by pi as m1 does, which settles in 1 ms: m1 bounds k.
    # (M^-1)_11 is the same extended and folded, so no settling > 0 of m7 or m8 fits it
    cap = _k_static("shoulder", 0.0, EXTENDED, math.pi)
    for name, t, q_end in (("m7", 0.302, EXTENDED), ("m8", 0.265, FOLDED)):
        note = _wire_note(_settling(f"table_6_4.{name}.shoulder.settling", t), "shoulder",
                          WIRES)
        need = _k_static("shoulder", t, q_end, math.pi)
        assert need > cap
        assert f"k = {need:.3f} N m/rad (twin 0.040, bound 3.16)" in note
        assert "fitted m1 moved the shoulder as far" in note
        assert f"own wire k <= {cap:.3f}" in note and "cannot give both" in note
    # the twin's wires at the end of m7: the shoulder's own and all three, in counts
    kp = (2 * math.pi * FINAL_GAINS.wd_hz[0]) ** 2
    m_inv = np.linalg.inv(mass_matrix(np.asarray(EXTENDED), spectra_fit_parameters().bps()))
    k = np.array([WIRES[f"wire_{n}"] for n in REVOLUTE_JOINTS])
    own = m_inv[0, 0] * k[0] * math.pi / kp * COUNTS_PER_RAD
    three = m_inv[0] @ (k * math.pi) / kp * COUNTS_PER_RAD
    note = _wire_note(_settling("table_6_4.m7.shoulder.settling", 0.302), "shoulder", WIRES)
    assert f"own wire holds it at e0 = {own:.0f} counts, its three wires at {three:.0f}" \
        in note
    assert abs(three - own) > 10                     # the others' share is seen


def test_the_wire_note_when_a_fitted_motion_allows_it(monkeypatch):
    # a fitted 1 ms elbow settling after motion 4's pi (ending at (pi, 0, pi), (M^-1)_22
    # 5.8) allows motion 3's (ending folded, 26.6) 531 ms: the same wire holds motion 3's
    # elbow 4.6 times further off (no such fitted target ships: monkeypatched)
    fast = _settling("table_6_4.m4.elbow.settling", 0.001)
    monkeypatch.setattr(calibration, "FIT_TARGETS", [*calibration.FIT_TARGETS, fast])
    note = _wire_note(_settling("table_6_4.m3.elbow.settling", 0.531), "elbow", WIRES)
    need = _k_static("elbow", 0.531, (0.0, math.pi, 0.0), math.pi)
    cap = _k_static("elbow", 0.0, (math.pi, 0.0, math.pi), math.pi)
    assert need < cap and f"k = {need:.3f} N m/rad" in note
    assert f"the fitted m4, which moved the elbow as far and settled in 1 ms, allows its " \
        f"own wire k <= {cap:.3f}" in note


def test_the_wire_note_when_nothing_bounds_it():
    # the elbow: motion 3 (531 ms) is no 1 ms settling, motion 1 does not move the elbow
    note = _wire_note(_settling("table_6_4.m4.elbow.settling", 0.742), "elbow", WIRES)
    need = _k_static("elbow", 0.742, (math.pi, 0.0, math.pi), math.pi)
    assert f"k = {need:.3f} N m/rad (twin 0.030, bound 0.55)" in note
    assert "no fitted 1 ms settling" in note


def test_the_stiffness_the_note_computes_gives_that_settling_in_the_closed_loop():
    # an independent check of the static law in the loop it estimates: the rigid arm with
    # the decoupler's model as the plant too, Table 6.1's PD + static integrator, the one
    # wire the note computes for motion 3's elbow (the robot's 531 ms), and nothing else:
    # the elbow settles in the robot's time (the 1 / M_jj law needs 4.7 times this k and
    # would settle in 1.15 s)
    need = _k_static("elbow", 0.531, (0.0, math.pi, 0.0), math.pi)
    model = spectra_fit_parameters()
    loop = build_closed_loop(outer_loop="pd", motion=3, gains=FINAL_GAINS, flexible=False,
                             plant_params=model, model_params=model,
                             joint_stiffness=JointStiffness((0.0, need, 0.0)))
    settling = simulate(loop).metrics()["elbow"]["settling_time_s"]
    assert settling == pytest.approx(0.531, rel=0.1)    # the slow mode is -ki / kp to 5 %


@pytest.mark.parametrize("name", REVOLUTE_JOINTS)
def test_a_wire_at_its_bound_keeps_the_coupled_decoupled_spectra_within_4_db(name):
    # section 6.1 on the coupled arm, written out: the decoupled plant with one wire at its
    # bound, diag((-w^2 M_hat + K)^-1 M_hat), against the rigid 1 / -w^2, every joint, 1-10
    # Hz, the four configurations of section 4.2, the decoupler's model as the arm: the
    # largest lift is the 4 dB, reached (no joint's spectrum leaves the band)
    j = REVOLUTE_JOINTS.index(name)
    k = np.zeros((3, 3))
    k[j, j] = EFFECTS[f"wire_{name}"].high
    a = spectra_fit_parameters().bps()
    worst = 0.0
    for q in CONFIGURATIONS.values():
        M_hat = mass_matrix(np.asarray(q, dtype=float), a)
        for f in np.linspace(1.0, 10.0, 91):
            w2 = (2 * math.pi * f) ** 2
            ratio = np.diag(np.linalg.solve(-w2 * M_hat + k, M_hat)) * -w2
            worst = max(worst, float(np.max(np.abs(20 * np.log10(np.abs(ratio))))))
    assert worst == pytest.approx(4.0, abs=1e-6)


def test_the_single_joint_bound_of_before_review_21_put_a_mode_into_the_band():
    # at the elbow's bound the extended arm's corner sqrt(k (M^-1)_22) is 0.61 Hz, below 1 Hz;
    # the single-joint bound of before review 21 (1 / min M_22: 2.65 N m/rad) put it at a
    # 1.34 Hz mode, inside the band section 6.1 finds within 4 dB of 1 / s^2
    m_inv = np.linalg.inv(mass_matrix(np.asarray(CONFIGURATIONS["extended"], dtype=float),
                                      spectra_fit_parameters().bps()))[1, 1]
    corner = math.sqrt(EFFECTS["wire_elbow"].high * m_inv) / (2 * math.pi)
    assert corner == pytest.approx(0.6075, abs=1e-3)
    old = SPECTRA_4DB_SPRING_RATIO * (2 * math.pi) ** 2 * MIN_DIAGONAL_INERTIA["elbow"]
    assert math.sqrt(old * m_inv) / (2 * math.pi) == pytest.approx(1.337, abs=1e-3)


def test_the_wire_note_of_a_twin_without_wires():
    # the shipped twin's file has no wire_<joint> (an optional effect): the note takes 0
    note = _wire_note(_settling("table_6_4.m4.elbow.settling", 0.742), "elbow", {})
    assert "(twin 0.000, bound 0.55)" in note and "holds it at" not in note
