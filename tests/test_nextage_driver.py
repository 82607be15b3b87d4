"""The real driver's wire format and its parts: goals, joint-state mapping, DIO bytes,
speed scale, ROS depth camera, file camera, hand-eye file."""

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from polling import wait_for

from drivers.depth_source import CameraError
from drivers.errors import ExecutionFault, SensorUnavailableError, TrajectoryRejectedError
from drivers.file_camera import FileCamera, replay_files
from drivers.handeye import HandEyeError, load_handeye, quaternion_matrix
from drivers.loopback.server import LoopbackRosbridge
from drivers.nextage import ros_msgs as rm
from drivers.nextage.driver import HandIOConfig, NextageConfig, NextageDriver
from drivers.nextage.link import Goal, hold_trajectories
from drivers.nextage.ros_camera import RosCameraConfig, RosDepthCamera, decode_depth, encode_depth
from planner.io import save_depth_npy
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.nextage import GROUPS, JOINT_BY_NAME, JOINT_NAMES, POSE_ORDER
from planner.types import DepthFrame, Intrinsics
from twin.cell.driver_factories import nextage_driver
from twin.cell.joints import arm_q7
from twin.cell.registry import DEFAULT_DRIVER, DRIVERS

ROOT = Path(__file__).parents[1]
INTR = Intrinsics(fx=60.0, fy=61.0, cx=31.5, cy=23.5, width=64, height=48)


def config(port: int, **kw) -> NextageConfig:
    """Generous deadlines: these tests are about the wire format, the watchdog and the ack
    timeout are tested in test_nextage_faults.py; a busy CI machine must not trip them."""
    base = {"first_state_timeout": 10.0, "goal_accept_timeout": 10.0, "state_max_age": 5.0,
            "hand": HandIOConfig(settle=0.01)}
    return NextageConfig(host="127.0.0.1", port=port, **{**base, **kw})


@pytest.fixture
def server():
    with LoopbackRosbridge() as srv:
        yield srv


def move(driver, delta=0.05, speed=0.25, arm="larm"):
    q7 = arm_q7(driver.read_joints(), arm)
    seg = plan_segment(q7, q7 + np.r_[0.0, delta, delta, 0.0, 0.0, delta, 0.0],
                       arm_limits(arm), speed_scale=speed)
    return list(split_groups(seg, arm).values())


def test_registry_has_nextage_but_sim_stays_the_default():
    assert DEFAULT_DRIVER == "sim" and "nextage" in DRIVERS
    drv = nextage_driver(NextageConfig(host="robot-pc"))
    assert isinstance(drv, NextageDriver) and not drv.connected
    assert drv.config.port == 9090 and drv.config.speed_scale == 0.25


def test_config_defaults_are_the_documented_safety_limits():
    c = NextageConfig(host="robot-pc")
    assert (c.speed_scale, c.start_tolerance, c.state_max_age) == (0.25, 0.01, 0.5)
    assert (c.overrun_factor, c.overrun_margin) == (1.1, 0.5)
    with pytest.raises(ValueError, match="speed_scale"):
        NextageConfig(host="robot-pc", speed_scale=1.5)
    with pytest.raises(ValueError, match="groups"):
        NextageConfig(host="robot-pc", groups=("left_arm",))


def test_goals_carry_all_group_joints_in_radians_sent_together(server):
    with NextageDriver(config(server.port)) as drv:
        trajs = move(drv)
        drv.execute(trajs)
    torso, arm = server.goals[-2:]
    assert (torso["group"], arm["group"]) == ("torso", "larm")
    # one motion, one time base: sent back to back, not one after the other's motion (their
    # arrival gap is the machine's scheduling, 50 ms on a busy one, so no tighter bound)
    assert server.goals[-2:] == [torso, arm] and abs(torso["t"] - arm["t"]) < trajs[0].duration
    assert arm["names"] == list(GROUPS["larm"])
    assert np.allclose(arm["final"], trajs[1].q[-1], atol=1e-12)  # radians, not degrees
    assert arm["points"] == len(trajs[1].t) - 1  # the t = 0 point is not sent


