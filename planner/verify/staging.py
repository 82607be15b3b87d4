"""Count parts lying on a flat staging surface from one top-down depth frame (and a before).

A pixel is *raised* when its observed point lies more than ``min_height`` above the known
surface plane (world z from depth, intrinsics and ``world_T_cam``). Raised pixels that are also
``min_change`` above the highest valid before-height within 2 px, outside the projected robot
mask and inside the staging ROI are *changed*; a small closing joins thin parts that sensor
dropout split, and blobs below ``min_component_area`` are dropped.

Rule "voxels" (default): the changed pixels' 3D points occupy about one ``voxel`` per voxel
edge of part centreline whatever the part's tilt, so one part occupies at most
``max_single_voxels`` (less a discount for a large height-field volume, the sign of a part
leaning on a wall). Rule "volume": each component's height-field volume over one part's seen
volume (of the kind its height says: a C stands 10 mm, an S 7 mm) counts its parts.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.types import DepthFrame, Intrinsics, Transform
from planner.verify.config import VerifyConfig

Roi = tuple[int, int, int, int]  # (u0, v0, u1, v1) [px], half-open


@dataclass(frozen=True, slots=True)
class StagingVerdict:
    """What lies on the staging surface.

    Attributes:
        count: 0 (nothing), 1 (one part) or 2 (two or more parts).
        n_estimate: summed volume ratio over components (about the number of parts).
        area: changed area [m^2] on the surface plane.
        volume: height-field volume [m^3] of the changed pixels.
        components: (kind, volume ratio, area [m^2]) of each component kept.
        voxels: occupied ``voxel``-sized cubes of the changed pixels' 3D points (about a
            part's centreline length over the voxel size, whatever its tilt).
        top: 99th percentile of the changed pixels' heights above the surface [m] (0 when
            nothing changed): one part lying flat stays below ``tall_height``.
        changed: (H, W) bool, the changed pixels after closing.
    """

    count: int
    n_estimate: float
    area: float
    volume: float
    components: tuple[tuple[str, float, float], ...]
    voxels: int
    top: float
    changed: npt.NDArray[np.bool_]


def staging_roi(cfg: VerifyConfig, world_T_cam: Transform, intr: Intrinsics,
                rise: float = 0.03) -> Roi:
    """Pixel box around the staging area (all its rectangles), from the surface up to
    ``rise`` [m] above it.

    Args:
        cfg: camera check settings (``watched_rects``, ``surface_z``).
        world_T_cam: (4, 4) OpenCV camera pose in the world [m].
        intr: intrinsics [px].
        rise: height [m] above the surface the box must still contain.

    Returns:
        (u0, v0, u1, v1) [px], half-open, clipped to the image.
    """
    pts = np.array([[cx + sx * hx, cy + sy * hy, cfg.surface_z + dz, 1.0]
                    for (cx, cy), (hx, hy) in cfg.watched_rects
                    for sx in (-1, 1) for sy in (-1, 1) for dz in (0.0, rise)])
    cam = (np.linalg.inv(world_T_cam) @ pts.T)[:3]
    u = intr.fx * cam[0] / cam[2] + intr.cx
    v = intr.fy * cam[1] / cam[2] + intr.cy
    u0, v0 = max(int(np.floor(u.min())), 0), max(int(np.floor(v.min())), 0)
    u1 = min(int(np.ceil(u.max())) + 1, intr.width)
    v1 = min(int(np.ceil(v.max())) + 1, intr.height)
    return u0, v0, u1, v1


def surface_geometry(frame: DepthFrame, surface_z: float, roi: Roi
                     ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Height above a horizontal plane and the plane area of each pixel, inside ``roi``.

    Args:
        frame: depth frame with intrinsics and world_T_cam; depth (H, W) [m], 0 = invalid.
        surface_z: world z of the plane [m].
        roi: (u0, v0, u1, v1) [px].

    Returns:
        height: (v1 - v0, u1 - u0) height [m] above the plane, NaN where depth is invalid.
        pixel_area: same shape, area [m^2] a pixel covers on the plane (at the plane's depth).
    """
    if frame.intrinsics is None or frame.world_T_cam is None:
        raise ValueError("frame needs intrinsics and world_T_cam")
    k, pose = frame.intrinsics, np.asarray(frame.world_T_cam, dtype=np.float64)
    u0, v0, u1, v1 = roi
    z = frame.depth[v0:v1, u0:u1].astype(np.float64)
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    rx, ry = (uu - k.cx) / k.fx, (vv - k.cy) / k.fy  # ray with unit z in the camera
    r_up = pose[2, :3]  # world z axis expressed in camera coordinates (row of world_R_cam)
    up_dot = r_up[0] * rx + r_up[1] * ry + r_up[2]  # world-z per unit camera depth
    valid = z > 0
    height = np.where(valid, z * up_dot + pose[2, 3] - surface_z, np.nan)
    # planar depth where the ray meets the plane, and the pixel footprint on it
    z_plane = (surface_z - pose[2, 3]) / np.where(np.abs(up_dot) > 1e-9, up_dot, -1e-9)
    norm = np.sqrt(rx * rx + ry * ry + 1.0)
    pixel_area = (z_plane ** 2 / (k.fx * k.fy)) * (1.0 / norm) / np.maximum(
        np.abs(up_dot) / norm, 1e-6)
    return height, pixel_area


