"""Perception plugins (config group ``perception``): implementations of :class:`lfud.perception.Perception`.

* :mod:`.ground_truth` — :class:`~.ground_truth.GroundTruthPerception`: the simulator's exact tag poses.
"""
