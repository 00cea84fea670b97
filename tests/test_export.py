"""Controller export: the exported numbers, run by hand-written difference equations, must
reproduce the library's Drake blocks; the C header must compile and carry the JSON's numbers."""

import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from scara_drake.diagrams import make_outer_loop
from scara_drake.export import (
    c_header_text,
    controller_coefficients,
    write_c_header,
    write_json,
)
from scara_drake.gains import DECENTRALIZED_GAINS, FINAL_GAINS, REPORT_GAINS
from scara_drake.systems.velocity import make_corrector, make_lowpass, make_observer

GCC = shutil.which("gcc")
N = 400


def run_discrete(diagram, inputs: dict[str, np.ndarray], outputs: list[str]):
    """Step a discrete Drake diagram sample by sample: y[n] = out(x[n], u[n]), then update."""
    ctx = diagram.CreateDefaultContext()
    xd = diagram.AllocateDiscreteVariables()
    n = len(next(iter(inputs.values())))
    for name in (diagram.get_input_port(i).get_name()
                 for i in range(diagram.num_input_ports())):
        if name not in inputs:
            diagram.GetInputPort(name).FixValue(ctx, np.zeros(3))
    ys = {o: [] for o in outputs}
    for k in range(n):
        for name, seq in inputs.items():
            diagram.GetInputPort(name).FixValue(ctx, seq[k])
        for o in outputs:
            ys[o].append(diagram.GetOutputPort(o).Eval(ctx).copy())
        diagram.CalcForcedDiscreteVariableUpdate(ctx, xd)
        ctx.SetDiscreteState(xd)
    return {o: np.array(v) for o, v in ys.items()}


def eq_5_7(lp: dict, u: np.ndarray) -> np.ndarray:
    """y[n] a2 = b2 u[n] + b1 u[n-1] + b0 u[n-2] - a1 y[n-1] - a0 y[n-2] (eq. 5.7), per joint."""
    y = np.zeros_like(u)
    for j in range(3):
        b2, b1, b0 = lp["b2"][j], lp["b1"][j], lp["b0"][j]
        a2, a1, a0 = lp["a2"][j], lp["a1"][j], lp["a0"][j]
        for n in range(u.shape[0]):
            u1 = u[n - 1, j] if n >= 1 else 0.0
            u2 = u[n - 2, j] if n >= 2 else 0.0
            y1 = y[n - 1, j] if n >= 1 else 0.0
            y2 = y[n - 2, j] if n >= 2 else 0.0
            y[n, j] = (b2 * u[n, j] + b1 * u1 + b0 * u2 - a1 * y1 - a0 * y2) / a2
    return y


def test_lowpass_coefficients_reproduce_make_lowpass_step_response():
    c = controller_coefficients("pd_lowpass")
    lp = c["velocity_lowpass"]
    assert c["feedback_lowpass"] is None and c["velocity_source"] == "lowpass"
    assert lp["a2"] == [1.0, 1.0, 1.0]
    g = REPORT_GAINS["pd_lowpass"]
    assert lp["freq_hz"] == list(g.lowpass_hz)
    step = np.ones((N, 3))
    ours = eq_5_7(lp, step)
    lib = run_discrete(make_lowpass(g.lowpass_hz, g.lowpass_damping, c["period_s"]),
                       {"qd_raw": step}, ["qd_filtered"])["qd_filtered"]
    np.testing.assert_allclose(ours, lib, rtol=0, atol=1e-12)
    # DC gain 1: the step response settles at 1 (25 Hz: well within 400 samples)
    assert abs(ours[-1, 0] - 1.0) < 1e-3


def test_pd_form_reproduces_outer_loop_command(rng):
    """Eq. 5.2 form c0 e[n] + c1 e[n-1] equals the pd outer loop's u for q_ref = 0, q = -e."""
    c = controller_coefficients("pd")
    pd = c["pd"]
    e = np.cumsum(rng.normal(scale=1e-4, size=(N, 3)), axis=0)
    e_prev = np.vstack([np.zeros((1, 3)), e[:-1]])
    ours = np.asarray(pd["c0"]) * e + np.asarray(pd["c1"]) * e_prev
    lib = run_discrete(make_outer_loop("pd", period=c["period_s"]), {"q": -e},
                       ["command"])["command"]
    np.testing.assert_allclose(ours, lib, rtol=1e-12, atol=1e-12)
    g = REPORT_GAINS["pd"]
    np.testing.assert_allclose(pd["kp"], g.kp, rtol=1e-15)
    np.testing.assert_allclose(pd["c0"], g.kp + g.kd / 1e-3, rtol=1e-15)


