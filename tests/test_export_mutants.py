"""Tests for the surviving mutants of scara_drake/export.py (issue 26, docs/mutation.md).

They live apart from the module's main test files so that mutmut re-tests only the
survivors when tests are added here: editing a test file resets every verdict of the
functions its tests cover (a full re-run of the module).
"""

from __future__ import annotations

import ast
import dataclasses
import math
import re

import numpy as np
import pytest
import scipy.signal

from scara_drake import constants
from scara_drake.export import (
    _frequencies,
    c_header_text,
    check_sample_rate,
    controller_coefficients,
    gains_as_dict,
    write_c_header,
    write_json,
)
from scara_drake.gains import REPORT_GAINS, DecentralizedGains, OuterLoopGains
from scara_drake.outputs import OutputError
from scara_drake.parameters import ScaraParameters

STRUCTURES = ("pd", "pd_lowpass", "observer_corrector", "decentralized")
DECL = re.compile(r"^static const double (\w+)((?:\[\d+\])*) = (.*?); /\* (.*) \*/$")
DEFINE = re.compile(r"^#define (\w+)(?: (.*))?$")


def parse_header(text: str):
    """The header's ``static const double`` values (name -> array), their comments and the
    ``#define`` macros, read back as numbers (C initialisers as nested lists)."""
    values, comments, defines = {}, {}, {}
    for line in text.splitlines():
        if m := DECL.match(line):
            name, dims, init, comment = m.groups()
            arr = np.array(ast.literal_eval(init.replace("{", "[").replace("}", "]")))
            shape = tuple(int(d) for d in re.findall(r"\d+", dims))
            assert arr.shape == shape, (name, arr.shape, shape)
            values[name], comments[name] = arr, comment
        elif m := DEFINE.match(line):
            defines[m.group(1)] = m.group(2)
    return values, comments, defines


def section_names(c: dict) -> set[str]:
    names = {"SCARA_SAMPLE_RATE_HZ", "SCARA_SAMPLE_PERIOD_S", "SCARA_DIFFERENTIATOR_GAIN",
             "SCARA_PD_KP", "SCARA_PD_KD", "SCARA_PD_C0", "SCARA_PD_C1",
             "SCARA_INTEGRATOR_KI", "SCARA_INTEGRATOR_KI_T", "SCARA_KTAU2DAC_CONTROLLER",
             "SCARA_KTAU2DAC_AMPLIFIER", "SCARA_ENCODER_RAD_PER_COUNT"}
    for key in ("velocity_lowpass", "feedback_lowpass"):
        if c[key] is not None:
            names |= {f"SCARA_{key.upper()}_{k}" for k in
                      ("FREQ_HZ", "DAMPING", "B2", "B1", "B0", "A2", "A1", "A0")}
    if c["observer"] is not None:
        names |= {f"SCARA_OBSERVER_{k}" for k in ("FREQ_HZ", "DAMPING", "A", "B")}
    if c["corrector"] is not None:
        names |= {f"SCARA_CORRECTOR_{k}" for k in
                  ("FREQ_HZ", "DAMPING", "B2", "B1", "B0", "A2", "A1", "A0", "DB2", "DB1",
                   "DB0", "SS_A", "SS_B", "SS_C", "SS_D")}
    if c["decoupler"] is not None:
        names |= {"SCARA_DECOUPLER_BPS", "SCARA_DECOUPLER_R1_M", "SCARA_DECOUPLER_R2_M"}
    return names


def tustin(num, den, T):
    """Independent Tustin map of a continuous transfer function, numerator padded to 3."""
    b, a = scipy.signal.bilinear(num, den, fs=1.0 / T)
    b = np.r_[np.zeros(3 - len(b)), b]
    return b / a[0], a / a[0]


