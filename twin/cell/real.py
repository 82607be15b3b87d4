"""``twin pick --driver nextage``: the twin's pick cycle on the real NEXTAGE.

The same PickCycle and planner drive the real arm through ``drivers.nextage``. The twin still
checks every planned motion against the cell (a ``TwinWorld([])`` without parts, its robot
kept at the measured joints) and provides the geometry for the rerun recordings. There is no
oracle on the real cell: a closed hand counts as a pick ("count not verified").

Safety defaults: the run refuses to start without the operator's confirmation; joint speeds
are scaled by 0.25; the driver refuses trajectories off the measured start or beyond the
limits, stops on stale joint states or a lost connection, and latches any fault (the run ends;
a new run is the explicit, human restart).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from drivers.base import CellDriver
from drivers.depth_source import DepthSource, WithBinRoi
from drivers.errors import DriverError
from planner.layout import CellLayout
from planner.motion.pick import PickPlan
from planner.nextage import JOINT_BY_NAME
from planner.presets import preset
from planner.verify.load import LoadConfig
from planner.verify.mass_book import PartMassBook
from twin.cell.attempts import AttemptLog
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.driver_factories import nextage_driver
from twin.cell.judges import WidthJudge
from twin.cell.mass_file import read_masses, save_masses, with_saved_masses
from twin.cell.observer import CycleObserver, CycleObserverBase
from twin.cell.ops import Ranker
from twin.cell.outcome import CycleResult
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full, staging_config
from twin.cell.recovery import RecoveryConfig
from twin.cell.run import RunReport, RunSummary, move_to, new_run_dir, run_picks, write_summary
from twin.cell.run_config import REAL_SPEED_SCALE, PickRunConfig, RealCellConfig
from twin.cell.start_check import StartChecked, cell_geometry, checked_areas
from twin.cell.strategy import strategy_for
from twin.cell.telemetry import RunRecorder
from twin.sim.collision import CellCollisionChecker
from twin.sim.part_set import pile_parts
from twin.sim.pile import pile_kind
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)
CONFIRM_FLAG = "--i-understand-this-moves-a-real-robot"


def speed_problem(pick: PickPlan, speed_scale: float) -> str | None:
    """The first phase whose joint velocities exceed the limits x ``speed_scale``, or None.

    The driver would refuse such a phase; every phase is planned at the speed scale (the
    straight lines too), so this is a last check, and the reason names the run's own limit.
    """
    names = ("CHEST_JOINT0",) + tuple(f"{pick.arm.upper()}_JOINT{i}" for i in range(6))
    vmax = np.array([JOINT_BY_NAME[n].velocity for n in names]) * speed_scale
    for phase, seg in pick.phases.items():
        if len(seg.t) > 1:
            v = np.abs(np.diff(seg.q, axis=0) / np.diff(seg.t)[:, None]).max(axis=0)
            if np.any(v > vmax):
                j = int(np.argmax(v / vmax))
                return (f"over this run's own speed limit (speed scale {speed_scale:.2f}): "
                        f"{phase}: {names[j]} at {v[j]:.2f} rad/s > {vmax[j]:.2f} rad/s")
    return None


def real_camera(cfg: RealCellConfig) -> DepthSource:
    """The depth source of a real run: a replayed folder or a ROS topic (needs hand-eye)."""
    from drivers.handeye import load_handeye

    pose = load_handeye(cfg.handeye).world_T_cam if cfg.handeye else None
    if cfg.camera_dir is not None:
        from drivers.file_camera import FileCamera

        return FileCamera(cfg.camera_dir, world_T_cam=pose, loop=cfg.camera_loop)
    if pose is None:
        raise ValueError("--camera-topic needs --handeye (the camera pose in the cell)")
    from drivers.nextage.ros_camera import RosCameraConfig, RosDepthCamera

    return RosDepthCamera(RosCameraConfig(image_topic=cfg.camera_topic or ""), pose)


def bin_interior_corners(layout: CellLayout) -> npt.NDArray[np.float64]:
    """(8, 3) world corners of the layout's bin interior, at floor and rim height [m]."""
    b = layout.bin
    (cx, cy), (hx, hy) = b.center_xy, b.inner_half
    return np.array([[cx + sx * hx, cy + sy * hy, z] for sx in (-1, 1) for sy in (-1, 1)
                     for z in (b.floor_z, b.rim_z)])


