"""Tests of scara_drake.analysis.units against the report's hand numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_drake.analysis import units as u


def test_constants():
    assert u.ENCODER_COUNTS_PER_REV == 4e6
    assert u.RAD_PER_COUNT == pytest.approx(1.5708e-6, rel=1e-4)  # section 1: 1.57e-6 rad
    assert u.COUNTS_PER_RAD * u.RAD_PER_COUNT == pytest.approx(1.0)
    assert u.VERTICAL_M_PER_COUNT == 0.444e-6
    assert u.KTAU2DAC_CALCULATED == (104.5, 256, 339)
    assert u.KTAU2DAC_MEASURED == (131, 283, 408)
    assert u.KTAU2DAC_FINAL == (131, 283, 356)
    assert u.DAC_BITS == 16
    assert u.LOOP_DELAY_S == pytest.approx(1 / 3 * 1e-3)


def test_counts_round_trip_and_scalars():
    assert u.rad_to_counts(2 * math.pi) == pytest.approx(4e6)
    assert isinstance(u.rad_to_counts(1.0), float)
    q = np.array([0.0, 0.1, -3.0])
    np.testing.assert_allclose(u.counts_to_rad(u.rad_to_counts(q)), q)
    # Table 6.4 settling band: 50 counts is about 8e-5 rad
    assert u.counts_to_rad(50) == pytest.approx(7.85e-5, rel=1e-3)
    assert u.vertical_m_to_counts(0.444e-3) == pytest.approx(1000.0)
    assert u.vertical_counts_to_m(1000.0) == pytest.approx(0.444e-3)


def test_db_hand_numbers():
    w = 2 * math.pi * 10.0
    assert u.db(1.0 / w**2) == pytest.approx(-71.93, abs=0.005)  # section 6.1: -72 dB
    assert u.db(4e6 / (2 * math.pi)) == pytest.approx(116.08, abs=0.005)  # counts per rad
    assert u.db(0.444e-6) == pytest.approx(-127.05, abs=0.005)  # App. N: -127 dB
    assert u.db(0.0) == -math.inf
    np.testing.assert_allclose(u.db(np.array([1.0, -10.0, 1j])), [0.0, 20.0, 0.0])
    assert u.from_db(u.db(3.7)) == pytest.approx(3.7)
    # section 6.1: 43 dB measured, -72 dB model -> 115 dB = 5.6234e5
    assert u.from_db(43 + 72) == pytest.approx(5.6234e5, rel=1e-4)


def test_frf_unit_scaling():
    rng = np.random.default_rng(0)
    G = rng.standard_normal((5, 3, 3)) + 1j * rng.standard_normal((5, 3, 3))
    Gc = u.frf_rad_to_counts(G)
    np.testing.assert_allclose(u.db(Gc) - u.db(G), 116.0774, atol=1e-3)
    np.testing.assert_allclose(u.frf_counts_to_rad(Gc), G)
    Gd = u.frf_torque_to_dac(G, u.KTAU2DAC_FINAL)
    for j, k in enumerate(u.KTAU2DAC_FINAL):
        np.testing.assert_allclose(Gd[:, :, j], G[:, :, j] / k)
    np.testing.assert_allclose(u.frf_dac_to_torque(Gd, u.KTAU2DAC_FINAL), G)
    np.testing.assert_allclose(u.frf_torque_to_dac(G, 2.0), G / 2.0)
    with pytest.raises(ValueError):
        u.frf_torque_to_dac(G, (1.0, 2.0))
    with pytest.raises(ValueError):
        u.frf_torque_to_dac(G[:, 0, 0], u.KTAU2DAC_FINAL)
    with pytest.raises(ValueError):
        u.frf_torque_to_dac(G, (1.0, 0.0, 1.0))


def test_velocity_to_position_continuous():
    f = np.geomspace(0.5, 500.0, 40)
    s = 2j * np.pi * f
    vel = (1.0 / s)[:, None, None]  # torque -> velocity of a unit inertia
    pos = u.velocity_to_position_frf(vel, f)
    np.testing.assert_allclose(pos[:, 0, 0], 1.0 / s**2)
    assert u.db(pos[np.argmin(abs(f - 10.0)), 0, 0]) == pytest.approx(
        u.db(1 / (2 * np.pi * f[np.argmin(abs(f - 10.0))]) ** 2)
    )
    np.testing.assert_allclose(u.position_to_velocity_frf(pos, f), vel)


def test_velocity_to_position_per_sample_app_l():
    fs = 1000.0
    f = np.array([1.0, 10.0, 100.0])
    vel = np.array([2.0 + 1.0j, 0.5 - 0.2j, -0.1 + 0.3j])
    pos = u.velocity_to_position_frf(vel, f, sample_rate_hz=fs)
    # (L.2): Pos = Vel + 20 log10 Fs - 20 log10 (2 pi f) in dB; phase -90 deg
    np.testing.assert_allclose(
        u.db(pos), u.db(vel) + 20 * np.log10(fs) - 20 * np.log10(2 * np.pi * f)
    )
    dphi = np.degrees(np.angle(pos / vel))
    np.testing.assert_allclose(dphi, -90.0)
    np.testing.assert_allclose(u.position_to_velocity_frf(pos, f, sample_rate_hz=fs), vel)
    with pytest.raises(ValueError):
        u.velocity_to_position_frf(vel, f[:2])
    with pytest.raises(ValueError):
        u.velocity_to_position_frf(vel, -f)
    with pytest.raises(ValueError):
        u.velocity_to_position_frf(vel, f, sample_rate_hz=0.0)


def test_delay_helpers_app_m():
    f = np.linspace(500.0, 1000.0, 11)
    ph = -20.0 + u.delay_phase_deg(f)  # Td = 1/3 ms
    assert ph[0] - ph[-1] == pytest.approx(60.0)  # App. M: 60 deg over 500 Hz
    assert u.delay_from_phase(f, ph) == pytest.approx(1 / 3 * 1e-3)
    assert u.delay_phase_deg(1000.0, 1e-3) == pytest.approx(-360.0)
