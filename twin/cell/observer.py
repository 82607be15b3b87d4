"""The pick cycle's one typed seam for watchers: recordings, progress bars, logs.

A ``CycleObserver`` hears every step of a cycle in order: start, frame, plan, the planned
motion, each executed phase, each gripper command, the verdict, the camera checks and
recovery steps of a verified pick, each checked attempt (grasp and camera verdict), free-text
events and the outcome. Observers only watch:
they never change what the cycle does. ``CycleObserverBase`` gives no-op defaults so an
implementation overrides just what it needs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol

from drivers.base import ExecutionReport, GripperState
from planner.grasp.grasps import PlanResult
from planner.motion.pick import PickPlan
from planner.types import DepthFrame, JointGroup, JointTrajectory

if TYPE_CHECKING:  # only types
    from twin.cell.attempt import Attempt
    from twin.cell.judges import LiftVerdict
    from twin.cell.outcome import CycleResult
    from twin.cell.recovery import Recovery
    from twin.cell.staging_check import StagingCheck


class CycleObserver(Protocol):
    """What the pick cycle reports, step by step (all methods return nothing)."""

    def on_cycle_start(self, cycle: int) -> None:
        """A new cycle with index ``cycle`` begins."""

    def on_frame(self, frame: DepthFrame) -> None:
        """The depth frame the plan was made from."""

    def on_plan(self, result: PlanResult, frame: DepthFrame | None, chosen: int | None,
                plan_ms: float) -> None:
        """Ranked grasps; ``chosen`` is the rank that will be executed (None: none)."""

    def on_motion(self, pick: PickPlan) -> None:
        """The joint trajectories planned for the chosen grasp (every phase)."""

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """One phase ran: the planned trajectories per group and what the driver reported."""

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        """A gripper command and the state it reached."""

    def on_verdict(self, verdict: LiftVerdict, width: float) -> None:
        """The lift judge's verdict after the lift; ``width`` is the closed finger gap [m]."""

    def on_check(self, check: StagingCheck) -> None:
        """A camera check of the staging spot: frames compared, counted pixels, verdict."""

    def on_recovery(self, step: Recovery) -> None:
        """A recovery step (retry, return to bin, fresh frame, re-pick, clear staging)."""

    def on_attempt(self, attempt: Attempt) -> None:
        """A verified attempt ended in its camera check: the grasp tried and the verdict."""

    def on_event(self, text: str) -> None:
        """A free-text event (skipped grasps, fallbacks, outcomes)."""

    def on_outcome(self, result: CycleResult) -> None:
        """The cycle ended with this typed result."""


class CycleObserverBase:
    """No-op implementation of every ``CycleObserver`` method (subclass and override)."""

    def on_cycle_start(self, cycle: int) -> None:
        """Ignored."""

    def on_frame(self, frame: DepthFrame) -> None:
        """Ignored."""

    def on_plan(self, result: PlanResult, frame: DepthFrame | None, chosen: int | None,
                plan_ms: float) -> None:
        """Ignored."""

    def on_motion(self, pick: PickPlan) -> None:
        """Ignored."""

    def on_executed(self, phase: str, planned: Mapping[JointGroup, JointTrajectory],
                    report: ExecutionReport) -> None:
        """Ignored."""

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        """Ignored."""

    def on_verdict(self, verdict: LiftVerdict, width: float) -> None:
        """Ignored."""

    def on_check(self, check: StagingCheck) -> None:
        """Ignored."""

    def on_recovery(self, step: Recovery) -> None:
        """Ignored."""

    def on_attempt(self, attempt: Attempt) -> None:
        """Ignored."""

    def on_event(self, text: str) -> None:
        """Ignored."""

    def on_outcome(self, result: CycleResult) -> None:
        """Ignored."""
