"""One verified attempt as the observers hear it: the grasp laid on the staging spot and the
camera's verdict (``CycleObserver.on_attempt``; recorded by ``twin.cell.attempts``)."""

from __future__ import annotations

from dataclasses import dataclass

from planner.grasp.grasps import Grasp, PlanResult


@dataclass(frozen=True, slots=True)
class Attempt:
    """One verified attempt: the grasp laid on the staging spot and what the camera counted.

    Attributes:
        cycle: cycle index.
        attempt: attempt number within the cycle (1 = first try).
        rank: the grasp's rank in ``result`` (0 = best).
        grasp: the grasp tried.
        result: the plan it came from.
        verdict: the cell's verdict ("none", "one", "several"): the camera check's of the
            staging spot, or the wrist load check's (or the finger gap's "none") when the lift
            already decided; "several" when the lift weighed several, even if a shake over
            the bin then left one part in the hand (the grasp itself dragged a neighbour).
        judge_n_lifted: the lift judge's count (twin: the oracle), None if unknown.
        payload: the wrist load check's payload at the top of the lift [kg] (None: not
            weighed).
        finger_gap: the closed fingers' measured gap [m] (None: the hand has no stroke
            sensor).
    """

    cycle: int
    attempt: int
    rank: int
    grasp: Grasp
    result: PlanResult
    verdict: str
    judge_n_lifted: int | None
    payload: float | None = None
    finger_gap: float | None = None
