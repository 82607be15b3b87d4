"""Verified picks: lay what was lifted on a staging spot, count it with the bin camera, and
recover, the same on every driver.

The sequence of one cycle (``CycleConfig.verify``):

1. Plan on the bin frame; take the first reachable candidate outside the neighbourhoods that
   already failed on this frame.
2. Pick it and lay what came up on the staging spot (a free, flat table area in the bin
   camera's view), then go home, out of the view.
3. Capture and count with ``planner.verify`` (the frame before the lay-down is the reference;
   the robot is masked by projecting its own geometry).
   - one part: re-pick it from the staging spot (graspability on the staging area) and drop
     it in the output tray. Only parts counted as one ever reach the tray.
   - nothing: an empty grasp; mark the neighbourhood and try the next candidate.
   - more than one: put everything back into the bin, low over its emptiest area, mark the
     neighbourhood, capture a fresh frame and try again.
4. After ``max_tries`` attempts without a single part the cycle ends as ``returned_to_bin``
   (if more than one part was ever counted) or ``empty_grasp``.

Every check and every recovery step goes to the observers as typed events
(:class:`StagingCheck`, :class:`Recovery`).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import numpy.typing as npt

from drivers.errors import DriverError
from planner.errors import PlannerError, PlanningError, UnreachableError
from planner.grasp.grasps import Grasp, PlanResult
from planner.grasp.plan import plan
from planner.motion.ik import top_down_grasp_pose
from planner.motion.pick import PickPlan, plan_pick
from planner.motion.place import plan_place
from planner.motion.trajectory import chain
from planner.types import DepthFrame, Transform
from planner.verify.config import VerifyConfig
from planner.verify.free_spot import free_spot
from planner.verify.robot_mask import project_robot_mask
from planner.verify.staging import (
    StagingVerdict,
    count_parts_on_surface,
    staging_roi,
    staging_view,
)
from twin.cell.joints import arm_q7
from twin.sim.world import BIN_CENTER_XY, BIN_INNER_HALF

if TYPE_CHECKING:
    from twin.cell.cycle import CycleResult, PickCycle

log = logging.getLogger(__name__)

Verdict = Literal["none", "one", "several"]
VERDICTS: tuple[Verdict, ...] = ("none", "one", "several")
RecoveryAction = Literal["retry", "return_to_bin", "fresh_frame", "repick", "clear_staging"]
STAGING_GRASP_GAP_PX = 12  # re-pick grasps this close to the counted pixels are tried first


@dataclass(frozen=True, slots=True, kw_only=True)
class RecoveryConfig:
    """What a verified cycle does when a check fails.

    Attributes:
        max_tries: grasp attempts per cycle before it gives up.
        fresh_frame_after: attempts planned on one bin frame before a fresh capture.
        exclusion_radius: a failed grasp's neighbourhood [m] skipped for the rest of the frame.
        max_clear_picks: picks to clear the staging spot back into the bin.
        return_clearance: height [m] above the emptiest bin area where parts are released.
        repick_attempts: picks tried to take a single part from the staging spot.
        bin_xy, bin_half: bin interior centre and half extents (x, y) in the world [m].
    """

    max_tries: int = 3
    fresh_frame_after: int = 2
    exclusion_radius: float = 0.03
    max_clear_picks: int = 3
    return_clearance: float = 0.10
    repick_attempts: int = 2
    bin_xy: tuple[float, float] = (float(BIN_CENTER_XY[0]), float(BIN_CENTER_XY[1]))
    bin_half: tuple[float, float] = (float(BIN_INNER_HALF[0]), float(BIN_INNER_HALF[1]))

    def __post_init__(self) -> None:
        if self.max_tries < 1 or self.fresh_frame_after < 1 or self.repick_attempts < 1:
            raise ValueError("max_tries, fresh_frame_after and repick_attempts must be >= 1")
        if self.exclusion_radius < 0 or self.max_clear_picks < 1 or self.return_clearance <= 0:
            raise ValueError("exclusion_radius >= 0, max_clear_picks >= 1, "
                             "return_clearance > 0 required")


@dataclass(frozen=True, slots=True)
class StagingCheck:
    """One camera check of the staging spot.

    Attributes:
        stage: "laid" (after a pick was laid down), "start" (emptiness before a cycle) or
            "cleared" (after a pick back into the bin).
        verdict: "none", "one" or "several".
        before, after: the frames compared (before is None for an absolute check).
        detail: the counter's measurements (area, volume ratio per component, mask).
    """

    stage: str
    verdict: Verdict
    before: DepthFrame | None
    after: DepthFrame
    detail: StagingVerdict = field(repr=False)

    @property
    def changed(self) -> npt.NDArray[np.bool_]:
        """(H, W) bool: pixels counted as parts on the staging spot."""
        return self.detail.changed


@dataclass(frozen=True, slots=True)
class Recovery:
    """A recovery step the cycle takes.

    Attributes:
        action: "retry" (next candidate), "return_to_bin", "fresh_frame", "repick" (the single
            part from staging to the tray) or "clear_staging".
        reason: why.
    """

    action: RecoveryAction
    reason: str


def _verdict(count: int) -> Verdict:
    return VERDICTS[min(count, 2)]


class VerifiedPicking:
    """The verified sequence of one cycle, run on a ``PickCycle``'s driver and observers."""

    def __init__(self, cycle: PickCycle, verify: VerifyConfig, recovery: RecoveryConfig) -> None:
        self.cycle = cycle
        self.verify = verify
        self.recovery = recovery
        self.sim_s = 0.0
        self.motion_ms = 0.0  # IK + ruckig + motion checks of every plan of the cycle [ms]
        self.last_skip = ""  # why the last candidate was skipped (named when none is left)
        self.n_lifted: int | None = None  # the twin oracle's count of the last lift

    # ---- perception ---------------------------------------------------------------------
    def _empty_reference(self, frame: DepthFrame) -> DepthFrame:
        """A before frame with nothing seen: the count becomes absolute."""
        return dataclasses.replace(frame, depth=np.zeros_like(frame.depth))

    def _check(self, stage: str, before: DepthFrame | None, after: DepthFrame) -> StagingCheck:
        """Count what lies on the staging spot in ``after`` (relative to ``before``)."""
        if after.intrinsics is None or after.world_T_cam is None:
            raise PlannerError("the staging check needs a frame with intrinsics and the "
                               "camera pose (hand-eye calibration)")
        if before is not None and (before.depth.shape != after.depth.shape
                                   or before.intrinsics != after.intrinsics):
            raise PlannerError(f"frames do not match: {before.depth.shape} with "
                               f"{before.intrinsics} against {after.depth.shape} with "
                               f"{after.intrinsics}")
        if not np.any(after.depth > 0):
            raise PlannerError("the staging frame has no valid depth")
        q = self.cycle.driver.read_joints().position
        mask = project_robot_mask(q, after.world_T_cam, after.intrinsics, after.depth.shape,
                                  self.verify.robot_margin_px)
        roi = staging_roi(self.verify, after.world_T_cam, after.intrinsics)
        ref = before if before is not None else self._empty_reference(after)
        detail = count_parts_on_surface(ref, after, mask, self.verify.surface_z, roi,
                                        self.verify)
        check = StagingCheck(stage=stage, verdict=_verdict(detail.count), before=before,
                             after=after, detail=detail)
        if check.verdict == "none":  # the empty spot as it looks now: the next reference
            self.cycle.staging_reference = after
        for o in self.cycle.observers:
            o.on_check(check)
        self.cycle._event(f"staging check ({stage}): {check.verdict}, {detail.voxels} voxels, "
                          f"top {detail.top * 1e3:.0f} mm, {detail.area * 1e4:.1f} cm2")
        return check

    def _reference(self) -> DepthFrame | None:
        """The last frame that showed the staging spot empty (None: count absolutely)."""
        return self.cycle.staging_reference

    def _capture(self) -> DepthFrame:
        frame = self.cycle.driver.capture()
        for o in self.cycle.observers:
            o.on_frame(frame)
        return frame

    def _recover(self, action: RecoveryAction, reason: str) -> None:
        for o in self.cycle.observers:
            o.on_recovery(Recovery(action=action, reason=reason))
        self.cycle._event(f"recovery: {action} ({reason})")

    # ---- motion -------------------------------------------------------------------------
    def _staging_above(self) -> Transform:
        v = self.verify
        z = v.surface_z + v.drop_height + v.lower
        return top_down_grasp_pose(np.array([*v.place_xy, z]), 0.0)

    def _tray_drop(self) -> Transform:
        """Over the output tray, lower than a plain pick's drop: one part hangs, not a clump."""
        drop = self.cycle.drop.copy()
        drop[2, 3] -= self.verify.tray_drop_lowering
        return drop

    def _plan(self, grasp: Grasp, drop: Transform, lower: float | None,
              from_staging: bool = False, rise_to: float | None = None) -> PickPlan:
        """Pick ``grasp``; drop over ``drop``, or lay down ``lower`` [m] below it and go home.

        From the staging spot (a flat, open table) the pre-grasp and the lift are short and
        the hand then rises straight to ``rise_to`` (world z [m]: over the tray's walls, or
        over the bin's rim); from the bin they clear the rim.
        """
        c = self.cycle.cfg
        assert grasp.world_T_grasp is not None
        # start where the arm is (the driver refuses a plan off the measured state); every
        # verified motion ends at the observe pose, which is where it then is
        q_home = arm_q7(self.cycle.driver.read_joints(), c.arm)
        if from_staging:  # one straight lift to ``rise_to``: no rim to clear first
            pregrasp = self.verify.clear_height
            lift = max(self.verify.clear_height, (rise_to or 0.0) - grasp.world_T_grasp[2, 3])
            rise_to = None
        else:
            pregrasp = max(c.pregrasp_height,
                           c.rim_z + c.rim_clearance - grasp.world_T_grasp[2, 3])
            lift, rise_to = c.lift_height, c.transfer_height
        pick = plan_pick(c.arm, q_home, grasp.world_T_grasp, drop, self.cycle.limits, pregrasp,
                         lift, speed_scale=c.speed_scale, transfer_height=rise_to)
        if lower is not None:
            place = plan_place(c.arm, pick.phases["transfer"].q[-1], q_home,
                               self.verify.clear_height, self.cycle.limits, lower=lower,
                               speed_scale=c.speed_scale)
            phases = {k: v for k, v in pick.phases.items() if k != "retreat"}
            if "lower" in place.phases:  # one trajectory: no start check in between, where an
                # arm carrying parts still lags the end of the fast transfer by ~15 mrad
                phases["transfer"] = chain([phases["transfer"], place.phases.pop("lower")])
            pick = PickPlan(arm=pick.arm, phases={**phases, **place.phases}, ik=pick.ik)
        problem = self.cycle.motion_check(pick) if self.cycle.motion_check else None
        if problem:
            raise UnreachableError(problem)
        return pick

    def _first_plan(self, grasps: list[Grasp], drop: Transform, lower: float | None,
                    exclude: list[npt.NDArray[np.float64]], from_staging: bool = False,
                    rise_to: float | None = None) -> tuple[int, Grasp, PickPlan] | None:
        """The first candidate outside ``exclude``'s neighbourhoods with a full, checked plan."""
        t0 = time.perf_counter()
        try:
            for rank, g in enumerate(grasps[: self.cycle.cfg.max_candidates]):
                if g.world_T_grasp is None:
                    continue
                xy = g.world_T_grasp[:2, 3]
                if any(np.linalg.norm(xy - e[:2]) < self.recovery.exclusion_radius
                       for e in exclude):
                    continue
                try:
                    return rank, g, self._plan(g, drop, lower, from_staging, rise_to)
                except (UnreachableError, PlanningError) as e:
                    self.cycle._event(f"grasp #{rank + 1} skipped: {e}")
                    self.last_skip = str(e)
            return None
        finally:
            self.motion_ms += (time.perf_counter() - t0) * 1e3

    def _run(self, pick: PickPlan, phases: tuple[str, ...]) -> None:
        for phase in phases:
            if phase in pick.phases:
                self.sim_s += self.cycle._execute(pick, phase)

    def _lay_down(self, pick: PickPlan) -> float:
        """Execute a pick that lays its parts on the staging spot; returns the closed width."""
        cy = self.cycle
        cy._gripper("open")
        self._run(pick, ("approach",))
        cy.verifier.before_pick()
        self._run(pick, ("descend",))
        width = cy._gripper("close").width
        self._run(pick, ("lift",))
        verdict = cy.verifier.after_lift(cy.cfg.arm, width)
        for o in cy.observers:
            o.on_verdict(verdict, width)
        self.n_lifted = verdict.n_lifted
        self._run(pick, ("raise", "transfer"))  # the transfer ends with the straight lowering
        cy._gripper("open")
        self._run(pick, ("rise", "retreat"))
        return width

    def _deliver(self, pick: PickPlan) -> None:
        """Execute a plain pick (approach ... transfer, open, retreat) into ``pick``'s drop."""
        cy = self.cycle
        cy._gripper("open")
        self._run(pick, ("approach", "descend"))
        cy._gripper("close")
        self._run(pick, ("lift", "raise", "transfer"))
        cy._gripper("open")
        self._run(pick, ("retreat",))

    def _staging_grasps(self, frame: DepthFrame, check: StagingCheck) -> list[Grasp]:
        """Graspability on the staging spot: grasps over the rectangle, nearest to what the
        check counted first."""
        result = plan(staging_view(frame, self.verify), "graspability", self.cycle.cfg.planner)
        (cx, cy), (hx, hy) = self.verify.staging_xy, self.verify.staging_half
        vv, uu = np.nonzero(check.changed)
        scored = []
        for g in result.grasps:
            if g.world_T_grasp is None:
                continue
            x, y = g.world_T_grasp[0, 3], g.world_T_grasp[1, 3]
            if abs(x - cx) > hx or abs(y - cy) > hy:
                continue
            gap = float(np.min(np.hypot(uu - g.u, vv - g.v))) if len(uu) else 0.0
            scored.append((gap > STAGING_GRASP_GAP_PX, -g.score, g))
        return [g for *_, g in sorted(scored, key=lambda t: (t[0], t[1]))]

    def _clear_staging(self, check: StagingCheck, bin_frame: DepthFrame) -> StagingCheck:
        """Pick what lies on the staging spot back into the bin until the check sees nothing."""
        rc = self.recovery
        for _ in range(rc.max_clear_picks):
            if check.verdict == "none":
                return check
            spot = free_spot(bin_frame, rc.bin_xy, rc.bin_half)
            drop = top_down_grasp_pose(spot + np.array([0.0, 0.0, rc.return_clearance]), 0.0)
            chosen = self._first_plan(self._staging_grasps(check.after, check), drop, None, [],
                                      from_staging=True, rise_to=self.cycle.cfg.transfer_height)
            if chosen is None:
                self._recover("clear_staging", "no reachable grasp on the staging spot")
                return check
            self._recover("return_to_bin", f"to the bin at ({spot[0]:.3f}, {spot[1]:.3f}) m")
            self._deliver(chosen[2])
            after = self._capture()
            check = self._check("cleared", self._reference(), after)
            bin_frame = after
        return check

    def _repick(self, check: StagingCheck) -> bool:
        """The single part from the staging spot into the output tray; True if it went."""
        for attempt in range(self.recovery.repick_attempts):
            chosen = self._first_plan(self._staging_grasps(check.after, check),
                                      self._tray_drop(), None, [], from_staging=True,
                                      rise_to=self.verify.surface_z + self.verify.tray_rise)
            if chosen is None:
                self.cycle._event(f"re-pick {attempt + 1}: no reachable grasp on the part")
                return False
            self._recover("repick", f"one part counted; to the tray (attempt {attempt + 1})")
            self._deliver(chosen[2])
            after = self._capture()
            left = self._check("cleared", self._reference(), after)
            if left.verdict == "none":
                return True
            check = left
        return False

    # ---- the cycle ----------------------------------------------------------------------
    def run(self, cycle: int, frame: DepthFrame, result: PlanResult,
            timings: dict[str, float], t_cycle: float) -> CycleResult:
        """Pick with checks and recovery until one part is delivered or the tries run out."""
        cy = self.cycle
        rc = self.recovery
        self.sim_s = 0.0
        self.motion_ms = 0.0
        self.n_lifted = None
        tries = 0
        exclude: list[npt.NDArray[np.float64]] = []
        on_frame = 0
        several = False
        last: Verdict | None = None
        rank_done: int | None = None
        t0 = time.perf_counter()

        def done(outcome: str, reason: str | None) -> CycleResult:
            timings["execute_s"] = time.perf_counter() - t0
            timings["motion_ms"] = self.motion_ms
            r = cy._result(cycle, t_cycle, timings, outcome, reason,  # type: ignore[arg-type]
                           self.n_lifted, rank_done, tries, self.sim_s, result)
            return dataclasses.replace(r, tries=tries, verdict=last)

        try:
            start = self._check("start", self._reference(), frame)
            if start.verdict != "none":
                self._recover("clear_staging", "the staging spot is not empty")
                start = self._clear_staging(start, frame)
                if start.verdict != "none":
                    return done("fault", "the staging spot cannot be cleared: the cell needs "
                                "an operator")
                frame = start.after
                result = self._replan(frame, timings)
            before = frame
            while tries < rc.max_tries:
                self._plan_chosen(result, frame, None, timings)
                if not result.grasps:
                    return done("no_grasp", result.reason) if tries == 0 else \
                        done(self._give_up(several), "no grasp left")
                chosen = self._first_plan(list(result.grasps), self._staging_above(),
                                          self.verify.lower, exclude)
                if chosen is None:
                    if tries == 0:
                        return done("unreachable", "no reachable grasp outside the failed "
                                    "neighbourhoods" + (f" (last skip: {self.last_skip})"
                                                        if self.last_skip else ""))
                    return done(self._give_up(several), "no reachable grasp left")
                rank, grasp, pick = chosen
                rank_done = rank
                for o in cy.observers:
                    o.on_motion(pick)
                tries += 1
                on_frame += 1
                self._lay_down(pick)
                after = self._capture()
                check = self._check("laid", before, after)
                last = check.verdict
                assert grasp.world_T_grasp is not None
                if check.verdict == "one":
                    if self._repick(check):
                        outcome = "success" if tries == 1 else "success_after_retry"
                        return done(outcome, f"one part counted and delivered (try {tries})")
                    return done("unreachable", "one part counted but the staging re-pick failed")
                exclude.append(grasp.world_T_grasp[:3, 3].copy())
                if check.verdict == "several":
                    several = True
                    self._recover("return_to_bin", "more than one part counted")
                    cleared = self._clear_staging(check, frame)
                    if cleared.verdict != "none":
                        return done("fault", "the staging spot cannot be cleared: the cell "
                                    "needs an operator")
                    frame, on_frame, exclude = cleared.after, 0, []
                    self._recover("fresh_frame", "the pile changed")
                    result = self._replan(frame, timings)
                    before = frame  # the cleared spot is the next reference
                else:
                    self._recover("retry", "nothing counted on the staging spot (empty grasp)")
                    if on_frame >= rc.fresh_frame_after:
                        self._recover("fresh_frame", f"{on_frame} tries on one frame")
                        frame, on_frame, exclude = after, 0, []
                        result = self._replan(frame, timings)
                    before = after
            return done(self._give_up(several), f"{tries} tries without a single part")
        except PlannerError as e:  # a bad or mismatched frame: nothing unverified moves on
            self._safe_stop()
            return done("fault", f"verification: {e}")
        except DriverError as e:
            self._safe_stop()
            return done("fault", f"{type(e).__name__}: {e}")

    def _give_up(self, several: bool) -> str:
        return "returned_to_bin" if several else "empty_grasp"

    def _replan(self, frame: DepthFrame, timings: dict[str, float]) -> PlanResult:
        t0 = time.perf_counter()
        result = plan(frame, self.cycle.cfg.method, self.cycle.cfg.planner)
        if self.cycle.ranker is not None:
            result = self.cycle.ranker(frame, result)
        timings["plan_ms"] = timings.get("plan_ms", 0.0) + (time.perf_counter() - t0) * 1e3
        return result

    def _plan_chosen(self, result: PlanResult, frame: DepthFrame,
                     chosen: int | None, timings: dict[str, float]) -> None:
        for o in self.cycle.observers:
            o.on_plan(result, frame, chosen, timings.get("plan_ms", 0.0))

    def _safe_stop(self) -> None:
        try:
            self.cycle.driver.stop()
        except DriverError:
            pass
