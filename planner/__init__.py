"""Pure planning core: depth image in, ranked grasps and joint trajectories out.

This package must not import MuJoCo or rerun (tests/test_layering.py::
test_planner_imports_no_simulator_or_viewer checks it), so the same code runs against the twin
and against a real camera.
"""
