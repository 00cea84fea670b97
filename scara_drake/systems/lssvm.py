"""Decoupler from learned inverse dynamics (report section 3.4, Wen et al.): LS-SVM regression.

The inverse dynamics tau = f(q, q', q'') is learned from input/output data of the robot by
least-squares support-vector regression (Suykens' LS-SVM) and used as the decoupler,
tau = f_hat(q, q', u), with the outer loop's acceleration command u in place of q''
(eq. 3.1 without a model). No robot model enters the decoupler; it knows only the data.

* Data: :func:`excitation_data` plays random multisine joint trajectories (5 harmonics, random
  phases and offsets, amplitudes scaled to velocity and acceleration limits) and records
  (q, q', q'', tau) at random instants, the torque from Drake's inverse dynamics of the TRUE
  robot (what a perfectly measured excitation experiment gives; add ``torque_noise_nm`` for
  sensor noise). Measured data go straight into :class:`TrainingData`.
* Features: cos/sin of the elbow and wrist angles (the shoulder angle does not enter the
  dynamics of a horizontal arm), the three velocities and the three accelerations,
  standardised with the training mean and standard deviation.
* LS-SVM with the RBF kernel k(x, z) = exp(-|x - z|^2 / sigma^2): the dual linear system
  [[0, 1^T], [1, K + I / gamma]] [b; alpha] = [0; y] solved directly (Cholesky of
  K + I / gamma, one factorisation for the three joints). No scikit-learn needed: the
  solve is ten lines of scipy and keeps the bias term b of the LS-SVM formulation, which
  KernelRidge lacks.
* Hyper-parameters (sigma, gamma) by hold-out validation on a grid (:func:`fit_lssvm`);
  the final model is refitted on all the data. :attr:`LSSVM.info` states the training-set
  size, the training time and the validation error.
* Per control step: one kernel row against all N training points (N x 10 operations plus N
  exponentials); ``scripts/compare_controllers.py`` prints its cost in microseconds.

The report's remark that "the input data to the LS-SVM will be transformed with use of pole
placement" (to keep the subsystems stable while collecting data) is not needed here: the
excitation is generated as joint trajectories, as a closed-loop identification would.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..constants import SERVO_PERIOD_S
from ..parameters import ScaraParameters
from ..validators import number_or_nan
from ._laws import check_period
from .plant import make_plant, scara_indices

__all__ = ["LSSVM", "LSSVMDecoupler", "LSSVMDecoupler_", "TrainingData", "excitation_data",
           "fit_lssvm", "make_lssvm_decoupler"]

N_FEATURES = 10


def _features(q, qd, qdd) -> np.ndarray:
    """Raw features (..., 10): cos q2, sin q2, cos q3, sin q3, q', q''."""
    return np.concatenate([np.cos(q[..., 1:2]), np.sin(q[..., 1:2]), np.cos(q[..., 2:3]),
                           np.sin(q[..., 2:3]), qd, qdd], axis=-1)


