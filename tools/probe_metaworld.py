"""Probe: MetaWorld 3.0.0 scripted experts on the installed mujoco (measurement, not part of lfud).

Per v3 task (MT50 list): the expert from ``metaworld.policies.ENV_POLICY_MAP`` on reset seeds 0..N-1,
with per-reset randomisation as lerobot 0.6.1's ``MetaworldEnv`` does it (MT1(name, seed=42), set_task,
one plain reset, then ``_freeze_rand_vec=False``, ``seeded_rand_vec=True``; each episode
``env.seed(s); env.reset(seed=s)``). Success = first step where ``info["success"]`` is true (within
``max_path_length`` = 500 steps); "held" = success still true 20 policy steps later.

Also: object / goal spread over seeds (from the observation), whether obs[4:11] equals the env's own
``_get_pos_objects()/_get_quat_objects()``, and corner2 rendering cost.

    MUJOCO_GL=egl PYTHONPATH=/tmp/mj38:$PWD python tools/probe_metaworld.py --seeds 10 --out /tmp/mw.json
"""
from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import metaworld  # noqa: E402
from metaworld.policies import ENV_POLICY_MAP  # noqa: E402


def make_env(name: str, **kwargs):
    ml = metaworld.MT1(name, seed=42)
    env = ml.train_classes[name](**kwargs)
    env.set_task(ml.train_tasks[0])
    env.reset()
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    return env


def run_task(name: str, seeds: list[int], hold: int = 20) -> dict:
    env = make_env(name)
    policy = ENV_POLICY_MAP[name]()
    res = {"task": name, "episodes": []}
    steps_total, t_step = 0, 0.0
    obj0, goal0, pose_err = [], [], 0.0
    for s in seeds:
        env.seed(s)
        obs, _ = env.reset(seed=s)
        obj0.append(obs[4:7].copy())
        goal0.append(obs[-3:].copy())
        # obs layout check against the env's own accessors (object pos + quat)
        pos, quat = env._get_pos_objects(), env._get_quat_objects()
        pose_err = max(pose_err, float(np.abs(obs[4:7] - pos[:3]).max()), float(np.abs(obs[7:11] - quat[:4]).max()))
        first, held, closes = None, None, 0
        grip_min, grip_max = obs[3], obs[3]
        prev_effort = None
        for t in range(env.max_path_length):
            a = policy.get_action(obs)
            if prev_effort is not None and prev_effort <= 0 < a[3]:
                closes += 1
            prev_effort = a[3]
            t0 = time.perf_counter()
            obs, r, term, trunc, info = env.step(np.clip(a, -1, 1))
            t_step += time.perf_counter() - t0
            steps_total += 1
            grip_min, grip_max = min(grip_min, obs[3]), max(grip_max, obs[3])
            if first is None and info["success"]:
                first = t + 1
            if first is not None and t + 1 == first + hold:
                held = bool(info["success"])
                break
            if trunc:
                break
        if first is not None and held is None:
            held = bool(info["success"])
        res["episodes"].append({"seed": s, "success": first is not None, "steps": first, "held": held,
                                "grip_range": [float(grip_min), float(grip_max)], "close_cmds": closes})
    ok = [e for e in res["episodes"] if e["success"]]
    obj0, goal0 = np.array(obj0), np.array(goal0)
    res.update({
        "n": len(seeds), "successes": len(ok),
        "held": sum(1 for e in ok if e["held"]),
        "mean_steps": float(np.mean([e["steps"] for e in ok])) if ok else None,
        "max_steps": int(max(e["steps"] for e in ok)) if ok else None,
        "steps_per_s": steps_total / t_step,
        "obj_spread_xyz": (obj0.max(0) - obj0.min(0)).round(3).tolist(),
        "goal_spread_xyz": (goal0.max(0) - goal0.min(0)).round(3).tolist(),
        "n_objects_in_obs": int(sum(1 for k in range(2) if np.any(obs[4 + 7 * k: 11 + 7 * k] != 0))),
        "obs_vs_accessor_max_err": pose_err,
    })
    env.close()
    return res


def render_probe(name: str = "pick-place-v3", n: int = 20, out_png: str | None = None) -> dict:
    t0 = time.perf_counter()
    env = make_env(name, render_mode="rgb_array", camera_name="corner2")
    env.model.cam_pos[2] = [0.75, 0.075, 0.7]  # as lerobot's wrapper
    t_make = time.perf_counter() - t0
    env.seed(0)
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    img = env.render()
    t_first = time.perf_counter() - t0
    policy = ENV_POLICY_MAP[name]()
    times = []
    for _ in range(n):
        obs, *_ = env.step(policy.get_action(obs))
        t0 = time.perf_counter()
        img = env.render()
        times.append(time.perf_counter() - t0)
    env.model.light_castshadow[:] = 0
    times_ns = []
    for _ in range(n):
        t0 = time.perf_counter()
        env.render()
        times_ns.append(time.perf_counter() - t0)
    img = np.flip(img, (0, 1))
    if out_png:
        import imageio
        imageio.imwrite(out_png, img)
    env.close()
    return {"task": name, "shape": list(img.shape), "dtype": str(img.dtype), "mean_pixel": float(img.mean()),
            "make_s": t_make, "first_render_s": t_first, "render_ms_median": 1e3 * float(np.median(times)),
            "render_ms_median_no_shadows": 1e3 * float(np.median(times_ns)),
            "gl": os.environ.get("MUJOCO_GL")}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--tasks", nargs="*")
    p.add_argument("--out", default="/tmp/mw_probe.json")
    p.add_argument("--png", default=None)
    a = p.parse_args()
    names = a.tasks or list(metaworld.MT50().train_classes.keys())
    print(f"mujoco {mujoco.__version__}, metaworld {metaworld.__file__}, {len(names)} tasks", flush=True)
    results = {"mujoco": mujoco.__version__, "tasks": []}
    for name in names:
        t0 = time.perf_counter()
        try:
            r = run_task(name, list(range(a.seeds)))
        except Exception as e:  # report, keep going
            r = {"task": name, "error": f"{type(e).__name__}: {e}"}
        r["wall_s"] = time.perf_counter() - t0
        results["tasks"].append(r)
        if "error" in r:
            print(f"{name:32s} ERROR {r['error']}", flush=True)
        else:
            print(f"{name:32s} {r['successes']:2d}/{r['n']} held {r['held']:2d} steps {r['mean_steps']} max {r['max_steps']} "
                  f"{r['steps_per_s']:.0f} st/s objspread {r['obj_spread_xyz']} goalspread {r['goal_spread_xyz']} "
                  f"nobj {r['n_objects_in_obs']} err {r['obs_vs_accessor_max_err']:.1e} {r['wall_s']:.1f}s", flush=True)
    try:
        results["render"] = render_probe(out_png=a.png)
        print("render", results["render"], flush=True)
    except Exception as e:
        results["render"] = {"error": f"{type(e).__name__}: {e}"}
        print("render ERROR", results["render"], flush=True)
    with open(a.out, "w") as f:
        json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