@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("rate", [1000.0, 4000.0])
def test_header_numbers_are_an_independent_discretisation_of_the_structure(structure, rate):
    """Every array of the header, parsed back as numbers, is the structure's discrete
    controller recomputed here from the report's equations: the PD of eq. 5.2, the Tustin
    lowpasses w^2/(s^2 + 2 zeta w s + w^2) of eqs. 5.4-5.7, the corrector Gc of eq. 4.12 and
    its derivative (same denominator), the observer of eq. 4.8 whose poles are
    exp(s T) of s^2 + 2 zeta w s + w^2; the hardware constants are the library's."""
    c = controller_coefficients(structure, sample_rate_hz=rate)
    values, _, defines = parse_header(c_header_text(c))
    assert set(values) == section_names(c)
    T = 1.0 / rate
    g = c["gains"]
    kp, kd = np.array(g["kp"]), np.array(g["kd"])
    assert values["SCARA_SAMPLE_RATE_HZ"] == rate
    assert values["SCARA_SAMPLE_PERIOD_S"] == pytest.approx(T, rel=1e-15)
    assert values["SCARA_DIFFERENTIATOR_GAIN"] == pytest.approx(rate, rel=1e-15)
    np.testing.assert_array_equal(values["SCARA_PD_KP"], kp)
    np.testing.assert_array_equal(values["SCARA_PD_KD"], kd)
    np.testing.assert_allclose(values["SCARA_PD_C0"], kp + kd * rate, rtol=1e-14)
    np.testing.assert_allclose(values["SCARA_PD_C1"], -kd * rate, rtol=1e-14)
    ki = np.zeros(3) if structure == "decentralized" else np.array(g["ki"])
    np.testing.assert_array_equal(values["SCARA_INTEGRATOR_KI"], ki)
    np.testing.assert_allclose(values["SCARA_INTEGRATOR_KI_T"], ki * T, rtol=1e-14)
    for key in ("velocity_lowpass", "feedback_lowpass", "corrector"):
        if c[key] is None:
            continue
        title = key.upper()
        hz = g["corrector_hz" if key == "corrector" else "lowpass_hz"]
        zeta = g["corrector_damping" if key == "corrector" else "lowpass_damping"]
        np.testing.assert_array_equal(values[f"SCARA_{title}_FREQ_HZ"], hz)
        np.testing.assert_array_equal(values[f"SCARA_{title}_DAMPING"], zeta)
        for j in range(3):
            w = 2 * math.pi * hz[j]
            den = [1.0, 2 * zeta[j] * w, w * w]
            b, a = tustin([w * w], den, T)
            got_b = [values[f"SCARA_{title}_{k}"][j] for k in ("B2", "B1", "B0")]
            got_a = [values[f"SCARA_{title}_{k}"][j] for k in ("A2", "A1", "A0")]
            np.testing.assert_allclose(got_b, b, rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(got_a, a, rtol=1e-12)
            if key == "corrector":
                db, _ = tustin([w * w, 0.0], den, T)
                got = [values[f"SCARA_CORRECTOR_{k}"][j] for k in ("DB2", "DB1", "DB0")]
                np.testing.assert_allclose(got, db, rtol=1e-9, atol=1e-12)
                # the state space is a realisation of the same two transfer functions
                num, den_ss = scipy.signal.ss2tf(
                    *(values[f"SCARA_CORRECTOR_SS_{m}"][j] for m in "ABCD"))
                np.testing.assert_allclose(den_ss / den_ss[0], a, rtol=1e-9, atol=1e-12)
                np.testing.assert_allclose(num[0] / den_ss[0], b, rtol=1e-7, atol=1e-12)
                np.testing.assert_allclose(num[1] / den_ss[0], db, rtol=1e-7, atol=1e-9)
    if c["observer"] is not None:
        np.testing.assert_array_equal(values["SCARA_OBSERVER_FREQ_HZ"], g["observer_hz"])
        np.testing.assert_array_equal(values["SCARA_OBSERVER_DAMPING"], g["observer_damping"])
        for j in range(3):
            A, B = values["SCARA_OBSERVER_A"][j], values["SCARA_OBSERVER_B"][j]
            w = 2 * math.pi * g["observer_hz"][j]
            s = np.roots([1.0, 2 * g["observer_damping"][j] * w, w * w])
            np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)),
                                       np.sort_complex(np.exp(s * T)), rtol=1e-6, atol=1e-6)
            # prediction form of the double integrator (eq. 4.8): A = Phi - L [1 0],
            # B = [L, Gamma]
            L = B[:, 0]
            np.testing.assert_allclose(A, [[1 - L[0], T], [-L[1], 1.0]], rtol=1e-13)
            np.testing.assert_allclose(B[:, 1], [T * T / 2, T], rtol=1e-13)
    np.testing.assert_array_equal(values["SCARA_KTAU2DAC_CONTROLLER"], constants.KTAU2DAC_FINAL)
    np.testing.assert_array_equal(values["SCARA_KTAU2DAC_AMPLIFIER"], constants.KTAU2DAC_FINAL)
    assert values["SCARA_ENCODER_RAD_PER_COUNT"] == pytest.approx(
        2 * math.pi / constants.ENCODER_COUNTS_PER_REV, rel=1e-15)
    assert int(defines["SCARA_DAC_MIN_COUNTS"].strip("()")) == constants.DAC_MIN_COUNTS
    assert int(defines["SCARA_DAC_MAX_COUNTS"].strip("()")) == constants.DAC_MAX_COUNTS
    assert defines["SCARA_N_JOINTS"] == "3"
    flags = {"SCARA_HAS_VELOCITY_LOWPASS": c["velocity_lowpass"] is not None,
             "SCARA_HAS_FEEDBACK_LOWPASS": c["feedback_lowpass"] is not None,
             "SCARA_HAS_OBSERVER": c["observer"] is not None,
             "SCARA_HAS_CORRECTOR": c["corrector"] is not None,
             "SCARA_HAS_INTEGRATOR": bool(np.any(ki > 0)),
             "SCARA_HAS_DECOUPLER": structure != "decentralized"}
    assert {k: defines[k] for k in flags} == {k: str(int(v)) for k, v in flags.items()}
    if structure != "decentralized":
        p = ScaraParameters.nominal()
        np.testing.assert_array_equal(values["SCARA_DECOUPLER_BPS"], p.bps())
        assert values["SCARA_DECOUPLER_R1_M"] == p.R1
        assert values["SCARA_DECOUPLER_R2_M"] == p.R2