@dataclass(frozen=True)
class TrainingData:
    """Samples of the inverse dynamics: arrays (N, 3) of q [rad], qd [rad/s], qdd [rad/s^2]
    and tau [N m]. Checked on construction (shapes, finite values, N >= 10)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in ("q", "qd", "qdd", "tau"):
            try:
                arr = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"TrainingData.{name} must be numeric") from None
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ValueError(f"TrainingData.{name} must have shape (N, 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"TrainingData.{name} must be finite")
            n = arr.shape[0] if n is None else n
            if arr.shape[0] != n:
                raise ValueError(f"TrainingData arrays must have the same length, "
                                 f"{name} has {arr.shape[0]}, q has {n}")
            object.__setattr__(self, name, arr)
        if n < 10:
            raise ValueError(f"TrainingData needs at least 10 samples, got {n}")

    def __len__(self) -> int:
        return self.q.shape[0]

    def validation_size(self, fraction: float) -> int:
        """The number of rows :meth:`split` holds out for ``fraction`` (at least one)."""
        return max(1, int(round(fraction * len(self))))

    def split(self, fraction: float, seed: int) -> tuple[TrainingData, TrainingData]:
        """A random (1 - fraction, fraction) split."""
        idx = np.random.default_rng(seed).permutation(len(self))
        k = self.validation_size(fraction)
        pick = (idx[k:], idx[:k])
        return tuple(TrainingData(self.q[p], self.qd[p], self.qdd[p], self.tau[p])
                     for p in pick)


def excitation_data(plant_params: ScaraParameters | None = None, *, n_samples: int = 1500,
                    seed: int, qd_max: float = 8.0, qdd_max: float = 30.0,
                    base_frequency_hz: float = 0.2, harmonics: int = 5,
                    samples_per_trajectory: int = 25,
                    torque_noise_nm: float = 0.0) -> TrainingData:
    """Random-excitation data of the (true) robot ``plant_params`` (module docstring).

    Each trajectory: q_j(t) = c_j + sum_k A_jk sin(2 pi k f0 t + phi_jk), k = 1..harmonics,
    with random offsets c in [-pi, pi], phases and amplitudes, scaled so that
    sum |A| w <= ``qd_max`` [rad/s] and sum |A| w^2 <= ``qdd_max`` [rad/s^2] (bounds of the
    velocity and acceleration). ``samples_per_trajectory`` random instants of each one.
    tau from Drake's ``CalcInverseDynamics`` of the plant (vertical axis clamped), plus
    Gaussian noise of ``torque_noise_nm`` [N m] std. Every random draw uses ``seed``.
    """
    n = _count("n_samples", n_samples, 10)
    n_harm = _count("harmonics", harmonics, 1)
    per_traj = _count("samples_per_trajectory", samples_per_trajectory, 1)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an integer (the data are reproducible only with "
                         f"one), got {seed!r}")
    qd_max, qdd_max, base_frequency_hz = (
        _real(name, v, positive=True) for name, v in (
            ("qd_max", qd_max), ("qdd_max", qdd_max), ("base_frequency_hz", base_frequency_hz)))
    torque_noise_nm = _real("torque_noise_nm", torque_noise_nm, positive=False)
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * base_frequency_hz * np.arange(1, n_harm + 1)   # (K,)
    n_traj = -(-n // per_traj)
    amp = rng.uniform(-1, 1, (n_traj, 3, w.size))
    scale = np.minimum(qd_max / (np.abs(amp) @ w), qdd_max / (np.abs(amp) @ w**2))
    amp *= scale[..., None] * rng.uniform(0.3, 1.0, (n_traj, 3, 1))
    phase = rng.uniform(0, 2 * math.pi, (n_traj, 3, w.size))
    offset = rng.uniform(-math.pi, math.pi, (n_traj, 3))
    t = rng.uniform(0, 1 / base_frequency_hz, (n_traj, per_traj))
    arg = w[None, None, None, :] * t[:, :, None, None] + phase[:, None]       # (J, S, 3, K)
    A = amp[:, None]
    q = offset[:, None] + np.sum(A * np.sin(arg), axis=-1)
    qd = np.sum(A * w * np.cos(arg), axis=-1)
    qdd = -np.sum(A * w**2 * np.sin(arg), axis=-1)
    q, qd, qdd = (x.reshape(-1, 3)[:n] for x in (q, qd, qdd))
    tau = _inverse_dynamics(plant_params, q, qd, qdd)
    if torque_noise_nm > 0:
        tau = tau + rng.normal(0.0, float(torque_noise_nm), tau.shape)
    return TrainingData(q, qd, qdd, tau)


def _count(name: str, value, least: int) -> int:
    """``value`` as an int >= ``least`` (no bool, no fraction, no string); ValueError naming
    it (``int(40.7)`` used to give 40 silently, a string was taken, 0 divided by zero)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


def _real(name: str, value, *, positive: bool) -> float:
    """``value`` as a finite float (> 0 or >= 0); ValueError naming it (no strings)."""
    v = number_or_nan(value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} must be a finite number {'> 0' if positive else '>= 0'}, "
                         f"got {value!r}")
    return v


