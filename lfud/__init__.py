"""lfud: learning multi-step tasks from unsegmented demonstrations.

Importing lfud sets one thing and imports nothing heavy: headless MuJoCo rendering by default. MuJoCo
reads ``MUJOCO_GL`` once, when it is first imported, and every path by which lfud imports it
(:mod:`lfud.plugins.tasks.whiteboard_survey.scene`, :mod:`~lfud.plugins.robots.mujoco_backend`,
:mod:`lfud.plugins.tasks.whiteboard_survey.demonstrator`, and pytorch_kinematics under :mod:`lfud.kinematics`) comes through this
package first. ``setdefault``: a ``MUJOCO_GL`` the user set (``osmesa``, ``glfw``) wins. A program that
imports mujoco itself before lfud must set it first.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
