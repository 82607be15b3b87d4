"""Fault handling of the real driver against the loopback robot PC (docs/real-robot.md §5).

Each test asserts the safe outcome: a typed error, a stop (cancel + hold) sent when the link
still works, a latched fault, and no further motion command until reset_fault().
"""

import json
import pickle
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from polling import wait_for

from drivers.errors import ConnectionFailedError, ExecutionFault, NotConnectedError
from drivers.loopback.server import LoopbackRosbridge
from drivers.nextage.driver import GripperFault, HandIOConfig, NextageConfig, NextageDriver
from drivers.nextage.rosbridge import RosbridgeClient, ServiceCallError
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from twin.cell.joints import arm_q7

ARM = "larm"
# Upper bounds on a wall-clock wait get this much room: a busy 2-core CI machine can leave a
# thread unscheduled for seconds (issue 23.16). The lower bounds, which say that a timeout did
# not fire early, stay exact: a wait never ends before its deadline, whatever the load.
SLOW = 5.0


# The deadlines under test, at the values the tests measure against; the other tests get
# generous ones, so that a busy machine's late joint state or late answer is not a false fault
# in a test about something else (issue 23.16).
DEADLINES = {"state_max_age": 0.5, "service_timeout": 0.3, "goal_accept_timeout": 0.5}
GENEROUS = {"state_max_age": 5.0, "service_timeout": 5.0, "goal_accept_timeout": 5.0}


def config(port: int, **kw) -> NextageConfig:
    """Real overrun limits (1.1 x + 0.5 s), generous other deadlines unless ``kw`` sets them."""
    base = {"host": "127.0.0.1", "port": port, "connect_timeout": 1.0,
            "first_state_timeout": 10.0, **GENEROUS, "speed_scale": 1.0,
            "hand": HandIOConfig(settle=0.01)}
    return NextageConfig(**{**base, **kw})


@pytest.fixture
def server():
    with LoopbackRosbridge() as srv:
        yield srv


@pytest.fixture
def driver(server):
    drv = NextageDriver(config(server.port))
    drv.connect()
    yield drv
    drv.disconnect()


@pytest.fixture
def strict_driver(server):
    """A driver with the short deadlines that the test measures (``DEADLINES``)."""
    drv = NextageDriver(config(server.port, **DEADLINES))
    drv.connect()
    yield drv
    drv.disconnect()


def move(driver, delta: float = 0.2):
    """A rest-to-rest torso + left-arm move (0.2 rad: 0.53 s at full speed)."""
    q7 = arm_q7(driver.read_joints(), ARM)
    seg = plan_segment(q7, q7 + np.r_[0.0, delta, delta, 0.0, 0.0, delta, 0.0],
                       arm_limits(ARM), speed_scale=driver.config.speed_scale)
    return list(split_groups(seg, ARM).values())


def assert_latched(driver, server) -> None:
    """No automatic resume: every motion command raises and nothing reaches the robot."""
    def motions():  # goals other than the stop's own hold goals
        return [g for g in server.goals if "-hold-" not in g["id"]]

    goals, dio = len(motions()), len(server.dio)
    assert driver.fault is not None
    with pytest.raises(ExecutionFault, match="latched"):
        driver.execute(move(driver))
    with pytest.raises(ExecutionFault, match="latched"):
        driver.gripper(ARM, "open")
    time.sleep(0.05)
    assert len(motions()) == goals and len(server.dio) == dio


def assert_stopped(server, since: float, groups=("larm", "torso")) -> None:
    """A cancel reached the robot after ``since`` and each moving group got a 1-point hold."""
    def holds():
        return [g for g in server.goals if "-hold-" in g["id"] and g["t"] >= since]

    assert wait_for(lambda: len(holds()) == len(groups))
    assert any(t >= since for t, _, _ in server.cancels)
    assert sorted(g["group"] for g in holds()) == sorted(groups)
    assert all(g["points"] == 1 for g in holds())


