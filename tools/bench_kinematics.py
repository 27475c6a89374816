"""Benchmark of lfud.kinematics (FK, Jacobian, IK) of the PR2 (its description, lfud/plugins/robots/descriptions/pr2.yaml) vs pytorch-kinematics PseudoInverseIK."""
import os, time
os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np, torch
from scipy.spatial.transform import Rotation
from lfud.kinematics import ArmKinematics

def best(f, n=7):
    ts = []
    for _ in range(n):
        t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
    return min(ts)

t = time.perf_counter(); arm = ArmKinematics("pr2"); print(f"build chain: {time.perf_counter()-t:.3f} s")
rng = np.random.default_rng(0)
Q = arm.sample_configurations(1000, rng)
print(f"FK 1000 configs: {best(lambda: arm.forward(Q))*1e3:.1f} ms (best of 7)")
print(f"Jacobian 1000 configs: {best(lambda: arm.jacobian(Q))*1e3:.1f} ms")
print(f"FK 1 config: {best(lambda: arm.forward(Q[0]), 50)*1e3:.2f} ms")

P = arm.forward(Q[:200])
for noise in (0.1, 0.3):
    seeds = Q[:200] + rng.normal(0, noise, (200, 7))
    t = time.perf_counter(); res = [arm.inverse(p, s) for p, s in zip(P, seeds)]; dt = time.perf_counter() - t
    ok = np.array([r.converged for r in res]); pe = np.array([np.linalg.norm(arm.forward(r.q)[:3]-p[:3]) for r, p in zip(res, P)])
    print(f"IK single, seed = truth + N(0,{noise}) rad: {ok.sum()}/200 converged, max pos err of converged {pe[ok].max()*1e3:.3f} mm, {dt/200*1e3:.2f} ms/target")
t = time.perf_counter(); res = [arm.inverse(p, np.zeros(7), num_restarts=20, rng=np.random.default_rng(i)) for i, p in enumerate(P[:100])]; dt = time.perf_counter()-t
print(f"IK single, seed zeros + up to 20 restarts: {sum(r.converged for r in res)}/100, {dt/100*1e3:.1f} ms/target")

# Smooth Cartesian path: 200 waypoints, 20 cm line + 0.8 rad turn.
q0 = np.array([0.6, 0.2, 1.5, -1.4, 0.4, -0.9, 0.3]); start = arm.forward(q0)
s = np.linspace(0, 1, 200)
path = np.column_stack([start[:3] + s[:, None] * [0.1, -0.1, 0.14], (Rotation.from_quat(start[3:]) * Rotation.from_rotvec(s[:, None] * [0.8, 0, 0])).as_quat()])
t = time.perf_counter(); pr = arm.inverse_path(path, q0); dt = time.perf_counter() - t
pe = np.linalg.norm(arm.forward(pr.q)[:, :3] - path[:, :3], axis=1)
print(f"IK path 200 waypoints (ours, sequential warm start): {pr.converged.sum()}/200, {dt/200*1e3:.2f} ms/waypoint, mean {pr.iterations.mean():.2f} iterations, max pos err {pe.max()*1e3:.3f} mm, max joint step {pr.max_joint_step():.4f} rad")

# Same with pytorch-kinematics PseudoInverseIK, a new solver per waypoint seeded with the previous solution.
import pytorch_kinematics as pk
lim = torch.tensor(np.column_stack(arm.joint_limits()), dtype=torch.float64)
seed = q0.copy(); qs = []; conv = []
t = time.perf_counter()
for p in path:
    m = torch.tensor(np.r_[p[:3]], dtype=torch.float64)
    tf = pk.Transform3d(pos=torch.tensor(p[:3]), rot=torch.tensor(np.r_[p[6], p[3:6]]), dtype=torch.float64)
    ik = pk.PseudoInverseIK(arm.chain, retry_configs=torch.tensor(seed[None]), joint_limits=lim, max_iterations=50, early_stopping_any_converged=True)
    sol = ik.solve(tf)
    q = sol.solutions[0, 0].numpy(); c = bool(sol.converged[0, 0]); qs.append(q); conv.append(c)
    if c: seed = q
dt = time.perf_counter() - t; qs = np.array(qs)
pe = np.linalg.norm(arm.forward(qs)[:, :3] - path[:, :3], axis=1)
print(f"IK path 200 waypoints (pk PseudoInverseIK, sequential): {sum(conv)}/200, {dt/200*1e3:.2f} ms/waypoint, max pos err {pe.max()*1e3:.3f} mm, max joint step {np.abs(np.diff(qs, axis=0)).max():.4f} rad")
# Wrist roll through pi with PseudoInverseIK: its limit handling wraps to the limits' centre.
qq = np.tile([0.4, 0.1, 1.3, -1.0, 0.2, -0.7, 0.0], (40, 1)); qq[:, 6] = np.linspace(2.6, 3.8, 40)
pr = arm.inverse_path(arm.forward(qq), qq[0]); print(f"wrist roll 2.6 -> 3.8 rad path (ours): {pr.converged.sum()}/40, max joint step {pr.max_joint_step():.3f} rad, final roll {pr.q[-1,6]:.3f}")
