"""Put parts back: what the operator does on the real cell between benchmark picks.

Parts outside the bin (in the drop tray, on the table or floor) are dropped back into the bin
from a random pose above the pile, then the pile settles, so it keeps its part count and
re-tangles.
"""

from __future__ import annotations

import numpy as np

from twin.pile import _penetrates, random_quaternion, settle
from twin.world import BIN_CENTER_XY, BIN_INNER_HALF, TwinWorld


def redrop_parts(world: TwinWorld, rng: np.random.Generator, settle_time: float = 1.0,
                 drop_gap: float = 0.04, max_attempts: int = 60) -> list[int]:
    """Drop every part that is not in the bin back in; returns the indices dropped."""
    outside = [i for i, inside in enumerate(world.parts_in_bin()) if not inside]
    if not outside:
        return []
    for i in outside:
        world.park_part(i)
    top = float(world.part_positions()[world.parts_in_bin(), 2].max(initial=0.919))
    z = top + drop_gap
    for i in outside:
        radius = world.cell.part_shapes[i].bounding_radius
        half = np.maximum(BIN_INNER_HALF - radius, 0.0) * 0.6
        placed = False
        while not placed:
            for _ in range(max_attempts):
                xy = BIN_CENTER_XY + rng.uniform(-1, 1, 2) * half
                world.set_part_pose(i, [*xy, z], random_quaternion(rng))
                if not _penetrates(world, i):
                    placed = True
                    break
            else:
                z += 0.01
        z += 0.02
    settle(world, settle_time)
    return outside
