"""Niekum-formulation DMP policy: reproduction, goal generalisation, quaternions, plan length,
gripper, and cross-checks against movement_primitives."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfud.geometry import quat_multiply, quat_to_rotvec, quaternion_angle
from lfud.plugins.policies.dmp import (
    ALPHA_PHASE,
    DMPPolicy,
    _rotate,
    _rotvec_of_error,
    backward_differences,
    forcing_targets,
    phase,
)
from lfud.policy import Plan, Policy

CONF = Path(__file__).resolve().parents[1] / "conf"


def demo(T=100, dt=0.1, rest_to_rest=True, fixed_axis=True):
    """A curved 0.3 m reach with a 90° turn, ``(t (T,), poses (T, 7))``.

    ``rest_to_rest``: zero velocity at both ends (quintic time law); otherwise the y motion
    starts at speed, like a segment cut out of an ongoing motion.
    """
    t = np.arange(T) * dt
    u = t / t[-1]
    sm = 10 * u**3 - 15 * u**4 + 6 * u**5
    w = sm if rest_to_rest else u
    xyz = np.stack([0.3 * sm, 0.1 * np.sin(np.pi * w), -0.05 * sm + 0.02 * np.sin(2 * np.pi * sm)], axis=1) + [0.5, 0.0, 0.0]
    turn = Rotation.from_rotvec(np.outer(sm, [0, 0, np.pi / 2]))
    if not fixed_axis:
        turn = Rotation.from_rotvec(np.outer(np.sin(np.pi * sm), [0.4, 0, 0])) * turn
    rot = turn * Rotation.from_rotvec([0.2, 0.1, 0.0])
    return t, np.concatenate([xyz, rot.as_quat()], axis=1)


# ------------------------------------------------------------------------- formulation pieces


def test_formulation_pieces_by_hand():
    t = np.array([0.0, 0.5, 1.0])
    x = np.array([[0.0], [1.0], [3.0]])
    v, a = backward_differences(t, x)
    np.testing.assert_allclose(v[:, 0], [0.0, 2.0, 4.0])
    np.testing.assert_allclose(a[:, 0], [0.0, 4.0, 4.0])
    assert phase(1.0, 1.0) == pytest.approx(0.01) and phase(0.0, 3.0) == 1.0
    s = phase(t, 1.0)
    f = forcing_targets(3.0 - x, v, a, np.array([3.0]), s, 1.0, 100.0, 20.0)
    expected = ((a + 20.0 * v) / 100.0 - (3.0 - x) + 3.0 * s[:, None]) / s[:, None]
    np.testing.assert_allclose(f, expected)
    assert f[0, 0] == 0.0  # at rest at the start: no force


def test_scalar_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(0)
    for _ in range(20):
        g, q = Rotation.random(2, random_state=rng).as_quat()
        err = Rotation.from_quat(g) * Rotation.from_quat(q).inv()
        np.testing.assert_allclose(_rotvec_of_error(g.tolist(), q.tolist()), err.as_rotvec(), atol=1e-10)
        np.testing.assert_allclose(quat_to_rotvec(quat_multiply(g, np.array([-q[0], -q[1], -q[2], q[3]]))), err.as_rotvec(), atol=1e-10)
        r = rng.normal(0, 1.0, 3)
        out = _rotate(r.tolist(), q.tolist())
        ref = (Rotation.from_rotvec(r) * Rotation.from_quat(q)).as_quat()
        np.testing.assert_allclose(out * np.sign(out @ ref), ref, atol=1e-12)


# ------------------------------------------------------------------------------ reproduction


@pytest.mark.parametrize("orientation", ["components", "quaternion"])
def test_linear_reproduces_its_demonstration(orientation):
    # Even with a non-zero start velocity (quirk 3's spike) the backward-Euler plan at the demo's
    # rate is the exact inverse of the backward-difference targets.
    t, poses = demo(rest_to_rest=False)
    pol = DMPPolicy(orientation=orientation).fit(t, poses)
    plan = pol.plan(poses[0], poses[-1])
    assert plan.num_steps == len(t) and plan.at_goal
    np.testing.assert_allclose(plan.times, t, atol=1e-12)
    np.testing.assert_allclose(plan.poses, poses, atol=1e-9)
    assert isinstance(pol, Policy) and isinstance(plan, Plan)


def test_quaternion_dmp_reproduces_a_turning_axis_closely():
    t, poses = demo(fixed_axis=False)
    plan = DMPPolicy(orientation="quaternion").fit(t, poses).plan(poses[0], poses[-1])
    np.testing.assert_allclose(plan.poses[:, :3], poses[:, :3], atol=1e-9)
    assert quaternion_angle(plan.poses[:, 3:], poses[:, 3:]).max() < 1e-6


@pytest.mark.parametrize("approximator, tol", [("rbf", 1e-4), ("fourier", 5e-4)])
def test_regression_approximators_reproduce_closely(approximator, tol):
    t, poses = demo()
    pol = DMPPolicy(approximator=approximator, num_bases=50).fit(t, poses)
    plan = pol.plan(poses[0], poses[-1])
    assert np.abs(plan.poses - poses).max() < tol
    # Fewer bases: coarser but still a faithful reach (not a stub fit).
    coarse = DMPPolicy(approximator=approximator, num_bases=10).fit(t, poses).plan(poses[0], poses[-1])
    assert 1e-6 < np.abs(coarse.poses[: len(t)] - poses).max() < 0.02


def test_explicit_and_implicit_integrate_the_same_ode():
    t, poses = demo()
    # Niekum's explicit update at the demo rate lags by about a sample, but refined sub-steps of
    # both schemes converge to the one continuous trajectory.
    explicit = DMPPolicy(integrator="explicit").fit(t, poses).plan(poses[0], poses[-1])
    err = np.abs(explicit.poses[: len(t)] - poses).max()
    step = np.abs(np.diff(poses, axis=0)).max()
    assert 1e-4 < err < 2.5 * step
    fine = [DMPPolicy(integrator=i, integrate_iter=200).fit(t, poses).plan(poses[0], poses[-1]) for i in ("explicit", "implicit")]
    assert np.abs(fine[0].poses - fine[1].poses).max() < 2e-4


# ------------------------------------------------------------------------- generalisation


@pytest.mark.parametrize("orientation", ["components", "quaternion"])
def test_converges_to_a_moved_goal_smoothly_without_overshoot(orientation):
    t, poses = demo()
    pol = DMPPolicy(orientation=orientation, goal_threshold=0.01).fit(t, poses)
    shift = np.array([0.1, -0.12, 0.05])
    goal = poses[-1].copy()
    goal[:3] += shift
    goal[3:] = (Rotation.from_rotvec([0, 0.5, 0]) * Rotation.from_quat(goal[3:])).as_quat()
    start = poses[0].copy()
    start[:3] += [0.03, 0.0, -0.02]
    plan = pol.plan(start, goal)
    assert plan.at_goal
    assert np.all(np.abs(plan.poses[-1, :3] - goal[:3]) <= 0.01)
    assert quaternion_angle(plan.poses[-1, 3:], goal[3:]) < 0.03
    np.testing.assert_allclose(plan.poses[0], start, atol=1e-12)
    # No overshoot blow-up: the plan stays inside the box spanned by the demo and the demo moved
    # by the start and goal shifts, plus 1 cm.
    lo = np.minimum(poses[:, :3].min(0), poses[:, :3].min(0) + np.minimum(shift, start[:3] - poses[0, :3])) - 0.01
    hi = np.maximum(poses[:, :3].max(0), poses[:, :3].max(0) + np.maximum(shift, start[:3] - poses[0, :3])) + 0.01
    assert np.all(plan.poses[:, :3] >= lo) and np.all(plan.poses[:, :3] <= hi)
    # Smooth: accelerations of the same order as the demo's, no jump at the start.
    acc = np.abs(np.diff(plan.poses[:, :3], 2, axis=0)).max() / 0.1**2
    acc_demo = np.abs(np.diff(poses[:, :3], 2, axis=0)).max() / 0.1**2
    assert acc < 3.0 * acc_demo
    assert np.all(np.abs(np.linalg.norm(plan.poses[:, 3:], axis=1) - 1.0) < 1e-12)


def test_quaternion_dmp_stays_unit_and_reaches_a_goal_orientation():
    t, poses = demo(fixed_axis=False)
    pol = DMPPolicy(orientation="quaternion", goal_threshold=1e-3).fit(t, poses)
    goal = poses[-1].copy()
    goal[3:] = (Rotation.from_rotvec([0.6, -0.5, 0.4]) * Rotation.from_quat(goal[3:])).as_quat()
    goal[3:] *= -1  # the other sign of the same rotation must change nothing
    plan = pol.plan(poses[0], goal)
    assert plan.at_goal
    assert np.abs(np.linalg.norm(plan.poses[:, 3:], axis=1) - 1.0).max() < 1e-12
    assert quaternion_angle(plan.poses[-1, 3:], goal[3:]) < 3e-3
    # Velocities are the quaternion components' time derivatives.
    dq = np.diff(plan.poses[:, 3:], axis=0) / 0.1
    assert np.abs(dq - plan.velocities[1:, 3:]).max() < 0.02


# ------------------------------------------------------------------------------ plan length


def test_plans_last_at_least_tau_and_stop_once_within_threshold():
    t, poses = demo()
    thr = 1e-5
    pol = DMPPolicy(goal_threshold=thr).fit(t, poses)
    goal = poses[-1].copy()
    goal[:3] += [0.2, 0.0, 0.0]
    plan = pol.plan(poses[0], goal, dt=0.05, tau=2 * pol.tau_)
    n_min = int(np.ceil(2 * pol.tau_ / 0.05))
    assert plan.at_goal and plan.num_steps > n_min + 1  # ran past tau to reach the tight threshold
    assert np.all(np.abs(plan.poses[-1] - goal) <= thr)
    assert np.any(np.abs(plan.poses[-2] - goal) > thr)  # the step before was not yet there
    # A loose threshold: the plan is exactly tau long.
    loose = DMPPolicy(goal_threshold=0.05).fit(t, poses).plan(poses[0], goal, dt=0.05, tau=2 * pol.tau_)
    assert loose.num_steps == n_min + 1 and loose.duration == pytest.approx(2 * pol.tau_)
    # Thresholds <= 0 ignore a dimension; an unreachable threshold is cut at the cap.
    cut = DMPPolicy(goal_threshold=1e-12, max_duration_factor=1.0).fit(t, poses).plan(poses[0], goal)
    assert not cut.at_goal and cut.num_steps == len(t)
    ignore = DMPPolicy(goal_threshold=[1e-12, 0, 0, 0, 0, 0, 0], max_duration_factor=1.0).fit(t, poses)
    assert not ignore.plan(poses[0], goal).at_goal
    ignore.goal_threshold = [0, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    assert ignore.plan(poses[0], goal).at_goal


def test_time_scaling_slows_the_same_path():
    t, poses = demo()
    pol = DMPPolicy().fit(t, poses)
    # Twice tau at twice the step: the same path, each sample twice as late.
    slow = pol.plan(poses[0], poses[-1], dt=0.2, tau=2 * pol.tau_)
    np.testing.assert_allclose(slow.poses, poses, atol=1e-9)
    np.testing.assert_allclose(slow.times, 2 * t, atol=1e-12)
    # At a finer step the same path is sampled more densely (discretisation differs slightly).
    fine = pol.plan(poses[0], poses[-1], dt=0.05, tau=2 * pol.tau_)
    assert np.abs(fine.poses[::4] - poses).max() < 4e-3  # backward differences lag ~half a demo sample


def test_gripper_follows_the_demonstrated_profile_in_scaled_time():
    t, poses = demo()
    gripper = np.where(t < 6.0, 1.0, 0.0)  # closes at 60 % of the motion
    pol = DMPPolicy(goal_threshold=1e-6).fit(t, poses, gripper)
    np.testing.assert_array_equal(pol.plan(poses[0], poses[-1]).gripper, gripper)
    goal = poses[-1].copy()
    goal[:3] += 0.1
    slow = pol.plan(poses[0], goal, dt=0.1, tau=2 * pol.tau_)
    assert slow.num_steps > 2 * len(t)  # ran past tau
    assert slow.gripper[np.searchsorted(slow.times, 11.8)] == 1.0 and slow.gripper[np.searchsorted(slow.times, 12.2)] == 0.0
    assert np.all(slow.gripper[slow.times >= 2 * pol.tau_] == 0.0)
    assert DMPPolicy().fit(t, poses).plan(poses[0], poses[-1]).gripper is None


def test_quaternion_signs_are_handled():
    t, poses = demo()
    flipped = poses.copy()
    flipped[1::2, 3:] *= -1  # sign-discontinuous input
    pol = DMPPolicy().fit(t, flipped)
    start, goal = poses[0].copy(), poses[-1].copy()
    start[3:] *= -1
    goal[3:] *= -1
    plan = pol.plan(start, goal)
    assert quaternion_angle(plan.poses[:, 3:], poses[:, 3:]).max() < 1e-8


# ------------------------------------------------------------------------- bad input, config


def test_bad_input_is_rejected_with_clear_errors():
    t, poses = demo(T=10)
    with pytest.raises(ValueError, match="approximator"):
        DMPPolicy(approximator="spline").fit(t, poses)
    with pytest.raises(ValueError, match="orientation"):
        DMPPolicy(orientation="euler").fit(t, poses)
    with pytest.raises(ValueError, match=r"poses must be a finite \(10, 7\)"):
        DMPPolicy().fit(t, poses[:, :6])
    with pytest.raises(ValueError, match="strictly increasing"):
        DMPPolicy().fit(t[::-1], poses)
    with pytest.raises(ValueError, match="num_bases"):
        DMPPolicy(approximator="rbf", num_bases=1).fit(t, poses)
    with pytest.raises(RuntimeError, match="before fit"):
        DMPPolicy().plan(poses[0], poses[-1])
    pol = DMPPolicy().fit(t, poses)
    with pytest.raises(ValueError, match="goal must be a finite"):
        pol.plan(poses[0], poses[-1, :3])
    with pytest.raises(ValueError, match="dt"):
        pol.plan(poses[0], poses[-1], dt=0.0)


def test_policy_builds_from_its_yaml():
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    pol = instantiate(OmegaConf.load(CONF / "policy" / "dmp.yaml"))
    assert isinstance(pol, DMPPolicy) and pol.K == 100.0 and pol.damping == 20.0 and pol.approximator == "linear"


# -------------------------------------------------------- cross-check: movement_primitives

# movement_primitives.dmp (0.9.1) implements ÿ = (α(β(g − y) − τẏ − β(g − y0)z) + f)/τ² with
# smooth_scaling=True: Niekum's system with K = αβ, D = α, and its forcing term equal to K·s·f of
# ours. Comparable: the transformation system (exactly) and the behaviour (same demo reproduced,
# same moved start/goal reached). Not comparable: its forcing term (RBFs in phase, ridge fit to
# np.gradient targets with final ẏ, ÿ forced to 0) and its integrator (semi-implicit Euler with
# int_dt sub-steps), so trajectories agree within millimetres, not to round-off.

K, D = 100.0, 20.0


def _mp():
    # movement_primitives.dmp's package __init__ imports pytransform3d, which its wheel does not
    # require; skip (visibly, with -rs) rather than depend on half-imported modules.
    pytest.importorskip("pytransform3d", reason="movement_primitives.dmp needs pytransform3d (not installed)")
    return pytest.importorskip("movement_primitives.dmp._dmp")


def test_transformation_system_matches_movement_primitives_exactly():
    mp = _mp()
    t, poses = demo(T=101, dt=0.01)
    xyz = poses[:, :3]
    F_mp, *_ = mp.determine_forces(t, xyz, np.full(3, D), np.full(3, K / D), ALPHA_PHASE, False, smooth_scaling=True)
    # Same derivatives as mp uses, fed through our target formula.
    yd = np.gradient(xyz, axis=0) / 0.01
    yd[-1] = 0.0
    ydd = np.gradient(yd, axis=0) / 0.01
    ydd[-1] = 0.0
    s = phase(t, t[-1])
    np.testing.assert_allclose(s, mp.phase(t, ALPHA_PHASE, t[-1], 0.0), rtol=1e-14)
    ours = K * s[:, None] * forcing_targets(xyz[-1] - xyz, yd, ydd, xyz[-1] - xyz[0], s, t[-1], K, D)
    np.testing.assert_allclose(ours, F_mp, rtol=1e-10, atol=1e-10 * np.abs(F_mp).max())


def test_behaviour_matches_movement_primitives():
    mp = _mp()
    t, poses = demo(T=101, dt=0.01)
    xyz = poses[:, :3]
    ref = mp.DMP(3, execution_time=t[-1], dt=0.01, n_weights_per_dim=50, int_dt=1e-4, smooth_scaling=True, alpha_y=D, beta_y=K / D)
    ref.imitate(t, xyz)
    _, y_ref = ref.open_loop(step_function="euler-cython")
    pol = DMPPolicy(K=K).fit(t, poses)
    ours = pol.plan(poses[0], poses[-1])
    assert np.abs(y_ref - xyz).max() < 1e-3 and np.abs(ours.poses[:, :3] - xyz).max() < 1e-9
    start, goal = poses[0].copy(), poses[-1].copy()
    start[:3] += [0.05, 0.0, 0.0]
    goal[:3] += [0.15, -0.1, 0.05]
    ref.configure(start_y=start[:3], goal_y=goal[:3])
    _, y_ref = ref.open_loop(step_function="euler-cython")
    ours = pol.plan(start, goal)
    n = min(len(y_ref), ours.num_steps)
    assert np.abs(ours.poses[:n, :3] - y_ref[:n]).max() < 2e-3


def test_no_plan_takes_more_than_max_plan_steps_and_the_check_allocates_nothing(monkeypatch):
    """A plan's arrays grow with ``max_duration_factor · τ / dt · integrate_iter``: dt=1e-9 from a crafted skill
    library (or a setting) would ask for ~10¹⁰ steps. Refused before anything is allocated, from plan's own
    arguments and, at set_state, from the state's default plan."""
    import tracemalloc

    import lfud.plugins.policies.dmp as dmp
    from lfud.policy import MAX_PLAN_STEPS

    t, poses = demo(T=20)
    pol = DMPPolicy(integrate_iter=10).fit(t, poses)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=rf"a plan over tau=1\.9 s at dt=1e-09 s takes up to max_duration_factor 5 × 1\.9e\+09 steps × integrate_iter 10 = 9\.5e\+10 integration steps, more than the {MAX_PLAN_STEPS:,}"):
            pol.plan(poses[0], poses[-1], dt=1e-9)
        with pytest.raises(ValueError, match=r"tau=1e\+300 s"):
            pol.plan(poses[0], poses[-1], tau=1e300, dt=1e-300)  # inf steps
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20
    state = pol.get_state()
    with pytest.raises(ValueError, match=r"DMP state 'dt' is 1e-09 s, but 'tau' / \(samples of 'u' - 1\) is 0\.1 s"):
        DMPPolicy(integrate_iter=10).set_state(state | {"dt": 1e-9})
    monkeypatch.setattr(dmp, "MAX_PLAN_STEPS", 500)  # 5 × 19 steps × 10 sub-steps = 950
    with pytest.raises(ValueError, match=r"DMP state 'u' has 20 samples: a plan over tau=1\.9 s at dt=0\.1 s takes up to .* = 950 integration steps, more than the 500"):
        DMPPolicy(integrate_iter=10).set_state(state)
    assert DMPPolicy(integrate_iter=5).set_state(state).plan(poses[0], poses[-1]).num_steps <= 5 * 19 + 1  # 475: fits


def test_the_policy_declares_its_state_arrays():
    t, poses = demo(T=20)
    for kwargs in ({}, {"approximator": "fourier", "num_bases": 6}, {"approximator": "rbf", "num_bases": 5, "orientation": "quaternion"}):
        for gripper in (None, np.linspace(0, 1, 20)):
            pol = DMPPolicy(**kwargs).fit(t, poses, gripper)
            arrays = {k: v.shape for k, v in pol.get_state().items() if isinstance(v, np.ndarray)}
            assert pol.state_arrays(20, gripper is not None) == arrays
