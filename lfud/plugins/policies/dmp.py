"""Discrete dynamic movement primitives in Niekum's formulation (``sniekum/dmp``, ``src/dmp.cpp``).

Per Cartesian dimension, all sharing one phase (``reference/dmp_and_replay.md`` §1):

* phase ``s(t) = exp(-ln(100) t / τ)`` (closed form; ``s(τ) = 0.01``);
* transformation system (Pastor/Hoffmann 2009, goal-shift safe), ``V = τ ẋ``::

      τ V̇ = K (g - x) - D V - K (g - x0) s + K s f(u),      τ ẋ = V;

* forcing input: scaled time ``u = t / τ`` (not the phase); ``f = 0`` for ``u > 1``;
* learning targets from the demonstration (``τ`` its duration, ``x0``, ``g`` its first and last
  samples) with **backward differences** ``v[i] = (x[i] - x[i-1]) / Δt``, ``a`` likewise from
  ``v``, ``v[0] = a[0] = 0``::

      f_target = [ (τ² a + D τ v) / K - (g - x) + (g - x0) s ] / s;

* K = 100, D = 2√K (critically damped) by default.

Function approximators for ``f(u)``:

* ``"linear"`` (Niekum's ``LinearApprox``, his default since 2014): linear interpolation of the
  targets; nothing is fitted, ``num_bases`` is ignored.
* ``"fourier"`` (his 2012 ``FourierApprox``): features ``cos(π i u)``, ``i = 0..num_bases``.
* ``"rbf"``: ``num_bases`` normalised Gaussians in ``u`` with centres evenly spread over
  ``[0, 1]`` and neighbouring Gaussians crossing at half height. The same centres are used for
  learning and evaluation (Niekum's ``RadialApprox`` places them differently in the two
  constructors, so a learned RBF DMP would not replay; it was never used).

Both regressions are least squares (singular values below ``1e-10`` relative cut, as his
pseudo-inverse) with each sample weighted by its phase ``s``: the dynamics apply ``K s f``, so
this minimises the error of the force actually applied; Niekum fitted ``f`` unweighted, which
spends the fit on the last samples where ``1/s`` amplifies the targets up to 100-fold.

Integration (``integrator``):

* ``"implicit"`` (default): backward Euler. The transformation system is linear, so each step is a
  closed-form solve. It is the exact discrete inverse of the backward-difference targets: planned
  at the demonstration's own rate with its start, goal and ``τ``, the linear approximator
  reproduces the demonstration to round-off. It is also unconditionally stable.
* ``"explicit"``: Niekum's update (forward Euler, position advanced with the old velocity). With
  backward-difference targets it lags the demonstration by about one sample (≈1.4 mm RMSE on a
  0.3 m, 20 s reach at 10 Hz, ``reference/dmp_and_replay.md`` §3).

``integrate_iter`` sub-steps of ``dt / integrate_iter`` per plan step, as Niekum.

Orientation (``orientation``):

* ``"components"`` (the paper): the quaternion's four components are four more independent DMP
  dimensions. The demonstration's quaternion signs are made continuous first, the start and goal
  signs are matched to the demonstration's start and goal, and the plan's quaternions are
  renormalised on output.
* ``"quaternion"``: the Cartesian quaternion DMP of Ude, Nemec, Petrič, Morimoto (ICRA 2014) in
  the same goal-shift-safe form, with the orientation error ``e = 2 log(g ∗ q̄)`` (a rotation
  vector) in place of ``g - x`` and ``η = τ ω``::

      τ η̇ = K e - D η - K e0 s + K s f_o(u),     q(t + h) = exp(h η / (2τ)) ∗ q(t),

  targets from backward-difference angular velocities ``ω[i] = 2 log(q[i] ∗ q̄[i-1]) / Δt``. The
  plan stays on the unit sphere by construction. The implicit step is solved by a few Newton
  steps (Jacobian from linearising ``e`` over the step, exact for rotation about a fixed axis).

Plan length: at least ``τ`` (the minimum duration), then until every dimension with a positive
``goal_threshold`` is within it of the goal; cut at ``max_duration_factor · τ`` (``at_goal`` is
then False). Niekum's cap is a fixed 1000 s, which at a 10 ms step is 10⁵ steps of a diverged
plan; a multiple of ``τ`` scales with the skill.

Gripper: not a DMP dimension. The plan carries the demonstration's gripper profile re-timed by
scaled time (``gripper(t) = gripper_demo(u = t / τ)``, linear interpolation, the final value after
``τ``): a grasp or release happens at the same point of the motion, and the plan ends in the
demonstrated final gripper state. (Niekum's replay code made the gripper an eighth DMP dimension
after a boxcar smoothing of radius 5 so the forcing term never saw a step; re-timing the profile
needs no smoothing and cannot over- or undershoot the gripper's range.)

Niekum's quirks (``reference/dmp_and_replay.md`` §1) and what is done with them:

1. Initial velocity used unscaled on the first step: **not reproduced**; ``start_velocity`` is
   ``ẋ`` and enters as ``V0 = τ ẋ0``.
2. Approximator input frozen within sub-steps while the phase advances: **not reproduced**;
   both are evaluated at each sub-step's time (identical for ``integrate_iter = 1``).
3. Acceleration spike at sample 1 (backward differences with ``v[0] = 0``): **reproduced**, it
   is the formulation: the DMP starts at rest, and a segment cut out of a moving demonstration is
   reached in one step at its sample-1 velocity. Replay's velocity limits absorb it.
4. ``LinearApprox`` reads one past the end in an unreachable branch: **not reproduced**.
5. ``.srv`` comment says 95 % phase convergence, code gives 99 %: the code's ``s(τ) = 0.01``.

Not reproduced either: planning from ``t_0 > 0`` (re-plans from mid-skill; his executor never
re-planned) and dropping the ``t = 0`` point from the plan (replay drops it if its controller
needs that).
"""

