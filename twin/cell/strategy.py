"""``PickStrategy``: what a cycle does with a planned bin frame, injected into ``PickCycle``.

``twin.cell.plain.PlainPicking`` picks and drops into the tray; ``twin.cell.verified.
VerifiedPicking`` lays every pick on the staging spot, counts it with the camera and recovers.
Both act on the cell only through ``twin.cell.ops.CellOps``.
"""

from __future__ import annotations

from typing import Protocol

from planner.grasp.grasps import PlanResult
from planner.types import DepthFrame
from twin.cell.ops import CellOps
from twin.cell.outcome import CycleResult


class PickStrategy(Protocol):
    """One way to turn a planned bin frame into a cycle's result."""

    def run(self, ops: CellOps, cycle: int, frame: DepthFrame, result: PlanResult,
            timings: dict[str, float], t_cycle: float) -> CycleResult:
        """Execute cycle ``cycle`` from ``frame`` and its plan ``result``.

        ``timings`` holds capture_ms and plan_ms [ms] so far (the strategy adds its own);
        ``t_cycle`` is the cycle's start (``time.perf_counter()`` [s]). Never raises for robot
        or planning trouble: a typed outcome instead.
        """
        ...

    def delivered(self, result: CycleResult, delivered: int) -> CycleResult:
        """``result`` given the lift judge's count of parts that reached the tray."""
        ...


def strategy_for(verify: bool) -> PickStrategy:
    """The camera-checked strategy (``verify``) or the plain one."""
    from twin.cell.plain import PlainPicking
    from twin.cell.verified import VerifiedPicking

    return VerifiedPicking() if verify else PlainPicking()
