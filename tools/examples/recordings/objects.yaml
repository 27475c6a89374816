# Object poses for the example recordings (lfud-convert --objects).
# Each pose is [x, y, z, qx, qy, qz, qw]: metres and a unit quaternion (scalar last),
# in the PR2's torso_lift_link frame.
task: pick up the marker
objects:                      # shared by every demonstration unless overridden below
  whiteboard: [0.75, 0.10, -0.05, 0.0, 0.0, 0.0, 1.0]
  marker_holder: [0.60, 0.30, -0.30, 0.0, 0.0, 0.7071068, 0.7071068]
demonstrations:               # per recording, by file name (or stem)
  demo1.csv:
    config_name: config_a
  demo2.csv:
    config_name: config_b
    objects:
      marker_holder: [0.58, 0.22, -0.30, 0.0, 0.0, 0.0, 1.0]
