"""The MuJoCo digital twin of the NEXTAGE bin-picking cell: world, pick cycle, telemetry, CLI."""

import os

# Headless by default: MuJoCo and dm_control read MUJOCO_GL at import time, and this machine
# class has no display. A user with a screen can still export MUJOCO_GL=glfw before running.
os.environ.setdefault("MUJOCO_GL", "egl")