def test_every_section_is_in_the_header_at_once_and_the_integrator_flag_follows_ki():
    """The final controller (Table 6.1: integrator, 120 Hz feedback lowpass) with an
    observer: feedback lowpass, observer and corrector all in one header, flags 1."""
    g = dataclasses.replace(
        OuterLoopGains.from_counts_pd(gain=(0.0125, 0.01, 0.0125), zero_hz=(20.0, 15.0, 30.0),
                                      ki_counts=(0.000029, 0.000025, 0.0001),
                                      lowpass_hz=(120.0, 120.0, 120.0), lowpass_on="feedback"),
        observer_hz=(60.0, 60.0, 60.0), corrector_hz=(30.0, 30.0, 30.0))
    c = controller_coefficients("observer_corrector", g)
    values, _, defines = parse_header(c_header_text(c))
    assert set(values) == section_names(c)
    assert {"SCARA_FEEDBACK_LOWPASS_B2", "SCARA_OBSERVER_A", "SCARA_CORRECTOR_SS_D"} <= set(values)
    assert defines["SCARA_HAS_INTEGRATOR"] == "1"
    assert defines["SCARA_HAS_FEEDBACK_LOWPASS"] == "1"
    assert defines["SCARA_HAS_VELOCITY_LOWPASS"] == "0"
    # a decoupler model other than the nominal one is the one exported
    p = ScaraParameters.nominal()
    p2 = dataclasses.replace(p, R1=p.R1 * 1.1)
    c2 = controller_coefficients("pd", params=p2)
    v2, _, _ = parse_header(c_header_text(c2))
    np.testing.assert_array_equal(v2["SCARA_DECOUPLER_BPS"], p2.bps())
    assert v2["SCARA_DECOUPLER_R1_M"] == p2.R1


UNITS = {"SCARA_SAMPLE_RATE_HZ": "[Hz]", "SCARA_SAMPLE_PERIOD_S": "[s]",
         "SCARA_DIFFERENTIATOR_GAIN": "[1/s]", "SCARA_INTEGRATOR_KI_T": "[1/s^2]",
         "SCARA_KTAU2DAC_CONTROLLER": "[counts/(N m)]",
         "SCARA_KTAU2DAC_AMPLIFIER": "[counts/(N m)]",
         "SCARA_ENCODER_RAD_PER_COUNT": "[rad/count]", "SCARA_DECOUPLER_BPS": "[kg m^2]",
         "SCARA_DECOUPLER_R1_M": "[m]", "SCARA_DECOUPLER_R2_M": "[m]",
         "SCARA_OBSERVER_A": "[-, 1/s]", "SCARA_OBSERVER_B": "u [rad/s^2]"}