def _inverse_dynamics(plant_params, q, qd, qdd) -> np.ndarray:
    plant = make_plant(plant_params, vertical="clamped")
    ix = scara_indices(plant)
    ctx = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        x = np.zeros(plant.num_positions() + plant.num_velocities())
        a = np.zeros(plant.num_velocities())
        for j in range(3):
            x[ix.q_revolute[j]] = q[k, j]
            x[plant.num_positions() + ix.v_revolute[j]] = qd[k, j]
            a[ix.v_revolute[j]] = qdd[k, j]
        plant.SetPositionsAndVelocities(ctx, x)
        tau = plant.CalcInverseDynamics(ctx, a, forces)
        out[k] = [tau[ix.v_revolute[j]] for j in range(3)]
    return out


@dataclass(frozen=True)
class LSSVM:
    """A fitted LS-SVM inverse-dynamics model (see the module docstring).

    ``support`` (N, 10) standardised training features, ``alpha`` (N, 3), ``bias`` (3,),
    ``sigma`` (3,) kernel widths in standardised units and ``gamma`` (3,) regularisations,
    one per joint (each joint's torque is its own LS-SVM on the same inputs), ``mean`` /
    ``scale`` of the features, ``info`` (n_samples, fit_time_s, validation_rms_nm and
    validation_relative per joint, the grid's scores).
    """

    support: np.ndarray
    alpha: np.ndarray
    bias: np.ndarray
    sigma: np.ndarray
    gamma: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    info: dict = field(default_factory=dict)

    def _z(self, q, qd, qdd):
        return (_features(np.asarray(q), np.asarray(qd), np.asarray(qdd)) - self.mean) / self.scale

    def predict(self, q, qd, qdd) -> np.ndarray:
        """tau_hat [N m] for arrays (N, 3) (or (3,)) of q, qd, qdd (floats)."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        if q.shape not in ((3,),) and not (q.ndim == 2 and q.shape[1] == 3) \
                or qd.shape != q.shape or qdd.shape != q.shape:
            raise ValueError(f"LSSVM.predict: q, qd, qdd must have the same shape (3,) or "
                             f"(N, 3), got {q.shape}, {qd.shape}, {qdd.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
                and np.all(np.isfinite(qdd))):
            raise ValueError("LSSVM.predict: q, qd, qdd must be finite")
        z = np.atleast_2d(self._z(q, qd, qdd))
        d2 = np.maximum(np.sum(z**2, axis=1)[:, None] - 2 * z @ self.support.T
                        + np.sum(self.support**2, axis=1)[None, :], 0.0)
        out = np.column_stack([np.exp(-d2 / self.sigma[j]**2) @ self.alpha[:, j]
                               for j in range(3)]) + self.bias
        return out if q.ndim > 1 else out[0]

    def jacobian_one(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray]:
        """(tau_hat (3,), d tau_hat / d[q, qd, qdd] (3, 9)) for one float state (analytic)."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        z = self._z(q, qd, qdd)
        d2 = self._support_sq - 2.0 * (self.support @ z) + z @ z
        k = np.exp(d2[:, None] * (-1.0 / self.sigma**2)[None, :])     # (N, 3)
        tau = np.sum(k * self.alpha, axis=0) + self.bias
        # d k_ij / d z = -2 / sigma_j^2 k_ij (z - s_i)
        wk = self.alpha * k                                            # (N, 3)
        dz = (-2.0 / self.sigma**2)[:, None] * (wk.sum(axis=0)[:, None] * z[None, :]
                                                - wk.T @ self.support)  # (3, 10)
        dz = dz / self.scale[None, :]
        J = np.zeros((3, 9))
        c2, s2, c3, s3 = np.cos(q[1]), np.sin(q[1]), np.cos(q[2]), np.sin(q[2])
        J[:, 1] = dz[:, 0] * -s2 + dz[:, 1] * c2
        J[:, 2] = dz[:, 2] * -s3 + dz[:, 3] * c3
        J[:, 3:9] = dz[:, 4:10]
        return tau, J

    def predict_one(self, q, qd, qdd) -> np.ndarray:
        """tau_hat for one state: floats, AutoDiffXd (analytic gradient) or Expression."""
        first = np.asarray(q).ravel()[0]
        if isinstance(first, AutoDiffXd):
            x = np.concatenate([np.asarray(v) for v in (q, qd, qdd)])
            tau, J = self.jacobian_one(ExtractValue(x).ravel()[:3], ExtractValue(x).ravel()[3:6],
                                       ExtractValue(x).ravel()[6:])
            grad = J @ ExtractGradient(x)
            return np.array([AutoDiffXd(float(tau[i]), grad[i]) for i in range(3)], dtype=object)
        z = self._z(q, qd, qdd)
        d2 = self._support_sq - 2.0 * (self.support @ z) + z @ z
        return np.array([np.exp(d2 * (-1.0 / self.sigma[j]**2)) @ self.alpha[:, j]
                         for j in range(3)]) + self.bias

    @property
    def _support_sq(self) -> np.ndarray:
        cached = self.__dict__.get("_sq")
        if cached is None:
            cached = np.sum(self.support**2, axis=1)
            object.__setattr__(self, "_sq", cached)
        return cached