def test_goal_message_uses_ros1_times_and_positions_only():
    t = np.array([0.0, 0.5, 1.25])
    q = np.array([[0.0], [0.1], [0.2]])
    msg = rm.goal_message("g-1", ("CHEST_JOINT0",), t, q, first_point_time=0.3)
    points = msg["goal"]["trajectory"]["points"]
    assert [p["time_from_start"] for p in points] == [{"secs": 0, "nsecs": 500_000_000},
                                                     {"secs": 1, "nsecs": 250_000_000}]
    assert all(p["velocities"] == [] and p["accelerations"] == [] for p in points)
    assert msg["goal_id"] == {"stamp": {"secs": 0, "nsecs": 0}, "id": "g-1"}
    hold = rm.goal_message("h", ("CHEST_JOINT0",), np.array([0.0]), q[:1], 0.3)
    assert hold["goal"]["trajectory"]["points"][0]["time_from_start"]["nsecs"] == 300_000_000
    assert rm.ros_time(1.9999999999) == {"secs": 2, "nsecs": 0}


def test_joint_states_are_mapped_by_name(server):
    with NextageDriver(config(server.port)) as drv:
        server.faults.joint_states = False
        names = list(reversed(POSE_ORDER)) + ["LHAND_JOINT0"]  # any order, extra joints
        value = {n: 0.01 * i for i, n in enumerate(JOINT_NAMES)}
        server.inject(json.dumps({"op": "publish", "topic": "/joint_states", "msg": {
            "name": names, "position": [value.get(n, 9.0) for n in names], "velocity": []}}))
        assert wait_for(lambda: drv.read_joints().position[1] == pytest.approx(0.01))
        assert np.allclose(drv.read_joints().position, [value[n] for n in JOINT_NAMES])
        server.faults.joint_states = True


def test_full_speed_trajectory_is_refused_at_the_default_speed_scale(server):
    with NextageDriver(config(server.port)) as drv:
        n = len(server.goals)
        with pytest.raises(TrajectoryRejectedError, match="speed scale 0.25"):
            drv.execute(move(drv, delta=0.3, speed=1.0))
        assert len(server.goals) == n


def test_stop_cancels_and_holds_at_the_commanded_setpoint(server):
    with NextageDriver(config(server.port)) as drv:
        trajs = move(drv, delta=0.2)

        def stop_soon():
            time.sleep(0.3)
            drv.stop()

        threading.Thread(target=stop_soon).start()
        with pytest.raises(ExecutionFault, match="PREEMPTED"):
            drv.execute(trajs)
        assert wait_for(lambda: len([g for g in server.goals if "-hold-" in g["id"]]) >= 2)
        time.sleep(0.1)
        assert len([g for g in server.goals if "-hold-" in g["id"]]) == 2  # held once
        hold = next(g for g in server.goals if "-hold-" in g["id"] and g["group"] == "larm")
        record = drv.stops[0]
        assert hold["points"] == 1 and record.held == ("larm", "torso") and record.sent
        assert {gid for _, _, gid in server.cancels} >= set(record.cancelled) | {""}
        stopped = server.q[[JOINT_NAMES.index(n) for n in GROUPS["larm"]]]
        assert np.allclose(hold["final"], stopped, atol=0.02)  # where the arm was
        assert not np.allclose(stopped, trajs[1].q[-1], atol=0.05)  # it did not finish


@pytest.mark.parametrize(("arm", "command", "byte"), [("larm", "close", 0x40),
                                                       ("larm", "open", 0x80),
                                                       ("rarm", "close", 0x10),
                                                       ("rarm", "open", 0x20)])
