"""``twin pick --driver nextage`` end to end on the loopback robot PC, with twin depth frames."""

import json
import logging
import socket

import numpy as np
import pytest

from drivers.loopback.server import LoopbackRosbridge
from drivers.nextage.driver import HandIOConfig, NextageConfig, NextageDriver
from planner.layout import default_cell_layout
from planner.nextage import JOINT_BY_NAME, JOINT_NAMES, POSE_ORDER, named_pose
from twin.cell.judges import WidthJudge
from twin.cell.outcome import judge
from twin.cell.real import CONFIRM_FLAG, move_to_observe
from twin.cli.main import build_parser, main
from twin.cli.pick import run_config
from twin.cli.pile import save_depth_frame
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.collision import CellCollisionChecker
from twin.sim.pile import PileConfig, new_pile

pytestmark = pytest.mark.usefixtures("loopback_timeouts")  # a busy CI machine (conftest)

TYPED = {"success", "empty_grasp", "unreachable", "no_grasp"}


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """Two depth frames of a twin pile, written as ``twin pile`` writes them."""
    folder = tmp_path_factory.mktemp("camera")
    world, _ = new_pile(PileConfig(kind="c", count=6, seed=1))
    with SimDepthCamera(world, CameraConfig()) as cam:
        for i in range(2):
            save_depth_frame(cam.capture(), folder / f"pile_c_{i:04d}")
    return folder


@pytest.fixture
def server():
    with LoopbackRosbridge(time_scale=20.0) as srv:  # plays motions 20x faster than planned
        yield srv


def pick_args(port, frames, tmp_path, *extra):
    # The loopback server runs in this process and shares the GIL with the planner and the
    # twin, so its 100 Hz joint states can pause longer than a real robot PC's; the watchdog
    # itself is tested in test_nextage_faults.py.
    return ["pick", "--driver", "nextage", "--host", "127.0.0.1", "--port", str(port),
            "--camera-dir", str(frames), "--logs", str(tmp_path), "--gripper-settle", "0.02",
            "--state-max-age", "2.0", *extra]


def test_d8_sim_is_the_default_driver_and_nextage_is_offered():
    args = build_parser().parse_args(["pick"])
    assert args.driver == "sim" and not args.confirm_real
    real = run_config(build_parser().parse_args(["pick", "--host", "robot-pc"])).real
    assert real.speed_scale == 0.25 and real.robot is not None and real.robot.port == 9090
    assert build_parser().parse_args(["pick", "--driver", "nextage"]).driver == "nextage"


def test_d8_nextage_without_confirmation_refuses_and_connects_to_nothing(server, frames,
                                                                         tmp_path, caplog):
    with caplog.at_level(logging.ERROR):
        assert main(pick_args(server.port, frames, tmp_path)) == 2
    assert CONFIRM_FLAG in caplog.text and "REAL robot" in caplog.text
    assert server.connections == 0 and not server.goals


def test_unreachable_robot_pc_is_a_clear_error(frames, tmp_path, caplog):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with caplog.at_level(logging.ERROR):
        assert main(pick_args(port, frames, tmp_path, CONFIRM_FLAG)) == 2
    assert "cannot reach rosbridge" in caplog.text


def test_pick_cycles_run_end_to_end_on_the_loopback_robot(server, frames, tmp_path):
    rc = main(pick_args(server.port, frames, tmp_path, CONFIRM_FLAG, "--cycles", "2",
                        "--no-verify"))
    assert rc == 0
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    cycles = summary["cycles"]
    assert len(cycles) == 2 and {c["outcome"] for c in cycles} <= TYPED
    assert summary["cell"] == default_cell_layout().to_dict() and summary["verify"] is False
    assert any(c["outcome"] == "success" and "count not verified" in c["reason"]
               for c in cycles)
    assert sorted(p.name for p in run.glob("cycle_*.rrd")) == ["cycle_0000.rrd",
                                                               "cycle_0001.rrd"]
    # Every goal respected the reduced speed (0.25 x the real limits) and the hand moved.
    for goal in server.goals:
        vmax = np.array([JOINT_BY_NAME[n].velocity for n in goal["names"]]) * 0.25
        assert np.all(np.array(goal["max_velocity"]) <= vmax * (1 + 1e-6) + 1e-9), goal["id"]
    assert ([0, 0, 0x40, 0], [0, 0, 0xC0, 0]) in server.dio  # left hand closed (DO23)
    assert ([0, 0, 0x80, 0], [0, 0, 0xC0, 0]) in server.dio  # and opened (DO24)


