"""Grasp perception: depth image in, ranked grasps out (entanglement map + graspability)."""
