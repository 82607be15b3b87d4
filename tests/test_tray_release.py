"""Releases into the output tray: the hand is lowered into the tray, then opens (plain and
verified picks), so a part is not dropped from high enough to bounce out."""

import dataclasses

import numpy as np
import pytest

from planner.motion.ik import top_down_grasp_pose
from planner.motion.kinematics import tcp_poses, world_from_waist
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.observer import CycleObserverBase
from twin.cell.ops import CellOps
from twin.cell.plain import PlainPicking
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.run import move_to
from twin.cell.twin_wiring import OracleJudge
from twin.cell.verified import VerifiedPicking
from twin.sim.collision import TRAY_FILL_ABOVE_RIM, CellCollisionChecker, with_filled_trays
from twin.sim.driver import SimDriver
from twin.sim.fixtures import isolated_part
from twin.sim.pile import settle
from twin.sim.world import TwinWorld

ARM = "larm"


def _world_tcp(q7: np.ndarray) -> np.ndarray:
    """(N, 4, 4) world TCP poses of (N, 7) configurations."""
    return np.array([world_from_waist(p) for p in tcp_poses(ARM, q7)])


@pytest.fixture(scope="module")
def cell():
    world = TwinWorld([])
    cfg = CycleConfig(method="graspability", staging=staging_config(ARM))
    ops = CellOps(SimDriver(world), OracleJudge(world), cfg, observe_pose(ARM), drop_pose(ARM))
    return world, ops


def test_a_plain_pick_lowers_into_the_tray_before_it_opens(cell):
    world, ops = cell
    tray = ops.cfg.layout.trays[ARM]
    grasp = top_down_grasp_pose(np.array([0.53, 0.06, tray.floor_z + 0.03]), 0.3)
    q_home = observe_pose(ARM)
    pick = ops.into_tray(ops.plan_bin_pick(q_home, grasp, ops.drop), q_home)
    assert tuple(pick.phases) == ("approach", "descend", "lift", "raise", "transfer",
                                  "retreat")  # (no rise by default: release_rise 0)
    assert CellCollisionChecker(world).check(pick) is None  # the tray's walls, the table
    tcp = _world_tcp(pick.phases["transfer"].q)
    end = tcp[-1, :3, 3]
    np.testing.assert_allclose(end[:2], tray.center_xy, atol=2e-3)
    assert end[2] == pytest.approx(tray.floor_z + ops.cfg.tray_release_height, abs=2e-3)
    # the last 0.15 m are a straight vertical line: the transfer ended at the drop pose, clear
    # of the walls, and the lowering goes straight down from there
    lowering = tcp[tcp[:, 2, 3] < ops.drop[2, 3] - 1e-3, :3, 3]
    assert ops.drop[2, 3] - end[2] == pytest.approx(ops.tray_lowering(ops.drop), abs=1e-4)
    assert np.abs(lowering[:, :2] - end[:2]).max() < 2e-3
    np.testing.assert_allclose(pick.phases["retreat"].q[-1], q_home, atol=1e-8)
    # the move home starts upwards: the open fingers leave the tray, not sweep through it
    home = _world_tcp(pick.phases["retreat"].q)[:, :3, 3]
    near = home[:, 2] < end[2] + 0.04
    assert np.all(home[near, 2] >= end[2] - 1e-3)
    assert np.abs(home[near, :2] - end[:2]).max() < 0.025
    risen = CellOps(ops.driver, ops.judge, dataclasses.replace(ops.cfg, release_rise=0.04),
                    ops.home, ops.drop)
    rise = _world_tcp(risen.into_tray(ops.plan_bin_pick(q_home, grasp, ops.drop),
                                      q_home).phases["rise"].q)[:, :3, 3]
    assert rise[-1, 2] - rise[0, 2] == pytest.approx(0.04, abs=1e-3)


