# MetaWorld's Sawyer (lfud/plugins/robots/metaworld_backend.py): pip install -e ".[metaworld]".
# Use with task=metaworld (the backend runs the environment of task.name). Control is end-effector
# position (MetaWorld's mocap; the hand's orientation is fixed) at MetaWorld's 80 Hz.
defaults:                 # MetaWorld's scenes carry no fiducial tags: the objects' poses are the simulator's (perception=... still wins)
  - override /perception@_global_.perception: ground_truth
  - _self_

_target_: lfud.plugins.robots.metaworld_backend.MetaWorldBackend
description: sawyer       # lfud/plugins/robots/descriptions/sawyer.yaml; a dataset of another robot is refused
max_path_length: 100000   # steps per reset (MetaWorld's own 500 would cut long replays off); 100000 = 21 min
offset_gain: 0.1          # per-step gain of the low-pass mocap-to-hand offset estimate (gravity sag ~4-5 mm)
lead: 3                   # steps each step aims ahead along the trajectory (the hand lags the mocap 2-3 steps)
offset_limit: 0.02        # m, the largest offset compensated (a hand blocked by contact must not wind it up)
camera: corner2           # camera_frame()'s MetaWorld camera (lerobot's); not needed with ground-truth perception
width: 480                # px, at most 640 x 480
height: 480
render_depth: true
shadows: false            # true: 3x slower frames on a software renderer
