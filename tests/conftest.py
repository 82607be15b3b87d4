"""Test setup: headless rendering and explicit rerun recording, before anything imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must be set before mujoco/dm_control are imported
# RERUN=off would silently disable file recordings (docs/twin-physics.md §11)
os.environ["RERUN"] = "on"