def test_the_collision_check_keeps_the_hand_out_of_the_trays_contents(cell):
    """The check sees the tray filled to its rim: a release lowered to 3 cm over the tray
    floor would push the fingers into the parts already delivered, and is refused; the cycle's
    own release height (10 cm over the floor, 5.8 cm over the rim) passes."""
    world, ops = cell
    tray = ops.cfg.layout.trays[ARM]
    assert tray.floor_z + ops.cfg.tray_release_height > tray.rim_z + TRAY_FILL_ABOVE_RIM
    filled = with_filled_trays(world.layout).trays[ARM]
    assert filled.rim_z == pytest.approx(tray.rim_z + TRAY_FILL_ABOVE_RIM)
    assert filled.floor_z > tray.rim_z + TRAY_FILL_ABOVE_RIM - 2e-3  # a solid block
    assert TRAY_FILL_ABOVE_RIM >= 0
    assert world.layout.trays[ARM] == tray  # the live cell is untouched
    grasp = top_down_grasp_pose(np.array([0.53, 0.06, tray.floor_z + 0.03]), 0.3)
    q_home = observe_pose(ARM)
    deep = CellOps(ops.driver, ops.judge, dataclasses.replace(ops.cfg, tray_release_height=0.03,
                                                          tray_release_lowest=None),
                   ops.home, ops.drop)
    pick = deep.into_tray(deep.plan_bin_pick(q_home, grasp, ops.drop), q_home)
    problem = CellCollisionChecker(world).check(pick)
    assert problem is not None and "tray_left" in problem, problem


def test_no_lowering_below_the_release_height_and_bad_settings(cell):
    _, ops = cell
    low = ops.drop.copy()
    low[2, 3] = ops.cfg.layout.trays[ARM].floor_z + ops.cfg.tray_release_height - 0.02
    assert ops.tray_lowering(low) == 0.0
    with pytest.raises(ValueError, match="tray_release_height"):
        CycleConfig(tray_release_height=0.0)


class Releases(CycleObserverBase):
    """The TCP position where each release (open after a transfer) happened, world [m]."""

    def __init__(self):
        self.last_q = None
        self.at: list[np.ndarray] = []

    def on_executed(self, phase, planned, report):
        q = np.hstack([planned["torso"].q, planned[ARM].q])
        self.last_q = q[-1] if phase == "transfer" else None

    def on_gripper(self, arm, command, state):
        if command == "open" and self.last_q is not None:
            self.at.append(_world_tcp(self.last_q[None])[0, :3, 3])


@pytest.mark.slow
@pytest.mark.parametrize("verify", [False, True])
def test_an_isolated_part_is_released_low_in_the_tray_and_stays_there(verify):
    world = TwinWorld(["c", "s"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    log = Releases()
    with SimDriver(world) as drv:
        move_to(drv, observe_pose_full())
        cfg = CycleConfig(method="graspability", staging=staging_config(ARM))
        cycle = PickCycle(drv, OracleJudge(world), cfg, observe_pose(ARM), drop_pose(ARM),
                          strategy=VerifiedPicking() if verify else PlainPicking(),
                          motion_check=CellCollisionChecker(world).check, observers=(log,))
        r = cycle.run_once(0)
    assert r.outcome == "success" and r.delivered == 1, r
    assert world.parts_in_tray(ARM)[0]
    tray = world.layout.trays[ARM]
    # (a verified pick first lays the part on the staging spot, away from the tray)
    in_tray = [p for p in log.at if np.abs(p[:2] - tray.center_xy).max() < 0.01]
    assert len(in_tray) == 1, log.at
    # the shipped cell opens at the fixed height (the release over the tray's contents is off)
    assert cfg.tray_release_lowest is None
    assert in_tray[0][2] == pytest.approx(tray.floor_z + cfg.tray_release_height, abs=3e-3)


def test_the_collision_check_opens_the_fingers_where_the_hand_is_open(cell):
    """A grasp on the table 12 mm beside the tray's outer wall, closing across it: the open
    hand's finger comes down inside the tray (a staging clearing pick that did so blocked the
    arm, a tracking fault). The checker opens the fingers for the phases the hand is open in
    (the descent), so it refuses it; the same motion with the fingers closed (as a loaded lift)
    passes."""
    from planner.motion.pick import PickPlan, plan_pick
    from planner.motion.trajectory import arm_limits

    world, ops = cell
    tray = ops.cfg.layout.trays[ARM]
    x_wall = tray.center_xy[0] + tray.inner_half[0] + tray.wall_thickness
    grasp = top_down_grasp_pose(np.array([x_wall + 0.012, tray.center_xy[1],
                                          ops.cfg.layout.table.top_z + 0.002]), 0.0)
    pick = plan_pick(ARM, observe_pose(ARM), grasp, ops.drop, arm_limits(ARM))
    checker = CellCollisionChecker(world)
    problem = checker.check(PickPlan(arm=ARM, phases={"descend": pick.phases["descend"]},
                                     ik={}))
    assert problem is not None and "descend" in problem and "tray_left" in problem, problem
    closed = PickPlan(arm=ARM, phases={"lift": pick.phases["descend"]}, ik={})
    assert checker.check(closed) is None
