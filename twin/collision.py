"""The twin as a collision checker: planned arm motions against the fixed cell.

The planner works from one depth image and does not know the robot's links; the twin does.
Before a pick is executed (in the sim or on the real cell), every phase is replayed through
the kinematics of a private copy of the model and checked for contact between the robot and
the table, bin and trays. Parts are left out on purpose: the fingers are meant to enter the
pile. A hit makes the grasp "unreachable" and the cycle moves to the next candidate.
"""

from __future__ import annotations

import mujoco
import numpy as np

from planner.nextage import GROUPS
from planner.pick import PickPlan
from twin.world import ROBOT_PREFIX, TwinWorld

CELL_BODIES = ("world", "table", "bin", "tray_left", "tray_right")


class CellCollisionChecker:
    """Replays planned phases at ``period`` [s] and reports the first robot-cell contact."""

    def __init__(self, world: TwinWorld, period: float = 0.03) -> None:
        self.world = world
        self.model = world.model
        self.data = mujoco.MjData(world.model)  # parts stay parked at qpos0, robot moves
        self.period = period
        m = world.model
        root = m.body(ROBOT_PREFIX).id
        self._robot_geom = m.body_rootid[m.geom_bodyid] == root
        cell = {m.body(n).id for n in CELL_BODIES}
        self._cell_geom = np.isin(m.geom_bodyid, list(cell))

    def check(self, pick: PickPlan) -> str | None:
        """None if no phase touches the cell, else a description of the first contact."""
        m, d, w = self.model, self.data, self.world
        d.qpos[w.robot_qpos] = w.robot_q()
        names = GROUPS["torso"] + GROUPS[pick.arm]
        adr = np.array([w.joint_qpos[n] for n in names])
        for phase, segment in pick.phases.items():
            step = max(1, round(self.period / float(segment.t[1] - segment.t[0]))) \
                if len(segment.t) > 1 else 1
            rows = list(range(0, len(segment.t), step)) + [len(segment.t) - 1]
            for k in rows:
                d.qpos[adr] = segment.q[k]
                mujoco.mj_kinematics(m, d)
                mujoco.mj_collision(m, d)
                for c in d.contact[: d.ncon]:
                    g1, g2 = c.geom1, c.geom2
                    if c.dist < 0 and ((self._robot_geom[g1] and self._cell_geom[g2])
                                       or (self._robot_geom[g2] and self._cell_geom[g1])):
                        a, b = (g1, g2) if self._robot_geom[g1] else (g2, g1)
                        return (f"{phase} at t={segment.t[k]:.2f} s: "
                                f"{m.geom(a).name or m.body(m.geom_bodyid[a]).name} would hit "
                                f"{m.geom(b).name or m.body(m.geom_bodyid[b]).name}")
        return None



