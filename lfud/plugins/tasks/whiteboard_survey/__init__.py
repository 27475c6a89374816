"""The PR2 whiteboard survey of Niekum (2013), the default task (``task=whiteboard_survey``).

* :mod:`.task` — configurations, tags, the success check and the plugin :class:`WhiteboardSurvey`;
* :mod:`.scene` — the MuJoCo scene (PR2, table, board, tags, marker) the ``robot=mujoco`` backend simulates;
* :mod:`.demonstrator` — the scripted demonstrator with human-like variability;
* :mod:`.sensing` — the Kinect-like noise of the simulated head camera.

Importing the package imports neither mujoco nor OpenCV (the scene and demonstrator are imported when used).
"""

from lfud.plugins.tasks.whiteboard_survey.task import WhiteboardSurvey

__all__ = ["WhiteboardSurvey"]
