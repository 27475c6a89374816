"""The names of the files lfud's apps write into a run folder (Hydra's output directory), spelled once.

``lfud-learn`` writes :data:`LEARN_JSON`, :data:`SEGMENTATION_NPZ`, :data:`LIBRARY_DIR` and
:data:`RUN_MANIFEST`; ``lfud-run`` adds :data:`METRICS_JSON` and :data:`SUMMARY_TXT`;
``lfud-replay`` writes :data:`REPLAY_JSON`; ``lfud-viz`` :data:`RERUN_RECORDING`.
"""

LEARN_JSON = "learn.json"
SEGMENTATION_NPZ = "segmentation.npz"
LIBRARY_DIR = "library"
METRICS_JSON = "metrics.json"
SUMMARY_TXT = "summary.txt"
REPLAY_JSON = "replay.json"
RERUN_RECORDING = "lfud.rrd"
#: lfud's record of the run outputs it wrote in a run folder (:func:`lfud.files.write_manifest`): what
#: ``overwrite=true`` may replace there
RUN_MANIFEST = "lfud_run.json"
