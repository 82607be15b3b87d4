"""One contract for every driver: the twin's SimDriver and the real NEXTAGE driver on the
loopback robot PC (rosbridge protocol) pass the same assertions."""

import json

import numpy as np
import pytest

from drivers.base import CellDriver, ExecutionReport, GripperState, JointState
from drivers.errors import NotConnectedError, TrajectoryRejectedError
from drivers.file_camera import FileCamera
from drivers.loopback.server import LoopbackFaults, LoopbackRosbridge, off_pose
from drivers.nextage.driver import HandIOConfig, NextageConfig, NextageDriver
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.nextage import GROUPS, JOINT_BY_NAME, JOINT_NAMES
from planner.types import DepthFrame, JointTrajectory
from twin.cell.joints import arm_q7
from twin.sim.driver import SimDriver
from twin.sim.world import TwinWorld

ARM = "larm"
SPEED = 0.25  # the real driver's default speed scale; the sim accepts it too


@pytest.fixture(scope="module")
def world():
    return TwinWorld([])


@pytest.fixture(scope="module")
def server():
    with LoopbackRosbridge() as srv:
        yield srv


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    folder = tmp_path_factory.mktemp("frames")
    for i in range(3):
        np.save(folder / f"f{i}.npy", np.full((48, 64), 1.0 + 0.01 * i, np.float32))
        (folder / f"f{i}.json").write_text(json.dumps({"fx": 60.0, "fy": 60.0, "cx": 31.5,
                                                       "cy": 23.5}))
    return folder


@pytest.fixture(params=["sim", "nextage"])
def driver(request, world, server, frames):
    if request.param == "sim":
        world.set_robot_pose(off_pose())
        drv = SimDriver(world)
    else:
        with server._lock:
            server.robot.q[:] = off_pose()
            server.robot.motions.clear()
        server.faults = LoopbackFaults()
        # generous deadlines: the contract is the point here, the watchdog, the ack timeout
        # and the overrun limit are tested in test_nextage_faults.py (busy CI: issue 23.16)
        cfg = NextageConfig(host="127.0.0.1", port=server.port, first_state_timeout=10.0,
                            goal_accept_timeout=10.0, state_max_age=5.0, overrun_margin=10.0,
                            hand=HandIOConfig(settle=0.01))
        drv = NextageDriver(cfg, camera=FileCamera(frames, loop=True))
    yield drv
    drv.disconnect()


def small_move(state: JointState, delta: float = 0.01) -> list[JointTrajectory]:
    """A short ruckig move of the torso + left arm, at the real speed scale."""
    q7 = arm_q7(state, ARM)
    seg = plan_segment(q7, q7 + np.r_[0.0, delta, delta, 0.0, 0.0, delta, 0.0],
                       arm_limits(ARM), speed_scale=SPEED)
    return list(split_groups(seg, ARM).values())


def test_satisfies_the_protocol_and_names_joints_in_table_order(driver):
    assert isinstance(driver, CellDriver)
    assert driver.joint_names == JOINT_NAMES


def test_commands_before_connect_raise_not_connected(driver):
    with pytest.raises(NotConnectedError):
        driver.read_joints()
    with pytest.raises(NotConnectedError):
        driver.gripper(ARM, "open")
    with pytest.raises(NotConnectedError):
        driver.capture()


def test_connect_and_disconnect_are_idempotent(driver):
    driver.disconnect()  # before connect: no-op
    driver.connect()
    driver.connect()
    first = driver.read_joints()
    driver.disconnect()
    driver.disconnect()
    with pytest.raises(NotConnectedError):
        driver.read_joints()
    driver.connect()
    assert np.allclose(driver.read_joints().position, first.position, atol=1e-6)


def test_joint_state_is_radians_in_joint_names_order(driver):
    with driver:
        state = driver.read_joints()
    assert state.position.shape == state.velocity.shape == (15,)
    assert state.position.dtype == np.float64 and np.all(np.isfinite(state.position))
    # Both cells start at the NEXTAGE "off" pose: any reordering or a degree would show.
    assert np.allclose(state.position, off_pose(), atol=1e-3)
    assert state.position[JOINT_NAMES.index("LARM_JOINT2")] == pytest.approx(-2.618, abs=1e-3)
    for name, q in zip(JOINT_NAMES, state.position, strict=True):
        assert JOINT_BY_NAME[name].lower - 1e-3 <= q <= JOINT_BY_NAME[name].upper + 1e-3