def test_hands05_dio_bytes(server, arm, command, byte):
    mask = 0xC0 if arm == "larm" else 0x30
    assert HandIOConfig().dio_bytes(arm, command) == ([0, 0, byte, 0], [0, 0, mask, 0])
    with NextageDriver(config(server.port)) as drv:
        state = drv.gripper(arm, command)
    assert server.dio[-1] == ([0, 0, byte, 0], [0, 0, mask, 0])
    assert state.measured is False
    assert state.width == (0.048 if command == "open" else HandIOConfig().closed_width)


def test_dio_pins_and_byte_count_are_configurable():
    iros13 = HandIOConfig(pins={"larm": (25, 26), "rarm": (20, 21)}, n_bytes=5)
    assert iros13.dio_bytes("larm", "close") == ([0, 0, 0, 0x01, 0], [0, 0, 0, 0x03, 0])
    assert iros13.dio_bytes("rarm", "open") == ([0, 0, 0x10, 0, 0], [0, 0, 0x18, 0, 0])
    with pytest.raises(ValueError, match="pins"):
        HandIOConfig(pins={"larm": (23, 23), "rarm": (21, 22)})
    with pytest.raises(ValueError, match="1..32"):
        HandIOConfig(pins={"larm": (33, 24), "rarm": (21, 22)})


# ---- ROS depth camera -----------------------------------------------------------------------
def depth_frames(n=3):
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        d = rng.uniform(0.8, 1.2, (INTR.height, INTR.width)).astype(np.float32)
        d[0, :5] = 0.0
        out.append(DepthFrame(depth=d, intrinsics=INTR))
    return out


@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
def test_ros_camera_decodes_depth_and_intrinsics(encoding):
    frames = depth_frames()
    pose = np.eye(4)
    with LoopbackRosbridge(camera_frames=frames, encoding=encoding, camera_rate=50) as srv:
        cam = RosDepthCamera(RosCameraConfig(frame_timeout=0.3), world_T_cam=pose)
        with NextageDriver(config(srv.port), camera=cam) as drv:
            a, b = drv.capture(), drv.capture()
            assert drv.intrinsics == INTR
            srv.camera_frames = []  # the camera stops: stale frames are refused
            with pytest.raises(CameraError, match="no fresh depth frame"):
                cam.capture()
    assert a.intrinsics == INTR and b.frame_id == a.frame_id + 1 and b.stamp > a.stamp
    assert a.depth.dtype == np.float32 and a.depth.flags.owndata
    assert np.allclose(a.world_T_cam, pose)
    tol = 1e-6 if encoding == "32FC1" else 5.1e-4  # millimetre steps
    assert any(np.allclose(a.depth, f.depth, atol=tol) for f in frames)
    assert np.all(a.depth[0, :5] == 0.0)


def test_a_camera_that_stops_publishing_is_told_from_one_repeating_stamps():
    """Issue 23.5: nothing new arrived at all is not "stale or repeated frames"."""
    with LoopbackRosbridge(camera_frames=depth_frames(), camera_rate=50) as srv:
        cam = RosDepthCamera(RosCameraConfig(frame_timeout=0.3), world_T_cam=np.eye(4))
        with NextageDriver(config(srv.port), camera=cam):
            cam.capture()
            srv.camera_frames = []
            with pytest.raises(CameraError, match=r"nothing arrived: the last frame came"):
                cam.capture()
    with LoopbackRosbridge(camera_rate=50) as srv:
        cam = RosDepthCamera(RosCameraConfig(frame_timeout=0.3), world_T_cam=np.eye(4))
        with NextageDriver(config(srv.port), camera=cam):
            with pytest.raises(CameraError, match=r"no camera_info"):
                cam.capture()


