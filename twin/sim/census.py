"""Where the twin's parts are: in the bin, a tray, at a staging spot, or escaped (and on the
floor). Ground truth for measuring a run (never an input to the cell)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.layout import ARMS
from planner.nextage import ArmName
from twin.sim.world import TwinWorld

BELOW_TABLE = 0.02  # m under the table top: a part this low lies on the floor


def at_staging(world: TwinWorld, arm: ArmName) -> npt.NDArray[np.bool_]:
    """(N,) parts on the table in ``arm``'s watched staging area (a cycle clears it)."""
    xy = world.part_positions()[:, :2]
    out = np.zeros(len(xy), dtype=bool)
    for r in world.layout.staging[arm].watched_rects:
        out |= np.all(np.abs(xy - np.asarray(r.center)) <= np.asarray(r.half), axis=1)
    return out


def escaped_parts(world: TwinWorld, arms: Iterable[ArmName] = ("larm",)) -> set[int]:
    """Parts neither in the bin, an output tray, nor the staging area of one of ``arms`` (nor
    held: cycles end open). A part left at a staging spot (a failed re-pick) is the next
    cycle's: its start check clears the spot first."""
    keep = world.parts_in_bin() | world.parts_in_tray("larm") | world.parts_in_tray("rarm")
    for arm in arms:
        keep |= at_staging(world, arm)
    return {int(i) for i in np.flatnonzero(~keep)}


def fell_off_table(world: TwinWorld, parts: set[int]) -> int:
    """How many of ``parts`` lie below the table top (on the floor), not on the table."""
    z = world.part_positions()[sorted(parts), 2] if parts else np.zeros(0)
    return int(np.sum(z < world.layout.table.top_z - BELOW_TABLE))


@dataclass(frozen=True, slots=True)
class PartCensus:
    """How many parts lie where, at one moment.

    Attributes:
        in_bin, in_trays, at_staging: parts in the bin, in either output tray, at either
            staging spot.
        escaped: all the others (on the table elsewhere, or on the floor).
        on_floor: of ``escaped``, those below the table top.
    """

    in_bin: int
    in_trays: int
    at_staging: int
    escaped: int
    on_floor: int

    def as_dict(self) -> dict[str, int]:
        """The counts by name (a summary file's ``parts_at_end``)."""
        return {"in_bin": self.in_bin, "in_trays": self.in_trays,
                "at_staging": self.at_staging, "escaped": self.escaped,
                "on_floor": self.on_floor}


def part_census(world: TwinWorld) -> PartCensus:
    """The census of ``world``'s parts now (both staging spots count as kept)."""
    trays = world.parts_in_tray("larm") | world.parts_in_tray("rarm")
    staged = (at_staging(world, "larm") | at_staging(world, "rarm")) & ~trays
    out = escaped_parts(world, ARMS)
    return PartCensus(in_bin=int(world.parts_in_bin().sum()), in_trays=int(trays.sum()),
                      at_staging=int(staged.sum()), escaped=len(out),
                      on_floor=fell_off_table(world, out))
