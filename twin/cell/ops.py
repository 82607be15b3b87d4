"""``CellOps``: the one typed seam through which a pick strategy acts on the cell.

A strategy (``twin.cell.plain``, ``twin.cell.verified``) never talks to the driver, the lift
judge or the observers directly: it captures, plans, executes phases, strokes the gripper and
reports events through these methods, so each step is written once and every observer hears
it the same way whatever the strategy.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from drivers.base import CellDriver, ForceSensing, GripperCommand, GripperState, Wrench
from drivers.errors import DriverError, TrajectoryRejectedError
from planner.errors import PlanningError, UnreachableError
from planner.grasp.grasps import PlanResult
from planner.grasp.methods import GraspMethod, grasp_method
from planner.motion.pick import PickPlan, plan_pick
from planner.motion.place import with_place, world_tcp
from planner.motion.trajectory import Segment, arm_limits, plan_segment, rebase, split_groups
from planner.types import DepthFrame, Transform
from planner.verify.laydown import load_lever_arm
from planner.verify.load import LoadReading, judge_load, payload_kg
from planner.verify.mass_book import PartMassBook
from planner.verify.tray_contents import TrayFill, release_height, tray_fill
from twin.cell.cycle_config import CycleConfig
from twin.cell.hanging import (
    TILT_MATCH,
    WRIST_ROLL,
    EmptyHand,
    PartHangsError,
    describe_hanging,
    shake_plan,
    shake_segment,
    still_hanging,
)
from twin.cell.joints import arm_q7
from twin.cell.judges import LiftJudge, LiftVerdict
from twin.cell.observer import CycleObserver

log = logging.getLogger(__name__)

SETTLE_GAP = 0.004  # rad; a phase may start this far off the measured joints (driver: 0.01)
MAX_SETTLE_GAP = 0.05  # rad; beyond this a start mismatch is a real fault, not drift
MAX_SETTLES = 2  # settle moves before a phase is re-planned from the measured joints
# rad; a phase that must not be settled (the lift) runs as planned within this gap: the driver
# accepts 0.01, and re-planning would only move the start onto where the hand already is
NO_SETTLE_RUN_GAP = 0.008

StartStep = Literal["run", "settle", "replan", "fault"]


def start_step(gap: float, settles: int, *, may_settle: bool) -> StartStep:
    """What to do before a phase planned to start ``gap`` [rad] (max over the joints) off the
    measured joints, after ``settles`` settle moves already made for it.

    "run" (within SETTLE_GAP, or NO_SETTLE_RUN_GAP when settling is not allowed: the driver
    accepts it), "settle" (a short move onto the planned start, then measure again; at most
    MAX_SETTLES), "replan" (the gap persists, the hand held by parts, or settling is not
    allowed: the phase is re-planned from the measured joints), "fault" (MAX_SETTLE_GAP or
    more: not drift, a typed fault).
    """
    if not np.isfinite(gap) or gap >= MAX_SETTLE_GAP:
        return "fault"
    if gap <= (SETTLE_GAP if may_settle else NO_SETTLE_RUN_GAP):
        return "run"
    return "settle" if may_settle and settles < MAX_SETTLES else "replan"

Ranker = Callable[[DepthFrame, PlanResult], PlanResult]
"""Re-orders the planner's candidates (the learned ranker of ``--method cnn``)."""
MotionCheck = Callable[[PickPlan], "str | None"]
"""Returns why a planned pick must not run (a collision, a speed limit), or None."""


@dataclass(slots=True)
class RobotTime:
    """Robot motion time [s] summed over the phases a cycle executes."""

    s: float = 0.0

    def add(self, seconds: float) -> None:
        """Count ``seconds`` more."""
        self.s += seconds


def measured_gap(state: GripperState) -> float | None:
    """The finger gap [m] a stroke reached, if the hand measured it (None: nominal only)."""
    return state.width if state.measured else None


