"""Where parts go back into the bin: the emptiest cells first, and one the hand reaches."""

import numpy as np

from planner.errors import UnreachableError
from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.verify.free_spot import free_spots
from twin.cell.cycle_config import CycleConfig
from twin.cell.joints import arm_q7
from twin.cell.ops import CellOps
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.run import move_to
from twin.cell.twin_wiring import OracleJudge
from twin.cell.verified import VerifiedCycle
from twin.sim.driver import SimDriver
from twin.sim.fixtures import isolated_part
from twin.sim.world import TwinWorld


def test_the_cells_come_emptiest_first_and_a_part_raises_its_cell():
    world = TwinWorld(["s"])
    bin_ = world.layout.bin
    isolated_part(world, 0, xy=(bin_.center_xy[0], bin_.center_xy[1]))
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        frame = driver.capture()
    spots = free_spots(frame, bin_.center_xy, bin_.inner_half)
    assert spots.shape[1] == 3 and len(spots) > 20
    assert np.all(np.diff(spots[:, 2]) >= 0)  # the lowest top first
    assert np.all(np.abs(spots[:, :2] - bin_.center_xy) <= np.asarray(bin_.inner_half) - 0.06)
    under = np.argmin(np.linalg.norm(spots[:, :2] - bin_.center_xy, axis=1))
    assert spots[under, 2] > spots[0, 2] + 0.005  # the part's cell stands out of the floor


def test_a_clearing_release_goes_to_the_emptiest_spot_the_hand_reaches():
    """With the torso held straight (both arms at work) the right hand does not reach the
    bin's far left; a clearing pick there found no plan and had to wait for the torso (a
    two-arm run then stopped: the staging spot could not be cleared). The release goes to
    the emptiest spot in reach instead."""
    world = TwinWorld([])
    cfg = CycleConfig(method="graspability", arm="rarm", staging=staging_config("rarm"),
                      use_torso=False)
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        ops = CellOps(driver, OracleJudge(world), cfg, observe_pose("rarm"), drop_pose("rarm"))
        cycle = VerifiedCycle(ops)
        q = arm_q7(driver.read_joints(), "rarm")
        far, near = np.array([0.66, 0.26, 0.93]), np.array([0.45, -0.05, 0.93])
        up = np.array([0.0, 0.0, cycle.recovery.return_clearance])
        for spot, reached in ((far, False), (near, True)):
            try:
                solve_grasp_ik("rarm", top_down_grasp_pose(spot + up, 0.0), q, False)
                assert reached
            except UnreachableError:
                assert not reached
        spot, drop = cycle._return_spot(np.array([far, near]))
        np.testing.assert_allclose(spot, near)
        np.testing.assert_allclose(drop[:3, 3], near + up)
        spot, _ = cycle._return_spot(np.array([far]))  # none in reach: the emptiest
        np.testing.assert_allclose(spot, far)
