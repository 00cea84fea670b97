"""The CLI alone from excitation to estimate for any arm (issue 23): ``simulate --arm FILE
--excitation S --csv run.csv`` then ``identify --arm FILE --method ls --data run.csv``.

Yardstick: the planar two-link arm's closed form (Spong et al. 2006, sec. 7.4.2,
tests/test_arm.py) on a held-out excitation (another seed); the simulated plant is Drake's,
the torques the loop's (computed torque + pd, quantised encoders, 16-bit DAC).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_arm import _two_link_closed_form
from test_arm_cli import TWO_LINK, _one_line

from scara_drake import cli, identification
from scara_drake.arm import load_arm
from scara_drake.identification.io import load_run_csv, run_csv_columns


@pytest.fixture(scope="module")
def run_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm_ident") / "run.csv"
    assert cli.main(["simulate", "--arm", TWO_LINK, "--excitation", "10", "--csv",
                     str(path), "--strict"]) == 0
    return path


def test_simulate_excitation_writes_a_run_file_of_the_arms_joints(run_csv):
    arm = load_arm(TWO_LINK)
    header = run_csv.read_text().splitlines()[0].split(",")
    assert set(run_csv_columns(arm.joint_names)) <= set(header)
    t, q, tau = load_run_csv(run_csv, joints=arm.joint_names)
    assert t.size == 10501 and q.shape == tau.shape == (10501, 2)
    # the excitation the CLI follows: about the zero configuration, starting at rest
    ex = identification.arm_excitation_trajectory(arm, 10.0, q_center=np.zeros(2),
                                                  q_amplitude=1.0)
    q_ref = ex.evaluate(t)[0]
    assert np.max(np.abs(q - q_ref)) < 5e-5
    _, qd_ref, qdd_ref = ex.evaluate(t)
    peak = max(np.abs(q_ref).max() / 1.0, np.abs(qd_ref).max() / 2.0,
               np.abs(qdd_ref).max() / 5.0)
    assert peak == pytest.approx(0.99, abs=0.01)          # scaled into the limits
    # at rest at t = 0 the loop holds gravity: the closed form's torque there
    np.testing.assert_allclose(tau[0], _two_link_closed_form(q[0], 0 * q[0], 0 * q[0])[1],
                               rtol=1e-9)


def test_identify_arm_predicts_held_out_torques_within_1_percent(run_csv, capsys):
    arm = load_arm(TWO_LINK)
    rc = cli.main(["identify", "--arm", TWO_LINK, "--method", "ls", "--data", str(run_csv),
                   "--tau-shift-ms", "0.5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    base = arm.base_parameters()
    assert out["names"] == list(base.names)
    bps = np.array([out["bps"][n] for n in base.names])
    held = identification.arm_excitation_trajectory(arm, 10.0, seed=7)
    q, v, a = held.evaluate(np.arange(0.0, 10.0, 0.05))
    ref = np.array([_two_link_closed_form(*s)[1] for s in zip(q, v, a, strict=True)])
    pred = np.einsum("nip,p->ni", base.regressor(q, v, a), bps)
    err = np.linalg.norm(pred - ref) / np.linalg.norm(ref)
    assert err < 0.01
    assert err < 1e-4                      # measured 8e-7 with the half-sample shift
    big = np.abs(base.values) > 1e-3
    np.testing.assert_allclose(bps[big], base.values[big], rtol=1e-3)
    assert 1.0 < out["condition_number"] < 10.0


def test_identify_arm_refuses_what_it_does_not_do(run_csv, capsys, tmp_path):
    base = ["identify", "--arm", TWO_LINK, "--data", str(run_csv)]
    _one_line(capsys, base + ["--method", "spectra"], "--method", "least squares")
    _one_line(capsys, base + ["--method", "ls", "--weighting", "joint"], "--weighting")
    scara_run = tmp_path / "scara.csv"
    scara_run.write_text("t_s,q_shoulder_rad,q_elbow_rad,q_wrist_rad,tau_shoulder_Nm,"
                         "tau_elbow_Nm,tau_wrist_Nm\n0,0,0,0,0,0,0\n")
    _one_line(capsys, ["identify", "--arm", TWO_LINK, "--method", "ls", "--data",
                       str(scara_run)], "--data", "too few samples")
    _one_line(capsys, ["simulate", "--arm", TWO_LINK, "--excitation", "7"],
              "--excitation", "whole number of periods")
