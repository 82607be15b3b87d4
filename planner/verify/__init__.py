"""Camera-based pick verification: count parts laid on a flat staging surface.

Pure planner-side modules (numpy, OpenCV, the planner's kinematics): no MuJoCo, no twin.
"""
