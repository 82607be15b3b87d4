"""The sim driver: 200 Hz streaming, tracking, the velocity limiter, refusals, the gripper."""

import numpy as np
import pytest

from drivers.errors import NotConnectedError, TrajectoryRejectedError
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.nextage import JOINT_BY_NAME, JOINT_NAMES
from planner.types import JointTrajectory
from twin.cell.joints import arm_q7
from twin.cell.poses import observe_pose, observe_pose_full
from twin.cell.run import move_to
from twin.sim.driver import SimDriver
from twin.sim.world import TwinWorld


@pytest.fixture()
def driver():
    world = TwinWorld([])
    world.set_robot_pose(observe_pose_full())
    with SimDriver(world) as drv:
        yield drv


def _move(drv, arm, delta):
    start = arm_q7(drv.read_joints(), arm)
    goal = start + np.asarray(delta)
    segment = plan_segment(start, goal, arm_limits(arm))
    return drv.execute(list(split_groups(segment, arm).values()))


def test_full_speed_ruckig_move_is_tracked_within_about_one_mrad(driver):
    report = _move(driver, "larm", [0.4, 0.3, -0.3, 0.2, 0.5, -0.4, 0.6])
    assert report.max_tracking_error < 2.5e-3  # rad (measured ~1.2-1.7 mrad at full speed)
    assert not report.velocity_limited
    assert np.allclose(report.t[1] - report.t[0], 0.005)  # streamed at the 200 Hz period
    assert report.duration == pytest.approx(report.planned_duration, abs=0.006)
    final = arm_q7(driver.read_joints(), "larm")
    assert np.abs(final - report.q_commanded[-1][[0, 3, 4, 5, 6, 7, 8]]).max() < 2.5e-3


def test_commands_stay_inside_real_velocity_limits(driver):
    report = _move(driver, "rarm", [0.0, -0.5, 0.4, 0.3, -0.4, -0.6, 0.5])
    vmax = np.array([JOINT_BY_NAME[n].velocity for n in JOINT_NAMES])
    v = np.abs(np.diff(report.q_commanded, axis=0)) / np.diff(report.t)[:, None]
    assert np.all(v <= vmax * (1 + 1e-6))


def test_trajectory_starting_away_from_the_measured_state_is_refused(driver):
    q = arm_q7(driver.read_joints(), "larm")[1:] + 0.02
    traj = JointTrajectory(group="larm", joint_names=tuple(f"LARM_JOINT{i}" for i in range(6)),
                           t=np.array([0.0, 1.0]), q=np.stack([q, q]))
    before = driver.read_joints().position
    with pytest.raises(TrajectoryRejectedError, match="starts .* away"):
        driver.execute([traj])
    assert np.array_equal(driver.read_joints().position, before)  # no motion


def test_too_fast_and_out_of_limit_trajectories_are_refused(driver):
    q0 = arm_q7(driver.read_joints(), "larm")[1:]
    names = tuple(f"LARM_JOINT{i}" for i in range(6))
    fast = JointTrajectory(group="larm", joint_names=names, t=np.array([0.0, 0.01]),
                           q=np.stack([q0, q0 + [0.5, 0, 0, 0, 0, 0]]))
    with pytest.raises(TrajectoryRejectedError, match="velocity"):
        driver.execute([fast])
    beyond = q0.copy()
    beyond[2] = 0.3  # LARM_JOINT2 upper limit is 0
    out = JointTrajectory(group="larm", joint_names=names, t=np.array([0.0, 5.0]),
                          q=np.stack([q0, beyond]))
    with pytest.raises(TrajectoryRejectedError, match="limits"):
        driver.execute([out])
    with pytest.raises(TrajectoryRejectedError, match="unknown group"):
        driver.execute([JointTrajectory(group="legs", joint_names=names, t=np.array([0.0]),
                                        q=q0[None])])


def test_gripper_reports_the_width_reached(driver):
    assert driver.gripper("larm", "open").width == pytest.approx(0.048, abs=1e-3)
    t0 = driver.read_joints().stamp
    closed = driver.gripper("larm", "close")
    assert closed.measured and closed.width < 0.001
    # the stroke's duration is the sim time it took (robot time a cycle counts)
    assert closed.duration == pytest.approx(driver.read_joints().stamp - t0, abs=1e-9)
    assert closed.duration > 0.05
    with pytest.raises(ValueError, match="larm|rarm"):
        driver.gripper("left", "open")


def test_commands_before_connect_raise():
    drv = SimDriver(TwinWorld([]))
    with pytest.raises(NotConnectedError):
        drv.read_joints()


def test_move_to_observe_pose_from_off(driver):
    world = TwinWorld([])  # starts at the "off" pose
    with SimDriver(world) as drv:
        move_to(drv, observe_pose_full())
        assert np.abs(arm_q7(drv.read_joints(), "larm") - observe_pose("larm")).max() < 3e-3


def test_the_wrist_noise_state_put_back_draws_the_same_noise_again(driver):
    """A replay (benchmarks/soak_replay.py) saves and restores the wrist sensor's noise."""
    state = driver.wrist_noise_state()
    snap = driver.world.snapshot()
    first = driver.measure_wrench("larm", 0.05).force
    driver.world.restore(snap)
    driver.set_wrist_noise_state(state)
    again = driver.measure_wrench("larm", 0.05).force
    assert np.array_equal(first, again)
    driver.world.restore(snap)
    other = driver.measure_wrench("larm", 0.05).force  # the generator moved on: new noise
    assert not np.array_equal(first, other)
    with pytest.raises(ValueError, match="wrist noise state"):
        driver.set_wrist_noise_state({"bit_generator": "nonsense"})