@pytest.mark.parametrize("structure", STRUCTURES)
def test_every_header_constant_states_its_si_unit(structure):
    """The module's promise "units in comments": each constant's comment carries its SI
    unit (Hz, s, 1/s, -, counts/(N m), ...), spelled as SI spells it (Hz, not hz or HZ)."""
    c = controller_coefficients(structure)
    _, comments, _ = parse_header(c_header_text(c))
    decentral = structure == "decentralized"
    units = dict(UNITS)
    units |= {"SCARA_PD_KP": "[N m/rad]" if decentral else "[1/s^2]",
              "SCARA_PD_KD": "[N m s/rad]" if decentral else "[1/s]",
              "SCARA_INTEGRATOR_KI": "[-]" if decentral else "[1/s^3]"}
    for name, comment in comments.items():
        if name.endswith("_FREQ_HZ"):
            unit = "[Hz]"
        elif name.endswith("_DAMPING") or re.search(r"_(A|B)[012]$", name):
            unit = "[-]"
        elif re.search(r"_DB[012]$", name):
            unit = "[1/s]"
        elif name in ("SCARA_PD_C0", "SCARA_PD_C1"):
            unit = units["SCARA_PD_KP"]
            assert comment.endswith("u in " + ("N m" if decentral else "rad/s^2"))
        elif name.startswith("SCARA_CORRECTOR_SS_"):
            continue
        else:
            unit = units[name]
        assert unit in comment, (name, comment)


def test_comment_text_cannot_close_the_comment_and_source_parameters_are_listed():
    """Text put in a comment (the file name, the gains) cannot end the comment early: the
    header has as many comment openers as closers; the "Source parameters" line names
    every field of the gains (not the derived kp, kd)."""
    c = controller_coefficients("pd")
    text = c_header_text(c, filename="evil*/name.h")
    assert text.count("/*") == text.count("*/")
    assert "evil* /name.h" in text
    src = next(line for line in text.splitlines() if "Source parameters:" in line)
    keys = re.findall(r"(?:: |, )(\w+) = ", src)
    assert set(keys) == set(gains_as_dict(REPORT_GAINS["pd"])) - {"kp", "kd"}
    assert len(keys) == len(set(keys))


def test_gains_as_dict_names_the_type_and_every_field_but_the_overrides():
    g = OuterLoopGains.from_counts_pd(gain=(0.0125, 0.01, 0.0125), zero_hz=(20.0, 15.0, 30.0),
                                      ki_counts=(0.000029, 0.000025, 0.0001))
    d = gains_as_dict(g)
    fields = {f.name for f in dataclasses.fields(g)} - {"kp_override", "kd_override"}
    assert set(d) == fields | {"type", "kp", "kd"}
    assert d["type"] == "OuterLoopGains"
    assert d["kp"] == list(g.kp) and d["kd"] == list(g.kd)
    dg = gains_as_dict(DecentralizedGains(kp=(3.0, 2.0, 1.0), kd=(0.3, 0.2, 0.1)))
    assert dg["type"] == "DecentralizedGains" and dg["kp"] == [3.0, 2.0, 1.0]
    assert dg["kd"] == [0.3, 0.2, 0.1]


def test_coefficients_are_python_floats_even_for_integer_inputs():
    """"lists of Python floats": integer DAC gains come out as floats (1.0, not 1)."""
    c = controller_coefficients("pd", ktau2dac_controller=(131, 283, 356),
                                ktau2dac_amplifier=(130, 280, 350))
    assert all(type(v) is float for v in c["ktau2dac"]["controller"] + c["ktau2dac"]["amplifier"])
    assert c["ktau2dac"]["amplifier"] == [130.0, 280.0, 350.0]


def test_observer_section_keys_gain_and_poles_of_an_underdamped_observer():
    """With damping 0.5 the observer's poles are the complex pair exp(s T), s = w (-zeta
    +- j sqrt(1 - zeta^2)), listed by increasing imaginary part; L is B's first column."""
    g = dataclasses.replace(OuterLoopGains(wd_hz=(11.0, 4.0, 12.5), observer_hz=(12.5, 7.0, 13.0),
                                           corrector_hz=(6.25, 3.5, 6.5)),
                            observer_damping=(0.5, 0.6, 0.7), corrector_damping=(0.5, 0.6, 0.9))
    T = 1e-3
    c = controller_coefficients("observer_corrector", g)
    ob = c["observer"]
    assert set(ob) == {"freq_hz", "damping", "A", "B", "L", "poles_z"}
    for j in range(3):
        w, z = 2 * math.pi * g.observer_hz[j], g.observer_damping[j]
        wd = w * math.sqrt(1 - z * z)
        expect = [np.exp((-z * w - 1j * wd) * T), np.exp((-z * w + 1j * wd) * T)]
        np.testing.assert_allclose(np.array(ob["poles_z"][j]),
                                   [[e.real, e.imag] for e in expect], rtol=1e-12)
        assert ob["L"][j] == [row[0] for row in ob["B"][j]]
    assert "eq. 4.12" in c["corrector"]["applies_to"]
    values, _, _ = parse_header(c_header_text(c))
    for j in range(3):
        w, z = 2 * math.pi * g.corrector_hz[j], g.corrector_damping[j]
        num, den = scipy.signal.ss2tf(*(values[f"SCARA_CORRECTOR_SS_{m}"][j] for m in "ABCD"))
        b, a = tustin([w * w], [1.0, 2 * z * w, w * w], T)
        np.testing.assert_allclose(den / den[0], a, rtol=1e-9)
        np.testing.assert_allclose(num[0] / den[0], b, rtol=1e-7, atol=1e-12)


