"""What one pick cycle ends in: the typed outcome, its result record, and the plain judgement."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

from planner.grasp.grasps import PlanResult
from twin.cell.judges import LiftVerdict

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
        execute_s: wall time [s] spent executing; sim_s: robot time [s], the motions and the
            gripper strokes (each stroke's ``GripperState.duration``).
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


def cycle_result(cycle: int, t_cycle: float, timings: dict[str, float], outcome: Outcome,
                 reason: str | None = None, n: int | None = None, rank: int | None = None,
                 tried: int = 0, sim_s: float = 0.0, result: PlanResult | None = None
                 ) -> CycleResult:
    """The result of cycle ``cycle`` that began at ``t_cycle`` (``time.perf_counter()`` [s]).

    ``timings`` holds capture_ms, plan_ms, motion_ms [ms] and execute_s [s] (missing: 0);
    ``result`` is the plan, if one was computed.
    """
    return CycleResult(cycle=cycle, outcome=outcome, reason=reason, n_lifted=n,
                       grasp_rank=rank, candidates_tried=tried,
                       capture_ms=timings.get("capture_ms", 0.0),
                       plan_ms=timings.get("plan_ms", 0.0),
                       motion_ms=timings.get("motion_ms", 0.0),
                       execute_s=timings.get("execute_s", 0.0), sim_s=sim_s,
                       cycle_s=time.perf_counter() - t_cycle, planned=result is not None)


def judge(verdict: LiftVerdict, width: float, measured: bool = True) -> tuple[Outcome, str]:
    """Outcome of a completed pick from the lift verdict and the closed finger gap [m].

    ``measured`` False: ``width`` is the hand's nominal value, not a sensor reading, so it
    is neither reported nor used to call the grasp empty.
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
