"""One pick cycle: capture -> plan -> first reachable grasp -> execute -> verify -> record.

The cycle only talks to a ``CellDriver`` and a ``Verifier``, so the same code runs the twin
and the real cell. Every cycle ends in exactly one typed outcome.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from drivers.base import CellDriver, GripperCommand, GripperState, JointState
from drivers.errors import DriverError, ExecutionFault, TrajectoryRejectedError
from planner.config import PlannerConfig
from planner.errors import PlannerError, PlanningError, UnreachableError
from planner.grasp.grasps import Method, PlanResult
from planner.grasp.plan import plan
from planner.motion.pick import PickPlan, plan_pick
from planner.motion.trajectory import arm_limits, plan_segment, split_groups
from planner.types import DepthFrame, Transform
from planner.verify.config import VerifyConfig
from twin.cell.joints import arm_q7
from twin.cell.observer import CycleObserver
from twin.cell.verified import RecoveryConfig, VerifiedPicking
from twin.cell.verifiers import LiftVerdict, Verifier

log = logging.getLogger(__name__)

Outcome = Literal["success", "success_after_retry", "multi_pick", "multi_delivered",
                  "returned_to_bin", "empty_grasp", "no_grasp", "unreachable", "fault"]
OUTCOMES: tuple[Outcome, ...] = ("success", "success_after_retry", "multi_pick",
                                 "multi_delivered", "returned_to_bin", "empty_grasp", "no_grasp",
                                 "unreachable", "fault")
"""``multi_pick``: an unverified pick lifted more than one part (the twin's oracle says so).
With the camera check (``--verify``): ``success_after_retry`` = one part delivered after earlier
tries were rejected; ``returned_to_bin`` = the check found more than one part and put them
back; ``multi_delivered`` = more than one part reached the tray although the check counted one
(a false accept, known only in the twin)."""
EMPTY_WIDTH = 0.001  # m; fingers closed this far mean nothing is between them
SETTLE_GAP = 0.004  # rad; a phase may start this far off the measured joints (driver: 0.01)
MAX_SETTLE_GAP = 0.05  # rad; beyond this a start mismatch is a real fault, not drift


Ranker = Callable[[DepthFrame, PlanResult], PlanResult]
"""Re-orders the planner's candidates (the learned ranker of ``--method cnn``)."""
MotionCheck = Callable[[PickPlan], "str | None"]
"""Returns why a planned pick must not run (a collision, a speed limit), or None."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CycleConfig:
    """Pick cycle settings.

    Attributes:
        method: grasp ranking method.
        arm: picking arm.
        max_candidates: ranked grasps tried for reachability before giving up.
        speed_scale: joint-space speed scaling in (0, 1].
        pregrasp_height: pre-grasp height above the grasp [m]; raised to ``rim_clearance``
            above the bin rim when that is higher, since a pre-grasp inside the bin makes the
            joint-space approach clip the walls.
        lift_height: straight lift after closing [m] (the oracle judges at its top).
        rim_z: world z of the bin rim [m]; rim_clearance: TCP clearance over it [m].
        transfer_height: world z [m] the hand rises to before moving to the tray.
        planner: planner parameters.
        verify: check every pick with the bin camera at the staging spot and recover
            (``twin.cell.verified``); only parts counted as one reach the tray.
        staging: the camera check's settings (staging spot, thresholds).
        recovery: what a verified cycle does when a check fails.
    """

    method: Method = "topology"
    arm: Literal["larm", "rarm"] = "larm"
    max_candidates: int = 5
    speed_scale: float = 1.0
    pregrasp_height: float = 0.10
    lift_height: float = 0.15
    rim_z: float = 1.039
    rim_clearance: float = 0.08
    transfer_height: float = 1.17
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    verify: bool = False
    staging: VerifyConfig = field(default_factory=VerifyConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)

    def __post_init__(self) -> None:
        if self.arm not in ("larm", "rarm"):
            raise ValueError(f"arm must be larm or rarm, got {self.arm!r}")
        if self.method not in ("topology", "graspability"):
            raise ValueError(f"method must be topology or graspability, got {self.method!r}")
        if not 0 < self.speed_scale <= 1 or self.max_candidates < 1:
            raise ValueError("speed_scale must be in (0, 1] and max_candidates >= 1")


@dataclass(frozen=True, slots=True)
class CycleResult:
    """One cycle's outcome and timings.

    Attributes:
        cycle: index.
        outcome: typed outcome.
        reason: detail (no_grasp reason, fault message, ...).
        n_lifted: parts lifted (None when unknown).
        grasp_rank: rank of the executed grasp (0 = best), None if none ran.
        candidates_tried: grasps checked for reachability.
        capture_ms, plan_ms, motion_ms: wall times [ms] of capture, grasp planning, IK + ruckig.
        execute_s: wall time [s] spent executing; sim_s: robot motion time [s].
        cycle_s: wall time [s] of the whole cycle.
        tries: grasp attempts executed in this cycle (retries of a verified pick included).
        verdict: the camera check's last verdict ("none", "one", "several"), None unchecked.
        delivered: parts that reached the output tray (twin oracle; None on a real cell).
        planned: a plan was computed (its timings are meaningful). The plan itself goes to
            the observers only: a run keeps every result, and plans hold full-frame maps.
    """

    cycle: int
    outcome: Outcome
    reason: str | None
    n_lifted: int | None
    grasp_rank: int | None
    candidates_tried: int
    capture_ms: float
    plan_ms: float
    motion_ms: float
    execute_s: float
    sim_s: float
    cycle_s: float
    tries: int = 0
    verdict: str | None = None
    delivered: int | None = None
    planned: bool = False


class PickCycle:
    """Runs pick cycles on a driver, scoring each with a verifier.

    Args:
        driver: the cell (sim or real).
        verifier: judges each lift.
        cfg: cycle settings.
        home: (7,) [torso, J0..J5] observe pose of the arm [rad].
        drop: (4, 4) TCP pose over the output tray.
        ranker: re-orders the planner's candidates (None: the planner's order).
        motion_check: vetoes a planned pick (collision, speed); its grasp counts as unreachable.
        observers: told every step of every cycle, in order.
    """

    def __init__(self, driver: CellDriver, verifier: Verifier, cfg: CycleConfig,
                 home: np.ndarray, drop: Transform, *, ranker: Ranker | None = None,
                 motion_check: MotionCheck | None = None,
                 observers: Sequence[CycleObserver] = ()) -> None:
        self.driver = driver
        self.verifier = verifier
        self.cfg = cfg
        self.home = np.asarray(home, dtype=np.float64)
        self.drop = drop
        self.limits = arm_limits(cfg.arm)
        self.ranker = ranker
        self.motion_check = motion_check
        self.observers = tuple(observers)
        # the last depth frame that showed the staging spot empty (verified picks compare
        # against it; None until a check has seen the spot empty)
        self.staging_reference: DepthFrame | None = None

    def _event(self, text: str) -> None:
        log.debug(text)
        for o in self.observers:
            o.on_event(text)

    def _execute(self, pick: PickPlan, phase: str) -> float:
        # the arm ends a fast phase (or a gripper stroke) a few mrad off; not before the lift,
        # where the closed fingers hold the part against the pile
        duration = self._settle_to(pick.phases[phase].q[0]) if phase != "lift" else 0.0
        planned = pick.trajectories(phase)
        report = self.driver.execute(list(planned.values()))
        for o in self.observers:
            o.on_executed(phase, planned, report)
        return duration + report.duration

    def _settle_to(self, q_start: np.ndarray) -> float:
        """Close a small gap [rad] between where the arm is and where a phase starts.

        After a fast joint-space transfer with parts hanging from the hand, or while the
        gripper strokes, the arm can end a few mrad off the next phase's planned start (seen:
        14.7 mrad of torso before a lay-down), which the driver refuses. A gap above
        SETTLE_GAP is closed by a short joint-space segment, planned and checked like any
        other; a gap above MAX_SETTLE_GAP is left for the driver to refuse.
        """
        q_now = arm_q7(self.driver.read_joints(), self.cfg.arm)
        gap = float(np.max(np.abs(q_now - q_start)))
        if not SETTLE_GAP < gap < MAX_SETTLE_GAP:
            return 0.0
        segment = plan_segment(q_now, q_start, self.limits, speed_scale=self.cfg.speed_scale)
        planned = split_groups(segment, self.cfg.arm)
        report = self.driver.execute(list(planned.values()))
        for o in self.observers:
            o.on_executed("settle", planned, report)
        return report.duration

    def _gripper(self, command: GripperCommand) -> GripperState:
        state = self.driver.gripper(self.cfg.arm, command)
        for o in self.observers:
            o.on_gripper(self.cfg.arm, command, state)
        return state

    def _choose(self, result: PlanResult, state: JointState) -> tuple[int | None, PickPlan | None,
                                                                       int, float, str | None]:
        """First ranked grasp with a full motion plan; returns (rank, plan, tried, ms, why)."""
        t0 = time.perf_counter()
        q_home = arm_q7(state, self.cfg.arm)
        why = None
        tried = 0
        for rank, grasp in enumerate(result.grasps[: self.cfg.max_candidates]):
            tried += 1
            if grasp.world_T_grasp is None:
                why = "grasp has no world pose (no hand-eye calibration)"
                continue
            c = self.cfg
            pregrasp = max(c.pregrasp_height, c.rim_z + c.rim_clearance - grasp.world_T_grasp[2, 3])
            try:
                pick = plan_pick(c.arm, q_home, grasp.world_T_grasp, self.drop, self.limits,
                                 pregrasp, c.lift_height, speed_scale=c.speed_scale,
                                 transfer_height=c.transfer_height)
                problem = self.motion_check(pick) if self.motion_check else None
                if problem:
                    raise UnreachableError(problem)
            except UnreachableError as e:
                why = f"unreachable: {e}"
                self._event(f"grasp #{rank + 1} skipped, {why}")
                continue
            except PlanningError as e:
                why = f"motion planning failed: {e}"
                self._event(f"grasp #{rank + 1} skipped, {why}")
                continue
            return rank, pick, tried, (time.perf_counter() - t0) * 1e3, None
        return None, None, tried, (time.perf_counter() - t0) * 1e3, why

    def run_once(self, cycle: int) -> CycleResult:
        """One full cycle; never raises for robot or planning trouble (typed outcome instead)."""
        for o in self.observers:
            o.on_cycle_start(cycle)
        self.verifier.start_cycle()
        result = self._run_once(cycle)
        delivered = self.verifier.delivered(self.cfg.arm)
        if delivered is not None:
            result = dataclasses.replace(result, delivered=delivered)
            if self.cfg.verify and delivered > 1:  # only the twin can know: a false accept
                result = dataclasses.replace(result, outcome="multi_delivered",
                                             reason=f"{delivered} parts reached the tray")
        for o in self.observers:
            o.on_outcome(result)
        return result

    def interrupted(self, cycle: int) -> CycleResult:
        """The operator stopped the run mid-cycle: hold the robot, close the cycle as a fault."""
        try:
            self.driver.stop()
        except DriverError as e:
            log.warning("stop after the interrupt failed: %s", e)
        result = self._result(cycle, time.perf_counter(), {}, "fault",
                              "interrupted by the operator")
        self._event(f"cycle {cycle}: interrupted by the operator; robot stopped")
        for o in self.observers:
            o.on_outcome(result)
        return result

    def _run_once(self, cycle: int) -> CycleResult:
        t_cycle = time.perf_counter()
        timings = {"capture_ms": 0.0, "plan_ms": 0.0}
        try:
            t0 = time.perf_counter()
            frame = self.driver.capture()
            timings["capture_ms"] = (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            result = plan(frame, self.cfg.method, self.cfg.planner)
            if self.ranker is not None:
                result = self.ranker(frame, result)
            if result.reason == "bin_empty" and frame.roi is None:
                # without the bin's ROI the floor around the bin set the floor estimate: a
                # full bin can read as empty, so the run must not end as "bin empty"
                result = dataclasses.replace(result, reason="bin_empty_unverified")
            timings["plan_ms"] = (time.perf_counter() - t0) * 1e3
        except PlannerError as e:
            return self._result(cycle, t_cycle, timings, "no_grasp", f"invalid_frame: {e}")
        except DriverError as e:
            return self._result(cycle, t_cycle, timings, "fault", f"capture failed: {e}")
        if self.cfg.verify:
            verified = VerifiedPicking(self, self.cfg.staging, self.cfg.recovery)
            return verified.run(cycle, frame, result, timings, t_cycle)
        return self.pick_from(result, cycle, frame=frame, t_cycle=t_cycle, timings=timings)

    def _result(self, cycle: int, t_cycle: float, timings: dict[str, float], outcome: Outcome,
                reason: str | None = None, n: int | None = None, rank: int | None = None,
                tried: int = 0, sim_s: float = 0.0, result: PlanResult | None = None
                ) -> CycleResult:
        return CycleResult(cycle=cycle, outcome=outcome, reason=reason, n_lifted=n,
                           grasp_rank=rank, candidates_tried=tried,
                           capture_ms=timings.get("capture_ms", 0.0),
                           plan_ms=timings.get("plan_ms", 0.0),
                           motion_ms=timings.get("motion_ms", 0.0),
                           execute_s=timings.get("execute_s", 0.0), sim_s=sim_s,
                           cycle_s=time.perf_counter() - t_cycle, planned=result is not None)

    def _plan_chosen(self, result: PlanResult, frame: DepthFrame | None, rank: int | None,
                     plan_ms: float) -> None:
        for o in self.observers:
            if frame is not None:
                o.on_frame(frame)
            o.on_plan(result, frame, rank, plan_ms)

    def pick_from(self, result: PlanResult, cycle: int = 0, *, frame: DepthFrame | None = None,
                  t_cycle: float | None = None, timings: dict[str, float] | None = None,
                  probe: bool = False) -> CycleResult:
        """Pick the first reachable grasp of ``result`` (ranked), execute it and judge it.

        ``probe`` stops right after the judged lift, parts still in the hand: for the twin,
        which then restores its snapshot (``twin dataset``); never on a real cell.
        """
        t_cycle = time.perf_counter() if t_cycle is None else t_cycle
        timings = dict(timings or {})

        def done(outcome: Outcome, reason: str | None = None, n: int | None = None,
                 rank: int | None = None, tried: int = 0, sim_s: float = 0.0) -> CycleResult:
            return self._result(cycle, t_cycle, timings, outcome, reason, n, rank, tried, sim_s,
                                result)

        if not result.grasps:
            self._plan_chosen(result, frame, None, timings.get("plan_ms", 0.0))
            return done("no_grasp", result.reason)
        try:
            state = self.driver.read_joints()
        except DriverError as e:
            return done("fault", f"joint state: {e}")
        rank, pick, tried, timings["motion_ms"], why = self._choose(result, state)
        if (pick is None and result.method == "topology" and isinstance(frame, DepthFrame)
                and self.cfg.planner.select.search == "regions"):
            # The last fallback of docs/algorithm.md §7, extended to reach: when no
            # low-entanglement grasp can be reached (or would hit the cell), rank by plain
            # graspability over the whole bin.
            # (search="candidates" already ranks graspability's own grasps: nothing to add.)
            t0 = time.perf_counter()
            fallback = plan(frame, "graspability", self.cfg.planner)
            timings["plan_ms"] = timings.get("plan_ms", 0.0) + (time.perf_counter() - t0) * 1e3
            rank2, pick, tried2, ms, why2 = self._choose(fallback, state)
            timings["motion_ms"] += ms
            tried += tried2
            if pick is not None:
                self._event(f"no reachable low-E grasp ({why}); fell back to global graspability")
                result, rank, why = fallback, rank2, None
            else:
                why = why2 or why
        self._plan_chosen(result, frame, rank, timings.get("plan_ms", 0.0))
        if pick is None:
            return done("unreachable", why, tried=tried)
        for o in self.observers:
            o.on_motion(pick)
        t0 = time.perf_counter()
        sim_s = 0.0
        try:
            self._gripper("open")
            sim_s += self._execute(pick, "approach")
            self.verifier.before_pick()
            sim_s += self._execute(pick, "descend")
            closed = self._gripper("close")
            width = closed.width
            sim_s += self._execute(pick, "lift")
            verdict = self.verifier.after_lift(self.cfg.arm, width)
            for o in self.observers:
                o.on_verdict(verdict, width)
            if not probe:
                sim_s += self._finish(pick, width)
        except (ExecutionFault, TrajectoryRejectedError, DriverError) as e:
            timings["execute_s"] = time.perf_counter() - t0
            try:
                self.driver.stop()
            except DriverError:
                pass
            return done("fault", f"{type(e).__name__}: {e}", rank=rank, tried=tried, sim_s=sim_s)
        timings["execute_s"] = time.perf_counter() - t0
        outcome, reason = judge(verdict, width, closed.measured)
        self._event(f"cycle {cycle}: {outcome} ({reason})")
        return dataclasses.replace(done(outcome, reason, verdict.n_lifted, rank, tried, sim_s),
                                   tries=1)

    def _finish(self, pick: PickPlan, width: float) -> float:
        """After the judged lift: to the tray and back, or straight home with an empty hand."""
        sim_s = self._execute(pick, "raise") if "raise" in pick.phases else 0.0
        if width < EMPTY_WIDTH:
            return sim_s + self._return_home()
        sim_s += self._execute(pick, "transfer")
        self._gripper("open")
        return sim_s + self._execute(pick, "retreat")

    def _return_home(self) -> float:
        """Empty hand after the lift: go straight back to the observe pose."""
        state = self.driver.read_joints()
        segment = plan_segment(arm_q7(state, self.cfg.arm), self.home, self.limits,
                               speed_scale=self.cfg.speed_scale)
        self._gripper("open")
        planned = split_groups(segment, self.cfg.arm)
        report = self.driver.execute(list(planned.values()))
        for o in self.observers:
            o.on_executed("home", planned, report)
        return report.duration


def judge(verdict: LiftVerdict, width: float, measured: bool = True) -> tuple[Outcome, str]:
    """Outcome of a completed pick from the lift verdict and the closed finger gap [m].

    ``measured`` False: ``width`` is the hand's nominal value, not a sensor reading, so it
    is neither reported nor used to call the grasp empty (issue 23.6).
    """
    if verdict.n_lifted is None and not measured:
        return "success", ("hand closed, no width sensor: whether it holds anything is unknown "
                           "(count not verified)")
    if width < EMPTY_WIDTH:
        return "empty_grasp", f"fingers closed to {width * 1000:.1f} mm"
    if verdict.n_lifted is None:  # a cell without an oracle: trust the gripper width
        return "success", f"holding something {width * 1000:.1f} mm wide (count not verified)"
    if verdict.n_lifted == 0 or not verdict.held:
        return "empty_grasp", f"{verdict.n_lifted} lifted, {verdict.held} held"
    if verdict.n_lifted == 1:
        return "success", "exactly one part lifted"
    return "multi_pick", f"{verdict.n_lifted} parts lifted"