# ---- D1 connection refused ------------------------------------------------------------------
def test_d1_refused_connection_is_typed_and_leaves_nothing_behind():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    threads = set(threading.enumerate())
    drv = NextageDriver(config(port))
    t0 = time.monotonic()
    with pytest.raises(ConnectionFailedError, match="cannot reach rosbridge"):
        drv.connect()
    assert time.monotonic() - t0 < 1.0 + SLOW  # no retry loop past connect_timeout
    assert not drv.connected and drv.client is None
    with pytest.raises(NotConnectedError):
        drv.read_joints()
    assert set(threading.enumerate()) <= threads
    drv.disconnect()


def test_d1_bridge_without_robot_fails_connect_and_closes_the_socket(server):
    server.faults.joint_states = False
    drv = NextageDriver(config(server.port, first_state_timeout=0.3))
    with pytest.raises(ConnectionFailedError, match="/joint_states"):
        drv.connect()
    assert drv.client is None
    assert wait_for(lambda: not server._conns)  # it connected, then hung up
    assert server.connections == 1
    server.faults.joint_states = True  # the robot comes up: the same driver object connects
    drv.connect()
    assert drv.connected and drv.fault is None
    drv.disconnect()


# ---- D2 drop mid-trajectory ----------------------------------------------------------------
def test_d2_drop_mid_trajectory_faults_and_never_resumes(server, driver):
    server.faults.drop_after_goal = 0.15
    trajs = move(driver)
    t0 = time.monotonic()
    with pytest.raises(ExecutionFault, match="connection") as err:
        driver.execute(trajs)
    # seen as the drop itself, not later as stale states (0.5 s) or an overrun
    assert "stale" not in str(err.value) and "overrun" not in str(err.value)
    assert time.monotonic() - t0 < 0.15 + SLOW
    assert driver.stops and not driver.stops[-1].sent  # stop tried; the link is gone
    server.faults.drop_after_goal = None
    driver.connect()  # reconnecting is allowed, resuming is not
    assert driver.connected
    assert_latched(driver, server)
    driver.reset_fault()  # the explicit, human-facing path
    driver.execute(move(driver, 0.05))


# ---- D3 slow replies -----------------------------------------------------------------------
def test_d3_result_slower_than_the_deadline_stops_and_faults(server, driver):
    server.faults.result_delay = 5.0
    trajs = move(driver)
    t0 = time.monotonic()
    with pytest.raises(ExecutionFault, match="overrun"):
        driver.execute(trajs)
    assert_stopped(server, t0)
    assert_latched(driver, server)


def test_d3_slow_gripper_service_times_out_and_faults(server, strict_driver):
    driver = strict_driver
    server.faults.service_delay = 1.0
    t0 = time.monotonic()
    with pytest.raises(GripperFault, match="no response"):
        driver.gripper(ARM, "close")
    assert 0.3 <= time.monotonic() - t0 < 0.3 + SLOW  # the 1 s late answer was not awaited
    assert_latched(driver, server)


def test_d3_goal_never_acknowledged_is_a_fault(server, strict_driver):
    driver = strict_driver
    server.faults.ignore_goals = True
    t0 = time.monotonic()
    with pytest.raises(ExecutionFault, match="not acknowledged"):
        driver.execute(move(driver))
    assert 0.5 <= time.monotonic() - t0 < 0.5 + SLOW
    assert wait_for(lambda: any(t >= t0 for t, _, _ in server.cancels))
    assert_latched(driver, server)


# ---- D4 response ids -----------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["wrong_id", "wrong_service"])
def test_d4_mismatched_response_ids_are_rejected(server, strict_driver, mode):
    driver = strict_driver
    server.faults.service_mode = mode
    with pytest.raises(GripperFault, match="no response"):
        driver.gripper(ARM, "close")
    assert driver.client.stats.unmatched >= 1
    assert_latched(driver, server)


def test_d4_duplicate_response_is_rejected_and_the_first_one_used(server, driver):
    server.faults.service_mode = "duplicate"
    state = driver.gripper(ARM, "close")
    assert state.command == "close"
    assert wait_for(lambda: driver.client.stats.unmatched == 1)  # the duplicate arrives later
    assert driver.fault is None


