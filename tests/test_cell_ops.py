"""``CellOps`` on the real driver path (the NEXTAGE driver on the loopback robot PC): what it
counts as robot time and how it meets a phase whose start is off the measured joints."""

import numpy as np
import pytest

from drivers.loopback.server import LoopbackFaults, LoopbackRosbridge
from drivers.nextage.driver import HandIOConfig, NextageConfig, NextageDriver
from twin.cell.cycle_config import CycleConfig
from twin.cell.judges import WidthJudge
from twin.cell.ops import CellOps, RobotTime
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
                      drop_pose("larm"))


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
