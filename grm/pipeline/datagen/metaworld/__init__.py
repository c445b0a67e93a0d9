"""Metaworld expert, partial and failed rollouts written as LeRobot v3.0 datasets."""

import os

# Headless rendering: MuJoCo picks its OpenGL backend when it is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")
