# Demonstration preprocessing (lfud.preprocess.Preprocessor): FK pose + quaternion + gripper,
# resampled, smoothed, centred and scaled by the std of first differences within each demo.
_target_: lfud.preprocess.Preprocessor
rate_hz: 10.0                 # Hz; null keeps the demonstrations' own rate
# smoothing_radius 3 (a 0.7 s window) instead of Niekum's 10 (2.1 s): his window blurs sub-second
# skills (the 0.7-1 s twitch) into their neighbours and merged moving-to-the-box with the drawing.
# Chosen by replay success on validation configurations (config seeds 5000-5029, ground-truth
# perception, segmenter seeds 0-5), never on the evaluation set (1000-1099); table in the README.
smoothing_radius: 3           # moving-average radius in resampled steps (window 2r+1, truncated at ends); 0 = off
normalize: true
junction_differences: false   # true: Niekum's scale over the concatenation, junction jumps included
include_gripper: true
use_recorded_ee_pose: false   # false: tool pose recomputed from the joints by FK
align_quaternion_signs: true  # whole demos flipped so all use the same quaternion hemisphere
segment_orientation: true    # null: not when the robot holds it (tool_orientation: held, MetaWorld's Sawyer); not the default (Preprocessor's docstring)
examples_rate_hz: 40.0        # Hz skill examples are cut, fitted and planned at (null: the segmentation's rate_hz); finer keeps sub-second grasps
gripper_boundaries: true      # every grasp and release becomes a segment boundary after segmentation (lfud.segmentation.split_at_gripper_events)