def test_d4_out_of_order_responses_reach_their_own_callers(server):
    client = RosbridgeClient("127.0.0.1", server.port)
    client.connect()
    try:
        server.faults.service_delay = 0.3  # the DIO call answers last
        out = {}

        def slow() -> None:
            out["dio"] = client.call_service(HandIOConfig().service,
                                             {"dout": [0] * 4, "mask": [0] * 4}, 2.0)

        th = threading.Thread(target=slow)
        th.start()
        time.sleep(0.05)
        with pytest.raises(ServiceCallError, match="does not exist"):
            client.call_service("/no/such/service", {}, 2.0)  # answered first
        th.join()
        assert out["dio"] == {"operation_return": True}
        server.inject(json.dumps({"op": "service_response", "id": "call:999:/x",
                                  "values": {}, "result": True}))  # never asked
        assert wait_for(lambda: client.stats.unmatched == 1)
    finally:
        client.close()


# ---- D5 malformed messages -----------------------------------------------------------------
def test_d5_malformed_and_unsafe_payloads_are_rejected(server, driver, tmp_path):
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    bad_state = {"op": "publish", "topic": "/joint_states"}
    payloads = [
        "not json", "[1, 2, 3]", json.dumps({"op": 5}), json.dumps({"op": "no_such_op"}),
        json.dumps({**bad_state, "msg": "a string"}),
        json.dumps({**bad_state, "msg": {"name": ["CHEST_JOINT0"], "position": ["zero"]}}),
        json.dumps({**bad_state, "msg": {"name": ["CHEST_JOINT0"], "position": [0.1]}}),
        '{"op": "publish", "topic": "/joint_states", "msg": {"name": ["CHEST_JOINT0"], '
        '"position": [NaN]}}',
        json.dumps({"op": "publish", "topic": "/larm_controller/follow_joint_trajectory_action/"
                    "status", "msg": {"status_list": [{"goal_id": 3, "status": "done"}]}}),
        pickle.dumps(Evil()),  # binary frame
        f"!!python/object/apply:builtins.open ['{marker}', 'w']",  # YAML
        "{" * 100_000,  # deeply nested
    ]
    q_before = driver.read_joints().position
    for raw in payloads:
        server.inject(raw)
    stats = driver.client.stats
    assert wait_for(lambda: stats.rejected >= len(payloads))
    assert not marker.exists()
    assert driver.fault is None and driver.connected
    assert np.allclose(driver.read_joints().position, q_before)
    driver.execute(move(driver, 0.05))  # still fully usable


# ---- D6 controller abort -------------------------------------------------------------------
def test_d6_aborted_goal_faults_stops_and_refuses_more(server, driver):
    server.faults.abort_after = 0.1
    t0 = time.monotonic()
    with pytest.raises(ExecutionFault, match="ABORTED"):
        driver.execute(move(driver))
    server.faults.abort_after = None
    assert_stopped(server, t0)
    assert_latched(driver, server)


# ---- D7 gripper failure --------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["false", "fail", "wrong_type"])
def test_d7_gripper_service_failure_is_a_latched_fault(server, driver, mode):
    server.faults.service_mode = mode
    with pytest.raises(GripperFault):
        driver.gripper(ARM, "close")
    assert_latched(driver, server)


