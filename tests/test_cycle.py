"""Pick cycles end to end in the twin: typed outcomes, real grasps, recordings, limits."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from planner.grasp.grasps import Grasp, PlanResult
from planner.motion.ik import top_down_grasp_pose
from planner.nextage import JOINT_BY_NAME, JOINT_NAMES
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.observer import CycleObserverBase
from twin.cell.outcome import OUTCOMES
from twin.cell.plain import choose
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full
from twin.cell.run import move_to, run_picks
from twin.cell.telemetry import RunRecorder
from twin.cell.twin_wiring import OracleJudge
from twin.sim.camera import SimDepthCamera
from twin.sim.collision import CellCollisionChecker
from twin.sim.driver import SimDriver
from twin.sim.fixtures import interlocked_c_pair
from twin.sim.pile import PileConfig, new_pile, settle
from twin.sim.world import BIN_FLOOR_Z, TwinWorld

pytestmark = pytest.mark.slow
REQUIRED_ENTITIES = [
    "/world/camera", "/world/camera/image", "/world/camera/image/depth",
    "/world/camera/image/segments", "/world/camera/image/entanglement",
    "/world/camera/image/graspability", "/world/camera/image/grasps/ranked",
    "/world/camera/image/grasps/chosen", "/world/grasps/ranked", "/world/grasps/chosen",
    "/plan/q/LARM_JOINT0", "/exec/q/LARM_JOINT0", "/world/tcp_path", "/events",
    "/metrics/success_rate", "/world/bodies/nextage_LARM_JOINT5_Link", "/cycle/result",
    "/metrics/sim_s",
]  # fmt: skip


def _cell(world, arm="larm", method="topology", observers=(), on_step=None):
    drv = SimDriver(world, on_step=on_step)
    drv.connect()
    move_to(drv, observe_pose_full())
    cycle = PickCycle(drv, OracleJudge(world), CycleConfig(method=method, arm=arm),
                      observe_pose(arm), drop_pose(arm),
                      motion_check=CellCollisionChecker(world).check, observers=observers)
    return drv, cycle


def _os_threads() -> int:
    """Threads of this process (Linux), native ones included."""
    status = Path("/proc/self/status").read_text().splitlines()
    return int(next(line for line in status if line.startswith("Threads:")).split()[1])


threads: list[int] = []  # OS threads after each cycle of the three_cycles run


def _entities(path: Path) -> set[str]:
    return {line.split(" ")[0] for line in str(RrdReader(str(path)).store().summary()).splitlines()}


@pytest.fixture(scope="module")
def three_cycles(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    world, _ = new_pile(PileConfig(kind="mixed", count=6, seed=0))
    reports = []

    class Reports(CycleObserverBase):
        def on_executed(self, phase, planned, report):
            reports.append(report)

        def on_outcome(self, result):
            threads.append(_os_threads())

    recorder = RunRecorder(run_dir, "test-run", world, "larm")
    drv, cycle = _cell(world, observers=(recorder, Reports()), on_step=recorder.sample_bodies)
    summary = run_picks(cycle, 3, max_failures=5)
    drv.disconnect()
    return world, summary, reports, run_dir


def test_three_cycles_give_typed_outcomes_and_a_success(three_cycles):
    _, summary, _, _ = three_cycles
    assert len(summary.results) == 3
    assert all(r.outcome in OUTCOMES for r in summary.results)
    assert summary.counts["success"] >= 1
    ok = next(r for r in summary.results if r.outcome == "success")
    assert ok.n_lifted == 1 and ok.plan_ms > 0 and ok.motion_ms > 0


def test_a_run_reuses_one_recording_stream_and_one_blueprint(three_cycles):
    # rerun-sdk never frees a RecordingStream (two threads, ~2 MB each): a stream or a
    # blueprint per cycle grew long runs by ~9 MB a cycle
    _, _, _, run_dir = three_cycles
    assert len(threads) == 3 and threads[2] == threads[1], threads
    assert (run_dir / "blueprint.rbl").stat().st_size > 0


def test_picked_parts_end_in_the_drop_tray(three_cycles):
    world, summary, _, _ = three_cycles
    assert world.parts_in_tray("larm").sum() >= summary.counts["success"]


def test_every_executed_trajectory_respects_the_joint_limits(three_cycles):
    _, _, reports, _ = three_cycles
    assert reports
    lo = np.array([JOINT_BY_NAME[n].lower for n in JOINT_NAMES])
    hi = np.array([JOINT_BY_NAME[n].upper for n in JOINT_NAMES])
    vmax = np.array([JOINT_BY_NAME[n].velocity for n in JOINT_NAMES])
    for rep in reports:
        q, dt = rep.q_commanded, 0.005
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        v = np.diff(q, axis=0) / dt
        assert np.all(np.abs(v) <= vmax * (1 + 1e-6))
        a = np.diff(v, axis=0) / dt
        assert np.all(np.abs(a) <= 2.0 * vmax * (1 + 1e-3) + 1e-6)  # planning acc = 2 x vmax
        assert rep.max_tracking_error < 0.01


def test_recordings_read_back_with_the_listed_entities(three_cycles):
    _, _, _, run_dir = three_cycles
    files = sorted(run_dir.glob("cycle_*.rrd"))
    assert len(files) == 3
    entities = _entities(files[0])
    missing = [e for e in REQUIRED_ENTITIES if e not in entities]
    assert missing == []
    assert RrdReader(str(files[0])).recordings()[0].recording_id == "test-run"


def _fake_grasp(world_xyz, yaw=0.0):
    pose = top_down_grasp_pose(np.array(world_xyz, float), yaw)
    return Grasp(u=0, v=0, angle=0.0, depth=1.0, width=0.048, score=1.0, graspability=1.0,
                 entanglement=None, height=0.002, cam_T_grasp=pose, world_T_grasp=pose)


def test_unreachable_grasps_are_skipped_for_the_next_candidate():
    world = TwinWorld(["s"])
    drv, cycle = _cell(world)
    far, near = _fake_grasp([1.4, 0.9, 0.95]), _fake_grasp([0.55, 0.12, 0.93])
    rank, pick, tried, _, _ = choose(cycle.ops, PlanResult(method="graspability",
                                                          grasps=[far, near]), drv.read_joints())
    assert rank == 1 and pick is not None and tried == 2
    before = world.robot_q()
    r = cycle.pick_from(PlanResult(method="graspability", grasps=[far, far]))
    assert r.outcome == "unreachable" and "unreachable" in r.reason
    assert np.array_equal(world.robot_q(), before)  # no motion


def test_forced_pick_of_an_interlocked_pair_reports_multi_pick():
    world = TwinWorld(["c", "c"])
    interlocked_c_pair(world)
    settle(world, 1.5)  # ring b stays threaded through ring a, which lies flat
    drv, cycle = _cell(world, method="graspability")
    a_centre = world.part_positions()[0] + world.cell.part_shapes[0].data_origin
    # grasp ring a's strip on the side away from b, closing across the strip (radially)
    grasp = _fake_grasp([a_centre[0] - 0.040, a_centre[1], BIN_FLOOR_Z + 0.003], yaw=0.0)
    r = cycle.pick_from(PlanResult(method="graspability", grasps=[grasp]))
    assert r.outcome == "multi_pick", r
    assert r.n_lifted == 2


def test_observe_pose_keeps_the_camera_view_of_the_bin_clear():
    world = TwinWorld([])
    with SimDepthCamera(world) as cam:
        world.set_robot_pose(observe_pose_full())
        seen = cam.capture().depth
        u0, v0, u1, v1 = cam.bin_roi()
        world.set_robot_pose(np.zeros(15))  # arms straight down, far from the view
        world.set_part_pose  # noqa: B018 (no parts)
        import mujoco

        mujoco.mj_forward(world.model, world.data)
        world.set_robot_pose(observe_pose_full())
    assert seen[v0:v1, u0:u1].min() > 0.85  # nothing above the bin walls' tops in the ROI


def test_killed_run_leaves_earlier_cycle_files_readable(tmp_path):
    script = f"""