def test_the_rerank_method_runs_on_the_loopback_robot(server, frames, tmp_path):
    rc = main(pick_args(server.port, frames, tmp_path, CONFIRM_FLAG, "--cycles", "1",
                        "--method", "topology-rerank", "--no-verify"))
    assert rc == 0
    (run,) = tmp_path.iterdir()
    (cycle,) = json.loads((run / "summary.json").read_text())["cycles"]
    assert cycle["outcome"] in TYPED and server.goals


def test_a_gripper_fault_ends_the_run_without_resuming(server, frames, tmp_path):
    server.faults.service_mode = "false"  # the DIO service answers operation_return false
    rc = main(pick_args(server.port, frames, tmp_path, CONFIRM_FLAG, "--cycles", "3"))
    assert rc == 1
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert [c["outcome"] for c in summary["cycles"]] == ["fault"]
    assert "no automatic resume" in summary["stop_reason"]
    assert len(server.dio) == 1  # the first hand command failed; nothing was tried after it
    t_fault = server.dio_times[0]
    assert all(g["t"] < t_fault for g in server.goals if "-hold-" not in g["id"])


def test_d7_the_width_verifier_trusts_the_hand_only_when_it_closed_on_something():
    verdict = WidthJudge().after_lift("larm", 0.0)
    assert verdict.n_lifted is None
    assert judge(verdict, 0.0)[0] == "empty_grasp"  # fingers closed on nothing
    outcome, reason = judge(verdict, 0.002)
    assert outcome == "success" and "count not verified" in reason
    outcome, reason = judge(verdict, 0.002, measured=False)  # issue 23.6: a nominal width
    assert outcome == "success" and "mm" not in reason and "no width sensor" in reason


def test_the_move_to_the_observe_pose_is_collision_checked_before_sending(server):
    class Blocked:
        def check(self, pick):
            return "larm_hand would hit table"

    cfg = NextageConfig(host="127.0.0.1", port=server.port, hand=HandIOConfig(settle=0.0))
    with NextageDriver(cfg) as drv:
        problem = move_to_observe(drv, Blocked(), lambda: None, 0.25)
    assert "table" in problem and not server.goals


def _pose_q(name):
    pose = dict(zip(POSE_ORDER, named_pose(name), strict=True))
    return np.array([pose[n] for n in JOINT_NAMES])


def test_go_initial_is_refused_with_a_start_pose_that_passes(frames, tmp_path, caplog):
    # goInitial's pose has this cell's fingers in the table top: the run refuses before any
    # goal, and the message names start poses that pass (and not goInitial again)
    with LoopbackRosbridge(q0=_pose_q("init"), time_scale=20.0) as srv:
        with caplog.at_level(logging.ERROR, logger="twin"):
            code = main(pick_args(srv.port, frames, tmp_path, CONFIRM_FLAG, "--cycles", "1"))
        assert code == 2 and not srv.goals
    (run,) = tmp_path.iterdir()  # issue 23.7: the refused run still says why, in its folder
    summary = json.loads((run / "summary.json").read_text())
    assert summary["cycles"] == [] and "refused before the first cycle" in summary["stop_reason"]
    err = " ".join(r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR)
    assert "table_top" in err and "lab_init" in err and "goOffPose()" in err
    assert "Not goInitial()" in err
    world, _ = new_pile(PileConfig(kind="c", count=6, seed=1))
    checker = CellCollisionChecker(world)
    for start in ("lab_init", "off"):  # the poses the message names reach the observe pose
        with LoopbackRosbridge(q0=_pose_q(start), time_scale=20.0) as srv:
            cfg = NextageConfig(host="127.0.0.1", port=srv.port, hand=HandIOConfig(settle=0.0),
                                state_max_age=20.0, goal_accept_timeout=20.0)  # CI load
            with NextageDriver(cfg) as drv:
                def sync(drv=drv):
                    world.data.qpos[world.robot_qpos] = drv.read_joints().position
                assert move_to_observe(drv, checker, sync, 0.25) is None, start
            assert srv.goals, start


