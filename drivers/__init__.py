"""One driver interface for the robot, its grippers and its depth camera (sim and real)."""