def test_a_frozen_camera_is_a_camera_fault():
    """Issue 23.2: new header stamps, the same pixels bit for bit: refused, named frozen."""
    with LoopbackRosbridge(camera_frames=depth_frames(1), camera_rate=50) as srv:
        cam = RosDepthCamera(RosCameraConfig(frame_timeout=1.0), world_T_cam=np.eye(4))
        with NextageDriver(config(srv.port), camera=cam):
            with pytest.raises(CameraError, match="camera frozen: new header stamps but the "
                                                  "same pixels"):
                for _ in range(3):  # the very first frame has nothing to be compared with
                    cam.capture()
            srv.camera_frames = depth_frames(2)  # the sensor lives again: frames are taken
            assert wait_for(lambda: cam._latest is not None and not cam._latest[3], 2.0)
            cam.capture()


def test_depth_decoding_rejects_malformed_images():
    hdr = {"seq": 0, "stamp": {"secs": 1, "nsecs": 0}, "frame_id": ""}
    good = encode_depth(np.ones((4, 6), np.float32), "32FC1", hdr)
    depth, stamp = decode_depth(good)
    assert depth.shape == (4, 6) and stamp == 1.0
    big = {**good, "is_bigendian": 1,
           "data": __import__("base64").b64encode(np.ones((4, 6), ">f4").tobytes()).decode()}
    assert np.allclose(decode_depth(big)[0], 1.0)
    for bad in ({**good, "encoding": "rgb8"}, {**good, "data": "***"},
                {**good, "height": 5}, {**good, "step": 3}, {**good, "data": [1, 2]},
                {**good, "header": {"stamp": {"sec": 1, "nanosec": 0}}}):
        with pytest.raises(ValueError):
            decode_depth(bad)


# ---- file camera and hand-eye ---------------------------------------------------------------
def test_file_camera_replays_twin_frames_in_order(tmp_path):
    from twin.cli.pile import save_depth_frame

    pose = np.eye(4)
    pose[2, 3] = 1.9
    for i, f in enumerate(depth_frames(2)):
        save_depth_frame(DepthFrame(depth=f.depth, intrinsics=INTR, world_T_cam=pose,
                                    roi=(1, 2, 30, 40)), tmp_path / f"pile_{i:04d}")
    assert [p.name for p in replay_files(tmp_path)] == ["pile_0000.npy", "pile_0001.npy"]
    cam = FileCamera(tmp_path)
    cam.open(None)
    a, b = cam.capture(), cam.capture()
    assert a.intrinsics == INTR and a.roi == (1, 2, 30, 40) and np.allclose(a.world_T_cam, pose)
    assert b.frame_id == 2 and a.depth.flags.owndata
    with pytest.raises(CameraError, match="replayed"):
        cam.capture()
    looped = FileCamera(tmp_path, loop=True, world_T_cam=np.eye(4))
    frames = [looped.capture() for _ in range(3)]
    assert [f.frame_id for f in frames] == [1, 2, 3] and np.allclose(frames[2].world_T_cam,
                                                                     np.eye(4))


def test_file_camera_needs_intrinsics(tmp_path):
    np.save(tmp_path / "bare.npy", np.ones((4, 4), np.float32))
    with pytest.raises(CameraError, match="intrinsics"):
        FileCamera(tmp_path).capture()
    with pytest.raises(FileNotFoundError):
        FileCamera(tmp_path / "missing")
    save_depth_npy(tmp_path / "bare.npy", DepthFrame(depth=np.ones((4, 4), np.float32),
                                                    intrinsics=INTR))  # adds the sidecar
    assert FileCamera(tmp_path).capture().intrinsics.fx == INTR.fx  # size from the image