def test_executes_a_small_ruckig_trajectory_on_torso_and_arm(driver):
    with driver:
        trajs = small_move(driver.read_joints())
        report = driver.execute(trajs)
        after = driver.read_joints()
    assert isinstance(report, ExecutionReport)
    assert report.groups == ("torso", ARM)
    assert report.planned_duration == pytest.approx(trajs[0].duration)
    assert 0.9 * report.planned_duration <= report.duration <= 1.1 * report.planned_duration + 0.5
    assert report.q_measured.shape[1] == report.q_commanded.shape[1] == 15
    assert np.all(np.diff(report.t) >= 0) and report.max_tracking_error < 0.01
    target = np.r_[trajs[0].q[-1], trajs[1].q[-1]]
    assert np.allclose(arm_q7(after, ARM), target, atol=5e-3)


def test_refuses_a_start_two_centiradians_off_without_moving(driver):
    with driver:
        before = driver.read_joints().position
        trajs = small_move(driver.read_joints())
        q = trajs[1].q.copy()
        q[:, 1] += 0.02  # LARM_JOINT1 starts 0.02 rad away from the measured state
        shifted = JointTrajectory(group=ARM, joint_names=GROUPS[ARM], t=trajs[1].t, q=q)
        with pytest.raises(TrajectoryRejectedError, match="starts"):
            driver.execute([trajs[0], shifted])
        assert np.allclose(driver.read_joints().position, before, atol=1e-6)


def test_refuses_out_of_limit_positions_without_moving(driver):
    with driver:
        state = driver.read_joints()
        before = state.position
        q0 = state.position[[JOINT_NAMES.index(n) for n in GROUPS[ARM]]]
        q1 = q0.copy()
        q1[0] = JOINT_BY_NAME["LARM_JOINT0"].upper + 0.05
        t = np.array([0.0, 10.0])  # slow: only the position limit is violated
        bad = JointTrajectory(group=ARM, joint_names=GROUPS[ARM], t=t, q=np.vstack([q0, q1]))
        with pytest.raises(TrajectoryRejectedError, match="limits"):
            driver.execute([bad])
        assert np.allclose(driver.read_joints().position, before, atol=1e-6)


def test_refuses_unknown_groups(driver):
    with driver:
        state = driver.read_joints()
        q0 = state.position[[JOINT_NAMES.index(n) for n in GROUPS[ARM]]]
        # an unknown group name, ill-typed on purpose: the driver must refuse it at run time
        bad = JointTrajectory(group="left_arm", joint_names=GROUPS[ARM],  # type: ignore[arg-type]
                              t=np.array([0.0, 1.0]), q=np.vstack([q0, q0]))
        with pytest.raises(TrajectoryRejectedError, match="group"):
            driver.execute([bad])


def test_gripper_open_and_close_report_both_arms(driver):
    with driver:
        for arm in ("larm", "rarm"):
            opened = driver.gripper(arm, "open")
            closed = driver.gripper(arm, "close")
            for state, command in ((opened, "open"), (closed, "close")):
                assert isinstance(state, GripperState)
                assert (state.arm, state.command) == (arm, command)
                assert isinstance(state.measured, bool) and 0.0 <= state.width <= 0.05
                # the stroke's duration [s]: sim time, or the real command's wall time (at
                # least the configured settle wait)
                assert np.isfinite(state.duration) and state.duration > 0
                if isinstance(driver, NextageDriver):
                    assert state.duration >= driver.config.hand.settle
            assert opened.width == pytest.approx(0.048, abs=2e-3)  # metres, not mm
            assert closed.width < opened.width
        with pytest.raises(ValueError):  # "left" is not an ArmName: ill-typed on purpose
            driver.gripper("left", "open")  # type: ignore[arg-type]


def test_stop_holds_and_the_driver_stays_usable(driver):
    with driver:
        before = driver.read_joints().position
        driver.stop()
        driver.stop()
        assert np.allclose(driver.read_joints().position, before, atol=1e-3)
        driver.execute(small_move(driver.read_joints()))


def test_capture_returns_a_sensor_like_frame(driver):
    with driver:
        a, b = driver.capture(), driver.capture()
    assert isinstance(a, DepthFrame)
    assert a.depth.dtype == np.float32 and a.depth.ndim == 2 and a.depth.flags.owndata
    assert a.intrinsics is not None and a.depth.shape == (a.intrinsics.height, a.intrinsics.width)
    assert b.frame_id > a.frame_id and b.stamp >= a.stamp
    assert np.all(a.depth >= 0) and not np.shares_memory(a.depth, b.depth)
