"""How a pick is judged after the lift: the verdict type, the ``LiftJudge`` protocol, and the
judge of a cell without a counting sensor.

A lift judge is not the camera check (``twin.cell.verified``, "verify"): the judge tells what
came up with the hand, and on the twin only (``twin.cell.twin_wiring.OracleJudge``, ground
truth, measuring only); ``WidthJudge`` is what a cell without any counting sensor has: the
finger gap. This module imports nothing of the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class LiftVerdict:
    """What the lift judge saw after the lift.

    Attributes:
        n_lifted: parts that came up (None if the cell cannot count them).
        held: parts between the fingers (None if unknown).
        lifted: indices of lifted parts (twin only).
    """

    n_lifted: int | None
    held: int | None
    lifted: tuple[int, ...] = ()


class LiftJudge(Protocol):
    """Judges a lift: the twin's oracle, or the gripper width on the real cell."""

    def start_cycle(self) -> None:
        """A cycle begins: remember what the output tray holds."""

    def delivered(self, arm: str) -> int | None:
        """Parts that reached ``arm``'s output tray since ``start_cycle`` (None: unknown)."""

    def before_pick(self) -> None:
        """Snapshot the state before the hand touches the pile."""

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Judge the lift, given the finger gap [m] reached on closing."""


class WidthJudge:
    """A cell without a counting sensor: no part count; ``judge`` trusts the gripper width."""

    def start_cycle(self) -> None:
        """Nothing to remember."""

    def delivered(self, arm: str) -> None:
        """Unknown: nothing counts the tray."""

    def before_pick(self) -> None:
        """Nothing to snapshot."""

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Unknown count (the cycle reports "count not verified" or an empty grasp)."""
        return LiftVerdict(n_lifted=None, held=None)
