"""Start-of-run cell check: the calibration must put the bin rim and the table where they are.

Wrong intrinsics or a wrong hand-eye pose do not fail loudly: grasps land centimetres off and
the camera check counts bare table as parts (issue 23.3: fx = fy = 900 read "several, 470
voxels" on an empty staging spot). Before the first pick, one depth frame is back-projected
through the intrinsics and the hand-eye pose, and two things the cell layout fixes are measured:

- the table plane: the median height of the points over the table and outside the bin;
- the bin rim: the points at rim height outline the bin's outer walls, and their extent along
  x and y (robust percentiles) must equal the bin's outer footprint.

A scaled focal length scales the rim about the principal point, a shifted principal point or
a wrong translation moves it, a wrong rotation tilts the table: each shows as a rim or table
offset. Pure numpy; the geometry comes in as arguments (the cell layout gives it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.types import Intrinsics, Transform

Vec2 = tuple[float, float]
NAN = float("nan")


@dataclass(frozen=True, slots=True, kw_only=True)
class CellGeometry:
    """What the layout says the camera must see [m, world frame].

    Attributes:
        table_z: height of the table top.
        table_center_xy, table_half_xy: the table top's footprint (centre, half extents).
        bin_center_xy: centre of the bin.
        bin_outer_half_xy: half extents of the bin's outer walls (the rim's outline).
        bin_rim_z: height of the rim (the walls' top).
    """

    table_z: float
    table_center_xy: Vec2
    table_half_xy: Vec2
    bin_center_xy: Vec2
    bin_outer_half_xy: Vec2
    bin_rim_z: float


@dataclass(frozen=True, slots=True, kw_only=True)
class CellCheckTolerance:
    """Accepted offsets [m] and the evidence needed.

    Attributes:
        table_z: largest |measured - layout| table height.
        rim_xy: largest |measured - layout| of any of the rim's four outer edges (1.5 cm:
            about the grasp error a planner tolerates; fx 900 instead of 1134 moves them 6 cm).
        rim_band: points within this height of the rim count as rim.
        margin: distance kept from the bin's and the table's edges when picking table points.
        min_points: fewer rim or table points than this: not seen, the check fails.
    """

    table_z: float = 0.01
    rim_xy: float = 0.015
    rim_band: float = 0.008
    margin: float = 0.03
    min_points: int = 200


@dataclass(frozen=True, slots=True)
class CellCheck:
    """The verdict. ``ok`` False: do not move; ``reason`` names what is off and what to check.

    Attributes:
        ok: both the table and the rim are where the layout says.
        table_z: measured table height [m] (NaN: no table point seen).
        rim_edges: measured (x_lo, x_hi, y_lo, y_hi) of the rim [m] (NaN: no rim seen).
        table_error: measured - layout table height [m].
        rim_error: largest |measured - layout| rim edge [m].
        reason: one line; empty when ok.
    """

    ok: bool
    table_z: float
    rim_edges: tuple[float, float, float, float]
    table_error: float
    rim_error: float
    reason: str = ""


def world_points(depth: npt.NDArray[np.floating], intrinsics: Intrinsics,
                 world_T_cam: Transform) -> npt.NDArray[np.float64]:
    """(N, 3) world points [m] of the valid pixels of ``depth`` (H, W) [m, 0 = invalid]."""
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u].astype(np.float64)
    k = intrinsics
    cam = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=1)
    pose = np.asarray(world_T_cam, dtype=np.float64)
    out: npt.NDArray[np.float64] = cam @ pose[:3, :3].T + pose[:3, 3]
    return out


def _inside(xy: npt.NDArray[np.float64], center: Vec2, half: Vec2,
            grow: float) -> npt.NDArray[np.bool_]:
    inside: npt.NDArray[np.bool_] = np.all(np.abs(xy - np.asarray(center))
                                           <= np.asarray(half) + grow, axis=1)
    return inside


def check_cell(depth: npt.NDArray[np.floating], intrinsics: Intrinsics,
               world_T_cam: Transform, cell: CellGeometry,
               tol: CellCheckTolerance = CellCheckTolerance()) -> CellCheck:  # noqa: B008
    """Measure the table and the bin rim through the calibration; compare with ``cell``.

    Args:
        depth: (H, W) depth [m] of the whole image (not cropped to a ROI), 0 = invalid.
        intrinsics: the camera's pinhole intrinsics [px].
        world_T_cam: (4, 4) hand-eye pose of the OpenCV camera frame in the world [m].
        cell: the layout's table and bin.
        tol: accepted offsets.

    Returns:
        The verdict; ``ok`` False names the table or the rim, the offset, and the calibration
        to check (intrinsics, hand-eye pose).
    """
    p = world_points(depth, intrinsics, world_T_cam)
    xy = p[:, :2]
    on_table = (_inside(xy, cell.table_center_xy, cell.table_half_xy, -tol.margin)
                & ~_inside(xy, cell.bin_center_xy, cell.bin_outer_half_xy, tol.margin)
                & (np.abs(p[:, 2] - cell.table_z) < 0.1))  # parts and trays stand higher
    table = p[on_table, 2]
    table_z = float(np.median(table)) if len(table) >= tol.min_points else NAN
    rim = xy[np.abs(p[:, 2] - cell.bin_rim_z) < tol.rim_band]
    (cx, cy), (hx, hy) = cell.bin_center_xy, cell.bin_outer_half_xy
    layout_edges = np.array([cx - hx, cx + hx, cy - hy, cy + hy])
    if len(rim) >= tol.min_points:
        lo, hi = np.percentile(rim, [1, 99], axis=0)
        edges = np.array([lo[0], hi[0], lo[1], hi[1]])
    else:
        edges = np.full(4, NAN)
    table_error = table_z - cell.table_z
    rim_error = float(np.max(np.abs(edges - layout_edges)))
    problems = []
    if np.isnan(rim_error):
        problems.append(f"the bin rim (z {cell.bin_rim_z:.3f} m) is not seen: {len(rim)} "
                        "points at its height")
    elif rim_error > tol.rim_xy:
        problems.append(f"the bin rim is seen {rim_error * 100:.1f} cm off the layout (x "
                        f"{edges[0]:.3f}..{edges[1]:.3f} m, y {edges[2]:.3f}..{edges[3]:.3f} m; "
                        f"layout x {layout_edges[0]:.3f}..{layout_edges[1]:.3f} m, y "
                        f"{layout_edges[2]:.3f}..{layout_edges[3]:.3f} m; tolerance "
                        f"{tol.rim_xy * 100:.1f} cm)")
    if np.isnan(table_error):
        problems.append(f"the table top (z {cell.table_z:.3f} m) is not seen beside the bin")
    elif abs(table_error) > tol.table_z:
        problems.append(f"the table top is seen at z {table_z:.3f} m, layout "
                        f"{cell.table_z:.3f} m (tolerance {tol.table_z * 100:.1f} cm)")
    reason = ""
    if problems:
        k = intrinsics
        reason = ("cell check failed: " + "; ".join(problems) + f". Check the calibration: "
                  f"the intrinsics (fx {k.fx:.1f}, fy {k.fy:.1f}, cx {k.cx:.1f}, cy {k.cy:.1f} "
                  "px) and the hand-eye pose world_T_cam")
    return CellCheck(ok=not problems, table_z=table_z,
                     rim_edges=(float(edges[0]), float(edges[1]), float(edges[2]),
                                float(edges[3])),
                     table_error=table_error, rim_error=rim_error, reason=reason)


def outside_view(corners: npt.ArrayLike, intr: Intrinsics, world_T_cam: Transform,
                 margin_px: float = 2.0) -> list[tuple[float, float]]:
    """The pixels (u, v) of those ``corners`` (N, 3) [m, world] that the camera does not see:
    behind it, or outside its image less ``margin_px`` [px]; empty when all are in view."""
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 3)
    cam_T_world = np.linalg.inv(np.asarray(world_T_cam, dtype=np.float64))
    cam = pts @ cam_T_world[:3, :3].T + cam_T_world[:3, 3]
    out = []
    for x, y, z in cam:
        if z <= 1e-3:
            out.append((NAN, NAN))
            continue
        u, v = intr.fx * x / z + intr.cx, intr.fy * y / z + intr.cy
        if not (margin_px <= u <= intr.width - 1 - margin_px
                and margin_px <= v <= intr.height - 1 - margin_px):
            out.append((float(u), float(v)))
    return out


def view_problem(areas: dict[str, npt.ArrayLike], intr: Intrinsics,
                 world_T_cam: Transform) -> str | None:
    """Why the camera cannot check every area of ``areas`` (name -> (N, 3) corners [m,
    world]): the first area with a corner out of the image, or None when all are in view."""
    for name, corners in areas.items():
        missed = outside_view(corners, intr, world_T_cam)
        if missed:
            where = ", ".join(f"({u:.0f}, {v:.0f})" for u, v in missed[:2])
            return (f"the {name} is outside the camera's {intr.width}x{intr.height} image "
                    f"(corners at pixels {where}): the camera check cannot see it; move it "
                    f"in the cell layout, or the camera")
    return None
