# Task replay (lfud/replay.py): nearest demonstration, goals moved with their frames, DMP plans,
# warm-started IK, velocity-limited spline timing; and the evaluation protocol of lfud-run.
# Built with lfud.replay.Replayer.from_config(library, <this node>).
num_configs: 100              # novel configurations replayed in (evaluation protocol)
config_seed: 1000             # configuration i = the task's sample_configuration(config_seed + i)
n_jobs: 2                     # worker processes replaying trials, each with its own simulator (1: in the app's process); results do not depend on it
translation_only: false       # true: goals shift by the frame's translation only (the paper's text)
plan_dt: null                 # DMP plan step (s); null = the segmentation period (0.1 s at 10 Hz)
time_scale: 1.0               # multiplies each skill's demonstrated duration (> 1 is slower)
max_gap_duration: 0.3         # s of plan; longer runs of IK failures fail the segment
velocity_limit_scale: 0.8     # re-time to this fraction of the URDF joint velocity limits
settle_time: 0.3              # s the final command is held after the motion
ik_restarts: 0                # random IK restarts for a failed waypoint (0: warm start only)
seed: 0                       # seed of the IK restarts
demo_attempts: 3              # plan the nearest qualifying demos in turn until one plan works (1: nearest only, the paper)
hold_failed_goals: true       # when every plan fails: leave a failing object-frame segment where it was demonstrated, one segment at a time (false: the paper)
