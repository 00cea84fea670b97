"""Blocks of the vertical stage (report ch. 7, App. N): friction, MRAC, PD, payload model.

The stage itself is the SDF's vertical prismatic axis (``make_plant(vertical="free")``,
eq. 7.1: m z'' = u - m g - Ff, force input in DAC counts with 1 count = 1 N, section 7.1);
the loop is assembled in :mod:`scara_drake.vertical`. Units are SI: z [m], force [N],
mass [kg]; counts only where a name says so.

* :class:`FrictionModel` -- Coulomb + viscous friction (eq. 7.2) with an optional Stribeck
  peak (Fig. 7.1), ``force(v)`` the sliding law with a regularised sign.
* :func:`make_friction` -- the stage's friction as a system named ``friction``: the sliding
  law plus stiction (the axis is held while the static limit suffices), see its docstring
  for why a velocity-only regularisation cannot hold a load at a 1 ms integration step.
* :func:`make_mrac` -- the model-reference adaptive controller of eqs. 7.3-7.8 (named
  ``mrac``), with one learning rate per parameter [m, fc, fv].
* :class:`VerticalPdGains`, :func:`make_vertical_pd` -- the PD of App. N (Table N.1, gains
  in counts) with gravity compensation and an optional gated static integrator (named
  ``pd``).
* :func:`payload_bps_matrices`, :func:`make_payload_model` -- the estimated mass turned
  into the decoupler's base parameter set by eqs. G.1-G.3 (affine in the payload), for a
  decoupler with a ``bps`` input (``make_decoupler(backend="bps", bps_input=True)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.symbolic import Expression, Variable, if_then_else, logical_and
from pydrake.symbolic import abs as sym_abs
from pydrake.symbolic import exp as sym_exp
from pydrake.symbolic import max as sym_max
from pydrake.symbolic import min as sym_min
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    ValueProducer,
)
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    ConstantVectorSource,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    PassThrough,
    SymbolicVectorSystem,
    TrajectoryLinearSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from ..constants import GRAVITY as _GRAVITY
from ..constants import VERTICAL_M_PER_COUNT
from ..parameters import ScaraParameters
from .hardware import check_period
from .velocity import tustin_lowpass_coefficients

__all__ = [
    "GRAVITY",
    "FrictionModel",
    "VerticalPdGains",
    "TABLE_N1_GAINS",
    "make_friction",
    "make_mrac",
    "initialize_mrac",
    "make_vertical_pd",
    "initialize_vertical_pd",
    "make_reference_source",
    "make_encoder_noise",
    "check_number",
    "payload_bps_matrices",
    "make_payload_model",
]

#: Gravity [m/s^2] of the report (m g = 20.5 * 9.81, section 7.1) and of Drake's default.
GRAVITY = _GRAVITY


def check_number(name: str, value: Any, *, positive: bool = False,
                 nonnegative: bool = False) -> float:
    """``value`` as a finite float, else a ValueError naming ``name`` (and the sign rule)."""
    if isinstance(value, bool | str | bytes):       # float("1e-3") would take a string
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and x <= 0.0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    if nonnegative and x < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return x


_number = check_number


# ============================================================================== friction
@dataclass(frozen=True)
class FrictionModel:
    """Friction of the vertical axis: Coulomb + viscous (eq. 7.2) + optional Stribeck peak.

    Sliding law, velocity v [m/s], force [N] opposing the motion (the report's Ff):

        Ff(v) = sgn_eps(v) (fc + (fs - fc) exp(-(v / vs)^2)) + fv v

    ``fc`` [N] (report: 100), ``fv`` [N s/m] (report: 1200), ``stribeck = (fs, vs)``: the
    force ``fs`` [N] reached as v -> 0 and the Stribeck velocity ``vs`` [m/s] over which the
    peak decays (Fig. 7.1 shows the peak but not its numbers; None: no peak, fs = fc).

    Regularised sign: ``sgn_eps(v) = clip(v / eps, -1, 1)`` with ``eps`` =
    ``velocity_tolerance`` [m/s] (default 1 mm/s, about two encoder counts per 1 ms
    sample): exact outside |v| > eps, linear inside, so :meth:`force` is odd and continuous
    (Lipschitz with slope fc / eps + fv). This is what a controller can compensate from a
    measured velocity without chattering between +fc and -fc on one-count velocity noise.
    The simulated plant adds stiction on top (:func:`make_friction`): a resting axis stays
    held while the drive stays below :attr:`static_force`.
    """

    fc: float = 100.0
    fv: float = 1200.0
    stribeck: tuple[float, float] | None = None
    velocity_tolerance: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "fc", _number("FrictionModel.fc (Coulomb friction [N])",
                                               self.fc, nonnegative=True))
        object.__setattr__(self, "fv", _number("FrictionModel.fv (viscous friction [N s/m])",
                                               self.fv, nonnegative=True))
        object.__setattr__(self, "velocity_tolerance", _number(
            "FrictionModel.velocity_tolerance [m/s]", self.velocity_tolerance, positive=True))
        if self.stribeck is not None:
            try:
                fs, vs = self.stribeck
            except (TypeError, ValueError):
                raise ValueError("FrictionModel.stribeck must be (peak force fs [N], Stribeck "
                                 f"velocity vs [m/s]) or None, got {self.stribeck!r}") from None
            fs = _number("FrictionModel.stribeck peak force fs [N]", fs, nonnegative=True)
            vs = _number("FrictionModel.stribeck velocity vs [m/s]", vs, positive=True)
            object.__setattr__(self, "stribeck", (fs, vs))

    @property
    def static_force(self) -> float:
        """Largest friction force at rest [N]: fs with a Stribeck peak, else fc."""
        return self.fc if self.stribeck is None else max(self.fc, self.stribeck[0])

    def magnitude(self, speed) -> np.ndarray:
        """The sign-multiplied part fc + (fs - fc) exp(-(|v| / vs)^2) [N] at |v| = speed."""
        speed = np.abs(np.asarray(speed, dtype=float))
        if self.stribeck is None:
            return np.full_like(speed, self.fc)
        fs, vs = self.stribeck
        return self.fc + (fs - self.fc) * np.exp(-(speed / vs) ** 2)

    def regularized_sign(self, v) -> np.ndarray:
        """clip(v / velocity_tolerance, -1, 1): odd, continuous, exact beyond the tolerance."""
        return np.clip(np.asarray(v, dtype=float) / self.velocity_tolerance, -1.0, 1.0)

    def force(self, v):
        """Sliding friction Ff(v) [N] (eq. 7.2 plus Stribeck), odd in v; float in, float out."""
        if np.ndim(v) == 0:
            x = float(v)
            return _sliding(self, x, max(-1.0, min(1.0, x / self.velocity_tolerance)))
        v_arr = np.asarray(v, dtype=float)
        return self.regularized_sign(v_arr) * self.magnitude(v_arr) + self.fv * v_arr

    def replace(self, **changes: Any) -> FrictionModel:
        """A copy with some fields changed (validated like the constructor)."""
        return replace(self, **changes)


def friction_force(model: FrictionModel, v: float, f_drive: float, *, mass_kg: float,
                   stick_time_s: float, direction_tolerance: float = 1e-6,
                   stiction: bool = True) -> float:
    """The friction force Ff [N] (opposing, as in eq. 7.1) of :func:`make_friction`.

    With ``stiction``: stick when |v| <= fs tau / m and |f_drive + m v / tau| <= fs:
    Ff = f_drive + m v / tau, so the axis decelerates as v' = -v / tau and then rests;
    else slip: Ff = dir (fc + Stribeck) + fv v with dir = sign(v), or
    sign(f_drive + m v / tau) below ``direction_tolerance`` (breakaway from rest).
    Without: ``model.force(v)`` (the regularised sliding law). Odd:
    Ff(-v, -f) = -Ff(v, f).
    """
    v = float(v)
    if not stiction:
        return _sliding(model, v, max(-1.0, min(1.0, v / model.velocity_tolerance)))
    need = f_drive + mass_kg * v / stick_time_s
    fs = model.static_force
    if abs(v) <= fs * stick_time_s / mass_kg and abs(need) <= fs:
        return need
    direction = math.copysign(1.0, v) if abs(v) > direction_tolerance else \
        math.copysign(1.0, need)
    return _sliding(model, v, direction)


def _sliding(model: FrictionModel, v: float, sign: float) -> float:
    """sign * (fc + Stribeck term) + fv v, scalar floats (the fast path of ``force``)."""
    mag = model.fc
    if model.stribeck is not None:
        fs, vs = model.stribeck
        mag += (fs - model.fc) * math.exp(-(v / vs) ** 2)
    return sign * mag + model.fv * v


def make_friction(model: FrictionModel, *, mass_kg: float, stick_time_s: float = 2e-3,
                  direction_tolerance: float = 1e-6, stiction: bool = True,
                  name: str = "friction") -> Diagram:
    """The stage's friction (eqs. 7.1-7.2, Fig. 7.1) as a system, with stiction.

    Ports: inputs ``v`` [m/s] (axis velocity) and ``f_drive`` [N] (every other force on the
    axis: motor force plus gravity plus disturbances); output ``force`` [N] = -Ff, the
    generalised force friction applies to the axis. The law is :func:`friction_force`,
    evaluated in C++ (a diagram of Drake built-ins, :func:`_friction_diagram`; bit for bit
    the Python function's numbers).

    Why not a regularised sign alone: a velocity-only law fc sgn_eps(v) is a stiff damper of
    slope fc / eps inside its band; an explicit step h is stable only for
    h fc / (eps m) < 2, i.e. eps > 2.4 mm/s at h = 1 ms, and a held load then creeps at
    about eps F / fc instead of resting. So with ``stiction`` (default) the sign is
    regularised in time instead (the implicit Coulomb treatment of time-stepping
    simulators): while the static limit fs can supply the force f_drive + m v / tau that
    stops the axis within ``stick_time_s`` = tau, friction is that force (stick:
    v' = -v / tau, the axis rests without chatter, a held load stays held); otherwise the
    sliding law with the exact sign acts (slip). The stick band |v| <= fs tau / m (9.8 mm/s
    for 100 N, 2 ms, 20.5 kg) is the largest speed that friction alone stops within tau.
    tau = 2 ms keeps a Runge-Kutta-2 step of 1 ms stable (h / tau = 0.5); ``mass_kg`` is
    the axis's moved mass (the plant's, payload included).

    ``stiction=False`` gives the memoryless ``model.force(v)`` (a resting axis has no
    friction at all, as a simulation with sign(0) = 0 like the report's section 7.3);
    integrate it with a step below m eps / fc (:attr:`FrictionModel.velocity_tolerance`).
    """
    m = _number("mass_kg", mass_kg, positive=True)
    tau = _number("stick_time_s", stick_time_s, positive=True)
    v_dir = _number("direction_tolerance", direction_tolerance, positive=True)
    if not isinstance(model, FrictionModel):
        raise ValueError(f"model must be a FrictionModel, got {type(model).__name__}")
    if not isinstance(stiction, bool | np.bool_):
        raise ValueError(f"stiction must be True or False, got {stiction!r}")
    return _friction_diagram(model, m, tau, v_dir, bool(stiction), name)


def _friction_law(model: FrictionModel, v: Variable, f: Variable, *, mass_kg: float,
                  stick_time_s: float, direction_tolerance: float, stiction: bool
                  ) -> Expression:
    """:func:`friction_force` as a symbolic expression of v and f_drive, operation for
    operation (the same roundings: tests check the two agree bit for bit)."""
    def sliding(sign: Expression) -> Expression:
        mag = Expression(model.fc)
        if model.stribeck is not None:
            fs, vs = model.stribeck
            mag = model.fc + (fs - model.fc) * sym_exp(-((v / vs) ** 2))
        return sign * mag + model.fv * v

    if not stiction:
        return sliding(sym_max(-1.0, sym_min(1.0, v / model.velocity_tolerance)))
    need = f + mass_kg * v / stick_time_s
    fs = model.static_force
    one, minus_one = Expression(1.0), Expression(-1.0)
    direction = if_then_else(sym_abs(v) > direction_tolerance,
                             if_then_else(v > 0.0, one, minus_one),
                             if_then_else(need >= 0.0, one, minus_one))
    stick = logical_and(sym_abs(v) <= fs * stick_time_s / mass_kg, sym_abs(need) <= fs)
    return if_then_else(stick, need, sliding(direction))


def _friction_diagram(model: FrictionModel, m: float, tau: float, v_dir: float,
                      stiction: bool, name: str) -> Diagram:
    """``friction_inputs`` (Multiplexer of v, f_drive; v alone without stiction) ->
    ``friction_law`` (a C++ ``SymbolicVectorSystem`` of :func:`_friction_law`, output
    -Ff): the law runs at every integration substep, so it is evaluated in C++ rather than
    as a Python leaf (a quarter of a memoryless run's time at 0.2 ms steps, issue 24). The
    law has one unused continuous state (derivative 0, stays 0): Drake's
    SymbolicVectorSystem refuses to sit stateless in a continuous diagram."""
    v, f, unused = Variable("v"), Variable("f_drive"), Variable("unused")
    law = _friction_law(model, v, f, mass_kg=m, stick_time_s=tau,
                        direction_tolerance=v_dir, stiction=stiction)
    b = DiagramBuilder()
    sym = b.AddNamedSystem("friction_law", SymbolicVectorSystem(
        state=[unused], input=[v, f] if stiction else [v], dynamics=[Expression(0.0)],
        output=[-law]))
    if stiction:
        mux = b.AddNamedSystem("friction_inputs", Multiplexer([1, 1]))
        b.Connect(mux.get_output_port(0), sym.get_input_port(0))
        b.ExportInput(mux.get_input_port(0), "v")
        b.ExportInput(mux.get_input_port(1), "f_drive")
    else:   # the memoryless law ignores the drive: an input nothing reads (may stay open)
        b.ExportInput(sym.get_input_port(0), "v")
        ignored = b.AddNamedSystem("ignored_drive", PassThrough(1))
        b.ExportInput(ignored.get_input_port(0), "f_drive")
    b.ExportOutput(sym.get_output_port(0), "force")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


# ============================================================================== reference
class _Reference(LeafSystem):
    def __init__(self, reference: Any, start_m: float) -> None:
        super().__init__()
        self._ref = reference
        self._z0 = start_m
        self._cache: tuple[float, tuple[float, float, float]] | None = None
        self.DeclareVectorOutputPort("z_ref", 1, lambda c, o: o.SetAtIndex(0, self._at(c)[0]))
        self.DeclareVectorOutputPort("zd_ref", 1, lambda c, o: o.SetAtIndex(0, self._at(c)[1]))
        self.DeclareVectorOutputPort("zdd_ref", 1,
                                     lambda c, o: o.SetAtIndex(0, self._at(c)[2]))

    def _at(self, context: Context) -> tuple[float, float, float]:
        t = context.get_time()
        if self._cache is None or self._cache[0] != t:
            z, zd, zdd = (x if type(x) is float else float(np.reshape(x, -1)[0])
                          for x in self._ref.evaluate(t))
            self._cache = (t, (self._z0 + z, zd, zdd))
        return self._cache[1]


def make_reference_source(reference: Any, *, start_m: float, name: str = "reference"
                          ) -> LeafSystem:
    """The vertical reference (the reference model of Fig. 7.2) as a system.

    ``reference`` has ``evaluate(t) -> (z, zd, zdd)``, displacements from ``start_m``, one
    value each at a scalar t (ValueError otherwise: a several-axis trajectory is not a
    vertical reference). Outputs ``z_ref`` [m] (= start_m + z), ``zd_ref`` [m/s],
    ``zdd_ref`` [m/s^2].
    """
    z0 = _number("start_m", start_m)
    if not callable(getattr(reference, "evaluate", None)):
        raise ValueError("reference must have evaluate(t) -> (z, zd, zdd), got "
                         f"{type(reference).__name__}")
    sizes = [int(np.size(x)) for x in reference.evaluate(0.0)]
    if sizes != [1, 1, 1]:
        raise ValueError("a vertical reference gives one z, zd and zdd at each time; "
                         f"evaluate(0.0) gave sizes {sizes}")
    sys = _Reference(reference, z0)
    sys.set_name(name)
    return sys


class _Noise(LeafSystem):
    def __init__(self, sigma_m: float, period: float, seed: int) -> None:
        super().__init__()
        self._sigma = sigma_m
        self._T = period
        self._rng = np.random.default_rng(seed)
        self._draws = np.zeros(0)
        self.DeclareVectorOutputPort("noise", 1, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        n = max(int(math.floor(context.get_time() / self._T + 0.5)), 0)
        while n >= self._draws.size:
            self._draws = np.r_[self._draws, self._rng.standard_normal(4096)]
        output.SetAtIndex(0, self._sigma * self._draws[n])


def make_encoder_noise(sigma_m: float, *, period: float, seed: int,
                       name: str = "encoder_noise") -> LeafSystem:
    """Gaussian encoder noise, standard deviation ``sigma_m`` [m], one draw per servo sample.

    Sample n (the one nearest t / period) is always the n-th draw of
    ``numpy.random.default_rng(seed)``, so every run of a diagram repeats exactly. Output
    ``noise`` [m].
    """
    sys = _Noise(_number("sigma_m", sigma_m, nonnegative=True), check_period(period),
                 int(_number("seed", seed, nonnegative=True)))
    sys.set_name(name)
    return sys


# ============================================================================== MRAC
_MRAC_INPUTS = ("z", "z_ref", "zd_ref", "zdd_ref")


class _Mrac(LeafSystem):
    """Discrete MRAC, state [z[n-1], m_hat, fc_hat, fv_hat]."""

    def __init__(self, lam: float, gamma: np.ndarray, initial: np.ndarray,
                 model_friction: FrictionModel, period: float, gravity: float) -> None:
        super().__init__()
        self._lam = lam
        self._gamma = gamma
        self._friction = model_friction
        self._T = period
        self._g = gravity
        self._initial = initial
        self._in = [self.DeclareVectorInputPort(n, 1) for n in _MRAC_INPUTS]
        self._state = self.DeclareDiscreteState(np.r_[0.0, initial])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareForcedDiscreteUpdateEvent(self._update)  # one step on demand (tests)
        deps = {self.xd_ticket(), *[self.input_port_ticket(p.get_index()) for p in self._in]}
        # the force, s and the update of one sample share one evaluation of the terms
        self._terms = self.DeclareCacheEntry(
            description="mrac terms", value_producer=ValueProducer(
                allocate=AbstractValue.Make(()).Clone, calc=self._calc_terms),
            prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("force", 1, self._calc_force,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("mass_estimate", 1, self._calc_mass,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("estimates", 3, self._calc_estimates,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("s", 1, self._calc_s, prerequisites_of_calc=deps)

    @property
    def learning_rates(self) -> np.ndarray:
        """gamma for [m, fc, fv] (zeros for the parameters not adapted)."""
        return self._gamma.copy()

    def terms(self, context: Context) -> tuple[float, list[float], np.ndarray]:
        """(s, v, theta_hat): combined error (7.5), regressor (7.6), estimates."""
        return self._terms.Eval(context)

    def _calc_terms(self, context: Context, value: AbstractValue) -> None:
        value.set_value(self._compute_terms(context))

    def _compute_terms(self, context: Context) -> tuple[float, list[float], np.ndarray]:
        x = context.get_discrete_state(self._state).value().copy()
        z, z_ref, zd_ref, zdd_ref = (p.Eval(context)[0] for p in self._in)
        zd = (z - x[0]) / self._T                       # backward difference, eq. 5.1
        e, ed = z - z_ref, zd - zd_ref                  # e = z - z_ref (section 7.2)
        lam = self._lam
        sgn = max(-1.0, min(1.0, zd / self._friction.velocity_tolerance))
        return ed + lam * e, [zdd_ref + self._g - 2 * lam * ed - lam * lam * e, sgn, zd], x[1:]

    def _force(self, v: list[float], theta: np.ndarray) -> float:
        u = theta[0] * v[0] + theta[1] * v[1] + theta[2] * v[2]
        fr = self._friction
        if fr.stribeck is not None:
            # a Stribeck peak in the controller's model is compensated, not adapted
            fs, vs = fr.stribeck
            u += v[1] * (fs - fr.fc) * math.exp(-(v[2] / vs) ** 2)
        return u

    def _calc_force(self, context: Context, output: BasicVector) -> None:
        _, v, theta = self.terms(context)
        output.SetAtIndex(0, self._force(v, theta))

    def _calc_mass(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).value()[1])

    def _calc_estimates(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).value()[1:])

    def _calc_s(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self.terms(context)[0])

    def _update(self, context: Context, state) -> None:
        s, v, theta = self.terms(context)
        z = self._in[0].Eval(context)[0]
        # eq. 7.8, phi' = -gamma v s, forward Euler at the servo period
        k = self._T * s
        g = self._gamma
        state.get_mutable_vector(self._state).SetFromVector(
            [z, theta[0] - k * g[0] * v[0], theta[1] - k * g[1] * v[1],
             theta[2] - k * g[2] * v[2]])


def _gamma3(gamma: float | Sequence[float]) -> np.ndarray:
    g = np.atleast_1d(np.asarray(gamma, dtype=float)) if not isinstance(gamma, bool) \
        else np.array([np.nan])
    if g.shape == (1,):
        g = np.array([g[0], 0.0, 0.0])
    if g.shape != (3,) or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError("gamma (learning rate) must be one non-negative number (mass only) or "
                         f"three (mass, fc, fv), got {gamma!r}")
    return g


def make_mrac(*, lam: float, gamma: float | Sequence[float], initial_mass_kg: float,
              model_friction: FrictionModel, period: float, gravity: float = GRAVITY,
              name: str = "mrac") -> LeafSystem:
    """The MRAC of eqs. 7.3-7.8 (Fig. 7.2) as a discrete system at the servo ``period``.

    u = m^ (zdd_ref + g - 2 lam e' - lam^2 e) + fc^ sgn(z') + fv^ z'   (7.3)
    s = e' + lam e   (7.5),   v = [zdd_ref + g - 2 lam e' - lam^2 e, sgn(z'), z']   (7.6)
    theta^[n+1] = theta^[n] - T gamma v s   (7.8, forward Euler; theta = [m, fc, fv])

    with e = z - z_ref, z' the backward difference of the measured z (eq. 5.1) and sgn the
    regularised sign of ``model_friction`` (whose fc, fv are the initial fc^, fv^; a
    Stribeck peak in it is compensated but not adapted). ``gamma``: one number adapts the
    mass only (gamma2 = gamma3 = 0, the proof of eq. 7.10), three numbers are the learning
    rates of m, fc, fv.

    Ports: inputs ``z`` [m] (measured), ``z_ref`` [m], ``zd_ref`` [m/s], ``zdd_ref``
    [m/s^2]; outputs ``force`` [N] (= DAC counts, section 7.1), ``mass_estimate`` m^ [kg],
    ``estimates`` [m^ kg, fc^ N, fv^ N s/m], ``s`` [m/s]. State [z[n-1], m^, fc^, fv^]
    (set z[n-1] with :func:`initialize_mrac`).
    """
    lam_ = _number("lam (MRAC control parameter lambda)", lam, positive=True)
    g3 = _gamma3(gamma)
    m0 = _number("initial_mass_kg", initial_mass_kg, positive=True)
    if not isinstance(model_friction, FrictionModel):
        raise ValueError(f"model_friction must be a FrictionModel, got "
                         f"{type(model_friction).__name__}")
    T = check_period(period)
    sys = _Mrac(lam_, g3, np.array([m0, model_friction.fc, model_friction.fv]),
                model_friction, T, _number("gravity", gravity, positive=True))
    sys.set_name(name)
    return sys


def initialize_mrac(mrac: LeafSystem, context: Context, z0: float) -> None:
    """Set the MRAC's z[n-1] to the resting measured position ``z0`` [m] (no velocity kick).

    ``context`` is the root context of a diagram containing ``mrac`` (or its own).
    """
    ctx = mrac.GetMyMutableContextFromRoot(context)
    x = ctx.get_discrete_state(0).value().copy()
    x[0] = float(z0)
    ctx.SetDiscreteState(0, x)


# ============================================================================== PD (App. N)
@dataclass(frozen=True)
class VerticalPdGains:
    """The vertical PD of App. N (Table N.1) in the units it is tuned in.

    ``gain`` [DAC counts per encoder count], ``zero_hz``: u = gain (1 + s / (2 pi zero))
    e_counts, as the arm's Table 6.1 PD is read (:mod:`scara_drake.gains`); with 1 DAC count
    = 1 N and 0.444 um per count: kp = gain / 0.444e-6 [N/m], kd = kp / (2 pi zero).
    ``lowpass_hz`` / ``lowpass_damping``: second-order Tustin lowpass on the PD output
    (None: none). ``ki_counts``: static integrator u_I = ki_counts * sum_n e_counts[n]
    while the commanded velocity is zero (0: off), i.e. ki = ki_counts / 0.444e-6 / T
    [N/(m s)].
    """

    gain: float = 1.0
    zero_hz: float = 60.0
    lowpass_hz: float | None = 400.0
    lowpass_damping: float = 0.7
    ki_counts: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _number("VerticalPdGains.gain", self.gain,
                                                 positive=True))
        object.__setattr__(self, "zero_hz", _number("VerticalPdGains.zero_hz", self.zero_hz,
                                                    positive=True))
        if self.lowpass_hz is not None:
            object.__setattr__(self, "lowpass_hz", _number("VerticalPdGains.lowpass_hz",
                                                           self.lowpass_hz, positive=True))
        object.__setattr__(self, "lowpass_damping", _number(
            "VerticalPdGains.lowpass_damping", self.lowpass_damping, positive=True))
        object.__setattr__(self, "ki_counts", _number("VerticalPdGains.ki_counts",
                                                      self.ki_counts, nonnegative=True))

    @property
    def kp(self) -> float:
        """Stiffness [N/m]."""
        return self.gain / VERTICAL_M_PER_COUNT

    @property
    def kd(self) -> float:
        """Damping [N s/m]."""
        return self.kp / (2 * math.pi * self.zero_hz)

    def ki(self, period: float) -> float:
        """Integral gain [N/(m s)] of the per-sample integrator at ``period``."""
        return self.ki_counts / VERTICAL_M_PER_COUNT / check_period(period)


#: Table N.1: gain 1, zero 60 Hz, lowpass 400 Hz with damping 0.7.
TABLE_N1_GAINS = VerticalPdGains()


def _gate(reference: Any, period: float, horizon: float) -> TrajectoryLinearSystem:
    """error_gated = enable(t) (z_ref - z), enable = 1 while zd_ref == 0 (Table 6.1 rule)."""
    T = period
    t = np.arange(0.0, horizon + T, T)
    _, zd, _ = (np.asarray(x, dtype=float).reshape(-1) for x in reference.evaluate(t))
    scale = max(float(np.max(np.abs(zd))), 1.0)
    enable = (np.abs(zd) <= 1e-12 * scale).astype(float)
    keep = np.r_[True, np.diff(enable) != 0]
    br, vals = t[keep], enable[keep]
    if br.size == 1:
        br, vals = np.r_[br, br[0] + T], np.r_[vals, vals]
    brk = np.r_[br, br[-1] + T].tolist()
    mats = [np.array([[v, -v]]) for v in vals]
    D = PiecewisePolynomial.ZeroOrderHold(brk, mats + [mats[-1]])
    return TrajectoryLinearSystem(PiecewisePolynomial(np.zeros((0, 0))),
                                  PiecewisePolynomial(np.zeros((0, 2))),
                                  PiecewisePolynomial(np.zeros((1, 0))), D, T)


def make_vertical_pd(gains: VerticalPdGains, *, period: float, model_mass_kg: float,
                     gravity: float = GRAVITY, reference: Any = None,
                     horizon_s: float = 60.0, name: str = "pd") -> Diagram:
    """The PD of App. N with gravity compensation, from Drake's C++ blocks.

    u = m_model g + LP( kp (z_ref - z) + kd (zd_ref - z') + ki x ),  x[n] = x[n-1] + T g[n]

    z' the backward difference of the measured z (eq. 5.1), LP the Tustin lowpass
    (eqs. 5.4-5.7), g[n] the error while the commanded velocity is zero (needs
    ``reference``, the displacement reference object, when ``gains.ki_counts > 0``;
    enable tabulated over ``horizon_s``). Ports: inputs ``z`` [m], ``z_ref`` [m],
    ``zd_ref`` [m/s], ``zdd_ref`` [m/s^2] (unused: App. N has no acceleration feed-forward;
    kept for the MRAC's interface); output ``force`` [N]. A lowpass at or beyond the
    Nyquist frequency 1 / (2 T) has no Tustin equivalent (Table N.1's 400 Hz needs a servo
    faster than 800 Hz): ValueError naming it.
    """
    if not isinstance(gains, VerticalPdGains):
        raise ValueError(f"gains must be VerticalPdGains, got {type(gains).__name__}")
    T = check_period(period)
    if gains.lowpass_hz is not None and gains.lowpass_hz >= 0.5 / T:
        raise ValueError(f"VerticalPdGains.lowpass_hz = {gains.lowpass_hz!r} Hz must lie below "
                         f"the Nyquist frequency {0.5 / T:g} Hz of the {1.0 / T:g} Hz servo")
    m = _number("model_mass_kg", model_mass_kg, positive=True)
    g = _number("gravity", gravity, positive=True)
    b = DiagramBuilder()
    mux = b.AddNamedSystem("inputs", Multiplexer([1, 1, 1, 1]))
    for k, port in enumerate(_MRAC_INPUTS):
        b.ExportInput(mux.get_input_port(k), port)
    # backward difference of z (state z[n-1]), eq. 5.1
    diff = b.AddNamedSystem("backward_difference", LinearSystem(
        np.zeros((1, 1)), np.array([[1.0, 0, 0, 0]]), np.array([[-1.0 / T]]),
        np.array([[1.0 / T, 0, 0, 0]]), T))
    b.Connect(mux.get_output_port(0), diff.get_input_port(0))
    stack = b.AddNamedSystem("pd_inputs", Multiplexer([4, 1]))
    b.Connect(mux.get_output_port(0), stack.get_input_port(0))
    b.Connect(diff.get_output_port(0), stack.get_input_port(1))
    kp, kd = gains.kp, gains.kd
    law = b.AddNamedSystem("pd_law", MatrixGain(np.array([[-kp, kp, kd, 0.0, -kd]])))
    b.Connect(stack.get_output_port(0), law.get_input_port(0))
    fb = law.get_output_port(0)
    if gains.ki_counts > 0:
        if reference is None:
            raise ValueError("the static integrator (ki_counts > 0) needs the reference")
        gate = b.AddNamedSystem("integrator_gate", _gate(reference, T, horizon_s))
        pick = b.AddNamedSystem("gate_inputs", MatrixGain(np.array([[0.0, 1, 0, 0],
                                                                    [1.0, 0, 0, 0]])))
        b.Connect(mux.get_output_port(0), pick.get_input_port(0))
        b.Connect(pick.get_output_port(0), gate.get_input_port(0))
        ki = gains.ki(T)
        integ = b.AddNamedSystem("static_integrator", LinearSystem(
            np.eye(1), T * np.eye(1), ki * np.eye(1), T * ki * np.eye(1), T))
        b.Connect(gate.get_output_port(0), integ.get_input_port(0))
        total = b.AddNamedSystem("pd_plus_integral", Adder(2, 1))
        b.Connect(fb, total.get_input_port(0))
        b.Connect(integ.get_output_port(0), total.get_input_port(1))
        fb = total.get_output_port(0)
    if gains.lowpass_hz is not None:
        num, den = tustin_lowpass_coefficients(gains.lowpass_hz, gains.lowpass_damping, T)
        # controllable canonical form of (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)
        a1, a2 = den[1], den[2]
        b0, b1, b2 = num
        A = np.array([[-a1, -a2], [1.0, 0.0]])
        B = np.array([[1.0], [0.0]])
        C = np.array([[b1 - b0 * a1, b2 - b0 * a2]])
        lp = b.AddNamedSystem("lowpass", LinearSystem(A, B, C, np.array([[b0]]), T))
        b.Connect(fb, lp.get_input_port(0))
        fb = lp.get_output_port(0)
    grav = b.AddNamedSystem("gravity_compensation", ConstantVectorSource([m * g]))
    total = b.AddNamedSystem("command", Adder(2, 1))
    b.Connect(grav.get_output_port(0), total.get_input_port(0))
    b.Connect(fb, total.get_input_port(1))
    b.ExportOutput(total.get_output_port(0), "force")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram


def initialize_vertical_pd(pd: Diagram, context: Context, z0: float) -> None:
    """Set the PD's backward-difference memory to the resting measured ``z0`` [m]."""
    diff = pd.GetSubsystemByName("backward_difference")
    diff.GetMyMutableContextFromRoot(context).SetDiscreteState(np.array([float(z0)]))


# ============================================================================== payload
def payload_bps_matrices(base: ScaraParameters, distance_m: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(a0, da): bps(base.with_payload(mp, distance)) = a0 + mp * da exactly.

    Eqs. G.1-G.3 make every base parameter of eq. 2.4 affine in the payload mp:
    m3p L3p = m3 L3 + mp Lp and I3p + m3p L3p^2 = I3 + m3 L3^2 + mp Lp^2, so
    da = [R1^2, R1 R2, Lp R1, Lp R2, R2^2, Lp^2].
    """
    if not isinstance(base, ScaraParameters):
        raise ValueError(f"base must be ScaraParameters, got {type(base).__name__}")
    lp = _number("distance_m (payload distance from the wrist axis)", distance_m)
    R1, R2 = base.R1, base.R2
    return base.bps(), np.array([R1 * R1, R1 * R2, lp * R1, lp * R2, R2 * R2, lp * lp])


def make_payload_model(base: ScaraParameters, *, distance_m: float,
                       base_vertical_mass_kg: float | None = None,
                       name: str = "payload_model") -> Diagram:
    """Estimated vertical mass -> the decoupler's base parameter set (eqs. G.1-G.3).

    mp = m^ - m_base (``base_vertical_mass_kg``, default ``base.vertical_mass``, 20.5 kg)
    placed at ``distance_m`` from the wrist axis; bps = a0 + mp da
    (:func:`payload_bps_matrices`), one C++ ``AffineSystem`` (no state). Ports: input
    ``mass_estimate`` [kg]; output ``bps`` (6) [kg m^2], for a decoupler built with
    ``backend="bps", bps_input=True``.
    """
    a0, da = payload_bps_matrices(base, distance_m)
    mb = base.vertical_mass if base_vertical_mass_kg is None else _number(
        "base_vertical_mass_kg", base_vertical_mass_kg, positive=True)
    b = DiagramBuilder()
    affine = b.AddNamedSystem("g1_g3", AffineSystem(
        np.zeros((0, 0)), np.zeros((0, 1)), np.zeros(0), np.zeros((6, 0)),
        da.reshape(6, 1), a0 - mb * da))
    b.ExportInput(affine.get_input_port(0), "mass_estimate")
    b.ExportOutput(affine.get_output_port(0), "bps")
    diagram = b.Build()
    diagram.set_name(name)
    return diagram
