"""``twin pick --driver nextage``: the twin's pick cycle on the real NEXTAGE.

The same PickCycle and planner drive the real arm through ``drivers.nextage``. The twin still
checks every planned motion against the cell (a ``TwinWorld([])`` without parts, its robot
kept at the measured joints) and provides the geometry for the rerun recordings. There is no
oracle on the real cell: a closed hand counts as a pick ("count not verified").

Safety defaults: the run refuses to start without ``--i-understand-this-moves-a-real-robot``;
joint speeds are scaled by 0.25; the driver refuses trajectories off the measured start or
beyond the limits, stops on stale joint states or a lost connection, and latches any fault
(the run ends; a new run is the explicit, human restart).
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from drivers.errors import DriverError
from drivers.nextage_config import DIO_SERVICE, HandConfig, NextageConfig
from drivers.registry import make_driver
from planner.motion import arm_limits, plan_segment, split_groups
from planner.nextage import GROUPS, JOINT_BY_NAME, JOINT_NAMES
from planner.pick import PickPlan
from twin.collision import CellCollisionChecker
from twin.cycle import CycleConfig, CycleResult, LiftVerdict, PickCycle, arm_q7
from twin.methods import method_setup
from twin.poses import drop_pose, observe_pose, observe_pose_full
from twin.run import RunSummary, run_picks, success_rate, write_summary
from twin.telemetry import CycleRecorder
from twin.world import TwinWorld

if TYPE_CHECKING:  # torch is an optional extra: only its type here
    from planner.learned import CnnRanker

log = logging.getLogger(__name__)
CONFIRM_FLAG = "--i-understand-this-moves-a-real-robot"
REAL_SPEED_SCALE = 0.25


def _pins(text: str) -> tuple[int, int]:
    try:
        close, open_ = (int(x) for x in text.split(","))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"pins are CLOSE,OPEN DO numbers, got {text!r}") from e
    return close, open_


def add_real_args(p: argparse.ArgumentParser) -> None:
    """The real-robot options of ``twin pick`` (used with ``--driver nextage``)."""
    g = p.add_argument_group("real robot (--driver nextage)")
    g.add_argument("--host", help="robot PC running rosbridge_server and hrpsys_ros_bridge")
    g.add_argument("--port", type=int, default=9090, help="rosbridge websocket port (9090)")
    cam = g.add_mutually_exclusive_group()
    cam.add_argument("--camera-topic", help="ROS depth image topic (32FC1 m or 16UC1 mm)")
    cam.add_argument("--camera-dir", type=Path, help="replay depth files from this folder")
    g.add_argument("--camera-loop", action="store_true", help="replay the folder in a loop")
    g.add_argument("--handeye", type=Path,
                   help="hand-eye TOML with world_T_cam (see config/handeye.example.toml)")
    g.add_argument("--speed-scale", type=float, default=REAL_SPEED_SCALE,
                   help=f"joint speed scale in (0, 1] (default {REAL_SPEED_SCALE})")
    g.add_argument(CONFIRM_FLAG, dest="confirm_real", action="store_true",
                   help="required: confirms that the cell is clear and the e-stop at hand")
    g.add_argument("--dio-service", default=DIO_SERVICE, help="digital-output service")
    g.add_argument("--dio-left-pins", type=_pins, default=(23, 24), help="CLOSE,OPEN (23,24)")
    g.add_argument("--dio-right-pins", type=_pins, default=(21, 22), help="CLOSE,OPEN (21,22)")
    g.add_argument("--dio-bytes", type=int, default=4, help="digital-output bytes (4)")
    g.add_argument("--gripper-settle", type=float, default=0.5, help="valve stroke time [s]")


class WidthVerifier:
    """The real cell's verifier: no part count; ``judge`` trusts the gripper width."""

    def before_pick(self) -> None:
        """Nothing to snapshot."""

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Unknown count (the cycle reports "count not verified" or an empty grasp)."""
        return LiftVerdict(n_lifted=None, held=None)


def speed_problem(pick: PickPlan, speed_scale: float) -> str | None:
    """The first phase whose joint velocities exceed the limits x ``speed_scale``, or None.

    The driver would refuse such a phase; Cartesian lines are timed by TCP limits, not by the
    speed scale, so they are checked here and the grasp counts as unreachable.
    """
    names = ("CHEST_JOINT0",) + tuple(f"{pick.arm.upper()}_JOINT{i}" for i in range(6))
    vmax = np.array([JOINT_BY_NAME[n].velocity for n in names]) * speed_scale
    for phase, seg in pick.phases.items():
        if len(seg.t) > 1:
            v = np.abs(np.diff(seg.q, axis=0) / np.diff(seg.t)[:, None]).max(axis=0)
            if np.any(v > vmax):
                j = int(np.argmax(v / vmax))
                return f"{phase}: {names[j]} at {v[j]:.2f} rad/s > {vmax[j]:.2f} rad/s"
    return None


def _camera(args: argparse.Namespace):  # -> DepthSource
    from drivers.handeye import load_handeye

    pose = load_handeye(args.handeye).world_T_cam if args.handeye else None
    if args.camera_dir is not None:
        from drivers.file_camera import FileCamera

        return FileCamera(args.camera_dir, world_T_cam=pose, loop=args.camera_loop)
    if pose is None:
        raise ValueError("--camera-topic needs --handeye (the camera pose in the cell)")
    from drivers.ros_camera import RosCameraConfig, RosDepthCamera

    return RosDepthCamera(RosCameraConfig(image_topic=args.camera_topic), pose)


def run_real(args: argparse.Namespace, ranker: CnnRanker | None = None) -> int:
    """Run pick cycles on the real robot; exit code 0 ok, 1 a fault, 2 refused or unreachable.

    ``ranker`` re-orders the candidates for ``--method cnn`` (loaded by ``twin pick`` before
    anything connects).

    Order: refuse without the confirmation flag; connect (typed failure); move each arm to
    the observe pose at the reduced speed after a collision check; run the cycles (each ends
    in a typed outcome; a fault ends the run); disconnect (cancels anything still active).
    """
    if not args.confirm_real:
        log.error("refusing to run: --driver nextage moves a REAL robot. Clear the cell, keep "
                  "the e-stop in reach, then add %s", CONFIRM_FLAG)
        return 2
    if not args.host:
        log.error("--driver nextage needs --host (the robot PC running rosbridge_server)")
        return 2
    if not (args.camera_dir or args.camera_topic):
        log.error("--driver nextage needs --camera-topic TOPIC or --camera-dir DIR")
        return 2
    if args.cycles < 1 or not 0 < args.speed_scale <= 1:
        raise ValueError("--cycles must be >= 1 and --speed-scale in (0, 1]")
    if args.speed_scale > REAL_SPEED_SCALE:
        log.warning("speed scale %.2f is above the reduced real-robot default %.2f",
                    args.speed_scale, REAL_SPEED_SCALE)
    from twin.pick_cli import ARMS, print_summary
    arm = ARMS[args.arm]
    method, planner = method_setup(args.method)
    hand = HandConfig(service=args.dio_service, n_bytes=args.dio_bytes,
                      pins={"larm": args.dio_left_pins, "rarm": args.dio_right_pins},
                      settle=args.gripper_settle)
    config = NextageConfig(host=args.host, port=args.port, speed_scale=args.speed_scale,
                           hand=hand)
    driver = make_driver("nextage", config=config, camera=_camera(args))
    world = TwinWorld([])  # the cell without parts: collision checks and recordings
    t_run = time.monotonic()

    def sync() -> None:  # the twin's robot at the measured joints, time = run wall time
        try:
            world.data.qpos[world.robot_qpos] = driver.read_joints().position
        except DriverError as e:  # stale or faulted: keep the last pose (the driver stops)
            log.warning("twin not synced: %s", e)
        _set_time(world, t_run)
        mujoco.mj_kinematics(world.model, world.data)

    run_id = f"{time.strftime('%Y%m%d-%H%M%S')}_nextage_{args.method}"
    run_dir = args.logs / run_id
    if args.view:
        import rerun as rr

        rr.spawn(connect=False)
    try:
        driver.connect()
    except DriverError as e:
        log.error("%s", e)
        return 2
    try:
        checker = CellCollisionChecker(world)
        problem = move_to_observe(driver, checker, sync, args.speed_scale)
        if problem:
            log.error("not moving: the way to the observe pose %s. Bring the robot to a safe "
                      "pose (e.g. goInitial) and start again", problem)
            return 2
        cycle = PickCycle(driver, WidthVerifier(), CycleConfig(
            method=method, arm=arm, speed_scale=args.speed_scale, planner=planner),  # type: ignore[arg-type]
            observe_pose(arm), drop_pose(arm))
        cycle.rerank = ranker.rank if ranker is not None else None

        def check(pick: PickPlan) -> str | None:
            sync()
            return checker.check(pick) or speed_problem(pick, args.speed_scale)

        cycle.check_motion = check
        recs: list[CycleRecorder] = []

        def start(i: int) -> None:
            rec = CycleRecorder(run_dir, run_id, i, world, arm, view=args.view)
            recs[:] = [rec]
            cycle.on_plan = lambda res, frame, chosen, ms: (
                sync(), rec.log_frame(frame), rec.log_plan(res, frame, chosen, ms))
            cycle.on_event = lambda text: (_set_time(world, t_run), rec.log_event(text))
            cycle.on_trajectory = lambda phase, rep: _log_report(rec, world, t_run, phase, rep)

        done: list[CycleResult] = []

        def result(r: CycleResult) -> None:
            sync()
            done.append(r)
            log.info("cycle %d: %s (%s)", r.cycle, r.outcome, r.reason)
            recs[0].finish(r.outcome + (f" ({r.reason})" if r.reason else ""),
                           success_rate(done), r.cycle_s)

        summary = run_picks(cycle, args.cycles, args.max_failures, start, result)
    except DriverError as e:  # the move to the observe pose failed: already stopped
        log.error("stopped before the first cycle: %s", e)
        return 1
    finally:
        driver.disconnect()
    print_summary(summary, f"twin pick --driver nextage --host {args.host} --method "
                           f"{args.method} --arm {args.arm} --speed-scale {args.speed_scale}")
    _write_summary(run_dir, summary)
    return 1 if any(r.outcome == "fault" for r in summary.results) else 0


def move_to_observe(driver, checker: CellCollisionChecker, sync: Callable[[], None],
                    speed_scale: float) -> str | None:
    """Each arm (with the torso) to its observe pose, every move checked against the cell.

    Returns:
        None when both arms arrived, else the contact the next move would make (not sent).
    """
    target = observe_pose_full()
    for arm in ("larm", "rarm"):
        sync()
        names = GROUPS["torso"] + GROUPS[arm]
        goal = np.array([target[JOINT_NAMES.index(n)] for n in names])
        seg = plan_segment(arm_q7(driver.read_joints(), arm), goal, arm_limits(arm),
                           speed_scale=speed_scale)
        problem = checker.check(PickPlan(arm=arm, phases={"observe": seg}, ik={}))
        if problem:
            return f"of {arm} collides ({problem})"
        log.info("%s to the observe pose: %.1f s at speed scale %.2f", arm, seg.duration,
                 speed_scale)
        driver.execute(list(split_groups(seg, arm).values()))
    sync()
    return None


def _set_time(world: TwinWorld, t_run: float) -> None:
    world.data.time = time.monotonic() - t_run


def _log_report(rec: CycleRecorder, world: TwinWorld, t_run: float, phase: str, report) -> None:
    """Planned and measured joints of one phase, and the twin's bodies along the motion."""
    t = time.monotonic() - t_run - report.duration + report.t
    for ti, q in zip(t, report.q_measured, strict=True):
        world.data.qpos[world.robot_qpos] = q
        world.data.time = ti
        rec.sample_bodies(float(ti))
    _set_time(world, t_run)
    rec.log_trajectory("plan/q", JOINT_NAMES, t, report.q_commanded)
    rec.log_trajectory("exec/q", JOINT_NAMES, t, report.q_measured)
    rec.log_event(f"{phase}: {report.duration:.2f} s (planned {report.planned_duration:.2f} s),"
                  f" tracking error {report.max_tracking_error * 1000:.1f} mrad")


def _write_summary(run_dir: Path, summary: RunSummary) -> None:
    write_summary(run_dir, summary, driver="nextage")
    print(f"recordings: {run_dir}/cycle_*.rrd  (open: rerun {run_dir}/*.rrd)")  # noqa: T201