from __future__ import annotations

import math

import numpy as np

from lfud.errors import ConfigError
from lfud.geometry import make_quaternions_continuous, normalize_quaternions, quat_conjugate, quat_multiply, quat_to_rotvec
from lfud.policy import MAX_PLAN_STEPS, Plan

ALPHA_PHASE = math.log(100.0)
"""Phase decay: ``s(τ) = exp(-ALPHA_PHASE) = 0.01``."""

APPROXIMATORS = ("linear", "fourier", "rbf")
_ORIENTATION_NEWTON_STEPS = 4
ORIENTATIONS = ("components", "quaternion")
INTEGRATORS = ("implicit", "explicit")
# Upper bounds of the options that size a plan's arrays and loops (a plan holds about
# ``max_duration_factor · τ / dt`` steps of ``integrate_iter`` sub-steps; the basis approximators fit a
# ``(T, num_bases)`` design matrix). Each is far above any useful value and keeps a plan within a
# few hundred megabytes, so a skill library carrying a crafted value is refused at load instead of failing every
# trial with a MemoryError.
MAX_NUM_BASES = 1000
"""Most features of the ``"fourier"`` / ``"rbf"`` approximators (Niekum used tens)."""
MAX_INTEGRATE_ITER = 1000
"""Most integration sub-steps per plan step (Niekum used 1; 200 already converges to the exact ODE)."""
MAX_DURATION_FACTOR = 100.0
"""Longest plan, as a multiple of ``τ`` (default 5)."""


# --------------------------------------------------------------------------------------------
# Formulation pieces (pure functions, shared by fit and the tests)
# --------------------------------------------------------------------------------------------


def phase(t: np.ndarray, tau: float) -> np.ndarray:
    """Phase ``s = exp(-ln(100) t / τ)`` of times ``t`` (s)."""
    return np.exp(-ALPHA_PHASE * np.asarray(t, dtype=np.float64) / tau)


