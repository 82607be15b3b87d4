"""A test scene: one S-hook alone in the bin of a mixed cell, flat, near the bin's centre.

Its load weighs one part but not surely one by the nominal masses (two C-rings weigh as
much), so a verified cycle lays it down for the camera unless the cell has learned the
part masses.
"""

from __future__ import annotations

import math

from twin.cell.poses import observe_pose_full
from twin.sim.world import TwinWorld

S_HOOK = 1  # the S-hook's index among the world's parts


def lone_s_hook_world() -> TwinWorld:
    """A mixed-cell world (5 C-rings, 5 S-hooks) with every part parked but one S-hook,
    settled flat in the bin; the robot at its observe poses."""
    world = TwinWorld(["c", "s"] * 5)
    world.reset(observe_pose_full())
    for i in range(10):
        if i != S_HOOK:
            world.park_part(i)
    z = world.layout.bin.floor_z + world.cell.part_shapes[S_HOOK].thickness / 2 + 0.01
    yaw = math.radians(4.9)
    world.set_part_pose(S_HOOK, [0.5635, 0.0643, z],
                        [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    world.step(1500)
    return world