def count_parts_on_surface(before: DepthFrame, after: DepthFrame,
                           robot_mask: npt.NDArray[np.bool_], surface_z: float, roi: Roi,
                           cfg: VerifyConfig = VerifyConfig()) -> StagingVerdict:  # noqa: B008
    """Count the parts that appeared on the staging surface between two frames.

    Args:
        before: frame of the empty staging area (same camera).
        after: frame after the hand laid the parts down and moved away.
        robot_mask: (H, W) bool, robot pixels in ``after`` (``project_robot_mask``).
        surface_z: world z of the surface [m].
        roi: (u0, v0, u1, v1) staging ROI [px] (``staging_roi``).
        cfg: thresholds and part models.

    Returns:
        The verdict (count 0 / 1 / 2 = two or more).
    """
    u0, v0, u1, v1 = roi
    h_after, pix_area = surface_geometry(after, surface_z, roi)
    h_before, _ = surface_geometry(before, surface_z, roi)
    # reference: the highest valid before-height nearby (sensor dropout in the before frame,
    # e.g. along tray walls, must not make the wall look new); the plane where none is valid
    ref = cv2.dilate(np.nan_to_num(h_before, nan=-1.0).astype(np.float32),
                     np.ones((5, 5), np.uint8))
    ref = np.maximum(ref, 0.0)
    h_a = np.nan_to_num(h_after, nan=-1.0)
    raised = (h_a > cfg.min_height) & (h_a < cfg.max_height) & _on_staging(after, roi, cfg)
    new = h_a > ref + cfg.min_change
    free = ~robot_mask[v0:v1, u0:u1]
    changed = (raised & new & free).astype(np.uint8)
    if cfg.close_px > 0:
        ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.close_px + 1,) * 2)
        changed = cv2.morphologyEx(changed, cv2.MORPH_CLOSE, ker) & free.astype(np.uint8)
    # heights of pixels the closing added or the sensor dropped: the highest valid neighbour
    h = np.nan_to_num(h_after, nan=0.0).astype(np.float32)
    h_fill = cv2.dilate(np.maximum(h, 0.0), np.ones((5, 5), np.uint8))
    h_used = np.where((h > cfg.min_height) & ~np.isnan(h_after), h, h_fill).astype(np.float64)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(changed, connectivity=8)
    comps: list[tuple[str, float, float]] = []
    keep = np.zeros_like(changed, dtype=bool)
    for i in range(1, n):
        sel = labels == i
        area = float(pix_area[sel].sum())
        if area < cfg.min_component_area:
            continue
        keep |= sel
        heights = h_used[sel]
        kind = "c" if float(np.percentile(heights, 95)) > cfg.c_height else "s"
        vol = float((heights * pix_area[sel]).sum())
        comps.append((kind, vol / cfg.kinds[kind].seen_volume, area))
    total_area = float(pix_area[keep].sum())
    volume = float((h_used[keep] * pix_area[keep]).sum())
    n_est = float(sum(r for _, r, _ in comps))
    if total_area < cfg.empty_area or not comps:
        count = 0
    else:
        count = min(2, sum(2 if r > cfg.multi_ratio else 1 for _, r, _ in comps))
    voxels = occupied_voxels(after, keep, roi, cfg.voxel)
    if cfg.rule == "voxels" and count > 0:
        score = voxels - cfg.volume_discount * np.log(max(volume, 1e-12) / cfg.volume_ref)
        count = 1 if score <= cfg.max_single_voxels else 2
    top = float(np.percentile(h_used[keep], 99)) if keep.any() else 0.0
    if count == 1 and top > cfg.tall_height:  # standing in another part, or on top of one
        count = 2
    full = np.zeros(robot_mask.shape, dtype=bool)
    full[v0:v1, u0:u1] = keep
    return StagingVerdict(count=count, n_estimate=n_est, area=total_area, volume=volume,
                          components=tuple(comps), voxels=voxels, top=top, changed=full)


def _on_staging(frame: DepthFrame, roi: Roi, cfg: VerifyConfig, *, counted: bool = True
                ) -> npt.NDArray[np.bool_]:
    """(v1 - v0, u1 - u0) bool: pixels whose world point lies over the staging area;
    ``counted``: only those the check counts (not the band next to the bin's wall, where the
    pile's own overhang lies)."""
    assert frame.intrinsics is not None and frame.world_T_cam is not None
    u0, v0, u1, v1 = roi
    z = frame.depth[v0:v1, u0:u1].astype(np.float64)
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    pose = np.asarray(frame.world_T_cam, dtype=np.float64)
    world = frame.intrinsics.backproject(uu, vv, z) @ pose[:3, :3].T + pose[:3, 3]
    (bx, by), (bhx, bhy) = cfg.bin_xy, cfg.bin_outer_half
    pile = (np.abs(world[..., 0] - bx) <= bhx + cfg.bin_margin) \
        & (np.abs(world[..., 1] - by) <= bhy + cfg.bin_margin)  # the pile's overhang
    over = (z > 0) & cfg.over_watched(world[..., 0], world[..., 1])
    return over & ~pile if counted else over


