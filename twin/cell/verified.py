"""Verified picks: lay what was lifted on a staging spot, count it with the bin camera, and
recover, the same on every driver.

The sequence of one cycle (the ``VerifiedPicking`` strategy):

1. Plan on the bin frame; take the first reachable candidate outside the neighbourhoods that
   already failed on this frame.
2. Pick it. At the top of the lift the wrist load check (if the arm has a force sensor) and
   the finger gap may already tell "nothing" or "more than one". More than one, with
   ``RecoveryConfig.clump_shakes`` (off by default): the wrist shakes over the bin and the
   hand is weighed again, and one part left in the hand goes on as a single. "Nothing", or
   still more than one: the hand opens over the bin at once and the policy goes on from
   there (no transfer, nothing to clear). Else
   lay what came up on the staging spot (a free, flat table area in the bin
   camera's view), then go home, out of the view.
3. Capture and count with ``planner.verify`` (the frame before the lay-down is the reference;
   the robot is masked by projecting its own geometry).
   - one part: re-pick it from the staging spot (graspability on the staging area) and drop
     it in the output tray. Only parts counted as one ever reach the tray. After the release
     the open hand is weighed, and a part hooked on a finger is shaken off (``CellOps.
     shake_off``) or the cycle ends as a fault.
   - nothing: an empty grasp; mark the neighbourhood and try the next candidate.
   - more than one: put everything back into the bin, low over its emptiest area, mark the
     neighbourhood, capture a fresh frame and try again.
4. After ``max_tries`` attempts without a single part the cycle ends as ``returned_to_bin``
   (if more than one part was ever counted) or ``empty_grasp``.

What to do next is decided by the pure policy ``twin.cell.recovery.next_action``; this module
carries its steps out through ``CellOps``. Every check and every recovery step goes to the
observers as typed events (``StagingCheck``, ``Recovery``). The bin's and the staging spot's
geometry come from the cycle's ``CellLayout`` and camera-check settings.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import numpy.typing as npt

from drivers.errors import DriverError
from planner.errors import PlannerError, PlanningError, UnreachableError
from planner.grasp.grasps import Grasp, PlanResult
from planner.grasp.methods import grasp_method
from planner.gripper import GRIPPER
from planner.motion.ik import IKConfig, leaned_grasp_pose, solve_grasp_ik, top_down_grasp_pose
from planner.motion.pick import PickPlan, plan_pick, plan_transfer
from planner.motion.place import plan_place, with_place, world_tcp
from planner.types import DepthFrame, Transform
from planner.verify.free_spot import free_spots
from planner.verify.laydown import laydown_yaw, turned_laydown_xy
from planner.verify.load import LoadReading
from planner.verify.staging import staging_view
from planner.verify.tray_fit import long_side_yaw
from twin.cell.attempt import Attempt
from twin.cell.hanging import WRIST_PITCH, WRIST_ROLL, PartHangsError
from twin.cell.joints import arm_q7
from twin.cell.ops import CellOps, Grasped, RobotTime, measured_gap
from twin.cell.outcome import EMPTY_WIDTH, CycleResult, Outcome, cycle_result
from twin.cell.recovery import (
    Action,
    Observation,
    Recovery,
    RecoveryState,
    Verdict,
    next_action,
)
from twin.cell.staging_check import StagingCheck, check_staging

STAGING_GRASP_GAP_PX = 12  # re-pick grasps this close to the counted pixels are tried first
# m; a measured gap this close to the full opening: the fingers did not close on anything
# between them (a fingertip landed on the wire and held it down)
BLOCKED_OPEN_MARGIN = 0.003


def fingers_blocked_open(grasped: Grasped) -> bool:
    """True when the hand measured its gap and the fingers stopped (nearly) fully open:
    nothing is between them, so whatever the wrist weighs hangs on the outside of a
    finger and would swing off in a fast transfer."""
    gap = measured_gap(grasped.closed)
    return gap is not None and gap >= GRIPPER.max_opening - BLOCKED_OPEN_MARGIN


def early_verdict(grasped: Grasped) -> Verdict | None:
    """What the top of a bin lift already tells, before any transfer: the load check's "none"
    or "several", or "none" when the measured finger gap closed on nothing; None: lay it
    down and let the camera count."""
    if grasped.load is not None and grasped.load.verdict != "one":
        return grasped.load.verdict
    if grasped.closed.measured and grasped.closed.width < EMPTY_WIDTH:
        return "none"
    return None


def closed_wider(grasped: Grasped, limit: float | None) -> bool:
    """True when the hand measured its gap and the fingers closed wider than ``limit`` [m]
    (None: no limit): a hold across the part, not on a wire."""
    gap = measured_gap(grasped.closed)
    return gap is not None and limit is not None and gap > limit


def attempt_verdict(lifted_several: bool, verdict: Verdict | None) -> Verdict:
    """The verdict an attempt record gives its grasp: "several" when its lift weighed
    several (it dragged a neighbour), whatever a shake over the bin then left in the hand;
    else the camera's or the load's ``verdict``, "one" when the load delivered it."""
    return "several" if lifted_several else verdict or "one"


def lifted_payload(lifted: Grasped | None) -> float | None:
    """The payload [kg] a bin lift first weighed (None: not weighed)."""
    return None if lifted is None or lifted.load is None else lifted.load.payload


class VerifiedPicking:
    """``PickStrategy``: every pick is counted at the staging spot, then recovered."""

    def run(self, ops: CellOps, cycle: int, frame: DepthFrame, result: PlanResult,
            timings: dict[str, float], t_cycle: float) -> CycleResult:
        """Pick with checks and recovery until one part is delivered or the tries run out."""
        return VerifiedCycle(ops).run(cycle, frame, result, timings, t_cycle)

    def delivered(self, result: CycleResult, delivered: int) -> CycleResult:
        """The result with the parts that reached the tray; more than one is a false accept
        (only the twin can know)."""
        result = dataclasses.replace(result, delivered=delivered)
        if delivered > 1:
            result = dataclasses.replace(result, outcome="multi_delivered",
                                         reason=f"{delivered} parts reached the tray")
        return result


NO_FLIP = IKConfig(allow_flip=False)
RETURN_SPOTS_TRIED = 8  # the emptiest bin cells tried for a reachable release over them


class VerifiedCycle:
    """One verified cycle on ``ops``: the policy's steps and this cycle's tallies."""

    latest: DepthFrame  # the last frame captured (or the bin frame the cycle began with)
    last_check: StagingCheck  # the last camera check of the staging spot

    def __init__(self, ops: CellOps) -> None:
        self.ops = ops
        self.verify = ops.cfg.staging
        self.recovery = ops.cfg.recovery
        self.lifted_several = False  # the last bin lift weighed several (before any shake)
        self.clock = RobotTime()
        self.motion_ms = 0.0  # IK + ruckig + motion checks of every plan of the cycle [ms]
        self.n_lifted: int | None = None  # the lift judge's count of the last lift
        self.lifted: Grasped | None = None  # the last bin lift, as first weighed
        # the load reading the last bin lift went on by (after any shake over the bin)
        self.went_on: LoadReading | None = None
        self.last_skip = ""  # why the last candidate was skipped (named when none is left)
        # grasps already tried on the staging spot since it was last seen empty: a re-pick or
        # clearing pick that failed is not repeated on the same spot of a part that hardly moved
        self.spot_tried: list[npt.NDArray[np.float64]] = []

    # ---- perception ---------------------------------------------------------------------
    def check(self, stage: str, before: DepthFrame | None, after: DepthFrame) -> StagingCheck:
        """Count what lies on the staging spot in ``after`` (relative to ``before``)."""
        q = self.ops.driver.read_joints().position
        check = check_staging(stage, before, after, q, self.verify)
        if check.verdict == "none":  # the empty spot as it looks now: the next reference
            self.ops.staging_reference = after
            self.spot_tried = []
        for o in self.ops.observers:
            o.on_check(check)
        detail = check.detail
        self.ops.event(f"staging check ({stage}): {check.verdict}, {detail.voxels} voxels, "
                       f"top {detail.top * 1e3:.0f} mm, {detail.area * 1e4:.1f} cm2")
        return check

    def capture(self) -> DepthFrame:
        """A bin camera frame, shown to the observers."""
        return self.ops.capture(show=True)

    def _recover(self, step: Recovery) -> None:
        for o in self.ops.observers:
            o.on_recovery(step)
        self.ops.event(f"recovery: {step.action} ({step.reason})")

    # ---- motion -------------------------------------------------------------------------
    def staging_above(self) -> Transform:
        """(4, 4) TCP pose over the staging spot where a lay-down's straight lowering begins."""
        v = self.verify
        z = v.surface_z + v.drop_height + v.lower
        return top_down_grasp_pose(np.array([*v.place_xy, z]), 0.0)

    def _tray_drop(self) -> Transform:
        """Over the output tray, lower than a plain pick's drop, for a re-pick from the staging
        spot (it crosses no wall higher than the tray's; the hand is then lowered into the
        tray before it opens: ``CellOps.tray_lowering``)."""
        drop = self.ops.drop.copy()
        drop[2, 3] -= self.verify.tray_drop_lowering
        return drop

    def _plan(self, grasp: Grasp, drop: Transform, lower: float | None,
              from_staging: bool = False, rise_to: float | None = None,
              into_tray: bool = False, lean: float = 0.0) -> PickPlan:
        """Pick ``grasp``; drop over ``drop``, or lay down ``lower`` [m] below it and go home
        (``into_tray``: ``drop`` is over the output tray, lower into it: ``CellOps.into_tray``).

        From the staging spot (a flat, open table) the pre-grasp and the lift are short and
        the hand then rises straight to ``rise_to`` (world z [m]: over the tray's walls, or
        over the bin's rim); from the bin they clear the rim. ``lean`` [rad]: the grasp turned
        about its closing direction first (``leaned_grasp_pose``).
        """
        ops, c = self.ops, self.ops.cfg
        assert grasp.world_T_grasp is not None
        world_T_grasp = (leaned_grasp_pose(grasp.world_T_grasp, lean) if lean
                         else grasp.world_T_grasp)
        # start where the arm is (the driver refuses a plan off the measured state); every
        # verified motion ends at the observe pose, which is where it then is
        q_home = arm_q7(ops.driver.read_joints(), c.arm)
        if from_staging:  # one straight lift to ``rise_to``: no rim to clear first
            lift = max(self.verify.clear_height, (rise_to or 0.0) - world_T_grasp[2, 3])
            above = max(self.verify.clear_height,
                        self.verify.surface_z + self.verify.spot_approach - world_T_grasp[2, 3])
            pick = plan_pick(c.arm, q_home, world_T_grasp, drop, ops.limits,
                             above, lift, speed_scale=c.speed_scale,
                             transfer_height=None, lines=c.lines, use_torso=c.use_torso)
        else:
            pick = ops.plan_bin_pick(q_home, world_T_grasp, drop)
        if lower is not None:  # the lowering is chained onto the transfer (with_place)
            pick = with_place(pick, q_home, self.verify.clear_height, ops.limits, lower=lower,
                              speed_scale=c.speed_scale, lines=c.lines, use_torso=c.use_torso)
        elif into_tray:
            pick = ops.into_tray(pick, q_home)
        ops.check_motion(pick)
        return pick

    def first_plan(self, grasps: list[Grasp], drop: Transform, lower: float | None,
                   exclude: list[npt.NDArray[np.float64]], from_staging: bool = False,
                   rise_to: float | None = None, into_tray: bool = False
                   ) -> tuple[int, Grasp, PickPlan] | None:
        """The first candidate outside ``exclude``'s neighbourhoods with a full, checked plan.

        Every candidate is tried top-down first; only when none plans are they tried again
        leaned, one lean at a time (``RecoveryConfig.spot_leans`` from the staging spot,
        ``bin_leans`` from the bin), so a lean never displaces a top-down grasp that plans.
        When none plans with the torso held straight (both arms at work), and the cell can
        widen the reach (``CellOps.reach_further``), they are all tried again with the torso."""
        chosen = self._first_plan(grasps, drop, lower, exclude, from_staging, rise_to, into_tray)
        ops = self.ops
        if (chosen is None and from_staging and not ops.cfg.use_torso
                and ops.reach_further is not None and ops.reach_further()):
            ops.event("nothing at the staging spot in reach with the torso straight: "
                      "again with the torso, the other arm holding still")
            chosen = self._first_plan(grasps, drop, lower, exclude, from_staging, rise_to,
                                      into_tray)
        return chosen

    def _first_plan(self, grasps: list[Grasp], drop: Transform, lower: float | None,
                    exclude: list[npt.NDArray[np.float64]], from_staging: bool,
                    rise_to: float | None, into_tray: bool) -> tuple[int, Grasp, PickPlan] | None:
        t0 = time.perf_counter()
        n = self.recovery.spot_candidates if from_staging else self.ops.cfg.max_candidates
        leans = self.recovery.spot_leans if from_staging else self.recovery.bin_leans
        try:
            for lean in leans:
                for rank, g in enumerate(grasps[:n]):
                    if g.world_T_grasp is None:
                        continue
                    xy = g.world_T_grasp[:2, 3]
                    if any(np.linalg.norm(xy - e[:2]) < self.recovery.exclusion_radius
                           for e in exclude):
                        continue
                    try:
                        plan = self._plan(g, drop, lower, from_staging, rise_to, into_tray,
                                          lean)
                    except (UnreachableError, PlanningError) as e:
                        if lean == leans[0]:  # told once per candidate, not once per lean
                            self.ops.event(f"grasp #{rank + 1} skipped: {e}")
                        self.last_skip = str(e)
                        continue
                    if lean:
                        where = "staging" if from_staging else "bin"
                        self.ops.event(f"{where} grasp #{rank + 1} leaned "
                                       f"{math.degrees(lean):+.0f} deg about its closing "
                                       "direction (no candidate plans top-down)")
                    return rank, g, plan
            return None
        finally:
            self.motion_ms += (time.perf_counter() - t0) * 1e3

    def lay_down(self, pick: PickPlan) -> Observation | None:
        """Execute a pick that lays its parts on the staging spot (None: laid down, the camera
        check comes next), unless the top of the lift already tells it failed: then the load
        goes back into the bin and the observation says why ("weighed")."""
        grasped = self.ops.grasp(pick, self.clock, weighed=True)
        assert grasped.verdict is not None
        self.n_lifted = grasped.verdict.n_lifted
        self.lifted = grasped
        self.lifted_several = early_verdict(grasped) == "several"
        if self.lifted_several:
            grasped = self._shake_clump(grasped)
        self.went_on = grasped.load
        early = early_verdict(grasped)
        if early is not None:
            self._drop_back(pick, early)
            return Observation("weighed", verdict=early)
        if self._held_across(grasped):
            self._drop_back(pick, "one, held across")
            return Observation("held_across")
        self.ops.run_phases(pick, ("raise",), self.clock)
        if self._deliver_by_load(grasped):
            return Observation("delivered")
        # the transfer ends with the straight lowering
        self.ops.release(self._along_wall(pick, grasped), self.clock, ("transfer",),
                         ("rise", "retreat"))
        return None

    def _learn_mass(self, obs: Observation) -> None:
        """File the last bin lift's payload as a sample of its kind's mass when the cell found
        it to be one part: the camera counted one after the lay-down, or it was delivered as
        surely one by the nominal masses (never on the learned masses' own word)."""
        load = self.went_on
        if load is None:
            return
        if ((obs.kind == "checked" and obs.verdict == "one")
                or (obs.kind == "delivered" and not load.learned)):
            self.ops.learn_single(load.payload)

    def _held_across(self, grasped: Grasped) -> bool:
        """A bin lift weighed as one part (a hand without a wrist sensor lays it down) with
        the fingers closed wider than ``VerifyConfig.load_drop_back_gap`` (when set and the
        gap is measured): held across its curls, it would slip out of the hand in the
        transfer."""
        limit, gap = self.verify.load_drop_back_gap, measured_gap(grasped.closed)
        if grasped.load is None or not closed_wider(grasped, limit):
            return False
        assert limit is not None and gap is not None
        self.ops.event(f"the fingers closed {gap * 1e3:.1f} mm apart, wider than "
                       f"{limit * 1e3:.0f} mm: the part is held across its curls")
        return True

    def _held_in_part(self, grasped: Grasped) -> bool:
        """A lift off the open staging table that weighs less than any whole part
        (``LoadConfig.whole_kg``): the part hangs from the hand only in part. Taken to the
        tray, it stayed hooked on the opened hand (the default run's first cycle, before the
        re-pick's view kept the output tray)."""
        load_cfg = self.ops.cfg.load
        return (load_cfg is not None and grasped.load is not None
                and grasped.load.verdict == "one" and grasped.load.payload < load_cfg.whole_kg)

    def _along_wall(self, pick: PickPlan, grasped: Grasped) -> PickPlan:
        """``pick``'s lay-down re-planned from where the arm is (over the bin, after the
        raise) with the hand turned so that the held part lies along the bin's wall, its
        body away from it (``planner.verify.laydown``), when the wrist felt which side of the
        fingers the part is on (``VerifyConfig.lay_along_wall``); ``pick`` as planned when it
        did not, or when that cannot be planned."""
        yaw = (laydown_yaw(self.verify, grasped.lever)
               if self.verify.lay_along_wall and grasped.lever is not None else None)
        if yaw is None:
            return pick
        ops, c = self.ops, self.ops.cfg
        q = arm_q7(ops.driver.read_joints(), c.arm)
        at = np.array([*turned_laydown_xy(self.verify), self.staging_above()[2, 3]])
        try:
            # not flipped: turned half round, the part would point at the wall
            tail = plan_transfer(c.arm, q, top_down_grasp_pose(at, yaw), ops.home,
                                 ops.limits, speed_scale=c.speed_scale, ik_config=NO_FLIP,
                                 use_torso=c.use_torso)
            aimed = with_place(tail, ops.home, self.verify.clear_height, ops.limits,
                               lower=self.verify.lower, speed_scale=c.speed_scale,
                               lines=c.lines, use_torso=c.use_torso)
            ops.check_motion(aimed)
        except (UnreachableError, PlanningError) as e:
            ops.event(f"lay-down along the bin's wall cannot be planned ({e}): as planned")
            return pick
        assert grasped.lever is not None
        ops.event(f"lay-down along the bin's wall: the load's centre "
                  f"{abs(grasped.lever[0]) * 1e3:.0f} mm across the fingers; "
                  f"yaw {math.degrees(yaw):.0f} deg")
        return aimed

    def _shake_clump(self, grasped: Grasped) -> Grasped:
        """A bin lift that weighs more than one part: shake the wrist in place over the bin
        (``RecoveryConfig.clump_shakes``) and weigh again after each shake. What falls off
        falls back into the bin, where it came from; ``grasped`` with the last reading is
        returned, and the caller goes on by it (one part: as a single; none or still
        several: the hand opens over the bin, as without the shake). Not tried when the
        fingers stopped fully open (nothing between them) or a shake cannot be planned."""
        rec = self.recovery
        if not rec.clump_shakes or grasped.tare is None or fingers_blocked_open(grasped):
            return grasped
        for shake in range(1, rec.clump_shakes + 1):
            try:
                self.ops.shake(rec.clump_roll, self.clock,
                               WRIST_PITCH if rec.clump_joint == "pitch" else WRIST_ROLL)
            except (UnreachableError, PlanningError) as e:
                self.ops.event(f"load check: several, and the wrist cannot shake ({e})")
                return grasped
            load = self.ops.weigh(grasped.tare, self.clock, measured_gap(grasped.closed))
            grasped = dataclasses.replace(grasped, load=load)
            self.ops.event(f"load check after shake {shake} over the bin: {load.verdict}")
            if load.verdict != "several":
                break
        return grasped

    def _deliver_by_load(self, grasped: Grasped) -> bool:
        """Take a load that weighs surely one part, at the top of the lift and again high over
        the bin (where a part hooked to it would hang too), straight to the tray. False: it is
        not sure, the fingers hold it across (wider than ``load_max_gap``, when set), or the
        tray is out of reach; the lay-down and the camera decide."""
        load_cfg = self.ops.cfg.load
        if (load_cfg is None or not load_cfg.deliver_sure or grasped.load is None
                or grasped.tare is None or not grasped.load.sure):
            return False
        gap = measured_gap(grasped.closed)
        if closed_wider(grasped, self.verify.load_max_gap):
            assert gap is not None
            self.ops.event(f"load says one part, but the fingers closed {gap * 1e3:.1f} mm "
                           "apart: held across the part, not on a wire; lay down")
            return False
        if not self.ops.weigh(grasped.tare, self.clock, gap).sure:
            return False
        c = self.ops.cfg
        try:
            # to the plain pick's drop, 0.25 m over the tray floor: from the bin the transfer
            # crosses the bin's wall, and a ring hanging 8 cm below the fingers must clear it;
            # the closing direction along the tray's longer side: a C-ring's body lies on it
            yaw = (long_side_yaw(c.layout.trays[c.arm].inner_half)
                   if self.verify.load_release_along_tray else 0.0)
            drop = top_down_grasp_pose(self.ops.drop[:3, 3].copy(), yaw)
            plan = plan_transfer(c.arm, arm_q7(self.ops.driver.read_joints(), c.arm),
                                 drop, self.ops.home, self.ops.limits,
                                 speed_scale=c.speed_scale * self.verify.load_transfer_speed,
                                 use_torso=c.use_torso)
            # lowered into the tray before it opens, then a straight rise: the part is set
            # down, not dropped, and a ring caught on a finger is not swung away
            plan = self.ops.into_tray(plan, self.ops.home, gap)
            self.ops.check_motion(plan)
        except (UnreachableError, PlanningError) as e:
            self.ops.event(f"load says one part, but the tray is out of reach ({e}): lay down")
            return False
        self._recover(Recovery("deliver", "the wrist weighed surely one part: to the tray"))
        self.ops.release(plan, self.clock, ("transfer",), ("rise", "retreat"),
                         empty=grasped.empty_hand())
        return True

    def _drop_back(self, pick: PickPlan, why: str) -> None:
        """Open over the bin at the top of the lift (what hangs from the hand falls back where
        it came from), rise empty to the transfer height, go home and capture the changed
        pile; ``why``: the load check's verdict, or the hold."""
        self.ops.event(f"load check: {why}; the hand opens over the bin at the lift")
        self.ops.gripper("open", self.clock)
        self.ops.run_phases(pick, ("raise",), self.clock)
        self.clock.add(self.ops.go_home())
        self.latest = self.capture()

    def _deliver(self, pick: PickPlan, into_tray: bool = False) -> None:
        """Execute a staging-spot pick (approach ... transfer [with its lowering], open,
        [rise,] retreat) into ``pick``'s drop; a hand that closed on nothing (the load check
        at the top of the lift, or the finger gap) goes home without the transfer, and the
        camera check that follows counts what still lies there. A re-pick (``into_tray``)
        that weighs more than one part never goes to the tray: it is set back on the spot."""
        grasped = self.ops.grasp(pick, self.clock, judged=False, weighed=True)
        early = early_verdict(grasped)
        if early == "none":
            self.ops.event("staging pick: nothing in the hand at the lift; home")
            self.clock.add(self.ops.go_home())
            return
        if early == "several" and into_tray:
            self.ops.event("staging re-pick: the wrist weighs more than one part at the lift "
                           "(a second part, or one held down); set back on the spot")
            self._set_back()
            return
        if into_tray and fingers_blocked_open(grasped):
            hangs = ", but the wrist weighs a part (it hangs on a finger)" if grasped.load else ""
            self.ops.event(f"staging re-pick: the fingers stopped {grasped.closed.width * 1e3:.1f}"
                           f" mm open, nothing between them{hangs}; set back on the spot")
            self._set_back()
            return
        if into_tray and self._held_in_part(grasped):
            assert grasped.load is not None
            self.ops.event(f"staging re-pick: the wrist weighs {grasped.load.payload * 1e3:.1f} g,"
                           " less than any whole part (one hooked on a finger, its other end on"
                           " the table); set back on the spot")
            self._set_back()
            return
        # into the tray, the open hand is weighed: a part hooked round a finger is shaken off
        self.ops.release(pick, self.clock, ("raise", "transfer"), ("rise", "retreat"),
                         empty=grasped.empty_hand() if into_tray else None)

    def _set_back(self) -> None:
        """Lower the hand straight down from where it is to the lay-down's release height
        over the staging surface, open, rise and go home (what it holds is laid back where it
        came from, not dropped from the top of the lift); if that cannot be planned, open
        where it is."""
        ops, c = self.ops, self.ops.cfg
        q = arm_q7(ops.driver.read_joints(), c.arm)
        z = world_tcp(c.arm, q)[2, 3]
        lower = max(0.0, z - (self.verify.surface_z + self.verify.drop_height))
        try:
            back = plan_place(c.arm, q, ops.home, self.verify.clear_height, ops.limits,
                              lower=lower, speed_scale=c.speed_scale, lines=c.lines,
                              use_torso=c.use_torso)
            ops.check_motion(back)
        except (UnreachableError, PlanningError) as e:
            ops.event(f"cannot lower the hand back ({e}): it opens where it is")
            ops.gripper("open", self.clock)
            self.clock.add(ops.go_home())
            return
        ops.release(back, self.clock, [p for p in ("lower",) if p in back.phases],
                    [p for p in ("rise", "retreat") if p in back.phases])

    def _staging_grasps(self, frame: DepthFrame, check: StagingCheck) -> list[Grasp]:
        """Graspability on the staging spot: grasps over the rectangle, nearest to what the
        check counted first."""
        planner = self.ops.cfg.planner
        planner = dataclasses.replace(planner, select=dataclasses.replace(
            planner.select, n_grasps=max(planner.select.n_grasps, self.recovery.spot_candidates)))
        result = grasp_method("graspability").plan(staging_view(frame, self.verify), planner)
        vv, uu = np.nonzero(check.changed)
        scored = []
        for g in result.grasps:
            if g.world_T_grasp is None:
                continue
            x, y = g.world_T_grasp[0, 3], g.world_T_grasp[1, 3]
            if not self.verify.over_watched(x, y):
                continue
            gap = float(np.min(np.hypot(uu - g.u, vv - g.v))) if len(uu) else 0.0
            scored.append((gap > STAGING_GRASP_GAP_PX, -g.score, g))
        return [g for *_, g in sorted(scored, key=lambda t: (t[0], t[1]))]

    # ---- the policy's steps -------------------------------------------------------------
    def _clear_one(self, check: StagingCheck, spot_frame: DepthFrame) -> Observation:
        """One pick from the staging spot back into the bin, over the emptiest area of
        ``spot_frame``; then the check."""
        layout = self.ops.cfg.layout
        spot, drop = self._return_spot(free_spots(spot_frame, layout.bin.center_xy,
                                                  layout.bin.inner_half))
        chosen = self._spot_plan(check, drop, None, rise_to=self.ops.cfg.transfer_height)
        if chosen is None:
            return Observation("unreachable")
        self._recover(Recovery("return_to_bin",
                               f"to the bin at ({spot[0]:.3f}, {spot[1]:.3f}) m"))
        self._deliver(chosen[2])
        return self._checked("cleared", self.ops.staging_reference)

    def _return_spot(self, spots: npt.NDArray[np.float64]
                     ) -> tuple[npt.NDArray[np.float64], Transform]:
        """The emptiest of ``spots`` ((K, 3) [m], the emptiest first: ``free_spots``) whose
        release pose, ``return_clearance`` above it, the hand reaches as the cycle plans now
        (with both arms at work the torso stays straight, and the emptiest area can lie past
        the hand's reach, on the other arm's side); none: the emptiest, and its pose."""
        c = self.ops.cfg
        q = arm_q7(self.ops.driver.read_joints(), c.arm)
        up = np.array([0.0, 0.0, self.recovery.return_clearance])
        for spot in spots[:RETURN_SPOTS_TRIED]:
            drop = top_down_grasp_pose(spot + up, 0.0)
            try:
                solve_grasp_ik(c.arm, drop, q, c.use_torso)
            except UnreachableError:
                continue
            return spot, drop
        return spots[0], top_down_grasp_pose(spots[0] + up, 0.0)

    def _repick_one(self, check: StagingCheck, attempt: int) -> Observation:
        """One pick of the single part from the staging spot into the tray; then the check."""
        chosen = self._spot_plan(check, self._tray_drop(), None,
                                 rise_to=self.verify.surface_z + self.verify.tray_rise,
                                 into_tray=True)
        if chosen is None:
            self.ops.event(f"re-pick {attempt}: no reachable grasp on the part")
            return Observation("unreachable")
        self._recover(Recovery("repick", f"one part counted; to the tray (attempt {attempt})"))
        self._deliver(chosen[2], into_tray=True)
        return self._checked("cleared", self.ops.staging_reference)

    def _spot_plan(self, check: StagingCheck, drop: Transform, lower: float | None,
                   rise_to: float, into_tray: bool = False
                   ) -> tuple[int, Grasp, PickPlan] | None:
        """The first staging-spot grasp with a checked plan, away from those already tried
        on this spot (if every reachable one was tried, the tried ones again); remembered.
        ``into_tray``: ``drop`` is over the output tray (``_plan``)."""
        grasps = self._staging_grasps(check.after, check)
        chosen = (self.first_plan(grasps, drop, lower, self.spot_tried, from_staging=True,
                                  rise_to=rise_to, into_tray=into_tray)
                  if self.spot_tried else None)
        if chosen is None:
            chosen = self.first_plan(grasps, drop, lower, [], from_staging=True, rise_to=rise_to,
                                     into_tray=into_tray)
        if chosen is not None:
            assert chosen[1].world_T_grasp is not None
            self.spot_tried.append(chosen[1].world_T_grasp[:3, 3].copy())
        return chosen

    def _checked(self, stage: str, before: DepthFrame | None) -> Observation:
        self.latest = self.capture()
        self.last_check = self.check(stage, before, self.latest)
        return Observation("checked", verdict=self.last_check.verdict)

    def run(self, cycle: int, frame: DepthFrame, result: PlanResult,
            timings: dict[str, float], t_cycle: float) -> CycleResult:
        """Run the cycle on the bin ``frame`` and its ``result`` until the policy finishes."""
        ops = self.ops
        state = RecoveryState()
        exclude: list[npt.NDArray[np.float64]] = []
        last: Verdict | None = None  # the last lay-down's verdict
        rank_done: int | None = None
        chosen: tuple[int, Grasp, PickPlan] | None = None
        spot_frame = frame  # where a clearing pick looks for the emptiest bin area
        self.latest = frame
        t0 = time.perf_counter()

        def done(outcome: Outcome, reason: str | None) -> CycleResult:
            timings["execute_s"] = time.perf_counter() - t0
            timings["motion_ms"] = self.motion_ms
            r = cycle_result(cycle, t_cycle, timings, outcome, reason, self.n_lifted,
                             rank_done, state.tries, self.clock.s, result)
            return dataclasses.replace(r, tries=state.tries, verdict=last)

        try:
            self.last_check = self.check("start", ops.staging_reference, frame)
            obs = Observation("checked", verdict=self.last_check.verdict)
            while True:
                action: Action = next_action(state, obs, self.recovery)
                state = action.state
                if action.exclude_last and chosen is not None:
                    assert chosen[1].world_T_grasp is not None
                    exclude.append(chosen[1].world_T_grasp[:3, 3].copy())
                for step in action.announce:
                    self._recover(step)
                if action.fresh_frame:  # the pile changed, or too many tries on one frame
                    frame = spot_frame = self.latest
                    exclude = []
                    result = ops.plan(frame, timings)
                if action.kind == "finish":
                    return done(action.outcome, action.reason)  # type: ignore[arg-type]
                if action.kind == "plan":
                    ops.show_plan(result, frame, None, timings.get("plan_ms", 0.0))
                    if not result.grasps:
                        obs = Observation("no_grasp", reason=result.reason)
                        continue
                    chosen = self.first_plan(list(result.grasps), self.staging_above(),
                                             self.verify.lower, exclude)
                    obs = (Observation("chosen") if chosen is not None else
                           Observation("unreachable", reason=self.last_skip or None))
                elif action.kind == "lay_down":
                    assert chosen is not None
                    rank_done = chosen[0]
                    ops.show_motion(chosen[2])
                    before = self.latest
                    early = self.lay_down(chosen[2])
                    if early is None:
                        obs = self._checked("laid", before)
                        last = self.last_check.verdict
                    else:  # decided at the lift by the wrist load or the finger gap
                        obs = early
                    self._learn_mass(obs)
                    # the cell's own verdict of this grasp (camera or load, never the oracle)
                    attempt = Attempt(cycle=cycle, attempt=state.tries, rank=chosen[0],
                                      grasp=chosen[1], result=result,
                                      verdict=attempt_verdict(self.lifted_several,
                                                              obs.verdict),
                                      judge_n_lifted=self.n_lifted,
                                      payload=lifted_payload(self.lifted),
                                      finger_gap=(None if self.lifted is None
                                                  else measured_gap(self.lifted.closed)))
                    for o in ops.observers:
                        o.on_attempt(attempt)
                elif action.kind == "clear":
                    if state.clear_picks == 1:  # a new clearing: the bin as last planned
                        spot_frame = frame
                    obs = self._clear_one(self.last_check, spot_frame)
                    spot_frame = self.latest
                else:  # "repick"
                    obs = self._repick_one(self.last_check, state.repicks)
        except PlannerError as e:  # a bad or mismatched frame: nothing unverified moves on
            ops.stop_safely()
            return done("fault", f"verification: {e}")
        except DriverError as e:
            ops.stop_safely()
            return done("fault", f"{type(e).__name__}: {e}")
        except PartHangsError as e:  # an operator takes it off; the arm stays over the tray
            ops.stop_safely()
            return done("fault", f"part hangs on the hand: {e}")
