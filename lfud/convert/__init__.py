"""Conversion tools: bring recordings into lfud, and take segmented datasets out to other tools.

Three tools, each a module with its function and its console script's ``main``:

* :mod:`lfud.convert.recordings` (``lfud-convert``): plain joint-angle recordings (CSV or NPZ, one
  file per demonstration) of any robot with a description (``--robot``, default the PR2) plus a YAML of
  object poses -> a LeRobot dataset with the lfud schema; the recording and object-pose formats are
  documented there.
* :mod:`lfud.convert.export` (``lfud-export-skills``): a segmented dataset -> one LeRobot dataset per
  skill, one episode per segment, for training a per-skill policy elsewhere.
* :mod:`lfud.convert.labels` (``lfud-label-dataset``): a segmented dataset -> a copy carrying the labels
  as a per-frame ``skill_index`` feature and as lerobot 0.6 ``subtask`` language rows.

The segmentation labels the last two read are ``lfud-learn``'s ``segmentation.npz``
(:mod:`lfud.segmentation_file`). None of the tools modifies its input, and none leaves partial output
behind (:mod:`lfud.convert.common` holds what they share; :mod:`lfud.convert.segmented` what the export
and labelling tools share).
"""
