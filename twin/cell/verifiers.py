"""How a pick is judged after the lift: the verdict type, the protocol, and its implementations.

``OracleVerifier`` counts with the twin's ground truth (measuring only); ``WidthVerifier`` is
what a cell without any counting sensor has: the finger gap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from twin.sim.oracle import lift_report
from twin.sim.world import TwinWorld


@dataclass(frozen=True, slots=True)
class LiftVerdict:
    """What the verifier saw after the lift.

    Attributes:
        n_lifted: parts that came up (None if the cell cannot count them).
        held: parts between the fingers (None if unknown).
        lifted: indices of lifted parts (twin only).
    """

    n_lifted: int | None
    held: int | None
    lifted: tuple[int, ...] = ()


class Verifier(Protocol):
    """Scores a pick: the twin's oracle, or the gripper width on the real cell."""

    def start_cycle(self) -> None:
        """A cycle begins: remember what the output tray holds."""

    def delivered(self, arm: str) -> int | None:
        """Parts that reached ``arm``'s output tray since ``start_cycle`` (None: unknown)."""

    def before_pick(self) -> None:
        """Snapshot the state before the hand touches the pile."""

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Judge the lift, given the finger gap [m] reached on closing."""


class OracleVerifier:
    """The pick cycle's Verifier on the twin: counts lifted parts with ground truth."""

    def __init__(self, world: TwinWorld) -> None:
        self.world = world
        self._z_before: npt.NDArray[np.float64] | None = None
        self._in_tray: dict[str, npt.NDArray[np.bool_]] = {}

    def start_cycle(self) -> None:
        """Remember which parts already lie in each output tray."""
        self._in_tray = {arm: self.world.parts_in_tray(arm) for arm in ("larm", "rarm")}

    def delivered(self, arm: str) -> int:
        """Parts newly resting in ``arm``'s output tray since ``start_cycle``."""
        now = self.world.parts_in_tray(arm)
        before = self._in_tray.get(arm, np.zeros_like(now))
        return int(np.sum(now & ~before))

    def before_pick(self) -> None:
        """Remember every part's height before the hand enters the pile."""
        self._z_before = self.world.part_positions()[:, 2].copy()

    def after_lift(self, arm: str, width: float) -> LiftVerdict:
        """Count the parts that rose with the hand and those held between the fingers."""
        if self._z_before is None:
            raise RuntimeError("after_lift() before before_pick()")
        report = lift_report(self.world, self._z_before, arm)
        return LiftVerdict(n_lifted=report.n_lifted, held=len(report.held), lifted=report.lifted)


class WidthVerifier:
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
