"""The plain pick strategy: the first reachable grasp, executed, judged at the top of the
lift, and whatever came up lowered into the output tray and released (no camera check)."""

from __future__ import annotations

import dataclasses
import time

from drivers.base import JointState
from drivers.errors import DriverError, ExecutionFault, TrajectoryRejectedError
from planner.errors import PlanningError, UnreachableError
from planner.grasp.grasps import PlanResult
from planner.grasp.methods import grasp_method
from planner.motion.pick import PickPlan
from planner.types import DepthFrame
from twin.cell.joints import arm_q7
from twin.cell.ops import CellOps, RobotTime
from twin.cell.outcome import EMPTY_WIDTH, CycleResult, Outcome, cycle_result, judge


class PlainPicking:
    """``PickStrategy``: pick, judge, drop into the tray (``--no-verify``)."""

    def run(self, ops: CellOps, cycle: int, frame: DepthFrame, result: PlanResult,
            timings: dict[str, float], t_cycle: float) -> CycleResult:
        """Pick the first reachable grasp of ``result`` (planned on ``frame``)."""
        return self.pick_from(ops, result, cycle, frame=frame, t_cycle=t_cycle, timings=timings)

    def delivered(self, result: CycleResult, delivered: int) -> CycleResult:
        """The result with the lift judge's count of parts that reached the tray."""
        return dataclasses.replace(result, delivered=delivered)

    def pick_from(self, ops: CellOps, result: PlanResult, cycle: int = 0, *,
                  frame: DepthFrame | None = None, t_cycle: float | None = None,
                  timings: dict[str, float] | None = None, probe: bool = False) -> CycleResult:
        """Pick the first reachable grasp of ``result`` (ranked), execute it and judge it.

        ``probe`` stops right after the judged lift, parts still in the hand: for the twin,
        which then restores its snapshot (``twin dataset``); never on a real cell.
        """
        t_cycle = time.perf_counter() if t_cycle is None else t_cycle
        timings = dict(timings or {})

        def done(outcome: Outcome, reason: str | None = None, n: int | None = None,
                 rank: int | None = None, tried: int = 0, sim_s: float = 0.0) -> CycleResult:
            return cycle_result(cycle, t_cycle, timings, outcome, reason, n, rank, tried, sim_s,
                                result)

        if not result.grasps:
            _show(ops, result, frame, None, timings)
            return done("no_grasp", result.reason)
        try:
            state = ops.driver.read_joints()
        except DriverError as e:
            return done("fault", f"joint state: {e}")
        rank, pick, tried, timings["motion_ms"], why = choose(ops, result, state)
        fallback = ops.method.fallback
        if pick is None and fallback is not None and isinstance(frame, DepthFrame):
            # no grasp of the method can be reached (or each would hit the cell): rank by the
            # fallback method (topology: plain graspability over the whole bin)
            plan_b = ops.plan(frame, timings, grasp_method(fallback))
            rank2, pick, tried2, ms, why2 = choose(ops, plan_b, state)
            timings["motion_ms"] += ms
            tried += tried2
            if pick is not None:
                ops.event(f"no reachable low-E grasp ({why}); fell back to global graspability")
                result, rank, why = plan_b, rank2, None
            else:
                why = why2 or why
        _show(ops, result, frame, rank, timings)
        if pick is None:
            return done("unreachable", why, tried=tried)
        ops.show_motion(pick)
        t0 = time.perf_counter()
        clock = RobotTime()
        try:
            grasped = ops.grasp(pick, clock)
            closed, verdict = grasped.closed, grasped.verdict
            assert verdict is not None
            if not probe:
                clock.add(self._finish(ops, pick, closed.width))
        except (ExecutionFault, TrajectoryRejectedError, DriverError) as e:
            timings["execute_s"] = time.perf_counter() - t0
            ops.stop_safely()
            return done("fault", f"{type(e).__name__}: {e}", rank=rank, tried=tried,
                        sim_s=clock.s)
        timings["execute_s"] = time.perf_counter() - t0
        outcome, reason = judge(verdict, closed.width, closed.measured)
        ops.event(f"cycle {cycle}: {outcome} ({reason})")
        return dataclasses.replace(done(outcome, reason, verdict.n_lifted, rank, tried, clock.s),
                                   tries=1)

    def _finish(self, ops: CellOps, pick: PickPlan, width: float) -> float:
        """After the judged lift: into the tray and back, or straight home with an empty hand."""
        clock = RobotTime()
        ops.run_phases(pick, ("raise",), clock)
        if width < EMPTY_WIDTH:
            return clock.s + ops.go_home()
        ops.release(pick, clock, ("transfer",), ("rise", "retreat"))  # lowered into the tray
        return clock.s


def _show(ops: CellOps, result: PlanResult, frame: DepthFrame | None, rank: int | None,
          timings: dict[str, float]) -> None:
    """The frame the plan was made from (if any), then the plan."""
    if frame is not None:
        for o in ops.observers:
            o.on_frame(frame)
    ops.show_plan(result, frame, rank, timings.get("plan_ms", 0.0))


def choose(ops: CellOps, result: PlanResult, state: JointState
           ) -> tuple[int | None, PickPlan | None, int, float, str | None]:
    """First ranked grasp with a full, checked motion plan from the bin to the tray.

    Returns:
        (rank, plan, candidates tried, motion planning wall time [ms], why the last failed).
    """
    t0 = time.perf_counter()
    q_home = arm_q7(state, ops.cfg.arm)
    why = None
    tried = 0
    for rank, grasp in enumerate(result.grasps[: ops.cfg.max_candidates]):
        tried += 1
        if grasp.world_T_grasp is None:
            why = "grasp has no world pose (no hand-eye calibration)"
            continue
        try:
            pick = ops.into_tray(ops.plan_bin_pick(q_home, grasp.world_T_grasp, ops.drop),
                                 q_home)
            ops.check_motion(pick)
        except UnreachableError as e:
            why = f"unreachable: {e}"
            ops.event(f"grasp #{rank + 1} skipped, {why}")
            continue
        except PlanningError as e:
            why = f"motion planning failed: {e}"
            ops.event(f"grasp #{rank + 1} skipped, {why}")
            continue
        return rank, pick, tried, (time.perf_counter() - t0) * 1e3, None
    return None, None, tried, (time.perf_counter() - t0) * 1e3, why
