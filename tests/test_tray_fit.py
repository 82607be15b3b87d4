"""How the hand turns over the output tray (planner.verify.tray_fit)."""

import math

import numpy as np
import pytest

from planner.motion.ik import top_down_grasp_pose
from planner.verify.tray_fit import centred_release_xy, long_side_yaw


def test_the_closing_direction_goes_along_the_longer_side():
    assert long_side_yaw((0.065, 0.08)) == pytest.approx(math.pi / 2)  # the shipped trays
    assert long_side_yaw((0.08, 0.065)) == 0.0
    assert long_side_yaw((0.07, 0.07)) == 0.0


def test_a_centred_release_moves_the_fingers_back_by_the_lever_arm():
    pose = top_down_grasp_pose([0.31, 0.42, 1.17], math.pi / 2)  # closing along world y
    # a load 3 cm along the closing direction (tcp x = world y here): fingers 3 cm back
    assert np.allclose(centred_release_xy(pose, [0.03, 0.0, 0.0], 0.04), [0.31, 0.39])
    # 3 cm across the fingers (tcp y = world x at this yaw)
    assert np.allclose(centred_release_xy(pose, [0.0, 0.03, 0.0], 0.04), [0.28, 0.42])
    # a longer offset is cut to the largest move, in its own direction
    moved = centred_release_xy(pose, [0.06, 0.08, 0.0], 0.04)
    assert np.isclose(np.linalg.norm(moved - [0.31, 0.42]), 0.04)
    assert np.allclose(centred_release_xy(pose, [0.0, 0.0, 0.0], 0.04), [0.31, 0.42])
