"""Perception plugins (config group ``perception``): implementations of :class:`lfud.perception.Perception`.

* :mod:`.aruco` — :class:`~.aruco.ArucoPerception`: the task's tags (its tag table, ``tags=``) seen by the
  head RGB-D camera, poses refined on the depth image.
* :mod:`.ground_truth` — :class:`~.ground_truth.GroundTruthPerception`: the simulator's exact object poses.
"""
