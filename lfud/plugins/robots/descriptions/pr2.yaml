# The PR2's left arm, as shipped by example-robot-data (the whiteboard survey's robot, Niekum 2013).
# Joint limits come from the URDF; continuous joints (forearm and wrist roll) get ±2π.
name: pr2
source:
  format: urdf
  distribution: example-robot-data
  path: cmeel.prefix/share/example-robot-data/robots/pr2_description/urdf/pr2.urdf
  package_uris:                 # mesh URIs of the URDF, made absolute
    "package://example-robot-data/robots/":
      distribution: example-robot-data
      path: cmeel.prefix/share/example-robot-data/robots
base_link: torso_lift_link      # every pose is expressed in it
tool_link: l_gripper_tool_frame
joints:
  - l_shoulder_pan_joint
  - l_shoulder_lift_joint
  - l_upper_arm_roll_joint
  - l_elbow_flex_joint
  - l_forearm_roll_joint
  - l_wrist_flex_joint
  - l_wrist_roll_joint
home: [1.7, -0.2, 1.2, -1.9, 0.3, -1.0, 0.0]   # rad, the arm raised beside the torso
gripper:
  command: position             # the opening is a finger position target
  joints: [l_gripper_l_finger_joint]
control: joint
