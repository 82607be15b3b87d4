"""The twin as a collision checker: planned arm motions against the fixed cell.

Samples are spaced by how far the links move, not by time: a new sample whenever any joint
frame (elbow, wrist, TCP) has moved ``spacing`` since the last one, which keeps a 20 mm wall
from slipping between samples of a fast joint-space move while slow straight lines need few.

The planner works from one depth image and does not know the robot's links; the twin does.
Before a pick is executed (in the sim or on the real cell), every phase is replayed through
the kinematics of a private copy of the model and checked for contact between the robot and
the table, bin and trays. Parts are left out on purpose: the fingers are meant to enter the
pile. A hit makes the grasp "unreachable" and the cycle moves to the next candidate.

The output trays are the exception: what they hold was delivered and must stay there, and a
heap of delivered parts can reach the rim. So the checker's copy of the cell has each tray
filled solid to its rim (``TRAY_FILL_ABOVE_RIM``): a motion that would sweep a finger
through the tray's contents (a staging pick's approach passing low over the tray) is refused
like one that hits a wall. A release into the tray stops higher (``CycleConfig``'s
``tray_release_height``; with ``tray_release_lowest`` set, at least that, 1.8 cm over the rim
at 0.06 m).

The fingers are checked as they are in each phase: open (the gripper's full opening) in the
phases that run with the hand open (``OPEN_HAND_PHASES``), closed in the others (a held part
keeps them at most that open, so closed is the narrower, hopeful case). The checker's copy once
had them closed in every phase: a grasp whose open finger comes down on the tray's wall
passed the check (a soak's tracking fault next to the tray was most likely one).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from planner.gripper import GRIPPER
from planner.layout import CellLayout
from planner.motion.kinematics import joint_frames, tcp_poses
from planner.motion.pick import PickPlan
from planner.nextage import GROUPS, ArmName
from twin.sim.cell_mjcf import cell_bodies
from twin.sim.world import TwinWorld

# phases a pick runs with the hand open (before its close, after its release): their fingers
# stand 24 mm either side of the TCP, and a finger that strikes a wall blocks the arm
OPEN_HAND_PHASES = frozenset({"approach", "descend", "rise", "retreat"})

# m over the rim. 0.02 was tried: the block then also stood in the way of the hand's body
# over the staging spot next to the tray, and a spot could not be cleared (a soak fault)
TRAY_FILL_ABOVE_RIM = 0.0


def with_filled_trays(layout: CellLayout, above_rim: float = TRAY_FILL_ABOVE_RIM
                      ) -> CellLayout:
    """``layout`` with each output tray a solid block ``above_rim`` [m] over its rim (its
    floor raised to just under the raised walls): the trays' contents as an obstacle."""
    trays = {}
    for arm, tray in layout.trays.items():
        top = tray.wall_height + above_rim
        trays[arm] = dataclasses.replace(tray, wall_height=top, floor_thickness=top - 1e-3)
    return dataclasses.replace(layout, trays=trays)


class CellCollisionChecker:
    """Replays planned phases and reports the first robot-cell contact."""

    def __init__(self, world: TwinWorld, spacing: float = 0.01) -> None:
        self.world = world
        # A private cell without parts: 3x fewer geoms for the broadphase, and the live world's
        # state is never touched. Only the robot's joints are copied in.
        self._empty = TwinWorld([], layout=with_filled_trays(world.layout))
        self.model = self._empty.model
        self.data = self._empty.data
        self.spacing = spacing
        m = self.model
        self._fingers = {arm: [int(m.joint(j).qposadr[0]) for j in names]
                         for arm, names in self._empty.cell.names.fingers.items()}
        self._robot_geom = m.body_rootid[m.geom_bodyid] == self._empty.robot_body
        cell = {m.body(n).id for n in ("world", *cell_bodies(world.layout))}
        self._cell_geom = np.isin(m.geom_bodyid, list(cell))

    def check(self, pick: PickPlan) -> str | None:
        """None if no phase touches the cell, else a description of the first contact."""
        m, d, e = self.model, self.data, self._empty
        d.qpos[e.robot_qpos] = self.world.robot_q()
        names = GROUPS["torso"] + GROUPS[pick.arm]
        adr = np.array([e.joint_qpos[n] for n in names])
        for phase, segment in pick.phases.items():
            opening = GRIPPER.half_opening if phase in OPEN_HAND_PHASES else 0.0
            d.qpos[self._fingers[pick.arm]] = opening
            for k in self._sample_rows(pick.arm, segment.q):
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

    def _sample_rows(self, arm: ArmName, q: np.ndarray) -> list[int]:
        """Rows of (N, 7) ``q`` at which some link point moved ``spacing`` since the last."""
        _, pos = joint_frames(arm, q)  # (N, 7, 3) joint origins [m]
        tcp = tcp_poses(arm, q)[:, :3, 3]
        points = np.concatenate([pos, tcp[:, None]], axis=1)
        rows, last = [0], points[0]
        for k in range(1, len(q)):
            if np.max(np.linalg.norm(points[k] - last, axis=1)) >= self.spacing:
                rows.append(k)
                last = points[k]
        if rows[-1] != len(q) - 1:
            rows.append(len(q) - 1)
        return rows



