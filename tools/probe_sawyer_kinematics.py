"""Probe: pytorch-kinematics 0.10.0 on MetaWorld's Sawyer MJCF under the installed mujoco (measurement only).

Builds the serial chain base -> right_hand from the env's MJCF without the JOINT_TYPE_MAP workaround,
compares FK with MuJoCo's body pose at random joint angles.
    PYTHONPATH=/tmp/mj38:$PWD python tools/probe_sawyer_kinematics.py
"""
import contextlib
import io
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
import pytorch_kinematics as pk  # noqa: E402
import metaworld  # noqa: E402

name = "pick-place-v3"
ml = metaworld.MT1(name, seed=42)
env = ml.train_classes[name]()
env.set_task(ml.train_tasks[0])
env.reset()
spec = mujoco.MjSpec.from_file(env.model_name)
base_dir = os.path.dirname(env.model_name)  # relative mesh/texture paths (environment.md 4.1 #4)
spec.meshdir = os.path.join(base_dir, spec.meshdir or "")
spec.texturedir = os.path.join(base_dir, spec.texturedir or "")
xml_str = spec.to_xml()
print("mujoco", mujoco.__version__, "model", os.path.basename(env.model_name), "xml chars", len(xml_str))
for end in ("right_hand", "hand"):
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            # rooted at the robot base: from the world the walk meets the objects' free joints, which
            # JOINT_TYPE_MAP has no entry for (KeyError np.int32(0) = mjJNT_FREE), whatever the mujoco version
            chain = pk.SerialChain(pk.build_chain_from_mjcf(xml_str, body="base"), end)
        print(end, "chain ok, joints", chain.get_joint_parameter_names())
    except Exception as e:
        print(end, "chain FAILED", type(e).__name__, e)
        continue
    m, d = env.model, env.data
    jn = chain.get_joint_parameter_names()
    adr = [m.joint(j).qposadr[0] for j in jn]
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(20):
        q = rng.uniform(-1, 1, len(jn))
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        base = d.body("base")
        tf = chain.forward_kinematics(torch.tensor(q, dtype=torch.float32)).get_matrix()[0].numpy()
        # chain is rooted at its own root body; express MuJoCo's pose in the base frame
        Rb = base.xmat.reshape(3, 3)
        p = Rb.T @ (d.body(end).xpos - base.xpos)
        errs.append((np.abs(p - tf[:3, 3]).max(), np.abs(d.body(end).xpos - tf[:3, 3]).max()))
    errs = np.array(errs)
    print(end, "FK max |err| vs mujoco (m): in base frame", errs[:, 0].max(), "in world frame", errs[:, 1].max())