def test_final_controller_pd_integrator_feedback_lowpass(rng):
    """Table 6.1's controller: u = LP(c0 e + c1 e_prev + u_I), u_I[n] = u_I[n-1] + ki T g[n]."""
    c = controller_coefficients("pd", FINAL_GAINS)
    assert c["integrator"]["enabled"] and c["feedback_lowpass"] is not None
    e = np.cumsum(rng.normal(scale=1e-5, size=(N, 3)), axis=0)
    e_prev = np.vstack([np.zeros((1, 3)), e[:-1]])
    u_i = np.cumsum(np.asarray(c["integrator"]["ki_T"]) * e, axis=0)
    fb = np.asarray(c["pd"]["c0"]) * e + np.asarray(c["pd"]["c1"]) * e_prev + u_i
    ours = eq_5_7(c["feedback_lowpass"], fb)
    lib = run_discrete(make_outer_loop("pd", FINAL_GAINS, period=c["period_s"]),
                       {"q": -e, "error_gated": e}, ["command"])["command"]
    np.testing.assert_allclose(ours, lib, rtol=1e-9, atol=1e-12 * np.abs(lib).max())


def test_observer_matrices_reproduce_make_observer(rng):
    c = controller_coefficients("observer_corrector")
    ob = c["observer"]
    g = REPORT_GAINS["observer_corrector"]
    theta = np.cumsum(rng.normal(scale=1e-3, size=(N, 3)), axis=0)
    u = rng.normal(scale=10.0, size=(N, 3))
    ours = np.zeros((N, 3, 2))
    for j in range(3):
        A, B = np.asarray(ob["A"][j]), np.asarray(ob["B"][j])
        x = np.zeros(2)
        for n in range(N):
            ours[n, j] = x                      # output = state (no feedthrough)
            x = A @ x + B @ np.array([theta[n, j], u[n, j]])
    lib = run_discrete(make_observer(g.observer_hz, g.observer_damping, c["period_s"]),
                       {"q": theta, "u": u}, ["q_observed", "qd_observed"])
    np.testing.assert_allclose(ours[:, :, 0], lib["q_observed"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours[:, :, 1], lib["qd_observed"], rtol=1e-12, atol=1e-10)


def test_corrector_coefficients_reproduce_make_corrector(rng):
    c = controller_coefficients("observer_corrector")
    co = c["corrector"]
    g = REPORT_GAINS["observer_corrector"]
    q = np.cumsum(rng.normal(scale=1e-3, size=(N, 3)), axis=0)
    qo = q + rng.normal(scale=1e-4, size=(N, 3))
    vo = rng.normal(size=(N, 3))
    lib = run_discrete(make_corrector(g.corrector_hz, g.corrector_damping, c["period_s"]),
                       {"q": q, "q_observed": qo, "qd_observed": vo},
                       ["q_correction", "q_substitute", "qd_substitute"])
    r = q - qo
    theta_c = eq_5_7(co, r)
    dtheta_c = eq_5_7({**co, "b2": co["db2"], "b1": co["db1"], "b0": co["db0"]}, r)
    np.testing.assert_allclose(theta_c, lib["q_correction"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qo + theta_c, lib["q_substitute"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(vo + dtheta_c, lib["qd_substitute"], rtol=0, atol=1e-10)


def _closed_form_lowpass(f_hz: float, zeta: float, T: float):
    w, K = 2 * math.pi * f_hz, 2.0 / T
    den = K * K + 2 * zeta * w * K + w * w
    return dict(b2=w * w / den, b1=2 * w * w / den, b0=w * w / den, a2=1.0,
                a1=(2 * w * w - 2 * K * K) / den, a0=(K * K - 2 * zeta * w * K + w * w) / den)


@pytest.mark.parametrize("rate", [1000.0, 4000.0])
def test_rates_follow_the_closed_forms(rate):
    T = 1.0 / rate
    c = controller_coefficients("pd", FINAL_GAINS, sample_rate_hz=rate)
    oc = controller_coefficients("observer_corrector", sample_rate_hz=rate)
    assert c["period_s"] == T and c["differentiator"]["gain_per_s"] == rate
    kp, kd = FINAL_GAINS.kp, FINAL_GAINS.kd
    np.testing.assert_allclose(c["pd"]["c0"], kp + kd / T, rtol=1e-14)
    np.testing.assert_allclose(c["pd"]["c1"], -kd / T, rtol=1e-14)
    np.testing.assert_allclose(c["integrator"]["ki_T"], np.asarray(FINAL_GAINS.ki) * T,
                               rtol=1e-14)
    for j in range(3):
        want = _closed_form_lowpass(120.0, 0.7, T)
        for k, v in want.items():
            assert c["feedback_lowpass"][k][j] == pytest.approx(v, rel=1e-10, abs=1e-15), k
        # observer: A = Phi - L [1 0], poles exp(p T) of s^2 + 2 xi w s + w^2
        w = 2 * math.pi * REPORT_GAINS["observer_corrector"].observer_hz[j]
        A, B = np.asarray(oc["observer"]["A"][j]), np.asarray(oc["observer"]["B"][j])
        z = np.exp(-w * T)                       # critically damped: double pole
        np.testing.assert_allclose(np.poly(A), [1.0, -2 * z, z * z], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(A[:, 1], [T, 1.0], rtol=1e-15)
        np.testing.assert_allclose(B[:, 1], [T * T / 2, T], rtol=1e-15)


def test_4khz_differs_from_1khz_by_the_closed_forms():
    c1 = controller_coefficients("pd", FINAL_GAINS, sample_rate_hz=1000.0)
    c4 = controller_coefficients("pd", FINAL_GAINS, sample_rate_hz=4000.0)
    np.testing.assert_allclose(np.asarray(c4["pd"]["c1"]) / c1["pd"]["c1"], 4.0, rtol=1e-14)
    # the lowpass numerator w^2/(K^2 + 2 zeta w K + w^2) drops by about 16 with K = 2/T
    ratio = np.asarray(c1["feedback_lowpass"]["b2"]) / c4["feedback_lowpass"]["b2"]
    K1, K4, w = 2000.0, 8000.0, 2 * math.pi * 120.0
    want = (K4**2 + 1.4 * w * K4 + w * w) / (K1**2 + 1.4 * w * K1 + w * w)
    np.testing.assert_allclose(ratio, want, rtol=1e-12)
    assert c1["pd"]["kp"] == c4["pd"]["kp"]


def test_structures_sections_and_units():
    d = controller_coefficients("decentralized")
    assert d["pd"]["units"]["kp"] == "N m/rad" and d["decoupler"] is None
    assert d["feedback_lowpass"]["freq_hz"] == list(DECENTRALIZED_GAINS.lowpass_hz)
    assert d["observer"] is None and not d["integrator"]["enabled"]
    p = controller_coefficients("pd")
    assert p["velocity_lowpass"] is p["feedback_lowpass"] is p["observer"] is None
    assert len(p["decoupler"]["bps"]) == 6
    assert p["ktau2dac"]["controller"] == [131.0, 283.0, 356.0]
    for bad in (dict(sample_rate_hz=0.0), dict(sample_rate_hz=-1000.0),
                dict(sample_rate_hz=float("nan"))):
        with pytest.raises(ValueError, match="sample_rate_hz"):
            controller_coefficients("pd", **bad)
    with pytest.raises(ValueError, match="outer_loop.*'pid'"):
        controller_coefficients("pid")
    # eq. 2.8's Ktau2dac is a positive count rate per joint: a NaN, a sign flip, a missing
    # joint or text would reach the DSP header (until 2026-12-24 all four were written)
    for key in ("ktau2dac_controller", "ktau2dac_amplifier"):
        for bad in ((-1.0, 283.0, 356.0), (131.0, float("nan"), 356.0), (131.0, 283.0),
                    "131", (131.0, 0.0, 356.0)):
            with pytest.raises(ValueError, match=f"{key} must be 3 positive numbers.*"
                               f"{re.escape(repr(bad))}"):
                controller_coefficients("pd", **{key: bad})
    with pytest.raises(ValueError, match="params must be ScaraParameters.*int"):
        controller_coefficients("pd", params=5)
    k = controller_coefficients("pd", ktau2dac_controller=(100, 200, 300))["ktau2dac"]
    assert k == {"controller": [100.0, 200.0, 300.0], "amplifier": [100.0, 200.0, 300.0],
                 "dac_min_counts": -32768, "dac_max_counts": 32767}
    with pytest.raises(ValueError, match="DecentralizedGains"):
        controller_coefficients("decentralized", REPORT_GAINS["pd"])


def _array(text: str, name: str) -> list[float]:
    m = re.search(rf"static const double {name}((?:\[\d+\])+) = (\{{.*?\}});", text)
    assert m, name
    return [float(v) for v in re.findall(r"[-+0-9.eE]+(?=[,}])", m.group(2))]


def test_header_and_json_carry_the_same_numbers(tmp_path):
    c = controller_coefficients("observer_corrector", sample_rate_hz=4000.0)
    h = write_c_header(c, tmp_path / "ctl.h")
    js = json.loads(write_json(c, tmp_path / "ctl.json").read_text())
    text = h.read_text()
    assert js == json.loads(json.dumps(c))
    assert "#pragma once" in text and "#ifndef CTL_H" in text and "#endif" in text
    assert "Generated by scara-drake" in text and "observer_hz = [12.5, 7.0, 13.0]" in text
    assert _array(text, "SCARA_PD_C0") == js["pd"]["c0"]
    assert _array(text, "SCARA_CORRECTOR_A1") == js["corrector"]["a1"]
    assert _array(text, "SCARA_OBSERVER_A") == [v for m in js["observer"]["A"]
                                                for row in m for v in row]
    assert _array(text, "SCARA_KTAU2DAC_CONTROLLER") == js["ktau2dac"]["controller"]
    m = re.search(r"SCARA_SAMPLE_PERIOD_S = ([^;]+);", text)
    assert float(m.group(1)) == js["period_s"] == 2.5e-4
    assert "[1/s^2]" in text and "[counts/(N m)]" in text


@pytest.mark.skipif(GCC is None, reason="gcc not installed")
@pytest.mark.parametrize("structure,gains", [("pd", FINAL_GAINS), ("pd_lowpass", None),
                                             ("observer_corrector", None),
                                             ("decentralized", None)])
def test_header_compiles(tmp_path, structure, gains):
    h = write_c_header(controller_coefficients(structure, gains), tmp_path / "scara_ctl.h")
    res = subprocess.run([GCC, "-fsyntax-only", "-x", "c", "-std=c99", "-pedantic-errors",
                          str(h)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


@pytest.mark.skipif(GCC is None, reason="gcc not installed")
def test_c_program_with_the_header_matches_the_library(tmp_path):
    """Eq. 5.7 in C with the header's coefficients = make_lowpass's step response."""
    c = controller_coefficients("pd_lowpass")
    (tmp_path / "scara_controller.h").write_text(c_header_text(c))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "scara_controller.h"\n'
        "int main(void) {\n"
        "  double u[3] = {0}, y[3][3] = {{0}};\n"  # y[j][0..2] = y[n], y[n-1], y[n-2]
        "  double u1[3] = {0}, u2[3] = {0};\n"
        "  for (int n = 0; n < 50; ++n) {\n"
        "    for (int j = 0; j < SCARA_N_JOINTS; ++j) {\n"
        "      u[j] = 1.0;\n"
        "      double out = (SCARA_VELOCITY_LOWPASS_B2[j] * u[j]"
        " + SCARA_VELOCITY_LOWPASS_B1[j] * u1[j] + SCARA_VELOCITY_LOWPASS_B0[j] * u2[j]"
        " - SCARA_VELOCITY_LOWPASS_A1[j] * y[j][1] - SCARA_VELOCITY_LOWPASS_A0[j] * y[j][2])"
        " / SCARA_VELOCITY_LOWPASS_A2[j];\n"
        "      y[j][2] = y[j][1]; y[j][1] = out; u2[j] = u1[j]; u1[j] = u[j];\n"
        '      printf("%.17g%c", out, j == 2 ? 10 : 32);\n'
        "    }\n  }\n  return 0;\n}\n")
    exe = tmp_path / "lp"
    res = subprocess.run([GCC, "-std=c99", "-Wall", "-Werror", "-O0", "-o", str(exe),
                          str(tmp_path / "main.c")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    ours = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    g = REPORT_GAINS["pd_lowpass"]
    lib = run_discrete(make_lowpass(g.lowpass_hz, g.lowpass_damping, 1e-3),
                       {"qd_raw": np.ones((50, 3))}, ["qd_filtered"])["qd_filtered"]
    np.testing.assert_allclose(ours, lib, rtol=0, atol=1e-12)


def _rate_limits_by_hand(structure, gains):
    """The accepted rates (lo, hi] of check_sample_rate's documented rule, from the gains'
    own fields: above twice the fastest frequency of the controller (Nyquist) and at most
    2 pi f_slow / sqrt(eps / 1e-6) (six significant digits in the Tustin sections). The
    frequencies [Hz]: a decoupled PD's natural frequency wd (s^2 + kd s + kp = (s + w)^2,
    kp = w^2, w = 2 pi wd, Table I); a decentralized PD's zero kp / kd [rad/s] / 2 pi
    (Table J.1); every filter the structure runs (the lowpass of pd_lowpass and
    decentralized, or of pd on its feedback; the observer and corrector)."""
    if structure == "decentralized":
        f = list(np.asarray(gains.kp) / np.asarray(gains.kd) / (2 * math.pi))
        f += list(gains.lowpass_hz)
    else:
        np.testing.assert_allclose(np.sqrt(gains.kp) / (2 * math.pi), gains.wd_hz, rtol=1e-12)
        f = list(gains.wd_hz)
        if structure == "pd_lowpass" or gains.lowpass_on == "feedback":
            f += list(gains.lowpass_hz or ())
        if structure == "observer_corrector":
            f += list(gains.observer_hz) + list(gains.corrector_hz)
    eps = np.finfo(float).eps
    return 2 * max(f), 2 * math.pi * min(f) / math.sqrt(eps / 1e-6)


@pytest.mark.parametrize(("structure", "gains", "lo_hz"), [
    ("pd", REPORT_GAINS["pd"], 8.0),                        # wd 4.0 Hz (wrist, Table I.1)
    ("pd", FINAL_GAINS, 240.0),                             # its 120 Hz feedback lowpass
    ("pd_lowpass", REPORT_GAINS["pd_lowpass"], 50.0),       # the 25 Hz shoulder lowpass
    ("observer_corrector", REPORT_GAINS["observer_corrector"], 26.0),  # 13 Hz wrist observer
    ("decentralized", DECENTRALIZED_GAINS, 240.0),          # the 120 Hz output filter
])
def test_every_structure_accepts_rates_just_inside_its_limits_and_refuses_just_outside(
        structure, gains, lo_hz):
    """A unit slip in one frequency (rad/s for Hz: the pd's PD has no filter to hide it)
    moves a limit 2 pi-fold; rates 0.1 % inside both limits are accepted, 0.1 % outside
    (and the Nyquist limit itself) refused with a ValueError naming sample_rate_hz."""
    from scara_drake.export import check_sample_rate

    lo, hi = _rate_limits_by_hand(structure, gains)
    assert lo == pytest.approx(lo_hz, rel=1e-12)
    for rate in (lo * (1 + 1e-3), hi * (1 - 1e-3)):
        assert check_sample_rate(structure, gains, rate) == rate
    assert controller_coefficients(structure, gains,
                                   sample_rate_hz=lo * (1 + 1e-3))["period_s"] > 0
    for rate in (lo, lo * (1 - 1e-3), hi * (1 + 1e-3)):
        with pytest.raises(ValueError, match="sample_rate_hz"):
            check_sample_rate(structure, gains, rate)
        with pytest.raises(ValueError, match="sample_rate_hz"):
            controller_coefficients(structure, gains, sample_rate_hz=rate)