def test_full_frames_without_a_roi_get_the_bin_roi_and_never_read_as_empty(server, tmp_path):
    import dataclasses

    folder = tmp_path / "full"
    world, _ = new_pile(PileConfig(kind="mixed", count=10, seed=2))
    with SimDepthCamera(world, CameraConfig()) as cam:
        save_depth_frame(dataclasses.replace(cam.capture(), roi=None), folder / "full_0000")
    logs = tmp_path / "logs"
    rc = main(pick_args(server.port, folder, logs, CONFIRM_FLAG, "--cycles", "1", "--no-verify"))
    assert logs.is_dir(), rc
    (run,) = [p for p in logs.iterdir() if p.is_dir()]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stop_reason"] != "bin empty", summary
    assert summary["cycles"][0]["outcome"] != "no_grasp", summary
    assert rc in (0, 1)


def test_an_abort_on_the_way_to_the_observe_pose_leaves_a_summary(server, frames, tmp_path):
    """Issue 23.7: a stop before the first cycle still writes summary.json with its reason."""
    server.faults.abort_after = 0.05
    code = main(pick_args(server.port, frames, tmp_path, CONFIRM_FLAG, "--cycles", "1"))
    assert code == 1
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["cycles"] == [] and "stopped before the first cycle" in summary["stop_reason"]
    assert "ABORTED" in summary["stop_reason"]


def test_the_first_run_command_of_the_docs_can_pick_at_speed_scale_0_1(server, frames, tmp_path):
    """Issue 23.1: at --speed-scale 0.1 the straight lines are slowed too, so a grasp is tried
    (before: every candidate was refused, "descend: LARM_JOINT1 at 0.26 rad/s > 0.23 rad/s")."""
    rc = main(pick_args(server.port, frames, tmp_path, CONFIRM_FLAG, "--speed-scale", "0.1",
                        "--cycles", "1", "--max-failures", "1", "--no-verify"))
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    (cycle,) = summary["cycles"]
    assert "speed limit" not in cycle["reason"] and "rad/s" not in cycle["reason"], cycle
    assert cycle["outcome"] in {"success", "empty_grasp"}, cycle
    assert rc == 0
    for goal in server.goals:  # every goal within 0.1 x the real limits
        vmax = np.array([JOINT_BY_NAME[n].velocity for n in goal["names"]]) * 0.1
        assert np.all(np.array(goal["max_velocity"]) <= vmax * (1 + 1e-6) + 1e-9), goal["id"]


def test_wrong_intrinsics_are_refused_before_the_first_pick(server, frames, tmp_path):
    """Issue 23.3: fx = fy = 900 in the camera's calibration: the start-of-run cell check
    refuses to pick, naming the calibration (before: clearing picks on bare table)."""
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    for f in frames.iterdir():
        data = f.read_bytes()
        if f.suffix == ".json":
            meta = json.loads(data)
            meta["fx"] = meta["fy"] = 900.0
            data = json.dumps(meta).encode()
        (wrong / f.name).write_bytes(data)
    logs = tmp_path / "logs"
    code = main(pick_args(server.port, wrong, logs, CONFIRM_FLAG, "--cycles", "2"))
    assert code == 1
    (run,) = logs.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    (cycle,) = summary["cycles"]
    assert cycle["outcome"] == "fault" and "cell check failed" in cycle["reason"]
    assert "fx 900.0" in cycle["reason"] and not server.dio  # the hand never moved


def test_a_masses_file_of_other_parts_is_refused_before_connecting(server, frames, tmp_path,
                                                                   caplog):
    masses = tmp_path / "masses.json"
    masses.write_text(json.dumps({"format": 1, "arms": {"larm": {
        "kinds": [{"nominal_kg": 0.070, "samples_kg": [0.07, 0.07, 0.07]},
                  {"nominal_kg": 0.0245, "samples_kg": []}]}}}))
    with caplog.at_level(logging.ERROR):
        assert main(pick_args(server.port, frames, tmp_path / "logs", CONFIRM_FLAG,
                              "--masses", str(masses))) == 2
    assert "another part set" in caplog.text
    assert server.connections == 0 and not server.goals
