# The embedded default: seven demonstrations of the whiteboard-survey task (Niekum 2013),
# recorded in simulation by `lfud-record` and shipped in datasets/whiteboard_survey.
_target_: lfud.plugins.datasets.lerobot_dataset.LeRobotDemonstrations
root: ${lfud_path:datasets/whiteboard_survey}
episodes: null