def _refusal(cfg: PickRunConfig) -> str | None:
    """Why the run must not start, or None."""
    real = cfg.real
    if not real.confirmed:
        return ("refusing to run: --driver nextage moves a REAL robot. Clear the cell, keep "
                f"the e-stop in reach, then add {CONFIRM_FLAG}")
    if real.robot is None:
        return "--driver nextage needs --host (the robot PC running rosbridge_server)"
    if not (real.camera_dir or real.camera_topic):
        return "--driver nextage needs --camera-topic TOPIC or --camera-dir DIR"
    load = load_config(cfg) if cfg.masses_file is not None else None
    if load is not None and load.learn_masses:  # a masses file of another part set
        return read_masses(cfg.masses_file, {cfg.arm: PartMassBook(load)})
    return None


class OutcomeLog(CycleObserverBase):
    """One INFO line per cycle outcome (a real cell has no progress bar to watch)."""

    def on_outcome(self, result: CycleResult) -> None:
        """Log the cycle's outcome and reason."""
        log.info("cycle %d: %s (%s)", result.cycle, result.outcome, result.reason)


def run_real(cfg: PickRunConfig, ranker: Ranker | None = None,
             observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Run pick cycles on the real robot; exit code 0 ok, 1 a fault, 2 refused or unreachable.

    ``ranker`` re-orders the candidates for ``--method cnn`` (loaded before anything
    connects).

    Order: refuse without the confirmation; connect (typed failure); move each arm to the
    observe pose at the reduced speed after a collision check; run the cycles (each ends in a
    typed outcome; a fault ends the run); disconnect (cancels anything still active).
    """
    problem = _refusal(cfg)
    if problem:
        log.error("%s", problem)
        return RunReport(summary=None, run_dir=None, exit_code=2)
    real = cfg.real
    assert real.robot is not None  # _refusal
    if real.speed_scale > REAL_SPEED_SCALE:
        log.warning("speed scale %.2f is above the reduced real-robot default %.2f",
                    real.speed_scale, REAL_SPEED_SCALE)
    camera = StartChecked(WithBinRoi(real_camera(real), bin_interior_corners(cfg.layout)),
                          cell_geometry(cfg.layout),  # the first frame is checked (calibration)
                          areas=checked_areas(cfg.layout, cfg.arm) if cfg.verify else None)
    driver = nextage_driver(real.robot, camera)
    # the cell without parts, built from the run's layout: collision checks and recordings
    world = TwinWorld([], layout=cfg.layout)
    t_run = time.monotonic()

    def clock() -> float:  # the recordings' time axis: run wall time
        return time.monotonic() - t_run

    def sync() -> None:  # the twin's robot at the measured joints
        try:
            world.data.qpos[world.robot_qpos] = driver.read_joints().position
        except DriverError as e:  # stale or faulted: keep the last pose (the driver stops)
            log.warning("twin not synced: %s", e)
        world.data.time = clock()
        mujoco.mj_kinematics(world.model, world.data)

    try:
        driver.connect()
    except DriverError as e:
        log.error("%s", e)
        return RunReport(summary=None, run_dir=None, exit_code=2)
    run_id, run_dir = new_run_dir(cfg, cfg.method)
    try:
        checker = CellCollisionChecker(world)
        problem = move_to_observe(driver, checker, sync, real.speed_scale, cfg.layout)
        if problem:
            log.error("not moving: the way to the observe pose %s. %s", problem, START_POSE_HINT)
            write_summary(run_dir, RunSummary((), f"refused before the first cycle: the way "
                                              f"to the observe pose {problem}"), driver="nextage")
            return RunReport(summary=None, run_dir=run_dir, exit_code=2)

        def check(pick: PickPlan) -> str | None:
            sync()
            return checker.check(pick) or speed_problem(pick, real.speed_scale)

        recorder = RunRecorder(run_dir, run_id, world, cfg.arm, stream=cfg.stream, clock=clock,
                               sync=sync, replay=True)
        # every camera-checked attempt, for `twin learn` (labels from the verdicts only)
        attempts = ((AttemptLog(run_dir, preset(cfg.preset), cfg.method),) if cfg.verify
                    else ())
        cycle = PickCycle(
            driver, WidthJudge(),
            CycleConfig(method=cfg.method, arm=cfg.arm, speed_scale=real.speed_scale,
                        planner=preset(cfg.preset), staging=staging_config(cfg.arm, cfg.layout),
                        layout=cfg.layout, load=load_config(cfg),
                        recovery=RecoveryConfig(clump_shakes=cfg.clump_shakes)),
            observe_pose(cfg.arm, cfg.layout), drop_pose(cfg.arm, cfg.layout),
            strategy=strategy_for(cfg.verify), ranker=ranker, motion_check=check,
            observers=(recorder, OutcomeLog(), *attempts, *observers))
        try:  # the masses learned stand even if the run ends in a driver error
            summary = run_picks(with_saved_masses(cycle, cfg, cfg.arm), cfg.cycles,
                                cfg.max_failures)
        finally:
            save_masses(cfg, {cfg.arm: cycle.ops.masses})
    except DriverError as e:  # the move to the observe pose failed: already stopped
        log.error("stopped before the first cycle: %s", e)
        write_summary(run_dir, RunSummary((), f"stopped before the first cycle: {e}"),
                      driver="nextage")
        return RunReport(summary=None, run_dir=run_dir, exit_code=1)
    finally:
        driver.disconnect()
    write_summary(run_dir, summary, driver="nextage", verify=cfg.verify, method=cfg.method,
                  preset=cfg.preset,
                  cell=cfg.layout.to_dict())
    code = 1 if any(r.outcome == "fault" for r in summary.results) else 0
    return RunReport(summary=summary, run_dir=run_dir, exit_code=code)


def load_config(cfg: PickRunConfig) -> LoadConfig | None:
    """The load check of a verified real run: the nominal masses of ``cfg.parts``'s kinds
    (their part definitions); None without ``--verify`` or ``--load-check``. It runs only
    where the driver reads a wrist sensor on the picking arm (``--wrench-topic``)."""
    if not (cfg.verify and cfg.load_check):
        return None
    kinds = sorted(set(pile_parts(pile_kind(cfg.parts))))
    parts = TwinWorld(kinds)
    return LoadConfig(part_masses=parts.nominal_part_masses(),
                      part_widths=parts.nominal_part_widths(), learn_masses=cfg.learned_masses)


START_POSE_HINT = (
    "Bring the robot to a start pose clear of the table and start again: goOffPose(), or the "
    "lab start pose lab_init (larm 23, -25.7, -127.5, -7, 0, 0 deg; rarm -10, -25.7, -127.5, "
    "0, 0, 0 deg). Not goInitial(): on this cell it puts the fingers ~3 cm into the table top")


def move_to_observe(driver: CellDriver, checker: CellCollisionChecker,
                    sync: Callable[[], None], speed_scale: float,
                    layout: CellLayout | None = None) -> str | None:
    """Each arm (with the torso) to its observe pose, every move checked against the cell.

    Returns:
        None when both arms arrived, else the contact the next move would make (not sent).
    """
    def check(move: PickPlan) -> str | None:
        problem = checker.check(move)
        if problem is None:
            log.info("%s to the observe pose: %.1f s at speed scale %.2f", move.arm,
                     move.phases["observe"].duration, speed_scale)
        return problem

    return move_to(driver, observe_pose_full(layout), speed_scale=speed_scale, check=check,
                   sync=sync)
