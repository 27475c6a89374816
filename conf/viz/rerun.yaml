# Visual debugging with rerun (lfud.viz.RerunVisualizer): a recording of the run's data
# (demonstration series and segments by skill, 3-D paths and frames, camera images, sampler
# traces, plans and replays). Open it with `rerun <file>`; spawn: true streams to a live viewer.
# RERUN=off in the environment turns it off.
_target_: lfud.viz.RerunVisualizer
path: ${hydra:runtime.output_dir}/lfud.rrd
spawn: false
overwrite: ${oc.select:overwrite,false}   # the app's overwrite= (an earlier run's lfud.rrd); only an .rrd is replaced
application_id: lfud
recording_id: null
