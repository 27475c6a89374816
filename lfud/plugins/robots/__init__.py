"""Robot backends (config group ``robot``): implementations of :class:`lfud.robot.RobotBackend`.

* :mod:`.mujoco_backend` — :class:`~.mujoco_backend.MujocoBackend`, the MuJoCo PR2 simulation of the
  whiteboard survey (built with ``task=`` a :class:`lfud.plugins.tasks.whiteboard_survey.WhiteboardSurvey`;
  scene in :mod:`lfud.plugins.tasks.whiteboard_survey.scene`).
* :mod:`.metaworld_backend` — :class:`~.metaworld_backend.MetaWorldBackend`, MetaWorld's Sawyer in any v3
  task (built with ``task=`` a :class:`lfud.plugins.tasks.metaworld.MetaWorldTask`; end-effector control).
* ``descriptions/`` — the robots as data (:class:`lfud.robot.RobotDescription`, one YAML file each).

Nothing is imported here, so importing the package does not import mujoco (which must see
``MUJOCO_GL`` first).
"""
