"""Robot backends (config group ``robot``): implementations of :class:`lfud.robot.RobotBackend`.

* :mod:`.mujoco_backend` — :class:`~.mujoco_backend.MujocoBackend`, the MuJoCo PR2 whiteboard-survey
  simulation (scene in :mod:`lfud.plugins.tasks.whiteboard_survey.scene`).

Nothing is imported here, so importing the package does not import mujoco (which must see
``MUJOCO_GL`` first).
"""
