"""Where to put parts back into the bin: the lowest free area of the pile, from one frame.

Parts that were lifted together go back into the bin. Dropped onto the top of the pile they
would hook into it again, so they are released low over the emptiest part of the bin: the
grid cell (inside the bin ROI, away from the walls) whose highest point is lowest.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from planner.types import DepthFrame


def free_spots(frame: DepthFrame, bin_xy: tuple[float, float], bin_half: tuple[float, float],
               wall_margin: float = 0.06, cell: float = 0.05) -> npt.NDArray[np.float64]:
    """World points above the bin's grid cells, the emptiest first: (K, 3) x, y and top z of
    each cell the camera saw [m], ordered by that top (a hand that cannot reach the first
    takes the next).

    Args:
        frame: depth frame with ``intrinsics`` and ``world_T_cam``; depth (H, W) [m], 0 invalid.
        bin_xy: bin interior centre in the world (x, y) [m].
        bin_half: half extents (x, y) of the bin interior [m].
        wall_margin: cells keep this distance from the walls [m] (the hand body must fit).
        cell: grid cell edge [m].

    Returns:
        (K, 3) world x, y of each seen cell's centre and the highest surface z seen in it
        [m], the lowest top first (ties: in grid order).

    Raises:
        ValueError: the frame has no intrinsics or camera pose, or no valid depth in the bin.
    """
    if frame.intrinsics is None or frame.world_T_cam is None:
        raise ValueError("free_spots needs a frame with intrinsics and world_T_cam")
    k = frame.intrinsics
    pose = np.asarray(frame.world_T_cam, dtype=np.float64)
    vv, uu = np.nonzero(frame.depth > 0)
    step = max(1, len(vv) // 200_000)  # a subsample keeps this a few ms on full frames
    vv, uu = vv[::step], uu[::step]
    pts = k.backproject(uu, vv, frame.depth[vv, uu]) @ pose[:3, :3].T + pose[:3, 3]
    cx, cy = bin_xy
    hx, hy = bin_half[0] - wall_margin, bin_half[1] - wall_margin
    inside = (np.abs(pts[:, 0] - cx) <= hx) & (np.abs(pts[:, 1] - cy) <= hy)
    pts = pts[inside]
    if len(pts) == 0:
        raise ValueError("no valid depth inside the bin: cannot choose where to put parts back")
    nx, ny = max(1, int(2 * hx // cell)), max(1, int(2 * hy // cell))
    ix = np.clip(((pts[:, 0] - (cx - hx)) / (2 * hx) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((pts[:, 1] - (cy - hy)) / (2 * hy) * ny).astype(int), 0, ny - 1)
    top = np.full((nx, ny), -np.inf)
    np.maximum.at(top, (ix, iy), pts[:, 2])
    i, j = np.nonzero(np.isfinite(top))  # cells the camera did not see are not chosen
    order = np.argsort(top[i, j], kind="stable")
    i, j = i[order], j[order]
    x = cx - hx + (i + 0.5) * 2 * hx / nx
    y = cy - hy + (j + 0.5) * 2 * hy / ny
    return np.column_stack([x, y, top[i, j]])