def backward_differences(times: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of ``(T, n)`` samples by backward differences, ``v[0] = a[0] = 0``.

    Args:
        times: ``(T,)`` strictly increasing (s).
        x: ``(T, n)`` samples.
    Returns:
        ``v``, ``a``: ``(T, n)`` each (units of x per s and per s²).
    """
    dt = np.diff(times)[:, None]
    v = np.zeros_like(x)
    a = np.zeros_like(x)
    v[1:] = np.diff(x, axis=0) / dt
    a[1:] = np.diff(v, axis=0) / dt
    return v, a


def forcing_targets(
    error: np.ndarray, v: np.ndarray, a: np.ndarray, error0: np.ndarray, s: np.ndarray, tau: float, K: float, D: float
) -> np.ndarray:
    """Forcing values ``f`` that make the transformation system follow the demonstration.

    ``f = [(τ² a + D τ v) / K - error + error0 s] / s``, with ``error = g - x`` (or the orientation
    error ``2 log(g ∗ q̄)``) of shape ``(T, n)``, ``error0`` ``(n,)`` its value at the start,
    ``v``/``a`` ``(T, n)`` the demonstration's (unscaled) velocity and acceleration, ``s`` ``(T,)``.
    """
    s = s[:, None]
    return ((tau * tau * a + D * tau * v) / K - error + error0 * s) / s


# --------------------------------------------------------------------------------------------
# Quaternion algebra (scalar-last), only what the quaternion DMP needs
# --------------------------------------------------------------------------------------------


def _rotvec_of_error(g: list[float], q: list[float]) -> np.ndarray:
    """``2 log(g ∗ q̄)`` for two unit quaternions given as 4 floats: scalar code for the plan loop."""
    gx, gy, gz, gw = g
    qx, qy, qz, qw = q
    # g ∗ conj(q): vector part -gw qv + qw gv - gv × qv, scalar part gw qw + gv · qv.
    x = -gw * qx + qw * gx - (gy * qz - gz * qy)
    y = -gw * qy + qw * gy - (gz * qx - gx * qz)
    z = -gw * qz + qw * gz - (gx * qy - gy * qx)
    w = gw * qw + gx * qx + gy * qy + gz * qz
    if w < 0.0:  # shortest rotation
        x, y, z, w = -x, -y, -z, -w
    vn = math.sqrt(x * x + y * y + z * z)
    scale = 2.0 * math.atan2(vn, w) / vn if vn > 1e-12 else 2.0
    return np.array([x * scale, y * scale, z * scale])


def _rotate(r: list[float], q: list[float]) -> np.ndarray:
    """``exp(r / 2) ∗ q`` renormalised, for a rotation vector ``r`` (3 floats) and a unit quaternion ``q``."""
    rx, ry, rz = r
    qx, qy, qz, qw = q
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    sc = math.sin(0.5 * angle) / angle if angle > 1e-12 else 0.5
    px, py, pz, pw = rx * sc, ry * sc, rz * sc, math.cos(0.5 * angle)
    out = np.array([
        pw * qx + qw * px + py * qz - pz * qy,
        pw * qy + qw * py + pz * qx - px * qz,
        pw * qz + qw * pz + px * qy - py * qx,
        pw * qw - px * qx - py * qy - pz * qz,
    ])
    return out / math.sqrt(out @ out)


# --------------------------------------------------------------------------------------------
# Forcing-term approximators f(u), u = t / τ, defined on [0, 1], zero outside
# --------------------------------------------------------------------------------------------


class _LinearForcing:
    """Piecewise-linear interpolation of the targets (Niekum's ``LinearApprox``)."""

    def __init__(self, u: np.ndarray, s: np.ndarray, targets: np.ndarray):
        self.knots, self.values = u, targets

    def __call__(self, u: np.ndarray) -> np.ndarray:
        k = self.knots
        i = np.clip(np.searchsorted(k, u, side="right") - 1, 0, k.size - 2)
        w = ((u - k[i]) / (k[i + 1] - k[i]))[:, None]
        out = (1.0 - w) * self.values[i] + w * self.values[i + 1]
        out[(u < 0.0) | (u > 1.0)] = 0.0
        return out


class _BasisForcing:
    """Linear model ``f(u) = Φ(u) W`` fitted by phase-weighted least squares."""

    def __init__(self, u: np.ndarray, s: np.ndarray, targets: np.ndarray):
        phi = self.features(u) * s[:, None]
        self.weights, *_ = np.linalg.lstsq(phi, targets * s[:, None], rcond=1e-10)

    def features(self, u: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, u: np.ndarray) -> np.ndarray:
        out = self.features(u) @ self.weights
        out[(u < 0.0) | (u > 1.0)] = 0.0
        return out


class _FourierForcing(_BasisForcing):
    """Cosine series ``cos(π i u)``, ``i = 0..order`` (Niekum's ``FourierApprox``)."""

    def __init__(self, u: np.ndarray, s: np.ndarray, targets: np.ndarray, order: int):
        self.frequencies = np.pi * np.arange(order + 1)
        super().__init__(u, s, targets)

    def features(self, u: np.ndarray) -> np.ndarray:
        return np.cos(np.outer(u, self.frequencies))


class _RBFForcing(_BasisForcing):
    """Normalised Gaussians in ``u``, centres evenly spread over ``[0, 1]``, crossing at half height."""

    def __init__(self, u: np.ndarray, s: np.ndarray, targets: np.ndarray, num_bases: int):
        self.centres = np.linspace(0.0, 1.0, num_bases)
        self.width = math.log(2.0) / (0.5 / (num_bases - 1)) ** 2
        super().__init__(u, s, targets)

    def features(self, u: np.ndarray) -> np.ndarray:
        act = np.exp(-self.width * (u[:, None] - self.centres[None, :]) ** 2)
        return act / act.sum(axis=1, keepdims=True)


# --------------------------------------------------------------------------------------------
# Integrators: one sub-step of ``h = dt / integrate_iter`` (``a_h = h / τ``) of each part of the DMP,
# given the forcing contribution ``c = K s (f - e0)`` of that sub-step
# --------------------------------------------------------------------------------------------


class _StepGains:
    """What every sub-step needs: gains ``K``, ``D``, ``a_h = h / τ`` and the implicit step's ``1 + a_h D + a_h² K``."""

    def __init__(self, K: float, D: float, a_h: float):
        self.K, self.D, self.a_h = K, D, a_h
        self.den = 1.0 + a_h * D + a_h * a_h * K


def _implicit_linear_step(x: np.ndarray, V: np.ndarray, g: np.ndarray, c: np.ndarray, k: _StepGains) -> tuple[np.ndarray, np.ndarray]:
    """Backward Euler on ``τ V̇ = K (g - x) - D V + c``, ``τ ẋ = V``: linear, so a closed-form solve."""
    V = (V + k.a_h * (k.K * (g - x) + c)) / k.den
    return x + k.a_h * V, V


def _explicit_linear_step(x: np.ndarray, V: np.ndarray, g: np.ndarray, c: np.ndarray, k: _StepGains) -> tuple[np.ndarray, np.ndarray]:
    """Niekum's forward Euler: the position advances with the old velocity."""
    acc = k.K * (g - x) - k.D * V + c
    return x + k.a_h * V, V + k.a_h * acc


def _implicit_rotation_step(q: np.ndarray, eta: np.ndarray, g: list[float], c: np.ndarray, k: _StepGains) -> tuple[np.ndarray, np.ndarray]:
    """Backward Euler on the sphere: solve ``η' (1 + a_h D) = η + a_h (K e(q') + c)`` with ``q' = exp(a_h η' / 2) ∗ q``.

    Newton steps whose Jacobian is the linearisation ``e(q') ≈ e(q) - a_h η'`` (exact about a fixed axis);
    ``q`` ``(4,)``, ``η`` ``(3,)``, ``g`` the goal quaternion as 4 floats.
    """
    err = _rotvec_of_error(g, q.tolist())
    base = eta + k.a_h * c
    q_list = q.tolist()
    eta_new = (base + k.a_h * k.K * err) / k.den
    for _ in range(_ORIENTATION_NEWTON_STEPS):
        q_new = _rotate((k.a_h * eta_new).tolist(), q_list)
        residual = eta_new * (1.0 + k.a_h * k.D) - base - k.a_h * k.K * _rotvec_of_error(g, q_new.tolist())
        eta_new = eta_new - residual / k.den
        if np.abs(residual).max() < 1e-14:
            break
    return _rotate((k.a_h * eta_new).tolist(), q_list), eta_new


def _explicit_rotation_step(q: np.ndarray, eta: np.ndarray, g: list[float], c: np.ndarray, k: _StepGains) -> tuple[np.ndarray, np.ndarray]:
    """Forward Euler on the sphere: ``q`` turns by the old ``η``, then ``η`` takes the old acceleration."""
    acc = k.K * _rotvec_of_error(g, q.tolist()) - k.D * eta + c
    return _rotate((k.a_h * eta).tolist(), q.tolist()), eta + k.a_h * acc


class _Integrator:
    """An integration scheme: its sub-step of the linear and of the quaternion system, and where in a
    sub-step the forcing term and phase are evaluated (``forcing_time``: 1 its end, 0 its start)."""

    def __init__(self, linear_step, rotation_step, forcing_time: int):
        self.linear_step, self.rotation_step, self.forcing_time = linear_step, rotation_step, forcing_time


_INTEGRATORS = {
    "implicit": _Integrator(_implicit_linear_step, _implicit_rotation_step, forcing_time=1),
    "explicit": _Integrator(_explicit_linear_step, _explicit_rotation_step, forcing_time=0),
}

# --------------------------------------------------------------------------------------------
# Orientation models: the parts a pose's DMP is made of, rolled out step by step
# --------------------------------------------------------------------------------------------


class _LinearPart:
    """Independent DMP dimensions ``x`` ``(n,)`` with ``V = τ ẋ``, towards ``g`` ``(n,)``.

    ``force`` ``(n_sub_f, n)``: ``K s (f - (g - x0))`` on the forcing grid; past it ``-K s (g - x0)``; ``V0`` ``(n,)`` ``τ ẋ0``.
    Records ``x`` and ``V`` into ``(n_out, n)`` arrays.
    """

    def __init__(self, x0: np.ndarray, g: np.ndarray, V0: np.ndarray, force: np.ndarray, n_out: int):
        self.x, self.g, self.V = x0.copy(), g, V0
        self.delta = g - x0
        self.force = force
        self.xs, self.Vs = np.empty((n_out, x0.size)), np.empty((n_out, x0.size))
        self.xs[0], self.Vs[0] = self.x, self.V

    def step(self, integrator: _Integrator, k: _StepGains, j: int | None, s: float | None) -> None:
        c = self.force[j] if j is not None else -k.K * s * self.delta
        self.x, self.V = integrator.linear_step(self.x, self.V, self.g, c, k)

    def record(self, i: int) -> None:
        self.xs[i], self.Vs[i] = self.x, self.V


class _RotationPart:
    """Ude et al.'s quaternion DMP: ``q`` ``(4,)`` with ``η = τ ω`` ``(3,)``, towards ``g`` ``(4,)``, error
    ``e = 2 log(g ∗ q̄)``. ``force_f`` ``(n_sub_f, 3)``: ``f_o`` on the forcing grid, ``Ks`` ``(n_sub_f, 1)``: ``K s``;
    a sub-step's forcing contribution is ``K s (f_o - e0)`` there and ``-K s e0`` past it."""

    def __init__(self, q0: np.ndarray, g: np.ndarray, eta0: np.ndarray, force_f: np.ndarray, Ks: np.ndarray, n_out: int):
        self.q, self.g, self.eta = q0.copy(), g, eta0
        self.g_list = g.tolist()
        self.e0 = quat_to_rotvec(quat_multiply(g, quat_conjugate(q0)))
        self.force = Ks * (force_f - self.e0)
        self.qs, self.etas = np.empty((n_out, 4)), np.empty((n_out, 3))
        self.qs[0], self.etas[0] = self.q, self.eta

    def step(self, integrator: _Integrator, k: _StepGains, j: int | None, s: float | None) -> None:
        c = self.force[j] if j is not None else -k.K * s * self.e0
        self.q, self.eta = integrator.rotation_step(self.q, self.eta, self.g_list, c, k)

    def record(self, i: int) -> None:
        self.qs[i], self.etas[i] = self.q, self.eta


class _ComponentsModel:
    """``"components"``: the quaternion's four components are four more linear dimensions (renormalised on output).

    Args (both models): ``start``/``goal`` ``(7,)`` poses, ``velocity0`` ``(7,)`` ``ẋ0``, ``tau`` (s), ``Ks`` ``(n_sub_f, 1)`` ``K s``
    and ``f`` ``(n_sub_f, n_force)`` on the forcing grid, ``n_out`` the most plan samples.
    """

    def __init__(self, start: np.ndarray, goal: np.ndarray, velocity0: np.ndarray, tau: float, Ks: np.ndarray, f: np.ndarray, n_out: int):
        x0 = start.copy()
        self.linear = _LinearPart(x0, goal, tau * velocity0, Ks * (f - (goal - x0)), n_out)

    def step(self, integrator: _Integrator, k: _StepGains, j: int | None, s: float | None) -> None:
        self.linear.step(integrator, k, j, s)

    def record(self, i: int) -> None:
        self.linear.record(i)

    def distance_to_goal(self) -> np.ndarray:
        """``(7,)`` |pose - goal| of the pose the plan will output (quaternion renormalised)."""
        x_out = self.linear.x.copy()
        x_out[3:] /= math.sqrt(x_out[3:] @ x_out[3:])
        return np.abs(x_out - self.linear.g)

    def trajectory(self, n: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """``(n, 7)`` poses and pose-component derivatives of the first ``n`` samples."""
        poses = self.linear.xs[:n].copy()
        poses[:, 3:] = normalize_quaternions(poses[:, 3:])
        return poses, self.linear.Vs[:n] / tau


class _QuaternionModel:
    """``"quaternion"``: position as three linear dimensions, orientation as Ude et al.'s quaternion DMP."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, velocity0: np.ndarray, tau: float, Ks: np.ndarray, f: np.ndarray, n_out: int):
        x0, q0 = start[:3].copy(), start[3:].copy()
        self.linear = _LinearPart(x0, goal[:3], tau * velocity0[:3], Ks * (f[:, :3] - (goal[:3] - x0)), n_out)
        omega0 = 2.0 * quat_multiply(velocity0[3:], quat_conjugate(q0))[:3]  # ω = 2 q̇ ∗ q̄
        self.rotation = _RotationPart(q0, goal[3:], tau * omega0, f[:, 3:], Ks, n_out)

    def step(self, integrator: _Integrator, k: _StepGains, j: int | None, s: float | None) -> None:
        self.linear.step(integrator, k, j, s)
        self.rotation.step(integrator, k, j, s)

    def record(self, i: int) -> None:
        self.linear.record(i)
        self.rotation.record(i)

    def distance_to_goal(self) -> np.ndarray:
        """``(7,)`` |pose - goal|, the goal quaternion taken in the plan's hemisphere."""
        q, gq = self.rotation.q, self.rotation.g
        gq_here = gq if q @ gq >= 0 else -gq
        return np.abs(np.concatenate([self.linear.x - self.linear.g, q - gq_here]))

    def trajectory(self, n: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """``(n, 7)`` poses and pose-component derivatives (``q̇ = ½ ω ∗ q``) of the first ``n`` samples."""
        quats = self.rotation.qs[:n]
        omega = self.rotation.etas[:n] / tau
        q_dot = 0.5 * quat_multiply(np.concatenate([omega, np.zeros((n, 1))], axis=1), quats)
        return np.concatenate([self.linear.xs[:n], quats], axis=1), np.concatenate([self.linear.Vs[:n] / tau, q_dot], axis=1)


_ORIENTATION_MODELS = {"components": _ComponentsModel, "quaternion": _QuaternionModel}


def _whole_in(value: float, low: int, high: int) -> bool:
    """``value`` is a whole number in ``low..high``: an int, or a float without a fraction when the policy is
    built in Python (from a config or ``library.json``, :func:`lfud.errors.check_option_types` refuses a float
    for an int option before this bound is checked)."""
    try:
        return bool(np.isfinite(value)) and int(value) == value and low <= value <= high
    except (TypeError, ValueError):  # not a number at all
        return False


# --------------------------------------------------------------------------------------------
# The policy
# --------------------------------------------------------------------------------------------


class DMPPolicy:
    """Niekum's per-segment DMP over the 7 pose dimensions, plus the gripper profile.

    Args:
        K: spring gain (per dimension, shared).
        D: damping gain; ``None`` gives ``2√K`` (critically damped).
        approximator: ``"linear"`` | ``"fourier"`` | ``"rbf"`` (see module docstring).
        num_bases: Fourier order (``num_bases + 1`` features) or number of Gaussians; ignored
            by ``"linear"``.
        integrator: ``"implicit"`` (backward Euler, exact inverse of the targets) | ``"explicit"``
            (Niekum's forward Euler).
        integrate_iter: integration sub-steps per plan step.
        goal_threshold: per-dimension distance to the goal (m for position, unitless for
            quaternion components) below which planning may stop once ``τ`` has passed; a scalar
            or ``(7,)``; entries ``<= 0`` ignore that dimension.
        max_duration_factor: plans are cut at this multiple of ``τ``.
        orientation: ``"components"`` (the paper) | ``"quaternion"`` (Ude et al. 2014).

    Learned attributes (after :meth:`fit`): ``tau_`` (s), ``dt_`` (s, mean sample interval),
    ``start_`` and ``goal_`` (``(7,)`` demonstration start and end pose, continuous quaternion
    signs), ``forcing_`` (the approximator; ``forcing_(u)`` gives ``(len(u), 7)`` for
    ``"components"``, ``(len(u), 6)`` = position + rotation vector for ``"quaternion"``),
    ``gripper_`` (``(T,)`` or ``None``), ``u_`` (``(T,)`` scaled sample times).
    """

    def __init__(
        self,
        K: float = 100.0,
        D: float | None = None,
        approximator: str = "linear",
        num_bases: int = 50,
        integrator: str = "implicit",
        integrate_iter: int = 1,
        goal_threshold: float | list[float] = 0.01,
        max_duration_factor: float = 5.0,
        orientation: str = "components",
    ):
        self.K = K
        self.D = D
        self.approximator = approximator
        self.num_bases = num_bases
        self.integrator = integrator
        self.integrate_iter = integrate_iter
        self.goal_threshold = goal_threshold
        self.max_duration_factor = max_duration_factor
        self.orientation = orientation

    # ---------------------------------------------------------------- parameters

    @property
    def damping(self) -> float:
        """The damping gain actually used: ``D``, or ``2√K``."""
        return 2.0 * math.sqrt(self.K) if self.D is None else float(self.D)

    def check_params(self) -> None:
        if not (np.isfinite(self.K) and self.K > 0):
            raise ConfigError(f"K must be a positive gain, got {self.K!r}")
        if not (np.isfinite(self.damping) and self.damping >= 0):
            raise ConfigError(f"D must be a non-negative gain or None, got {self.D!r}")
        for name, value, allowed in (
            ("approximator", self.approximator, APPROXIMATORS),
            ("orientation", self.orientation, ORIENTATIONS),
            ("integrator", self.integrator, INTEGRATORS),
        ):
            if value not in allowed:
                raise ConfigError(f"{name} must be one of {allowed}, got {value!r}")
        if self.approximator != "linear":
            minimum = 2 if self.approximator == "rbf" else 0
            if not _whole_in(self.num_bases, minimum, MAX_NUM_BASES):
                raise ConfigError(f"num_bases must be an integer in {minimum}..{MAX_NUM_BASES} for {self.approximator!r}, got {self.num_bases!r}")
        if not _whole_in(self.integrate_iter, 1, MAX_INTEGRATE_ITER):
            raise ConfigError(f"integrate_iter must be an integer in 1..{MAX_INTEGRATE_ITER}, got {self.integrate_iter!r}")
        if not (np.isfinite(self.max_duration_factor) and 1.0 <= self.max_duration_factor <= MAX_DURATION_FACTOR):
            raise ConfigError(f"max_duration_factor must be in 1..{MAX_DURATION_FACTOR:g} (plans last at least tau), got {self.max_duration_factor!r}")
        thr = np.asarray(self.goal_threshold, dtype=np.float64)
        if thr.shape not in ((), (7,)) or not np.all(np.isfinite(thr)):
            raise ConfigError(f"goal_threshold must be a finite scalar or a (7,) list, got {self.goal_threshold!r}")

    # ---------------------------------------------------------------- learning

    def fit(self, times: np.ndarray, poses: np.ndarray, gripper: np.ndarray | None = None) -> "DMPPolicy":
        """Fit to one demonstrated segment.

        Args:
            times: ``(T,)`` strictly increasing sample times (s), ``T >= 3``.
            poses: ``(T, 7)`` end-effector poses (quaternions need not be sign-continuous or
                exactly unit).
            gripper: ``(T,)`` gripper opening, or ``None``.
        Returns:
            ``self``.
        """
        self.check_params()
        times = np.asarray(times, dtype=np.float64)
        poses = np.asarray(poses, dtype=np.float64)
        if times.ndim != 1 or times.size < 3:
            raise ValueError(f"times must be a (T,) array with T >= 3, got shape {times.shape}")
        T = times.size
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("times must be finite and strictly increasing")
        if poses.shape != (T, 7) or not np.all(np.isfinite(poses)):
            raise ValueError(f"poses must be a finite ({T}, 7) array to match times, got shape {poses.shape}")
        if np.any(np.linalg.norm(poses[:, 3:], axis=1) < 1e-6):
            raise ValueError("poses contain a zero quaternion")
        if gripper is not None:
            gripper = np.asarray(gripper, dtype=np.float64)
            if gripper.shape != (T,) or not np.all(np.isfinite(gripper)):
                raise ValueError(f"gripper must be a finite ({T},) array, got shape {gripper.shape}")

        t = times - times[0]
        tau = float(t[-1])
        s = phase(t, tau)
        u = t / tau
        poses = np.concatenate([poses[:, :3], make_quaternions_continuous(normalize_quaternions(poses[:, 3:]))], axis=1)
        K, D = float(self.K), self.damping

        lin = poses if self.orientation == "components" else poses[:, :3]
        v, a = backward_differences(t, lin)
        targets = forcing_targets(lin[-1] - lin, v, a, lin[-1] - lin[0], s, tau, K, D)
        if self.orientation == "quaternion":
            q = poses[:, 3:]
            err = quat_to_rotvec(quat_multiply(q[-1:], quat_conjugate(q)))
            omega = np.zeros((T, 3))
            omega[1:] = quat_to_rotvec(quat_multiply(q[1:], quat_conjugate(q[:-1]))) / np.diff(t)[:, None]
            omega_dot = np.zeros((T, 3))
            omega_dot[1:] = np.diff(omega, axis=0) / np.diff(t)[:, None]
            targets = np.concatenate([targets, forcing_targets(err, omega, omega_dot, err[0], s, tau, K, D)], axis=1)

        if self.approximator == "linear":
            self.forcing_ = _LinearForcing(u, s, targets)
        elif self.approximator == "fourier":
            self.forcing_ = _FourierForcing(u, s, targets, int(self.num_bases))
        else:
            self.forcing_ = _RBFForcing(u, s, targets, int(self.num_bases))
        self.tau_ = tau
        self.dt_ = tau / (T - 1)
        self.u_ = u
        self.start_ = poses[0].copy()
        self.goal_ = poses[-1].copy()
        self.gripper_ = None if gripper is None else gripper.copy()
        return self

    # ---------------------------------------------------------------- planning

    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        dt: float | None = None,
        tau: float | None = None,
        start_velocity: np.ndarray | None = None,
    ) -> Plan:
        """Roll the DMP out from ``start`` to ``goal``.

        Args:
            start: ``(7,)`` start pose.
            goal: ``(7,)`` goal pose.
            dt: plan step (s); default the demonstration's mean sample interval.
            tau: duration (s) the motion is scaled to and the plan's minimum length; default the
                demonstration's duration.
            start_velocity: ``(7,)`` pose-component derivatives at the start; default rest.
        Returns:
            The :class:`~lfud.policy.Plan`, ``times[0] = 0``, ``poses[0] = start``.
        """
        if not hasattr(self, "forcing_"):
            raise RuntimeError("DMPPolicy.plan called before fit")
        start, goal = (self._check_pose(p, name) for p, name in ((start, "start"), (goal, "goal")))
        dt = self.dt_ if dt is None else float(dt)
        tau = self.tau_ if tau is None else float(tau)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive time step in seconds, got {dt!r}")
        if not (np.isfinite(tau) and tau > 0):
            raise ValueError(f"tau must be a positive duration in seconds, got {tau!r}")
        self._check_plan_size(tau, dt)
        # Quaternion signs: the hemispheres the demonstration started and ended in.
        if start[3:] @ self.start_[3:] < 0:
            start[3:] *= -1
        if goal[3:] @ self.goal_[3:] < 0:
            goal[3:] *= -1
        velocity0 = np.zeros(7) if start_velocity is None else np.asarray(start_velocity, dtype=np.float64)
        if velocity0.shape != (7,) or not np.all(np.isfinite(velocity0)):
            raise ValueError(f"start_velocity must be a finite (7,) array, got {start_velocity!r}")

        integrator = _INTEGRATORS[self.integrator]
        thr = np.broadcast_to(np.asarray(self.goal_threshold, dtype=np.float64), (7,))
        checked = thr > 0
        n_steps_max = int(math.ceil(self.max_duration_factor * tau / dt - 1e-9))
        n_steps_min = int(math.ceil(tau / dt - 1e-9))
        n_iter = int(self.integrate_iter)
        h = dt / n_iter
        gains = _StepGains(float(self.K), self.damping, h / tau)

        # Phase s and forcing term f on the sub-step grid while u <= 1 (beyond, f = 0), at each sub-step's
        # end (implicit) or start (explicit); past the grid only the phase decays, by ``decay`` a sub-step.
        n_sub_f = int(math.floor(tau / h + 1e-9)) + 1
        t_sub = h * (np.arange(n_sub_f) + integrator.forcing_time)
        s_sub = phase(t_sub, tau)
        f_sub = self.forcing_(t_sub / tau)
        decay = math.exp(-ALPHA_PHASE * h / tau)
        model = _ORIENTATION_MODELS[self.orientation](start, goal, velocity0, tau, gains.K * s_sub[:, None], f_sub, n_steps_max + 1)

        at_goal = False
        j = 0  # sub-step counter
        s_j = float(s_sub[-1]) * decay  # phase once past the precomputed grid
        k = 0
        while k < n_steps_max:
            for _ in range(n_iter):
                if j < n_sub_f:
                    model.step(integrator, gains, j, None)
                else:
                    model.step(integrator, gains, None, s_j)
                    s_j *= decay
                j += 1
            k += 1
            model.record(k)
            if k >= n_steps_min and np.all(model.distance_to_goal()[checked] <= thr[checked]):
                at_goal = True
                break

        n = k + 1
        times = dt * np.arange(n)
        poses, velocities = model.trajectory(n, tau)
        gripper = None if self.gripper_ is None else np.interp(times / tau, self.u_, self.gripper_)
        return Plan(times=times, poses=poses, velocities=velocities, gripper=gripper, at_goal=at_goal)

    def plan_steps(self, tau: float, dt: float) -> float:
        """Integration steps of the longest plan over ``tau`` s at step ``dt`` s: ``max_duration_factor · τ / dt``
        steps of ``integrate_iter`` sub-steps (a float: a crafted ``dt`` can make it astronomically large)."""
        return float(self.max_duration_factor) * tau / dt * float(self.integrate_iter)

    def _check_plan_size(self, tau: float, dt: float) -> None:
        """Refuse, before anything is allocated, a plan over :data:`lfud.policy.MAX_PLAN_STEPS` integration steps."""
        steps = self.plan_steps(tau, dt)
        if not steps <= MAX_PLAN_STEPS:
            raise ValueError(f"a plan over tau={tau:g} s at dt={dt:g} s takes up to max_duration_factor {self.max_duration_factor:g} × "
                             f"{tau / dt:.4g} steps × integrate_iter {self.integrate_iter} = {steps:.4g} integration steps, more than the "
                             f"{MAX_PLAN_STEPS:,} any plan may take (lfud.policy.MAX_PLAN_STEPS): use a larger dt or a shorter tau")

    @staticmethod
    def _check_pose(p: np.ndarray, name: str) -> np.ndarray:
        p = np.array(p, dtype=np.float64, copy=True)
        if p.shape != (7,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be a finite (7,) pose (x, y, z, qx, qy, qz, qw), got {p!r}")
        norm = np.linalg.norm(p[3:])
        if norm < 1e-6:
            raise ValueError(f"{name} has a zero quaternion")
        p[3:] /= norm
        return p

    # ---------------------------------------------------------------- learned state (skill library I/O)

    def get_state(self) -> dict[str, np.ndarray | float | str]:
        """The learned state as flat named arrays, scalars and strings (no pickle needed).

        Hyperparameters are not included (they are the constructor arguments, saved with the
        policy's config); ``approximator`` and ``orientation`` are repeated so :meth:`set_state`
        can refuse a state learned under other settings. Keys: ``approximator``, ``orientation``,
        ``tau`` (s), ``dt`` (s), ``u`` ``(T,)``, ``start``/``goal`` ``(7,)``, ``gripper`` ``(T,)``
        (absent when fitted without one), and the approximator's arrays ``forcing.knots`` ``(T,)``
        + ``forcing.values`` ``(T, n)`` (linear), ``forcing.frequencies`` ``(order + 1,)`` (fourier)
        or ``forcing.centres`` ``(num_bases,)`` + ``forcing.width`` (rbf), and ``forcing.weights``
        ``(n_features, n)`` (fourier, rbf); ``n`` = 7 (components) or 6 (quaternion).
        """
        if not hasattr(self, "forcing_"):
            raise RuntimeError("DMPPolicy.get_state called before fit")
        state: dict[str, np.ndarray | float | str] = {
            "approximator": str(self.approximator),
            "orientation": str(self.orientation),
            "tau": float(self.tau_),
            "dt": float(self.dt_),
            "u": self.u_.copy(),
            "start": self.start_.copy(),
            "goal": self.goal_.copy(),
        }
        if self.gripper_ is not None:
            state["gripper"] = self.gripper_.copy()
        f = self.forcing_
        if isinstance(f, _LinearForcing):
            state["forcing.knots"], state["forcing.values"] = f.knots.copy(), f.values.copy()
        elif isinstance(f, _FourierForcing):
            state["forcing.frequencies"], state["forcing.weights"] = f.frequencies.copy(), f.weights.copy()
        elif isinstance(f, _RBFForcing):
            state["forcing.centres"], state["forcing.weights"] = f.centres.copy(), f.weights.copy()
            state["forcing.width"] = float(f.width)
        else:  # pragma: no cover - fit only builds the three kinds
            raise TypeError(f"unknown forcing approximator {type(f).__name__}")
        return state

    def state_arrays(self, num_samples: int, gripper: bool) -> dict[str, tuple[int, ...]]:
        """The array entries of :meth:`get_state` with their shapes, for this policy's ``approximator``,
        ``num_bases`` and ``orientation`` fitted to ``num_samples`` samples (with a gripper series or not)."""
        n, n_force = int(num_samples), (7 if self.orientation == "components" else 6)
        shapes: dict[str, tuple[int, ...]] = {"u": (n,), "start": (7,), "goal": (7,)}
        if gripper:
            shapes["gripper"] = (n,)
        if self.approximator == "linear":
            shapes |= {"forcing.knots": (n,), "forcing.values": (n, n_force)}
        elif self.approximator == "fourier":
            shapes |= {"forcing.frequencies": (int(self.num_bases) + 1,), "forcing.weights": (int(self.num_bases) + 1, n_force)}
        else:
            shapes |= {"forcing.centres": (int(self.num_bases),), "forcing.weights": (int(self.num_bases), n_force)}
        return shapes

    def set_state(self, state: dict) -> "DMPPolicy":
        """Restore a state from :meth:`get_state`; the policy then plans bit-identically.

        Raises:
            ValueError: naming the key, when a key is missing, has the wrong shape or type, or the
                state was learned with another ``approximator`` / ``orientation`` than this policy's.
        """
        self.check_params()
        for key in ("approximator", "orientation"):
            if key not in state:
                raise ValueError(f"DMP state lacks {key!r}")
            if str(state[key]) != str(getattr(self, key)):
                raise ValueError(f"DMP state was learned with {key}={str(state[key])!r}, this policy has {key}={getattr(self, key)!r}")
        n_force = 7 if self.orientation == "components" else 6

        def array(key: str, shape: tuple) -> np.ndarray:
            if key not in state:
                raise ValueError(f"DMP state lacks {key!r}")
            a = np.asarray(state[key], dtype=np.float64)
            if a.ndim != len(shape) or any(want is not None and got != want for got, want in zip(a.shape, shape)):
                raise ValueError(f"DMP state {key!r}: expected shape {tuple('*' if w is None else w for w in shape)}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"DMP state {key!r} contains NaN or inf")
            return a.copy()

        def scalar(key: str) -> float:
            value = float(array(key, ()))
            if not value > 0:
                raise ValueError(f"DMP state {key!r} must be > 0, got {value}")
            return value

        u = array("u", (None,))
        if u.size < 3:
            raise ValueError(f"DMP state 'u' must have at least 3 samples, got {u.size}")
        start, goal = array("start", (7,)), array("goal", (7,))
        gripper = array("gripper", (u.size,)) if "gripper" in state else None
        if self.approximator == "linear":
            forcing = object.__new__(_LinearForcing)
            forcing.knots = array("forcing.knots", (None,))
            forcing.values = array("forcing.values", (forcing.knots.size, n_force))
        elif self.approximator == "fourier":
            forcing = object.__new__(_FourierForcing)
            forcing.frequencies = array("forcing.frequencies", (None,))
            forcing.weights = array("forcing.weights", (forcing.frequencies.size, n_force))
        else:
            forcing = object.__new__(_RBFForcing)
            forcing.centres = array("forcing.centres", (None,))
            forcing.width = scalar("forcing.width")
            forcing.weights = array("forcing.weights", (forcing.centres.size, n_force))
        tau, dt = scalar("tau"), scalar("dt")
        # fit's dt is tau / (T - 1): a state whose step disagrees with its own samples is not one fit made
        if not math.isclose(tau / dt, u.size - 1, rel_tol=1e-6):
            raise ValueError(f"DMP state 'dt' is {dt:g} s, but 'tau' / (samples of 'u' - 1) is {tau / (u.size - 1):g} s")
        try:  # the plan replay makes by default (the state's own tau and dt) must be possible
            self._check_plan_size(tau, dt)
        except ValueError as err:
            raise ValueError(f"DMP state 'u' has {u.size} samples: {err}") from None
        self.tau_, self.dt_ = tau, dt
        self.u_, self.start_, self.goal_, self.gripper_ = u, start, goal, gripper
        self.forcing_ = forcing
        return self
