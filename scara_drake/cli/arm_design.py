"""``loops --arm FILE`` and ``requirements --arm FILE`` (issue 23): the sampled-data loop of
the computed-torque arm on its rigid model (:mod:`scara_drake.analysis.arm_loops`), with the
outer loop of ``--outer-loop`` (default pd; pd_lowpass, observer_corrector), per joint, at
the configurations given by ``--q`` (n values in degrees, repeatable; default the arm's
default configuration, :func:`~scara_drake.cli.any_arm.default_q`)."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..analysis.arm_loops import arm_check_requirements, arm_open_loop
from ..arm import Arm
from ..systems.arm_blocks import ArmGains, ArmHardware
from .any_arm import (
    _deg,
    _label,
    _worst_model,
    arm_outer_loop,
    arm_q,
    default_q,
    refuse_options,
    wd_gains,
)
from .shared import Angles, _envelope, _fmt, _option, _print_json, _table

__all__ = ["cmd_loops", "cmd_requirements"]

_COMMON = {"arm", "q", "sample_rate_hz", "delay_ms", "wd_hz", "lowpass_hz", "observer_hz",
           "corrector_hz", "n_freq", "json", "config", "outer_loop"}
LOOPS_OPTIONS = _COMMON | {"model_error"}
REQUIREMENTS_OPTIONS = _COMMON | {"error", "min_bandwidth_hz", "freq_hz"}
_WHY = "an arm's loop is its outer loop + computed torque on its rigid model, ArmHardware"


def _setup(args: argparse.Namespace, actions: list, allowed: set[str]
           ) -> tuple[Arm, dict[str, np.ndarray], ArmHardware, str, ArmGains | None]:
    arm: Arm = args._arm
    outer = arm_outer_loop(args)
    refuse_options(args, actions, allowed, _WHY)
    qs = [q for q in (args.q or []) if isinstance(q, Angles)] or [default_q(arm)]
    configs = {_deg(q): arm_q(arm, q) for q in qs}
    with _option("--delay-ms"):
        hw = ArmHardware(servo_rate_hz=args.sample_rate_hz or 1000.0,
                         delay_s=(args.delay_ms or 0.0) / 1e3)
    return arm, configs, hw, outer, wd_gains(args, arm, outer, hw)


def _settings(arm: Arm, hw: ArmHardware, outer: str, gains: Any, **extra: Any
              ) -> dict[str, Any]:
    return {"arm": str(arm.chain.path), "outer_loop": outer, "sample_rate_hz": hw.servo_rate_hz,
            "delay_s": hw.delay_s, "wd_hz": None if gains is None else gains.wd_hz, **extra}


def cmd_loops(args: argparse.Namespace, actions: list) -> int:
    """``loops --arm``: per configuration and joint the crossover, phase and gain margins,
    sensitivity peak and bandwidth of the sampled-data loop (the perfect model, or with
    ``--model-error`` the worst corner there)."""
    arm, configs, hw, outer, gains = _setup(args, actions, LOOPS_OPTIONS)
    results = []
    for name, q in configs.items():
        model = arm if not args.model_error else _worst_model(arm, q, args.model_error)
        with _option("--q"):
            la = arm_open_loop(arm, q, model=model, gains=gains, hardware=hw,
                               n_freqs=args.n_freq, outer_loop=outer)
        results.append({"name": name, "q_rad": q, "closed_loop_stable": la.closed_loop_stable,
                        "wd_hz": la.gains.wd_hz, "joints": [j.as_dict() for j in la.joints]})
    if args.json:
        _print_json(_envelope("loops", _settings(arm, hw, outer, gains,
                                                 model_error=args.model_error,
                                                 n_freq=args.n_freq),
                              configurations=results))
        return 0
    print(f"loops {outer} on {_label(arm)}: {hw.servo_rate_hz:g} Hz, delay "
          f"{hw.delay_s * 1e3:.4g} ms, wd {results[0]['wd_hz'][0]:.4g} Hz, rigid model"
          + (f", {args.model_error:g} worst-case model" if args.model_error else
             ", perfect model"))
    for r in results:
        print(f"\nq = {r['name']} deg: closed loop "
              f"{'stable' if r['closed_loop_stable'] else 'UNSTABLE'}")
        rows = [[j["joint"], _fmt(j["crossover_hz"], ".4g"), _fmt(j["phase_margin_deg"], ".1f"),
                 _fmt(j["gain_margin_db"], ".2f"), _fmt(j["sensitivity_peak_db"], ".2f"),
                 _fmt(j["bandwidth_hz"], ".4g")] for j in r["joints"]]
        print(_table(["joint", "crossover [Hz]", "PM [deg]", "GM [dB]", "Ms [dB]",
                      "bandwidth [Hz]"], rows))
    return 0


def cmd_requirements(args: argparse.Namespace, actions: list, failed_code: int) -> int:
    """``requirements --arm``: (1) decoupled under the worst corner of ``--error`` and
    (2) every joint's bandwidth above ``--min-bandwidth-hz``, in every configuration."""
    arm, configs, hw, outer, gains = _setup(args, actions, REQUIREMENTS_OPTIONS)
    with _option("--error"):
        rep = arm_check_requirements(arm, configs, error=args.error, gains=gains, hardware=hw,
                                     min_bandwidth_hz=args.min_bandwidth_hz,
                                     freq_hz=args.freq_hz, n_freqs=args.n_freq,
                                     outer_loop=outer)
    code = 0 if rep.passed else failed_code
    if args.json:
        settings = _settings(arm, hw, outer, gains, error=args.error, configurations=configs,
                             min_bandwidth_hz=args.min_bandwidth_hz, freq_hz=args.freq_hz)
        _print_json(_envelope(
            "requirements", settings, passed=rep.passed, decoupled=rep.decoupled,
            worst_decoupling_margin_db=rep.worst_decoupling_margin_db,
            worst_decoupling_configuration=rep.worst_decoupling_configuration,
            bandwidth_ok=rep.bandwidth_ok,
            min_bandwidth_hz=dict(zip(rep.joint_names, rep.min_bandwidth_hz, strict=True)),
            worst_bandwidth_configuration=dict(zip(
                rep.joint_names, rep.worst_bandwidth_configuration, strict=True)),
            stable_everywhere=rep.stable_everywhere,
            unstable_configurations={c: list(j) for c, j in
                                     rep.unstable_configurations.items()},
            summary=rep.summary(), details=rep.details))
        return code
    print(f"requirements {outer} on {_label(arm)}, {args.error:g} model error, bandwidth > "
          f"{args.min_bandwidth_hz:g} Hz: {'PASSED' if rep.passed else 'FAILED'}")
    print(rep.summary())
    return code
