"""``CellOps`` on the real driver path (the NEXTAGE driver on the loopback robot PC) and the
twin's: what it counts as robot time and how it meets a phase whose start is off the measured
joints."""

import numpy as np
import pytest
from heard import Heard

from drivers.errors import TrajectoryRejectedError
from drivers.loopback.server import LoopbackFaults, LoopbackRosbridge
from drivers.nextage.driver import HandIOConfig, NextageConfig, NextageDriver
from planner.errors import PlanningError
from planner.motion.pick import PickPlan
from planner.motion.trajectory import arm_limits, plan_segment, rebase
from twin.cell.cycle_config import CycleConfig
from twin.cell.joints import arm_q7
from twin.cell.judges import WidthJudge
from twin.cell.ops import (
    MAX_SETTLE_GAP,
    MAX_SETTLES,
    NO_SETTLE_RUN_GAP,
    SETTLE_GAP,
    CellOps,
    RobotTime,
    start_step,
)
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full

SETTLE = 0.02  # s, the hand's settle wait in these tests


@pytest.fixture(scope="module")
def server():
    with LoopbackRosbridge(observe_pose_full(), time_scale=20.0) as srv:
        yield srv


@pytest.fixture
def ops(server):
    with server._lock:
        server.robot.q[:] = observe_pose_full()
        server.robot.motions.clear()
    server.faults = LoopbackFaults()
    cfg = NextageConfig(host="127.0.0.1", port=server.port, first_state_timeout=10.0,
                        goal_accept_timeout=10.0, state_max_age=5.0, overrun_margin=10.0,
                        hand=HandIOConfig(settle=SETTLE))
    with NextageDriver(cfg) as driver:
        yield CellOps(driver, WidthJudge(), CycleConfig(speed_scale=0.25), observe_pose("larm"),
                      drop_pose("larm"), observers=(Heard(),))


def test_gripper_strokes_count_as_robot_time(ops):
    clock = RobotTime()
    opened = ops.gripper("open", clock)
    closed = ops.gripper("close", clock)
    # the real driver measures each command's wall time: the valve write and the settle wait
    assert opened.duration >= SETTLE and closed.duration >= SETTLE
    assert clock.s == pytest.approx(opened.duration + closed.duration, abs=1e-12)
    home = RobotTime()
    home.add(ops.go_home())  # opens the hand, then moves (here: nowhere) to the observe pose
    assert home.s >= SETTLE
    assert np.isfinite(home.s)


def test_the_start_gap_rule():
    """Within SETTLE_GAP run; settle at most MAX_SETTLES times, then re-plan; the lift is
    never settled (the closed hand holds the part in the pile); MAX_SETTLE_GAP is a fault."""
    assert start_step(0.0, 0, may_settle=True) == "run"
    assert start_step(SETTLE_GAP, 0, may_settle=True) == "run"
    assert start_step(0.006, 0, may_settle=True) == "settle"
    assert start_step(NO_SETTLE_RUN_GAP, 0, may_settle=False) == "run"  # the driver takes it
    assert [start_step(0.012, k, may_settle=True) for k in range(MAX_SETTLES + 1)] == \
        ["settle"] * MAX_SETTLES + ["replan"]
    assert start_step(0.016, 0, may_settle=False) == "replan"
    assert start_step(MAX_SETTLE_GAP, 0, may_settle=True) == "fault"
    assert start_step(float("nan"), 0, may_settle=True) == "fault"