def _kernel(Z: np.ndarray, sigma: float) -> np.ndarray:
    sq = np.sum(Z**2, axis=1)
    return np.exp(-np.maximum(sq[:, None] - 2 * Z @ Z.T + sq[None, :], 0.0) / sigma**2)


def _solve(K: np.ndarray, Y: np.ndarray, gamma: float):
    """The LS-SVM dual system [[0, 1^T], [1, K + I/gamma]] [b; alpha] = [0; Y] (direct)."""
    import scipy.linalg
    H = K.copy()
    H[np.diag_indices_from(H)] += 1.0 / gamma
    cho = scipy.linalg.cho_factor(H, lower=True, check_finite=False)
    eta = scipy.linalg.cho_solve(cho, np.ones(len(K)), check_finite=False)
    nu = scipy.linalg.cho_solve(cho, Y, check_finite=False)
    b = np.sum(nu, axis=0) / np.sum(eta)
    return nu - np.outer(eta, b), b


def fit_lssvm(data: TrainingData, *, sigmas=(4.5, 6.0, 9.0, 13.0, 20.0),
              gammas=(1e5, 1e7, 1e9), validation_fraction: float = 0.25,
              seed: int = 0) -> LSSVM:
    """Fit the LS-SVM to ``data``; sigma and gamma per joint by hold-out validation on the
    grid (the validation RMS error of each joint's torque), then refit on all the data.

    Raises ValueError for missing or invalid data and for an empty grid.
    """
    if data is None:
        raise ValueError("fit_lssvm needs training data (TrainingData or excitation_data(...))")
    if not isinstance(data, TrainingData):
        raise ValueError(f"data must be a TrainingData, got {type(data).__name__}")
    sig = [float(s) for s in np.atleast_1d(sigmas)]
    gam = [float(g) for g in np.atleast_1d(gammas)]
    if not sig or not gam or min(sig) <= 0 or min(gam) <= 0:
        raise ValueError(f"sigmas and gammas must be non-empty and positive, got {sigmas!r}, "
                         f"{gammas!r}")
    frac = float(validation_fraction)
    if not 0 < frac < 1:
        raise ValueError(f"validation_fraction must lie in (0, 1), got {validation_fraction!r}")
    n_val = data.validation_size(frac)
    if min(n_val, len(data) - n_val) < 10:
        raise ValueError(
            f"fit_lssvm splits the {len(data)} samples into {len(data) - n_val} for training and "
            f"{n_val} for validation (validation_fraction={frac:g}); each part needs at least "
            f"10 samples: give more data or another validation_fraction")
    t0 = time.perf_counter()
    raw = _features(data.q, data.qd, data.qdd)
    mean, scale = raw.mean(axis=0), raw.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    train, val = data.split(frac, seed)
    zt = (_features(train.q, train.qd, train.qdd) - mean) / scale
    grid: dict[tuple[float, float], np.ndarray] = {}
    for s in sig:
        K = _kernel(zt, s)
        for g in gam:
            try:
                alpha, b = _solve(K, train.tau, g)
            except np.linalg.LinAlgError:        # numerically singular: skip this point
                grid[(s, g)] = np.full(3, math.inf)
                continue
            model = LSSVM(zt, alpha, b, np.full(3, s), np.full(3, g), mean, scale)
            err = model.predict(val.q, val.qd, val.qdd) - val.tau
            grid[(s, g)] = np.sqrt(np.mean(err**2, axis=0))
    keys = list(grid)
    scores = np.array([grid[k] for k in keys])                      # (grid, 3)
    if not np.all(np.isfinite(scores.min(axis=0))):
        raise ValueError(f"fit_lssvm: the kernel system is singular for every grid point "
                         f"(sigmas={sig}, gammas={gam}); use smaller sigma or gamma")
    best = [keys[int(np.argmin(scores[:, j]))] for j in range(3)]
    z_all = (raw - mean) / scale
    alpha = np.empty((len(data), 3))
    bias = np.empty(3)
    kernels: dict[float, np.ndarray] = {}
    for j, (s, g) in enumerate(best):
        K = kernels.setdefault(s, _kernel(z_all, s))
        a_j, b_j = _solve(K, data.tau[:, j:j + 1], g)
        alpha[:, j], bias[j] = a_j[:, 0], b_j[0]
    rms = np.array([grid[best[j]][j] for j in range(3)])
    info = {"n_samples": len(data), "fit_time_s": time.perf_counter() - t0,
            "validation_rms_nm": rms.tolist(),
            "validation_relative": (rms / np.maximum(np.std(val.tau, axis=0), 1e-12)).tolist(),
            "grid": {k: v.tolist() for k, v in grid.items()}}
    return LSSVM(z_all, alpha, bias, np.array([b[0] for b in best]),
                 np.array([b[1] for b in best]), mean, scale, info)


