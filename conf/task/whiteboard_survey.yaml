# The PR2 whiteboard survey of Niekum (2013), the default task: pick the red marker out of its holder and draw
# an X in the checkbox labelled "robot" (lfud/plugins/tasks/whiteboard_survey/). Simulated by robot=mujoco.
# Its objects, tag table (ArUco ids and sizes, given to perception) and configurations are the task's own.
#   lfud-record task.demonstrator.time_scale=0.8     # faster, shorter demonstrations
_target_: lfud.plugins.tasks.whiteboard_survey.WhiteboardSurvey
name: whiteboard_survey        # the task's name (its datasets' repo_id lfud/<name>); fixed for this task
min_stroke_length: 0.015       # m, shortest stroke inside the "robot" box that counts towards the X
demonstrator:                  # the scripted demonstrator of lfud-record (demonstrator.py, ScriptedDemonstrator)
  time_scale: 1.0              # multiplies every duration (1.0: 12-16 s per demonstration; < 1 is faster)
  duration_jitter: [0.8, 1.25] # range of each segment's duration factor
  via_point_noise: 0.01        # m, std of the via points' jitter
  tremor_amplitude: 0.0008     # m, std of the hand tremor (off while the pen is on the board)
  tremor_cutoff_hz: 2.0        # cut-off of the tremor's first-order low-pass
  x_half_length: 0.022         # m, nominal half-length of each stroke of the X
  x_size_range: [0.8, 1.1]     # range of the X's size factor
  x_angle_std_deg: 8.0         # std of each stroke's angle about its nominal +-45 deg
  x_center_std: 0.003          # m, std of the X's centre from the box centre
  pen_press_depth: 0.001       # m, planned depth of the pen tip below the board (the board stops it)
  twitch_amplitude: 0.06       # rad, shoulder pan/lift bump of the teacher's twitch
  ik_damping: 0.001            # damping (m/rad) of the damped-least-squares IK (lfud.kinematics)
  ik_iterations: 30            # IK iterations per waypoint at most
  ik_tolerance: 1.0e-05        # m and rad, IK position and rotation tolerance