def test_frequencies_of_each_structure():
    """The frequencies the rate check uses: sqrt(kp)/(2 pi) for the decoupled PDs, the PD
    zero kp/kd/(2 pi) of a decentralised joint with a derivative (none for kd = 0), and each
    filter the structure runs."""
    dec = DecentralizedGains(kp=(3.0, 2.0, 1.0), kd=(0.5, 0.0, 2.0), lowpass_hz=(90.0, 80.0, 70.0))
    f = _frequencies("decentralized", dec)
    assert f == pytest.approx({"shoulder PD zero": 6.0 / (2 * math.pi),
                               "wrist PD zero": 0.5 / (2 * math.pi),
                               "shoulder lowpass": 90.0, "elbow lowpass": 80.0,
                               "wrist lowpass": 70.0})
    g = OuterLoopGains(wd_hz=(11.0, 4.0, 12.5), observer_hz=(12.5, 7.0, 13.0),
                       corrector_hz=(6.25, 3.5, 6.5), lowpass_hz=(40.0, 41.0, 42.0))
    # a velocity lowpass is not part of the observer structure
    f = _frequencies("observer_corrector", g)
    pd = {f"{n} PD": math.sqrt(k) / (2 * math.pi)
          for n, k in zip(("shoulder", "elbow", "wrist"), g.kp, strict=True)}
    obs = {"shoulder observer": 12.5, "elbow observer": 7.0, "wrist observer": 13.0,
           "shoulder corrector": 6.25, "elbow corrector": 3.5, "wrist corrector": 6.5}
    assert f == pytest.approx(pd | obs)
    gf = dataclasses.replace(g, lowpass_on="feedback")
    assert _frequencies("observer_corrector", gf) == pytest.approx(
        pd | obs | {"shoulder lowpass": 40.0, "elbow lowpass": 41.0, "wrist lowpass": 42.0})
    with pytest.raises(ValueError, match="elbow corrector at 3.5 Hz"):
        check_sample_rate("observer_corrector", g, 2e6)
    with pytest.raises(ValueError, match="shoulder lowpass at 40 Hz"):
        check_sample_rate("pd_lowpass", dataclasses.replace(g, lowpass_hz=(40.0, 1.0, 1.0)),
                          79.0)


def test_header_guard_is_a_c_identifier_from_the_file_name(tmp_path):
    c = controller_coefficients("pd")
    for name, guard in (("Ctl.h", "CTL_H"), ("1ctl.h", "_1CTL_H"), ("a1.h", "A1_H"),
                        ("my-ctl.hpp", "MY_CTL_HPP_H"), ("ctl_h", "CTL_H")):
        text = write_c_header(c, tmp_path / name).read_text()
        assert f"#ifndef {guard}\n#define {guard}\n" in text
        assert text.rstrip().endswith(f"#endif /* {guard} */")
        assert text.splitlines()[1].startswith(f" * {name}:")
    # the string form's defaults are those of the default file name
    default = write_c_header(c, tmp_path / "scara_controller.h").read_text()
    assert c_header_text(c) == default


def test_writers_replace_by_default_and_refuse_when_asked(tmp_path):
    c = controller_coefficients("pd")
    h, j = tmp_path / "c.h", tmp_path / "c.json"
    write_c_header(c, h)
    write_c_header(c, h)
    write_json(c, j)
    write_json(c, j)
    with pytest.raises(OutputError, match=r"^header: .* exists"):
        write_c_header(c, h, force=False)
    with pytest.raises(OutputError, match=r"^json file: .* exists"):
        write_json(c, j, force=False)
    with pytest.raises(ValueError, match="nan|NaN|Out of range"):
        write_json({"x": float("nan")}, tmp_path / "n.json")
    bad = dict(c, pd=dict(c["pd"], kp=[float("inf"), 1.0, 1.0]))
    with pytest.raises(ValueError, match="non-finite coefficient inf"):
        c_header_text(bad)
