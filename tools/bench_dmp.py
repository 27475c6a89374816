"""Fit + plan timing and reproduction error of DMPPolicy on a 100-step 7-D segment (10 Hz)."""
import os
os.environ.setdefault("OMP_NUM_THREADS", "1")
import sys, timeit
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test module's demo segment, from this checkout
from test_dmp import demo
from lfud.plugins.policies.dmp import DMPPolicy

def best(fn, n=20):
    return min(timeit.repeat(fn, number=1, repeat=n)) * 1e3

for rest in (True, False):
    t, poses = demo(T=100, dt=0.1, rest_to_rest=rest)
    print(f"demo: 100 x 7, 10 Hz, tau {t[-1]:.1f} s, {'rest-to-rest' if rest else 'non-zero start velocity'}")
    for orient in ("components", "quaternion"):
        for integ in ("implicit", "explicit"):
            for appr, nb in (("linear", 0), ("rbf", 50), ("fourier", 50)):
                pol = DMPPolicy(approximator=appr, num_bases=max(nb, 2), integrator=integ, orientation=orient)
                fit_ms = best(lambda: pol.fit(t, poses))
                plan_ms = best(lambda: pol.plan(poses[0], poses[-1]))
                plan = pol.plan(poses[0], poses[-1])
                n = min(plan.num_steps, len(t))
                err = plan.poses[:n, :3] - poses[:n, :3]
                pos = np.linalg.norm(err, axis=1)
                print(f"  {orient:10s} {integ:8s} {appr:7s} fit {fit_ms:5.2f} ms  plan {plan_ms:5.2f} ms  steps {plan.num_steps}"
                      f"  pos RMSE {1e3*np.sqrt(np.mean(pos**2)):.4f} mm  max {1e3*pos.max():.4f} mm")
