# MuJoCo PR2 whiteboard-survey simulation (lfud/plugins/robots/mujoco_backend.py).
_target_: lfud.plugins.robots.mujoco_backend.MujocoBackend
width: 640                 # head RGB-D camera, px (fx = fy = 525 px, Kinect-v1-like)
height: 480
gravity: true              # robot gravity-compensated; a released marker falls
control_rate_hz: 100.0     # rate of trajectory points given to execute()
physics_timestep: 0.002    # s, must divide the control period
control_bandwidth_hz: 8.0  # natural frequency of the joint PD loops
grasp_tolerance: 0.012     # m, tool frame to marker grasp point for a grasp to take
render_depth: true