def occupied_voxels(frame: DepthFrame, sel: npt.NDArray[np.bool_], roi: Roi, size: float) -> int:
    """Number of world-aligned cubes of edge ``size`` [m] hit by the valid pixels ``sel``.

    Args:
        frame: depth frame with intrinsics and world_T_cam.
        sel: (v1 - v0, u1 - u0) bool pixels inside ``roi``.
        roi: (u0, v0, u1, v1) [px].
        size: voxel edge [m].

    Returns:
        Count of distinct occupied voxels (0 when no selected pixel has valid depth).
    """
    assert frame.intrinsics is not None and frame.world_T_cam is not None
    u0, v0, _, _ = roi
    z = frame.depth[v0:v0 + sel.shape[0], u0:u0 + sel.shape[1]]
    vv, uu = np.nonzero(sel & (z > 0))
    if len(vv) == 0:
        return 0
    cam = frame.intrinsics.backproject(uu + u0, vv + v0, z[vv, uu])
    pose = np.asarray(frame.world_T_cam, dtype=np.float64)
    world = cam @ pose[:3, :3].T + pose[:3, 3]
    keys = np.floor(world / size).astype(np.int64)
    return int(len(np.unique(keys, axis=0)))


def staging_view(frame: DepthFrame, cfg: VerifyConfig) -> DepthFrame:
    """The staging spot alone, as a frame the grasp planner can use to re-pick from it.

    Every pixel whose world point is not over the staging rectangle, or is higher than
    ``max_height`` (the bin wall's top, the robot), gets the depth the bare table plane would
    have there, so the planner (which looks a little beyond its ROI for the hand body) sees the
    staged parts on an empty, flat table. The band of the rectangle next to the bin's wall
    keeps its depth: the check does not count what lies there, but the fingers can land on it.
    So does the arm's output tray beside the spot (``cfg.tray_xy``), walls and all: the fingers
    must not land on its wall. Invalid pixels there stay invalid (no finger enters them).

    Args:
        frame: depth frame with intrinsics and world_T_cam; depth (H, W) [m].
        cfg: staging spot and surface height.

    Returns:
        A copy of ``frame`` with that depth and ``roi`` set to the staging ROI.
    """
    if frame.intrinsics is None or frame.world_T_cam is None:
        raise ValueError("frame needs intrinsics and world_T_cam")
    k, pose = frame.intrinsics, np.asarray(frame.world_T_cam, dtype=np.float64)
    h, w = frame.depth.shape
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    up_dot = pose[2, 0] * (uu - k.cx) / k.fx + pose[2, 1] * (vv - k.cy) / k.fy + pose[2, 2]
    table = (cfg.surface_z - pose[2, 3]) / np.where(np.abs(up_dot) > 1e-9, up_dot, -1e-9)
    depth = np.where(table > 0, table, 0.0).astype(frame.depth.dtype)
    roi = staging_roi(cfg, frame.world_T_cam, k)
    u0, v0, u1, v1 = roi
    height, _ = surface_geometry(frame, cfg.surface_z, roi)
    # the band next to the bin's wall is not counted, but what lies there is real to the
    # fingers: flattened, a staged part leaning on the wall let a finger land on its wire
    keep = _on_staging(frame, roi, cfg, counted=False) \
        & (np.nan_to_num(height, nan=0.0) < cfg.max_height)
    crop = depth[v0:v1, u0:u1]
    crop[keep] = frame.depth[v0:v1, u0:u1][keep]
    if cfg.tray_xy is not None:
        # the output tray beside the spot stays as seen: flattened, its wall let a finger land
        # on it (the re-pick's fingers struck it on held-out seeds; the spot is 2 cm from it)
        on_table = k.backproject(uu, vv, table) @ pose[:3, :3].T + pose[:3, 3]
        (tx, ty), (hx, hy) = cfg.tray_xy, cfg.tray_outer_half
        real = frame.depth
        robot = (real > 0) & ((table - real) * np.abs(up_dot) >= cfg.max_height)
        near_tray = ((np.abs(on_table[..., 0] - tx) <= hx + TRAY_VIEW_MARGIN)
                     & (np.abs(on_table[..., 1] - ty) <= hy + TRAY_VIEW_MARGIN) & (table > 0)
                     & ~robot)
        depth[near_tray] = real[near_tray]
    return dataclasses.replace(frame, depth=depth, roi=roi)


TRAY_VIEW_MARGIN = 0.01
"""The tray's footprint kept in the re-pick's view is grown by this [m]: the wall's top is
seen about 7 mm off its foot at the edge of the view, and the fingers keep their clearance."""