@TemplateSystem.define("LSSVMDecoupler_")
def LSSVMDecoupler_(T):
    class Impl(LeafSystem_[T]):
        """tau = f_hat(q, q', u): the learned inverse dynamics driven by the outer loop."""

        def _construct(self, model: LSSVM, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.model = model
            self._q = self.DeclareVectorInputPort("q", 3)
            self._qd = self.DeclareVectorInputPort("qd", 3)
            self._u = self.DeclareVectorInputPort("u", 3)
            # tau reads the three inputs (declared: no symbolic probe at Build())
            self.DeclareVectorOutputPort("tau", 3, self._calc, prerequisites_of_calc={
                self._q.ticket(), self._qd.ticket(), self._u.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.model, converter=converter)

        def _calc(self, context, output):
            output.SetFromVector(self.model.predict_one(
                self._q.Eval(context), self._qd.Eval(context), self._u.Eval(context)))

    return Impl


LSSVMDecoupler = LSSVMDecoupler_[None]


def make_lssvm_decoupler(*, model: LSSVM, period: float = SERVO_PERIOD_S,
                         name: str = "decoupler") -> LeafSystem_:
    """The LS-SVM decoupler of section 3.4 as a named Drake system.

    ``model``: a fitted :class:`LSSVM` (:func:`fit_lssvm`); ValueError if missing. Ports
    (size 3): inputs ``q`` [rad], ``qd`` [rad/s], ``u`` [rad/s^2]; output ``tau`` [N m].
    Static, evaluated behind the servo hold (``period`` is checked only).
    """
    check_period(period)
    if not isinstance(model, LSSVM):
        raise ValueError("make_lssvm_decoupler needs a fitted LSSVM model (fit_lssvm(data)); "
                         f"got {type(model).__name__}")
    system = LSSVMDecoupler(model)
    system.set_name(name)
    return system
