"""Ground truth the real cell does not have: which parts a lift took along, and which are held.

Two uses: scoring a pick (after the gripper lifted), and measuring how tangled a pile is
(lift one part alone by a kinematic weld, count the parts that come along; or, without moving
anything, the linking integral between the parts' true centrelines).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from planner.grasp.writhe import gli
from twin.sim.world import TwinWorld

LIFTED_RISE = 0.05  # m; a part counts as lifted when its COM rose this much (lift is 0.15 m)


@dataclass(frozen=True, slots=True)
class LiftReport:
    """Which parts rose during a lift.

    Attributes:
        lifted: indices of parts whose centre rose more than the threshold.
        held: indices of parts touching both fingers of the hand (empty for a weld lift).
        rise: (N,) rise [m] of every part's centre.
    """

    lifted: tuple[int, ...]
    held: tuple[int, ...]
    rise: npt.NDArray[np.float64]

    @property
    def n_lifted(self) -> int:
        """How many parts came up."""
        return len(self.lifted)

    @property
    def single(self) -> bool:
        """Exactly one part came up and it is the one between the fingers (a success)."""
        return self.n_lifted == 1 and set(self.held) <= set(self.lifted) and len(self.held) == 1


def held_parts(world: TwinWorld, arm: str) -> tuple[int, ...]:
    """Parts in contact with both fingers of ``arm``'s hand."""
    d = world.data
    left, right = world.finger_geoms[arm]
    touching: dict[int, set[int]] = {}
    for c in d.contact[: d.ncon]:
        if c.dist > 0.0005:  # speculative contacts are not touching
            continue
        for finger, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
            if finger in (left, right):
                part = int(world.part_of_geom[other])
                if part >= 0:
                    touching.setdefault(part, set()).add(int(finger))
    return tuple(sorted(p for p, fingers in touching.items() if len(fingers) == 2))


def lift_report(world: TwinWorld, z_before: npt.NDArray[np.float64], arm: str | None,
                min_rise: float = LIFTED_RISE) -> LiftReport:
    """Compare part heights to ``z_before`` (N,) [m] after a lift."""
    mujoco.mj_forward(world.model, world.data)
    rise = world.part_positions()[:, 2] - z_before
    lifted = tuple(int(i) for i in np.nonzero(rise > min_rise)[0])
    held = held_parts(world, arm) if arm else ()
    return LiftReport(lifted=lifted, held=held, rise=rise)


def top_parts(world: TwinWorld, k: int, candidates: npt.NDArray[np.bool_] | None = None
              ) -> list[int]:
    """The ``k`` parts with the highest top point (what a camera sees first)."""
    d = world.data
    tops = np.array([max(d.geom_xpos[g, 2] for g in p.geoms) for p in world.parts])
    if candidates is not None:
        tops = np.where(candidates, tops, -np.inf)
    order = [int(i) for i in np.argsort(-tops) if np.isfinite(tops[i])]
    return order[:k]


def weld_lift(world: TwinWorld, i: int, height: float = 0.15, duration: float = 1.0,
              hold: float = 0.3) -> LiftReport:
    """Lift part ``i`` alone straight up by ``height`` [m] with a mocap weld; report who followed.

    The weld pins the part's current pose to the lifter, which then rises at constant speed.
    The state is changed: save and restore it around calls (see ``measure_tangle``).
    """
    m, d = world.model, world.data
    mujoco.mj_forward(m, d)
    z0 = world.part_positions()[:, 2].copy()
    body = world.parts[i].link
    mocap = world.lifter_mocap
    start = d.xpos[body].copy()
    d.mocap_pos[mocap] = start
    d.mocap_quat[mocap] = d.xquat[body]
    eq = world.parts[i].weld
    m.eq_data[eq, 3:6] = 0.0  # relative pose = identity: the part stays where it is
    m.eq_data[eq, 6:10] = [1, 0, 0, 0]
    d.eq_active[eq] = 1
    n = max(1, round(duration / m.opt.timestep))
    for k in range(1, n + 1):
        d.mocap_pos[mocap] = start + [0, 0, height * k / n]
        mujoco.mj_step(m, d)
    world.step(max(1, round(hold / m.opt.timestep)))
    report = lift_report(world, z0, arm=None)
    d.eq_active[eq] = 0
    return report


def part_centrelines(world: TwinWorld) -> list[npt.NDArray[np.float64]]:
    """Every part's centreline (its shape file's polyline) in the world frame: (N_i, 3) [m]."""
    d = world.data
    out = []
    for p, shape in zip(world.parts, world.cell.part_shapes, strict=True):
        rot = d.xmat[p.link].reshape(3, 3)
        out.append(d.xpos[p.link] + shape.centreline @ rot.T)
    return out


LINKED = 0.5
"""Pair linking at or above which two parts count as linked: a wire crossing over another
gives at most about 0.5 and cancels as it leaves, a hook around it adds up; the two C rings
hooked through each other of ``twin.sim.fixtures.interlocked_c_pair`` give 0.58."""


def pair_linking(world: TwinWorld) -> npt.NDArray[np.float64]:
    """How much every two parts' true centrelines wind around each other (ground truth).

    Entry (i, j) is |sum of the signed Gaussian linking integrals| over all edge pairs of
    parts i and j (``planner.grasp.writhe.gli``, here on the shape files' polylines where the
    planner has image segments): 1 for two closed rings linked once, about 0 for parts apart
    or lying across each other without hooking (their crossings cancel).

    Returns:
        (N, N) symmetric, zero diagonal, dimensionless.
    """
    mujoco.mj_kinematics(world.model, world.data)
    lines = part_centrelines(world)
    n = len(lines)
    out = np.zeros((n, n))
    for i in range(n):
        a0, a1 = lines[i][:-1, None, :], lines[i][1:, None, :]
        for j in range(i + 1, n):
            b0, b1 = lines[j][None, :-1, :], lines[j][None, 1:, :]
            out[i, j] = out[j, i] = abs(float(gli(a0, a1, b0, b1, signed=True).sum()))
    return out
