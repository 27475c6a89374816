# Any MetaWorld v3 task (lfud/plugins/tasks/metaworld.py): pip install -e ".[metaworld]"; use with robot=metaworld.
# Configurations are MetaWorld's seeded arrangements; success is MetaWorld's info["success"] at any step;
# demonstrations are MetaWorld's scripted expert made to look like a person's (measured in
# tools/results/metaworld_demonstrator.md).
_target_: lfud.plugins.tasks.metaworld.MetaWorldTask
name: pick-place-v3         # any v3 task: assembly-v3, bin-picking-v3, hammer-v3, ... (an unknown name lists them)
demonstrator:
  speed: [0.25, 0.5]        # fraction of the expert's hand speed, drawn per demonstration (the expert is done in 0.4-2.5 s)
  noise: 0.03               # m/s, smooth random velocity added to the hand's motion (the expert corrects it)
  noise_time: 0.3           # s, correlation time of that noise
  pause_rate: 0.25          # pauses per second on average (hand still, gripper held)
  pause_duration: [0.2, 0.6]      # s
  finish_after_success: 1.0 # s the expert goes on after MetaWorld's first success (its experts stop at the region's edge)
  rest_after_success: [0.2, 0.5]  # s of rest after that; then the demonstration ends
  max_duration: 20.0        # s; no success by then: the demonstration fails and is skipped
  paces: [slowed, grasps, expert]  # tried in order until one succeeds: the hand at `speed` throughout; at the expert's pace
                            # through grasps (some experts time grasps to the fingers); at the expert's pace throughout
  camera: false             # store the first corner2 frame with each demonstration
