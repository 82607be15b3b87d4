"""Start-of-run cell check (issue 23.3): the bin rim and the table, seen through the
intrinsics and the hand-eye pose, must land where the cell layout says."""

import dataclasses

import numpy as np
import pytest

from planner.layout import default_cell_layout
from planner.verify.cell_check import CellGeometry, check_cell
from twin.cell.poses import observe_pose_full
from twin.cell.start_check import cell_geometry
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.pile import PileConfig, new_pile


@pytest.fixture(scope="module")
def frame():
    world, _ = new_pile(PileConfig(kind="c", count=6, seed=1))
    world.set_robot_pose(observe_pose_full())
    with SimDepthCamera(world, CameraConfig()) as cam:
        return cam.capture()


def check(frame, **changes):
    k = dataclasses.replace(frame.intrinsics, **changes)
    return check_cell(frame.depth, k, frame.world_T_cam, cell_geometry(default_cell_layout()))


def test_the_true_calibration_passes(frame):
    verdict = check(frame)
    assert verdict.ok and verdict.reason == ""
    assert abs(verdict.table_error) < 1e-3 and verdict.rim_error < 3e-3


def test_wrong_focal_lengths_are_refused_naming_the_intrinsics(frame):
    verdict = check(frame, fx=900.0, fy=900.0)  # the emulator run's wrong camera_info
    assert not verdict.ok and verdict.rim_error > 0.05
    assert "bin rim is seen" in verdict.reason and "fx 900.0, fy 900.0" in verdict.reason
    assert "hand-eye pose" in verdict.reason


def test_a_shifted_principal_point_is_refused(frame):
    verdict = check(frame, cx=frame.intrinsics.cx + 60)
    assert not verdict.ok and 0.03 < verdict.rim_error < 0.07


def test_a_hand_eye_pose_two_centimetres_high_is_refused_at_the_table(frame):
    pose = frame.world_T_cam.copy()
    pose[2, 3] += 0.02
    verdict = check_cell(frame.depth, frame.intrinsics, pose, cell_geometry(default_cell_layout()))
    assert not verdict.ok and verdict.table_error == pytest.approx(0.02, abs=2e-3)
    assert "table top is seen at z 0.931 m" in verdict.reason


def test_nothing_seen_is_not_a_pass(frame):
    verdict = check_cell(np.zeros_like(frame.depth), frame.intrinsics, frame.world_T_cam,
                         cell_geometry(default_cell_layout()))
    assert not verdict.ok and "not seen" in verdict.reason


def test_another_cell_is_compared_with_its_own_layout(frame):
    moved = dataclasses.replace(cell_geometry(default_cell_layout()), bin_center_xy=(0.55, 0.06))
    assert isinstance(moved, CellGeometry)
    verdict = check_cell(frame.depth, frame.intrinsics, frame.world_T_cam, moved)
    assert not verdict.ok and verdict.rim_error == pytest.approx(0.02, abs=3e-3)