# ---- D8 import opens no socket -------------------------------------------------------------
def test_d8_importing_and_building_the_real_driver_opens_no_socket():
    code = """
import socket
def refuse(*a, **k):
    raise AssertionError("socket opened")
socket.socket.connect = refuse
socket.create_connection = refuse
import drivers.nextage.driver, drivers.nextage.rosbridge, drivers.nextage.ros_camera
import drivers.loopback.server, twin.cell.real
from drivers.nextage.config import NextageConfig
from twin.cell.driver_factories import nextage_driver
import twin.cell.registry
d = nextage_driver(NextageConfig(host="robot-pc"))
assert not d.connected
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, cwd=Path(__file__).parents[1])
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


# ---- D9 heartbeat loss ---------------------------------------------------------------------
@pytest.mark.parametrize("speed_scale", [1.0, 0.25])
def test_d9_stale_joint_states_cancel_within_half_a_second_and_command_nothing(
        server, speed_scale):
    """Issue 14.1: no hold to a 0.5 s old pose; the cancel stops the arm where it is."""
    with NextageDriver(config(server.port, speed_scale=speed_scale,
                              state_max_age=DEADLINES["state_max_age"])) as driver:
        trajs = move(driver, 0.6 * speed_scale)  # about 1 s at either scale
        lost = {}
        n_goals = len(server.goals)

        def cut() -> None:  # 0.2 s into the motion, counted from the goals' arrival
            assert wait_for(lambda: len(server.goals) >= n_goals + len(trajs))
            time.sleep(0.2)
            lost["t"] = time.monotonic()  # before the cut: the driver may fault before this
            server.faults.joint_states = False  # thread runs again

        threading.Thread(target=cut, daemon=True).start()
        t0 = time.monotonic()
        with pytest.raises(ExecutionFault, match="stale"):
            driver.execute(trajs)
        t_lost = lost["t"]
        assert wait_for(lambda: any(t >= t0 for t, _, _ in server.cancels))
        first_cancel = min(t for t, _, _ in server.cancels if t >= t0)
        latency = first_cancel - t_lost
        assert 0.45 <= latency <= 0.5 + SLOW, latency  # measured: ~0.52 s on a quiet machine
        moving = {t.group for t in trajs}  # every group's cancel has landed, not just the first
        assert wait_for(lambda: moving <= {g for t, g, _ in server.cancels if t >= t0})
        q_cancel = server.q
        time.sleep(0.5)  # longer than the old 0.3 s hold goal
        assert [g["id"] for g in server.goals if g["t"] >= t_lost] == []  # cancels only
        assert np.allclose(server.q, q_cancel, atol=1e-9)  # it stayed where it stopped
        record = driver.stops[-1]
        assert record.sent and record.held == () and "stale" in record.no_hold
        server.faults.joint_states = True
        time.sleep(0.05)
        assert_latched(driver, server)


def test_d9_stale_state_while_idle_latches_a_fault(server, strict_driver):
    driver = strict_driver
    server.faults.joint_states = False
    t_lost = time.monotonic()
    assert wait_for(lambda: "stale" in (driver.fault or ""))
    assert time.monotonic() - t_lost >= 0.45  # not before the 0.5 s max age
    server.faults.joint_states = True
    time.sleep(0.05)
    assert_latched(driver, server)


# ---- D10 monotonic clocks ------------------------------------------------------------------
def test_d10_wall_clock_jumps_neither_trigger_nor_skip_timeouts(server, strict_driver,
                                                                monkeypatch):
    driver = strict_driver
    real = time.time
    jumps = iter(np.tile([1e6, -1e6, 3600.0, -86400.0], 10_000))
    monkeypatch.setattr(time, "time", lambda: real() + next(jumps))
    report = driver.execute(move(driver, 0.05))  # no false overrun, no false staleness
    assert driver.fault is None and report.duration < 1.0 + SLOW  # the jumps are 1e6 s
    monkeypatch.setattr(time, "time", lambda: 0.0)  # a frozen wall clock ...
    server.faults.joint_states = False
    assert wait_for(lambda: "stale" in (driver.fault or ""))  # ... does not hide a lost heartbeat


def test_d10_driver_code_never_reads_the_wall_clock():
    root = Path(__file__).parents[1] / "drivers"
    for name in ("nextage/driver.py", "nextage/link.py", "nextage/rosbridge.py",
                 "nextage/ros_camera.py", "file_camera.py"):
        assert "time.time(" not in (root / name).read_text(), name


# ---- M8 overrun ----------------------------------------------------------------------------
def test_m8_overrun_beyond_1_1_planned_plus_half_a_second_is_a_fault(server, driver):
    server.faults.hang_goals = True  # the bridge never finishes (an invalid goal on hrpsys)
    trajs = move(driver)
    deadline = 1.1 * trajs[0].duration + 0.5
    t0 = time.monotonic()
    with pytest.raises(ExecutionFault, match="overrun"):
        driver.execute(trajs)
    assert deadline <= time.monotonic() - t0 < deadline + SLOW
    assert_stopped(server, t0)
    assert_latched(driver, server)


# ---- D11 environment proxies (issue 14.3) --------------------------------------------------
def dead_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("var", ["http_proxy", "https_proxy", "all_proxy", "HTTPS_PROXY"])
def test_d11_proxy_variables_do_not_hijack_the_robot_link(server, monkeypatch, var):
    scheme = "socks5h" if var == "all_proxy" else "http"
    monkeypatch.setenv(var, f"{scheme}://127.0.0.1:{dead_port()}")
    monkeypatch.delenv("no_proxy", raising=False)
    monkeypatch.delenv("NO_PROXY", raising=False)
    with NextageDriver(config(server.port)) as drv:
        assert drv.connected and drv.client.proxy is None
        drv.read_joints()


def test_d11_an_explicit_proxy_is_used_and_named_in_the_error(server):
    proxy = f"http://127.0.0.1:{dead_port()}"
    drv = NextageDriver(config(server.port, proxy=proxy))
    with pytest.raises(ConnectionFailedError, match=f"via proxy {proxy}.*proxy .* may be"):
        drv.connect()
    assert server.connections == 0
    with pytest.raises(ValueError, match="proxy"):
        config(server.port, proxy="127.0.0.1:3128")


# ---- D12 gripper timeout: hand state unknown, outputs read back (issue 14.2) ----------------
def test_d12_timed_out_gripper_write_reads_the_outputs_back_and_says_so(server, strict_driver):
    driver = strict_driver
    server.faults.service_delay = 1.0  # the write lands 1 s late, after the driver gave up
    with pytest.raises(GripperFault, match="no response") as err:
        driver.gripper(ARM, "close")
    msg = str(err.value)
    assert "hand state unknown" in msg and "read back [0x00, 0x00, 0x00, 0x00]" in msg
    assert "not close (yet)" in msg and "may still reach the robot later" in msg
    assert len(server.dio_reads) == 1 and driver.hand_state[ARM] == "unknown"
    assert "hand state unknown" in (driver.fault or "")
    assert wait_for(lambda: server.dio_applied)  # the late write does land ...
    assert server.outputs[2] == 0x40
    assert_latched(driver, server)  # ... and nothing else is sent


def test_d12_lost_answer_read_back_shows_the_command_applied(server, strict_driver):
    driver = strict_driver
    driver.gripper(ARM, "open")
    assert driver.hand_state[ARM] == "open"
    server.faults.service_mode = "none"  # applied at once, the answer never comes
    with pytest.raises(GripperFault, match=r"read back \[0x00, 0x00, 0x40, 0x00\] show larm "
                                           r"close applied"):
        driver.gripper(ARM, "close")
    assert driver.hand_state[ARM] == "unknown"


@pytest.mark.parametrize("read_mode", ["missing", "none"])
def test_d12_no_read_back_says_the_state_is_unknown(server, strict_driver, read_mode):
    driver = strict_driver
    server.faults.service_delay, server.faults.read_mode = 1.0, read_mode
    with pytest.raises(GripperFault, match="hand state unknown: the outputs could not be read"):
        driver.gripper(ARM, "close")


def test_d12_read_back_decoding():
    hand = HandIOConfig()
    assert hand.decode("larm", [0, 0, 0x40, 0]) == "close"
    assert hand.decode("larm", [0, 0, 0x80, 0]) == "open"
    assert hand.decode("larm", [0, 0, 0xC0, 0]) == "unknown"
    assert hand.decode("rarm", [0, 0, 0x20]) == "open"
    assert hand.decode("rarm", [0]) == "unknown"