@dataclass(frozen=True, slots=True)
class Grasped:
    """What a grasp came to, at the top of its lift.

    Attributes:
        closed: the closed gripper's state (its width).
        verdict: the lift judge's verdict (None when not judged).
        load: the wrist load check at the top of the lift (None when not weighed).
        tare: (3,) the wrist force [N] with the open hand at the pre-grasp (None when not
            weighed): a later ``CellOps.weigh`` compares against it.
        tare_axis: (3,) the hand's axis (the TCP's z) in the world where ``tare`` was read:
            a reading compares with the tare only at the same tilt (``twin.cell.hanging``).
        lever: (3,) the load's centre-of-mass offset across its weight in the sensor (TCP)
            frame at the top of the lift [m] (``planner.verify.laydown.load_lever_arm``);
            None when not weighed or too light to tell.
    """

    closed: GripperState
    verdict: LiftVerdict | None
    load: LoadReading | None
    tare: npt.NDArray[np.float64] | None
    tare_axis: npt.NDArray[np.float64] | None = None
    lever: npt.NDArray[np.float64] | None = None

    def empty_hand(self) -> EmptyHand | None:
        """The open, empty hand's reading of this stroke (None when it was not weighed)."""
        if self.tare is None or self.tare_axis is None:
            return None
        return EmptyHand(self.tare, self.tare_axis)


