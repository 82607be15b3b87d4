"""How high the parts already delivered stand in an output tray, seen by the bin camera.

A part released over the tray falls the height between the hand and what it lands on. From
0.10 m over an empty tray's floor (5.8 cm over its rim) a ring can bounce over the wall; much
lower, the fingers push into the heap already delivered. So the release height follows the
heap (``release_height``), measured in every frame the cell captures anyway: the tray stands
in the bin camera's view.

Only the camera is used (no oracle), so a real cell measures it the same way. What the robot
hides, and anything standing higher than a part can (the hand over the tray), is not seen;
when too little of the tray's floor is seen, the fill is unknown and the release stays high.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.layout import Container
from planner.types import DepthFrame

WALL_MARGIN = 0.005
"""m: the tray's inner floor shrunk by this along each wall, so that the inner face of a wall
seen at a slant is not taken for a part."""
MAX_PART_HEIGHT = 0.08
"""m over the tray's floor: an S-hook standing on end reaches about 6 cm; higher points are
the robot (the hand at the observe pose is over the tray) and count as not seen."""
TOP_RANK = 30
"""The fill's top is the height of the 30th highest pixel (about 0.9 mm each at the tray), not
the highest: a few stray pixels (depth noise, an edge) must not lift the release."""
MIN_SEEN = 0.6
"""Fraction of the inner floor's expected pixels that must be seen for the fill to count."""


@dataclass(frozen=True, slots=True)
class TrayFill:
    """What the camera saw of one output tray.

    Attributes:
        top: height of the contents' top above the tray's inner floor [m] (0 when empty).
        seen: fraction of the inner floor's pixels seen (valid, not hidden by the robot).
    """

    top: float
    seen: float


def tray_fill(frame: DepthFrame, tray: Container) -> TrayFill | None:
    """The contents of ``tray`` in ``frame``; None when less than ``MIN_SEEN`` of its floor
    is seen (the arm over it, invalid depth), or the frame has no pose or does not match its
    intrinsics (a bad frame: the camera check that follows refuses it, not this).

    Args:
        frame: depth frame (H, W) [m] (0 = invalid) with intrinsics and world_T_cam.
        tray: the output tray (world frame, [m]).
    """
    k, pose = frame.intrinsics, frame.world_T_cam
    if k is None or pose is None or frame.depth.shape != (k.height, k.width):
        return None
    world_T_cam = np.asarray(pose, dtype=np.float64)
    if not np.all(np.isfinite(world_T_cam)):
        return None
    (cx, cy), (hx, hy) = tray.center_xy, tray.inner_half
    hx, hy = hx - WALL_MARGIN, hy - WALL_MARGIN
    floor = tray.floor_z
    # the pixel box of the inner floor and of the highest part over it
    corners = np.array([[cx + sx * hx, cy + sy * hy, floor + dz, 1.0]
                        for sx in (-1, 1) for sy in (-1, 1) for dz in (0.0, MAX_PART_HEIGHT)])
    cam = (np.linalg.inv(world_T_cam) @ corners.T)[:3]
    if np.any(cam[2] <= 0):
        return None
    u, v = k.fx * cam[0] / cam[2] + k.cx, k.fy * cam[1] / cam[2] + k.cy
    u0, v0 = max(int(np.floor(u.min())), 0), max(int(np.floor(v.min())), 0)
    u1, v1 = min(int(np.ceil(u.max())) + 1, k.width), min(int(np.ceil(v.max())) + 1, k.height)
    if u1 <= u0 or v1 <= v0:
        return None
    z = np.nan_to_num(frame.depth[v0:v1, u0:u1].astype(np.float64), nan=0.0, posinf=0.0,
                      neginf=0.0)
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    pts = np.stack([(uu - k.cx) / k.fx * z, (vv - k.cy) / k.fy * z, z], axis=-1)
    world = pts @ world_T_cam[:3, :3].T + world_T_cam[:3, 3]
    height = world[..., 2] - floor
    over = ((z > 0) & (np.abs(world[..., 0] - cx) <= hx) & (np.abs(world[..., 1] - cy) <= hy)
            & (height < MAX_PART_HEIGHT))
    # pixels the inner floor covers: its area over one pixel's footprint at the floor's depth
    depth_at_floor = float(np.mean(cam[2, ::2]))
    expected = (4 * hx * hy) / ((depth_at_floor / k.fx) * (depth_at_floor / k.fy))
    seen = float(over.sum() / expected)
    if seen < MIN_SEEN:
        return None
    h = np.sort(height[over])
    top = float(h[-min(TOP_RANK, len(h))])
    return TrayFill(top=max(top, 0.0), seen=min(seen, 1.0))


def release_height(fill: TrayFill | None, *, clearance: float, lowest: float,
                   highest: float) -> float:
    """TCP height above the tray's floor [m] where the hand opens: ``clearance`` [m] over the
    contents' top, within [``lowest``, ``highest``]; ``highest`` when the fill is unknown."""
    if fill is None:
        return highest
    return float(np.clip(fill.top + clearance, lowest, highest))