import os, signal
os.environ["MUJOCO_GL"] = "egl"; os.environ["RERUN"] = "on"
from twin.sim.world import TwinWorld
from twin.cell.telemetry import CycleRecorder
w = TwinWorld(["s"])
from pathlib import Path
rec = CycleRecorder(Path({str(tmp_path)!r}), "killed", 0, w, "larm")
rec.log_event("cycle 0 ran"); rec.finish("success", 1.0)
rec = CycleRecorder(Path({str(tmp_path)!r}), "killed", 1, w, "larm")
rec.log_event("cycle 1 started")
os.kill(os.getpid(), signal.SIGKILL)
"""
    env = {**os.environ, "RERUN": "on"}
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True)
    assert proc.returncode == -9
    first = tmp_path / "cycle_0000.rrd"
    assert "/events" in _entities(first)
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify",
                             str(first)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    # the killed cycle is marked partial, not left as a .rrd that looks complete
    assert not (tmp_path / "cycle_0001.rrd").exists()
    assert (tmp_path / "cycle_0001.rrd.partial").exists()


@pytest.mark.parametrize("kind", ["s", "c"])
def test_an_isolated_part_on_the_floor_is_picked_alone(kind):
    from twin.sim.fixtures import isolated_part

    world = TwinWorld([kind, "c"])
    isolated_part(world, 0, xy=(0.50, 0.10), yaw=0.4)
    settle(world, 0.5)
    drv, cycle = _cell(world)
    r = cycle.run_once(0)
    drv.disconnect()
    assert r.outcome == "success", r
    assert r.n_lifted == 1
    assert world.parts_in_tray("larm")[0]


def test_a_recovery_is_in_the_event_log_once(tmp_path, monkeypatch):
    """Issue 23.15: a recovery came as a WARN line and again as an INFO line."""
    from twin.cell.telemetry import CycleRecorder
    from twin.cell.verified import Recovery

    lines = []
    real_log = CycleRecorder.log_event

    def spy(self, text, level="INFO"):
        lines.append((text, level))
        real_log(self, text, level)

    monkeypatch.setattr(CycleRecorder, "log_event", spy)
    world, _ = new_pile(PileConfig(kind="c", count=3, seed=0))
    recorder = RunRecorder(tmp_path, "recovery-run", world, "larm")
    recorder.on_cycle_start(0)
    recorder.on_recovery(Recovery(action="clear_staging", reason="the staging spot is not empty"))
    recorder.on_event("recovery: clear_staging (the staging spot is not empty)")  # as _recover
    recorder.on_event("grasp #1 skipped")
    assert [t for t, _ in lines] == ["recovery: clear_staging (the staging spot is not empty)",
                                     "grasp #1 skipped"]
    assert lines[0][1] == "WARN"