class CellOps:
    """The cell as a pick strategy sees it.

    Args:
        driver: the cell (sim or real).
        judge: judges each lift (the twin's oracle, or the finger gap).
        cfg: cycle settings.
        home: (7,) [torso, J0..J5] observe pose of the arm [rad].
        drop: (4, 4) TCP pose over the output tray.
        ranker: re-orders the planner's candidates (None: the planner's order).
        motion_check: vetoes a planned pick (collision, speed); its grasp counts as unreachable.
        observers: told every step of every cycle, in order.
    """

    def __init__(self, driver: CellDriver, judge: LiftJudge, cfg: CycleConfig,
                 home: npt.ArrayLike, drop: Transform, *, ranker: Ranker | None = None,
                 motion_check: MotionCheck | None = None,
                 observers: Sequence[CycleObserver] = ()) -> None:
        self.driver = driver
        self.judge = judge
        self.cfg = cfg
        self.method: GraspMethod = grasp_method(cfg.method)
        self.home = np.asarray(home, dtype=np.float64)
        self.drop = drop
        self.limits = arm_limits(cfg.arm)
        self.ranker = ranker
        self.motion_check = motion_check
        self.observers = tuple(observers)
        # asked when nothing at the staging spot is in reach with the torso held straight
        # (both arms at work): True once the cycle may turn the torso (``cfg`` then says
        # so); None: the cell has no wider reach to offer
        self.reach_further: Callable[[], bool] | None = None
        # the last depth frame that showed the staging spot empty (verified picks compare
        # against it; None until a check has seen the spot empty)
        self.staging_reference: DepthFrame | None = None
        # the part masses learned from this run's single lifts (None: not learned)
        self.masses = (PartMassBook(cfg.load) if cfg.load is not None and cfg.load.learn_masses
                       else None)
        # the open hand's reading where shake_off last found it empty (None until then): a
        # second tare, so that one stroke's disturbed tare cannot stop the cell
        self.last_empty: EmptyHand | None = None
        # the output tray's contents in the last frame captured (None: not seen, or the
        # release height does not follow them)
        self.tray_seen: TrayFill | None = None

    # ---- telling the observers ----------------------------------------------------------
    def event(self, text: str) -> None:
        """A free-text event (skipped grasps, fallbacks, outcomes), logged at DEBUG too."""
        log.debug(text)
        for o in self.observers:
            o.on_event(text)

    def show_plan(self, result: PlanResult, frame: DepthFrame | None, chosen: int | None,
                  plan_ms: float) -> None:
        """The ranked grasps of ``frame`` and the rank that will run (None: none)."""
        for o in self.observers:
            o.on_plan(result, frame, chosen, plan_ms)

    def show_motion(self, pick: PickPlan) -> None:
        """The trajectories planned for the chosen grasp."""
        for o in self.observers:
            o.on_motion(pick)

    # ---- sensing and planning -----------------------------------------------------------
    def capture(self, *, show: bool = False) -> DepthFrame:
        """A depth frame of the bin camera; ``show`` also gives it to the observers."""
        frame = self.driver.capture()
        c = self.cfg
        if c.tray_release_lowest is not None:
            self.tray_seen = seen = tray_fill(frame, c.layout.trays[c.arm])
            self.event("output tray: not seen, release high" if seen is None else
                       f"output tray: contents' top {seen.top * 1e3:.0f} mm ({seen.seen:.0%} "
                       f"seen), a low release {self._low_release(c.tray_release_lowest) * 1e3:.0f}"
                       " mm over its floor")
        if show:
            for o in self.observers:
                o.on_frame(frame)
        return frame

    def plan(self, frame: DepthFrame, timings: dict[str, float],
             method: GraspMethod | None = None) -> PlanResult:
        """Ranked grasps of ``frame``; adds the wall time [ms] to ``timings["plan_ms"]``.

        ``method`` None: the cycle's method, re-ordered by the ranker if there is one;
        another method (a fallback, the staging spot's graspability) plans unranked.
        """
        t0 = time.perf_counter()
        if method is None:
            result = self.method.plan(frame, self.cfg.planner)
            if self.ranker is not None:
                result = self.ranker(frame, result)
        else:
            result = method.plan(frame, self.cfg.planner)
        timings["plan_ms"] = timings.get("plan_ms", 0.0) + (time.perf_counter() - t0) * 1e3
        return result

    def plan_bin_pick(self, q_home: npt.NDArray[np.float64], world_T_grasp: Transform,  # noqa: N803
                      drop: Transform) -> PickPlan:
        """Pick at ``world_T_grasp`` from the bin (pre-grasp over the rim, lift, rise to the
        transfer height) and move to ``drop``, starting at ``q_home`` (7,) [rad].

        Raises:
            UnreachableError, PlanningError: from ``planner.motion.pick.plan_pick``.
        """
        c = self.cfg
        return plan_pick(c.arm, q_home, world_T_grasp, drop, self.limits,
                         c.pregrasp_for(world_T_grasp[2, 3]), c.lift_height,
                         speed_scale=c.speed_scale, transfer_height=c.transfer_height,
                         lines=c.lines, use_torso=c.use_torso)

    def release_height(self, held_gap: float | None = None) -> float:
        """TCP height above the output tray's floor [m] where the hand opens.

        Over the tray's contents as last seen (``CycleConfig.tray_release_lowest``) when that
        is set and the hold allows it (``CycleConfig.tray_release_low_gap``: the fingers
        closed ``held_gap`` [m] apart, at most that; None: the gap is not known); else
        ``cfg.tray_release_height``.
        """
        c = self.cfg
        if c.tray_release_lowest is None or not self.low_release_allowed(held_gap):
            return c.tray_release_height
        return self._low_release(c.tray_release_lowest)

    def _low_release(self, lowest: float) -> float:
        """The release height over the tray's contents as last seen, at least ``lowest`` [m]."""
        c = self.cfg
        return release_height(self.tray_seen, clearance=c.tray_fill_clearance, lowest=lowest,
                              highest=c.tray_release_height)

    def low_release_allowed(self, held_gap: float | None) -> bool:
        """The hold may be lowered over the tray's contents: ``tray_release_low_gap`` is None
        (every hold), or the fingers closed ``held_gap`` [m] apart, at most that."""
        limit = self.cfg.tray_release_low_gap
        return limit is None or (held_gap is not None and held_gap <= limit)

    def tray_lowering(self, drop: Transform, held_gap: float | None = None) -> float:
        """The straight lowering [m] from ``drop`` (a TCP pose over the output tray) to the
        release height above the tray's floor (``release_height``); 0 when ``drop`` is not
        above it."""
        floor = self.cfg.layout.trays[self.cfg.arm].floor_z
        return max(0.0, float(drop[2, 3]) - floor - self.release_height(held_gap))

    def into_tray(self, pick: PickPlan, q_home: npt.NDArray[np.float64],
                  held_gap: float | None = None) -> PickPlan:
        """``pick`` (its transfer ending over the output tray) lowered into the tray before
        the release, then a straight rise and the joint move to ``q_home`` (7,) [rad].
        ``held_gap``: the fingers' measured gap [m] when the hold is known (a delivery by load,
        planned after the close), else None.

        Raises:
            UnreachableError: a line of the place has no IK solution.
        """
        c = self.cfg
        lower = self.tray_lowering(pick.ik["drop"].world_T_tcp, held_gap)
        return with_place(pick, q_home, c.release_rise, self.limits, lower=lower,
                          speed_scale=c.speed_scale, lines=c.lines, use_torso=c.use_torso)

    def check_motion(self, pick: PickPlan) -> None:
        """Raise ``UnreachableError`` when the motion check vetoes ``pick``."""
        problem = self.motion_check(pick) if self.motion_check else None
        if problem:
            raise UnreachableError(problem)

    # ---- acting -------------------------------------------------------------------------
    def execute(self, pick: PickPlan, phase: str) -> float:
        """Run one phase of ``pick`` from where the arm is; robot time [s] (settling included).

        The arm ends a fast phase (or a gripper stroke) a few mrad off, and parts pressing on
        the hand can hold it there. So before the phase: settle onto its start and measure
        again, at most MAX_SETTLES times, then re-plan the phase from the measured joints
        (``start_step``). Never settle before the lift: the closed fingers hold the part
        against the pile, and moving back would push into it; a lift more than
        NO_SETTLE_RUN_GAP off is re-planned instead.

        Raises:
            TrajectoryRejectedError: the start is MAX_SETTLE_GAP or more off the measured
                joints, or the re-planned phase fails its checks (nothing is sent).
        """
        segment = pick.phases[phase]
        duration, settles = 0.0, 0
        while True:
            q_now = arm_q7(self.driver.read_joints(), self.cfg.arm)
            gap = float(np.max(np.abs(q_now - segment.q[0])))
            step = start_step(gap, settles, may_settle=phase != "lift")
            if step == "run":
                break
            if step == "fault":
                raise TrajectoryRejectedError(
                    f"{phase} starts {gap:.4f} rad off the measured joints after {settles} "
                    f"settle moves (at most {MAX_SETTLE_GAP} rad is drift)")
            if step == "settle":
                duration += self._settle(q_now, segment.q[0])
                settles += 1
                continue
            segment = self._replanned(pick, phase, segment, q_now, gap, settles)
            break
        return duration + self._run(segment, phase)

    def _run(self, segment: Segment, name: str) -> float:
        """Execute the 7-DoF ``segment`` as the picking arm's group trajectories and tell the
        observers it ran as ``name``; robot time [s]."""
        planned = split_groups(segment, self.cfg.arm)
        report = self.driver.execute(list(planned.values()))
        for o in self.observers:
            o.on_executed(name, planned, report)
        return report.duration

    def _replanned(self, pick: PickPlan, phase: str, segment: Segment,
                   q_now: npt.NDArray[np.float64], gap: float, settles: int) -> Segment:
        """``segment`` re-planned from the measured (7,) ``q_now`` [rad], checked like any other
        motion (limits, speed, the motion check); TrajectoryRejectedError if it fails."""
        try:
            moved = rebase(segment, q_now, self.limits, self.cfg.speed_scale)
            self.check_motion(PickPlan(arm=pick.arm, phases={phase: moved}, ik=pick.ik))
        except (PlanningError, UnreachableError) as e:
            raise TrajectoryRejectedError(
                f"{phase} starts {gap:.4f} rad off the measured joints and cannot be re-planned "
                f"from there: {e}") from e
        self.event(f"{phase}: started {gap * 1e3:.1f} mrad off the measured joints after "
                   f"{settles} settle moves; re-planned from the measured joints")
        return moved

    def run_phases(self, pick: PickPlan, phases: Iterable[str], clock: RobotTime) -> None:
        """Run those of ``phases`` that ``pick`` has, in order, counting their time."""
        for phase in phases:
            if phase in pick.phases:
                clock.add(self.execute(pick, phase))

    def _settle(self, q_now: npt.NDArray[np.float64], q_start: npt.NDArray[np.float64]
                ) -> float:
        """A short joint-space move from ``q_now`` onto a phase's start ``q_start`` (7,) [rad],
        planned and executed like any other segment; robot time [s].

        After a fast joint-space transfer with parts hanging from the hand, or while the
        gripper strokes, the arm can end a few mrad off the next phase's planned start (seen:
        14.7 mrad of torso before a lay-down), which the driver refuses.
        """
        segment = plan_segment(q_now, q_start, self.limits, speed_scale=self.cfg.speed_scale)
        return self._run(segment, "settle")

    def gripper(self, command: GripperCommand, clock: RobotTime) -> GripperState:
        """Open or close the picking arm's gripper, counting the stroke's duration on
        ``clock`` (the arm waits for the fingers: robot time); the state it reached."""
        state = self.driver.gripper(self.cfg.arm, command)
        clock.add(state.duration)
        for o in self.observers:
            o.on_gripper(self.cfg.arm, command, state)
        return state

    def can_weigh(self) -> bool:
        """True if this cycle checks loads and the picking arm's wrist has a force sensor."""
        d = self.driver
        return (self.cfg.load is not None and isinstance(d, ForceSensing)
                and d.has_wrist_sensor(self.cfg.arm))

    def _wrench(self, clock: RobotTime) -> Wrench:
        assert self.cfg.load is not None and isinstance(self.driver, ForceSensing)
        wrench = self.driver.measure_wrench(self.cfg.arm, self.cfg.load.window)
        clock.add(wrench.window)
        return wrench

    def _wrench_force(self, clock: RobotTime) -> npt.NDArray[np.float64]:
        return self._wrench(clock).force

    def grasp(self, pick: PickPlan, clock: RobotTime, *, judged: bool = True,
              weighed: bool = False) -> Grasped:
        """Open, approach, descend, close and lift.

        ``judged``: the lift judge snapshots before the descent and judges at the top of the
        lift (the verdict goes to the observers). ``weighed`` (and ``can_weigh()``): the wrist
        sensor is tared at the pre-grasp and read at the top of the lift (``load``).
        """
        weigh = weighed and self.can_weigh()
        self.gripper("open", clock)
        self.run_phases(pick, ("approach",), clock)
        tared = self._wrench(clock) if weigh else None
        tare = None if tared is None else tared.force
        axis = self.hand_axis() if weigh else None
        if judged:
            self.judge.before_pick()
        self.run_phases(pick, ("descend",), clock)
        closed = self.gripper("close", clock)
        self.run_phases(pick, ("lift",), clock)
        load, lever = None, None
        if tared is not None:
            lifted = self._wrench(clock)
            load = self._judge(tared.force, lifted.force, measured_gap(closed))
            lever = load_lever_arm(tared.force, tared.torque, lifted.force, lifted.torque)
        if not judged:
            return Grasped(closed, None, load, tare, axis, lever)
        verdict = self.judge.after_lift(self.cfg.arm, closed.width)
        for o in self.observers:
            o.on_verdict(verdict, closed.width)
        return Grasped(closed, verdict, load, tare, axis, lever)

    def weigh(self, tare: npt.NDArray[np.float64], clock: RobotTime,
              gap: float | None = None) -> LoadReading:
        """Hold still, read the wrist and judge the load against ``tare`` (3,) [N], knowing
        the finger gap ``gap`` [m] the hand closed to (None: not measured)."""
        return self._judge(tare, self._wrench_force(clock), gap)

    def _judge(self, tare: npt.NDArray[np.float64], force: npt.NDArray[np.float64],
               gap: float | None) -> LoadReading:
        assert self.cfg.load is not None
        load = judge_load(payload_kg(tare, force), self.cfg.load, gap)
        if self.masses is not None:
            load = self.masses.judge(load)
        self.event(load.describe())
        return load

    def learn_single(self, payload: float) -> None:
        """A bin lift of ``payload`` [kg] that the cell found to be one part (the camera
        counted one, or the load was surely one by the nominal masses): a sample of its
        kind's mass (``planner.verify.mass_book``)."""
        if self.masses is not None and self.masses.add(payload) is not None:
            self.event(self.masses.describe())

    def new_batch(self) -> None:
        """Parts of another batch were poured: the learned masses no longer hold."""
        if self.masses is not None:
            self.masses.clear()

    def release(self, pick: PickPlan, clock: RobotTime, before: Sequence[str],
                after: Sequence[str], *, empty: EmptyHand | None = None) -> None:
        """Run the ``before`` phases, open the gripper, run the ``after`` phases. ``empty``
        (the stroke's open, empty hand): the open hand is weighed against it before
        ``after``, and a part left hanging on it is shaken off there (``shake_off``).

        Raises:
            PartHangsError: a part still hangs on the open hand (the arm holds still).
        """
        self.run_phases(pick, before, clock)
        self.gripper("open", clock)
        if empty is not None:
            self.shake_off(empty, clock)
        self.run_phases(pick, after, clock)

    def hand_axis(self) -> npt.NDArray[np.float64]:
        """(3,) the picking hand's axis (the TCP's z) in the world, from the measured joints."""
        q = arm_q7(self.driver.read_joints(), self.cfg.arm)
        return world_tcp(self.cfg.arm, q)[:3, 2].copy()

    def shake_off(self, empty: EmptyHand, clock: RobotTime) -> None:
        """Weigh the open hand against ``empty``; while a part hangs on it, roll the wrist one
        way and the other in place (``twin.cell.hanging``). Without a wrist sensor or a load
        check, or at another tilt than ``empty``'s: nothing (the event says why). Where an
        earlier release found the open hand empty against its own tare at this tilt, that
        reading is a second tare for a load lighter than a whole part (``last_empty``,
        ``still_hanging``). It is kept for the run: a real cell that re-biases its wrist sensor
        starts a new run.

        Raises:
            PartHangsError: it still hangs after ``recovery.hang_shakes`` shakes, or a shake
                cannot be planned or fails the motion check.
        """
        if not self.can_weigh():
            return
        assert self.cfg.load is not None
        axis = self.hand_axis()
        tilt = empty.tilt_to(axis)
        if tilt > TILT_MATCH:
            self.event(f"the open hand is not weighed: it is tilted {math.degrees(tilt):.1f} "
                       f"deg from where its tare was read")
            return
        rec, load = self.cfg.recovery, 0.0
        last = (self.last_empty.force if self.last_empty is not None
                and self.last_empty.tilt_to(axis) <= TILT_MATCH else None)
        load_cfg = self.cfg.load
        for shakes in range(rec.hang_shakes + 1):
            force = self._wrench_force(clock)
            hanging = still_hanging(empty.force, force, load_cfg.empty_kg, last,
                                    whole_kg=load_cfg.whole_kg)
            if hanging is None:
                against_tare = payload_kg(empty.force, force)
                if shakes:
                    self.event(f"the open hand is empty after {shakes} shake(s)")
                if against_tare >= load_cfg.empty_kg:
                    if not shakes:
                        self.event(f"the open hand weighs {against_tare * 1e3:.1f} g against this "
                                   "stroke's tare but is empty against the last empty-hand "
                                   "reading: the tare was disturbed")
                else:  # empty by its own tare: the next second tare
                    self.last_empty = EmptyHand(force, axis)
                return
            load = hanging
            self.event(describe_hanging(load, shakes))
            if shakes == rec.hang_shakes:
                break
            try:
                self.shake(rec.hang_roll, clock)
            except (UnreachableError, PlanningError) as e:
                raise PartHangsError(f"{load * 1e3:.0f} g hang on the open hand and the wrist "
                                     f"cannot shake them off ({e}): take the part off") from e
        raise PartHangsError(f"{load * 1e3:.0f} g still hang on the open hand after "
                             f"{rec.hang_shakes} shake(s): take the part off the hand")

    def shake(self, roll: float, clock: RobotTime, joint: int = WRIST_ROLL) -> None:
        """Turn the wrist joint ``joint`` (an index of the arm's (7,) configuration; the roll
        by default) ``roll`` [rad] one way, the other and back, from the measured joints
        (``twin.cell.hanging.shake_segment``; planned, checked, executed).

        Raises:
            UnreachableError, PlanningError: the shake cannot be planned, or the motion check
                vetoes it (nothing moved).
        """
        q = arm_q7(self.driver.read_joints(), self.cfg.arm)
        segment = shake_segment(q, self.limits, roll, self.cfg.speed_scale, joint)
        self.check_motion(shake_plan(self.cfg.arm, segment))
        clock.add(self._run(segment, "shake"))

    def go_home(self) -> float:
        """Open the hand and move straight back to the observe pose; robot time [s] (the
        stroke's included)."""
        segment = plan_segment(arm_q7(self.driver.read_joints(), self.cfg.arm), self.home,
                               self.limits, speed_scale=self.cfg.speed_scale)
        clock = RobotTime()
        self.gripper("open", clock)
        return clock.s + self._run(segment, "home")

    def stop_safely(self) -> None:
        """Stop the robot after a fault; a failing stop is logged, not raised."""
        try:
            self.driver.stop()
        except DriverError as e:
            log.warning("stop after a fault failed: %s", e)