def test_rebase_starts_at_the_measured_joints_and_ends_as_planned():
    limits = arm_limits("larm")
    q0 = observe_pose("larm")
    seg = plan_segment(q0, q0 + 0.2, limits, speed_scale=0.25)
    measured = q0 + np.r_[0.0, 0.014, -0.011, 0.0, 0.0, 0.0, 0.0]
    moved = rebase(seg, measured, limits, 0.25)
    np.testing.assert_allclose(moved.q[0], measured, atol=1e-12)
    np.testing.assert_allclose(moved.q[-1], seg.q[-1], atol=1e-12)
    assert np.abs(moved.qd[[0, -1]]).max() < 1e-12 and np.abs(moved.qdd[[0, -1]]).max() < 1e-9
    assert np.abs(moved.q - seg.q).max() <= 0.014 + 1e-12  # never farther than the gap
    assert np.all(np.abs(np.diff(moved.q, axis=0)) / np.diff(moved.t)[:, None]
                  <= limits.velocity * 0.25)
    with pytest.raises(PlanningError, match="faster"):  # a big offset in a short segment
        rebase(plan_segment(q0, q0 + 0.001, limits), q0 + 0.3, limits, 0.25)


def _offset_phase(ops, phase: str, delta: float) -> tuple[PickPlan, np.ndarray]:
    """A one-phase plan whose start is ``delta`` [rad] off the measured LARM_JOINT1."""
    q_now = arm_q7(ops.driver.read_joints(), "larm")
    start = q_now + np.r_[0.0, 0.0, delta, 0.0, 0.0, 0.0, 0.0]
    end = start + np.r_[0.0, 0.05, 0.0, 0.05, 0.0, 0.0, 0.0]
    seg = plan_segment(start, end, ops.limits, speed_scale=0.25)
    return PickPlan(arm="larm", phases={phase: seg}, ik={}), end


@pytest.mark.parametrize("phase", ["lift", "transfer"])
def test_a_start_12_mrad_off_runs_instead_of_faulting(ops, server, phase):
    """The driver refuses a start 10 mrad off; the cycle settles (not before the lift) and
    re-measures, or re-plans the phase from the measured joints, and the phase runs."""
    pick, end = _offset_phase(ops, phase, 0.012)
    with pytest.raises(TrajectoryRejectedError, match="away from the measured state"):
        ops.driver.execute(list(pick.trajectories(phase).values()))  # as planned: refused
    steps = ops.observers[0]
    robot_s = ops.execute(pick, phase)
    assert robot_s > 0
    q = arm_q7(ops.driver.read_joints(), "larm")
    assert np.abs(q - end).max() < 2e-3  # it ended where the phase was planned to end
    if phase == "lift":  # never settled: re-planned from where the hand was held
        assert steps.phases == ["lift"] and "re-planned" in steps.events[-1]
    else:  # settled once, measured again, then the phase as planned
        assert steps.phases == ["settle", "transfer"] and not steps.events


def test_a_start_beyond_max_settle_gap_is_a_typed_fault_and_sends_nothing(ops, server):
    pick, _ = _offset_phase(ops, "lift", MAX_SETTLE_GAP + 0.01)
    goals = len(server.goals)
    with pytest.raises(TrajectoryRejectedError, match="off the measured joints"):
        ops.execute(pick, "lift")
    assert len(server.goals) == goals


def test_the_twin_runs_a_lift_started_off_the_measured_joints_with_the_motion_check():
    """The same rule on the twin's driver, the re-planned lift checked against the cell."""
    from twin.cell.twin_wiring import OracleJudge
    from twin.sim.collision import CellCollisionChecker
    from twin.sim.driver import SimDriver
    from twin.sim.world import TwinWorld

    world = TwinWorld([])
    world.set_robot_pose(observe_pose_full())
    world.step(10)
    steps = Heard()
    with SimDriver(world) as driver:
        ops = CellOps(driver, OracleJudge(world), CycleConfig(), observe_pose("larm"),
                      drop_pose("larm"), motion_check=CellCollisionChecker(world).check,
                      observers=(steps,))
        pick, end = _offset_phase(ops, "lift", 0.014)
        assert ops.execute(pick, "lift") > 0
        assert np.abs(arm_q7(driver.read_joints(), "larm") - end).max() < 3e-3
    assert steps.phases == ["lift"] and "re-planned" in steps.events[-1]
