# MuJoCo PR2 whiteboard-survey simulation (lfud/plugins/robots/mujoco_backend.py); the app builds it with
# the task (task=whiteboard_survey, the only task it simulates) and the PR2 of lfud/plugins/robots/descriptions/pr2.yaml.
_target_: lfud.plugins.robots.mujoco_backend.MujocoBackend
description: pr2           # the robot description (lfud/plugins/robots/descriptions/pr2.yaml, or a .yaml path); datasets of another robot are refused
width: 640                 # head RGB-D camera, px (fx = fy = 525 px, Kinect-v1-like)
height: 480
gravity: true              # robot gravity-compensated; a released marker falls
control_rate_hz: 100.0     # rate of trajectory points given to execute()
physics_timestep: 0.002    # s, must divide the control period
control_bandwidth_hz: 8.0  # natural frequency of the joint PD loops
grasp_tolerance: 0.012     # m, tool frame to marker grasp point for a grasp to take
render_depth: true
sensor_noise:              # lfud.plugins.tasks.whiteboard_survey.sensing.SensorNoise applied to every camera frame; null = perfect sensing
  depth_noise: true        # Kinect-v1 axial noise 1.2 mm + 1.9 mm (z - 0.4 m)^2, then quantised
  depth_quantum_m: 0.001
  misregistration_px: [1.0, 0.0]   # depth image shifted (du, dv) px relative to RGB
  rgb_noise_std: 3.0       # 8-bit grey levels
  depth_range_m: [0.4, 4.5]
  edge_dropout_m: 0.03     # depth missing where a 3x3 neighbourhood spans > 3 cm
  seed: 0
