"""Put parts back: what the operator does on the real cell between benchmark picks.

Parts outside the bin (in the drop tray, on the table or floor) are dropped back into the bin
from a random pose above the pile (random orientation, position scattered around the pile's
centre, the way an operator tosses parts back onto the heap), then the pile settles, so it
keeps its part count and re-tangles. Dropping them anywhere in the bin instead spread the pile
out pick after pick until plain graspability found isolated parts everywhere.
"""

from __future__ import annotations

import numpy as np

from twin.sim.pile import penetrates, random_quaternion, settle
from twin.sim.world import TwinWorld


def redrop_parts(world: TwinWorld, rng: np.random.Generator, settle_time: float = 1.0,
                 drop_gap: float = 0.04, scatter: float = 0.04, max_attempts: int = 60
                 ) -> list[int]:
    """Drop every part that is not in the bin back in; returns the indices dropped.

    Args:
        world: the twin.
        rng: randomness of the drop poses.
        settle_time: simulated time [s] to settle afterwards.
        drop_gap: drop height [m] above the pile's top.
        scatter: standard deviation [m] of the drop position around the pile's centre.
        max_attempts: poses tried per part before moving one centimetre up.
    """
    outside = [i for i, inside in enumerate(world.parts_in_bin()) if not inside]
    if not outside:
        return []
    for i in outside:
        world.park_part(i)
    in_bin = world.parts_in_bin()
    pos = world.part_positions()
    bin_xy, bin_half = np.array(world.layout.bin.center_xy), np.array(world.layout.bin.inner_half)
    top = float(pos[in_bin, 2].max(initial=world.layout.bin.floor_z))
    centre = pos[in_bin, :2].mean(axis=0) if in_bin.any() else bin_xy
    z = top + drop_gap
    for i in outside:
        radius = world.cell.part_shapes[i].bounding_radius
        half = np.maximum(bin_half - radius, 0.0)
        placed = False
        while not placed:
            for _ in range(max_attempts):
                xy = np.clip(centre + rng.normal(0.0, scatter, 2), bin_xy - half, bin_xy + half)
                world.set_part_pose(i, [*xy, z], random_quaternion(rng))
                if not penetrates(world, i):
                    placed = True
                    break
            else:
                z += 0.01
        z += 0.02
    settle(world, settle_time)
    return outside
