"""Hand-built part arrangements with a known answer, for tests and demonstrations."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from twin.sim.world import TwinWorld


def _axis_angle(axis: npt.ArrayLike, angle: float) -> npt.NDArray[np.float64]:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def interlocked_c_pair(world: TwinWorld, a: int = 0, b: int = 1,
                       center_xy: npt.ArrayLike | None = None) -> None:
    """Thread C-ring ``b`` through C-ring ``a`` like two chain links, in the bin (around
    ``center_xy`` [m], default the bin's centre).

    Ring a lies flat with its opening towards -y. Ring b stands in the y-z plane, centred on
    a's wire at the middle of a's arc (+y), so a's wire passes through b's centre; b's opening
    faces down, so b hangs from the middle of its own arc (hung near an open end, either ring
    slides off the other). The pair floats 6 cm above the bin floor (nothing else can hold b
    threaded through a), so lift a at once: b hooks onto a's wire and comes along. Other parts
    are parked.
    """
    for p in world.parts:
        if p.index not in (a, b):
            world.park_part(p.index)
    shape_a = world.cell.part_shapes[a]
    shape_b = world.cell.part_shapes[b]
    if world.parts[a].kind != "c" or world.parts[b].kind != "c":
        raise ValueError("interlocked_c_pair needs two C-shaped part slots")
    radius = float(np.linalg.norm(shape_a.centreline[0] - shape_a.data_origin))
    xy = world.layout.bin.center_xy if center_xy is None else center_xy
    ring_center = np.r_[np.asarray(xy, float) - [0, radius / 2],
                        world.layout.bin.floor_z + radius + 0.06]
    qa = np.array([1.0, 0, 0, 0])
    world.set_part_pose(a, ring_center - shape_a.data_origin, qa)
    # b's local x -> world y, local y -> world z (its opening, local -y, faces down).
    rot_b = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]).ravel()
    qb = np.zeros(4)
    mujoco.mju_mat2Quat(qb, rot_b)
    b_center = ring_center + [0, radius, 0]
    world.set_part_pose(b, b_center - rot_b.reshape(3, 3) @ shape_b.data_origin, qb)
    mujoco.mj_forward(world.model, world.data)


def isolated_part(world: TwinWorld, i: int = 0, xy: npt.ArrayLike | None = None,
                  yaw: float = 0.0) -> None:
    """Lay part ``i`` flat on the bin floor at ``xy`` [m] (default the bin's centre), alone
    (other parts parked)."""
    for p in world.parts:
        if p.index != i:
            world.park_part(p.index)
    shape = world.cell.part_shapes[i]
    z = world.layout.bin.floor_z + shape.thickness / 2 + 0.0005
    at = world.layout.bin.center_xy if xy is None else xy
    world.set_part_pose(i, [*np.asarray(at, float), z], _axis_angle([0, 0, 1], yaw))
    mujoco.mj_forward(world.model, world.data)