def _quaternion_matrix_by_hand(wxyz):
    # the closed form drivers.handeye used before scipy's Rotation
    w, x, y, z = wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_quaternion_matrix_equals_the_closed_form():
    rng = np.random.default_rng(5)
    quats = rng.normal(size=(200, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    for q in [*quats, np.array([1.0, 0, 0, 0]), np.array([0, 0.70710678, 0.70710678, 0])]:
        q = q / np.linalg.norm(q)
        np.testing.assert_allclose(quaternion_matrix(q), _quaternion_matrix_by_hand(q),
                                   atol=1e-12)


def test_example_handeye_is_the_twin_camera():
    he = load_handeye(ROOT / "config" / "handeye.example.toml")
    expected = np.array([[0, 1, 0, 0.53], [1, 0, 0, 0.06], [0, 0, -1, 1.919], [0, 0, 0, 1]])
    assert np.allclose(he.world_T_cam, expected, atol=1e-6)


@pytest.mark.parametrize(("body", "match"), [
    ("translation_m = [0, 0, 1]\nquaternion_wxyz = [1, 0, 0, 0]\n"
     "rotation_matrix = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "exactly one"),
    ("quaternion_wxyz = [1, 0, 0, 0]", "translation_m"),
    ("translation_m = [0, 0, 1]\nquaternion_wxyz = [2, 0, 0, 0]", "norm"),
    ("translation_m = [0, 0, 1]\nrotation_matrix = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]",
     "not a rotation"),
    ("translation_m = [0, 0, 1]\nrpy_deg = [0, 0, 90]", "unknown keys"),
    ("translation_m = [0, 0]\nquaternion_wxyz = [1, 0, 0, 0]", "translation_m"),
])
def test_bad_handeye_files_are_refused(tmp_path, body, match):
    path = tmp_path / "he.toml"
    path.write_text("[world_T_cam]\n" + body + "\n")
    with pytest.raises(HandEyeError, match=match):
        load_handeye(path)


@pytest.mark.parametrize("speed_scale", [1.0, 0.25])
def test_stop_hold_is_the_setpoint_and_within_the_limits(server, speed_scale):
    """Issue 14.1: a stop's hold moves only what the arm ran during the stop's own latency,
    within velocity limit x speed scale (issue 23.4: not nothing; issue 23.16: the latency is
    measured, so a busy machine's longer latency is no failure)."""
    with NextageDriver(config(server.port, speed_scale=speed_scale)) as drv:
        trajs = move(drv, delta=0.6 * speed_scale, speed=speed_scale)
        n_goals = len(server.goals)
        t_start = time.monotonic()  # the goals are sent after it
        t_stop: list[float] = []  # the stop's setpoint time is >= t_stop[0]

        def stop_mid_motion() -> None:
            # Stop once the robot has the goals, never on a clock started before execute():
            # on a busy machine execute() may send them late, and a stop before the send
            # cancels nothing (the cause of a CI failure: the motion then ran to its end).
            wait_for(lambda: len(server.goals) >= n_goals + len(trajs))
            time.sleep(0.3)
            t_stop.append(time.monotonic())
            drv.stop()

        threading.Thread(target=stop_mid_motion, daemon=True).start()
        with pytest.raises(ExecutionFault, match="PREEMPTED"):
            drv.execute(trajs)
        assert wait_for(lambda: len([g for g in server.goals if "-hold-" in g["id"]]) == 2)
        vmax = {n: j.velocity for n, j in JOINT_BY_NAME.items()}
        for hold in (g for g in server.goals if "-hold-" in g["id"]):
            step = np.abs(np.subtract(hold["final"], hold["q_start"]))
            limit = np.array([vmax[n] for n in hold["names"]]) * speed_scale
            assert np.all(step / hold["duration"] <= limit), (step, hold["duration"])
            # The arm started when its goal arrived and stopped where the cancel found it; the
            # setpoint runs on the send time base. They differ by what the arm ran in the
            # two latencies (send -> arrival, stop -> cancel), and by the age of the measured
            # state the hold starts from (at most one joint-state period), never by more.
            arrival = next(g["t"] for g in server.goals[n_goals:] if g["group"] == hold["group"])
            t_cancel = min(t for t, group, _ in server.cancels if group == hold["group"])
            latency = (arrival - t_start) + (t_cancel - t_stop[0]) + 1.0 / server.rate
            assert np.all(step <= limit * latency + 1e-3), (step, latency)


def test_hold_refused_by_the_limit_checks_is_not_sent():
    """A hold that would jump (measured state far from the setpoint) is dropped: cancel only."""
    cfg = config(9090, speed_scale=0.25)
    q = np.zeros(len(JOINT_NAMES))
    names = GROUPS["larm"]
    sent = np.zeros((2, len(names)))
    sent[1, 1] = 0.5
    goal = Goal("g", "larm", sent=0.0, t=np.array([0.0, 1.0]), q=sent)
    holds, why = hold_trajectories([goal], now=1.0, q_measured=q, config=cfg)
    assert holds == [] and "velocity" in why and "cancel only" in why
    q[JOINT_NAMES.index(names[1])] = 0.49  # tracking: a 0.01 rad step in 0.3 s
    holds, why = hold_trajectories([goal], now=1.0, q_measured=q, config=cfg)
    assert why == "" and np.allclose(holds[0].q[-1], sent[-1])


def test_the_docs_say_what_a_hold_moves():
    """Issue 23.4: the hold closes the gap to the setpoint (< 20 mrad, tested above); the docs
    no longer claim it moves nothing."""
    for path in (ROOT / "docs" / "real-robot.md", ROOT / "drivers" / "nextage" / "link.py"):
        text = " ".join(path.read_text().split())
        assert "moves nothing" not in text and "1-2 mrad" in text, path


def test_a_handeye_folder_or_binary_file_is_one_line_naming_it(tmp_path):
    """Issue 23.13: before, an IsADirectoryError traceback and a UTF-8 error without a name."""
    with pytest.raises(HandEyeError, match=f"{tmp_path} is a folder"):
        load_handeye(tmp_path)
    binary = tmp_path / "he.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(HandEyeError, match=f"{binary}: not a text .UTF-8. TOML file"):
        load_handeye(binary)


def test_the_wrist_load_is_read_from_the_wrench_topic():
    """A payload on the loopback wrist shows in the averaged wrench; the load check's payload
    is the change against the tare."""
    from planner.verify.load import payload_kg

    with LoopbackRosbridge(wrench_topics={"rarm": "/rhsensor"}) as srv:
        drv = NextageDriver(config(srv.port, wrench_topics={"rarm": "/rhsensor"}))
        with drv:
            assert drv.has_wrist_sensor("rarm") and not drv.has_wrist_sensor("larm")
            srv.payload["rarm"] = 0.0245  # weighs only once the hand is closed
            tare = drv.measure_wrench("rarm", 0.3)
            drv.gripper("rarm", "close")
            loaded = drv.measure_wrench("rarm", 0.3)
            assert tare.samples > 3 and loaded.window >= 0.3
            assert payload_kg(tare.force, loaded.force) == pytest.approx(0.0245, abs=1e-6)
            with pytest.raises(SensorUnavailableError, match="larm"):
                drv.measure_wrench("larm", 0.1)


def test_a_silent_wrist_sensor_is_refused_not_read_as_zero(server):
    drv = NextageDriver(config(server.port, wrench_topics={"larm": "/lhsensor"}))
    with drv, pytest.raises(SensorUnavailableError, match="/lhsensor"):
        drv.measure_wrench("larm", 0.2)


def test_wrench_messages_are_parsed_strictly():
    f, t = rm.parse_wrench(rm.wrench_message([1, 2, 3], [0.1, 0.2, 0.3]))
    assert f.tolist() == [1, 2, 3] and t.tolist() == [0.1, 0.2, 0.3]
    with pytest.raises(ValueError):
        rm.parse_wrench({"wrench": {"force": {"x": 1, "y": "2", "z": 3},
                                    "torque": {"x": 0, "y": 0, "z": 0}}})
    with pytest.raises(ValueError):
        NextageConfig(host="h", wrench_topics={"left": "/lhsensor"})
