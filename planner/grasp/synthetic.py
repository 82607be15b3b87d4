"""Synthetic depth scenes of wire-like parts: fixtures for tests, benchmarks and demos.

Parts are drawn as height profiles (flat-topped strips) over a bin floor, in an orthographic
approximation of the twin camera looking straight down. Each part drapes over what is already
drawn, unless its base heights are given. Part centrelines follow the lab's models
(docs/cell.md §5.2): the S-hook (two R20 hooks joined by a diagonal, Ø7 mm wire, ~198 mm) and the
C-ring (R40 arc over 224 deg, a 2 mm strip standing 10 mm tall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.types import DepthFrame, Intrinsics

TWIN_FLOOR_DEPTH = 1.0  # m, camera above the bin floor
TWIN_BIN_MM = (478.0, 395.0)  # inner floor (along u, along v) [mm]
TWIN_WALL_MM = (20.0, 120.0)  # wall thickness, height above the floor [mm]


@dataclass(frozen=True, slots=True)
class Wire:
    """One part as a centreline with a strip profile.

    Attributes:
        points: (N, 2) centreline in the image plane [mm] (x right, y down).
        width: strip width seen from above [mm].
        thickness: strip height [mm].
        base: optional (N,) height of the strip bottom above the floor [mm]; None = drape.
    """

    points: npt.NDArray[np.float64]
    width: float
    thickness: float
    base: npt.NDArray[np.float64] | None = None


def twin_intrinsics(width: int = 1032, height: int = 772, fovy_deg: float = 37.6) -> Intrinsics:
    """Pinhole intrinsics of the twin camera (f = 0.5 H / tan(fovy / 2), centred)."""
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    return Intrinsics(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, width=width,
                      height=height)


def _arc(cx: float, cy: float, r: float, a0_deg: float, a1_deg: float) -> np.ndarray:
    a = np.radians(np.linspace(a0_deg, a1_deg, max(2, int(abs(a1_deg - a0_deg) / 3) + 1)))
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)


def c_ring_centreline() -> npt.NDArray[np.float64]:
    """(N, 2) C-ring centreline [mm] (y up in the part frame): R40 arc from 202 to -22 deg."""
    return _arc(0.0, 0.0, 40.0, 202.0, -22.0)


def s_hook_centreline() -> npt.NDArray[np.float64]:
    """(N, 2) S-hook centreline [mm]: hook about (0, 30), diagonal, hook about (0, -30)."""
    hook1 = _arc(0.0, 30.0, 20.0, 180.0, -30.0)
    hook2 = _arc(0.0, -30.0, 20.0, 150.0, 360.0)
    return np.concatenate([hook1, hook2])


def place(points: npt.ArrayLike, x: float, y: float, angle: float) -> npt.NDArray[np.float64]:
    """Rotate part-frame points [mm] by ``angle`` [rad] and move them to (x, y) [mm]."""
    p = np.asarray(points, dtype=np.float64)
    c, s = math.cos(angle), math.sin(angle)
    return p @ np.array([[c, s], [-s, c]], dtype=np.float64) + np.array([x, y], dtype=np.float64)


def c_ring(x: float, y: float, angle: float, width: float = 2.0, thickness: float = 10.0) -> Wire:
    """A C-ring placed at (x, y) [mm] rotated by ``angle`` [rad] (default: 2 x 10 mm strip)."""
    return Wire(place(c_ring_centreline(), x, y, angle), width=width, thickness=thickness)


def s_hook(x: float, y: float, angle: float) -> Wire:
    """An S-hook placed at (x, y) [mm] rotated by ``angle`` [rad]."""
    return Wire(place(s_hook_centreline(), x, y, angle), width=7.0, thickness=7.0)


def _resample(points: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    t = np.linspace(0.0, d[-1], max(2, int(d[-1] / step) + 1))
    return np.stack([np.interp(t, d, points[:, 0]), np.interp(t, d, points[:, 1])], 1), t / d[-1]


def _running_max(x: np.ndarray, half: int) -> np.ndarray:
    padded = np.pad(x, half, mode="edge")
    out: np.ndarray = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
    return out


def render_heights(wires: list[Wire], shape: tuple[int, int], px_per_mm: float,
                   heights: npt.NDArray[np.float32] | None = None) -> npt.NDArray[np.float32]:
    """Draw wires, in order, as height profiles.

    Args:
        wires: parts; later ones lie on top of earlier ones where they drape.
        shape: (H, W) of the image [px].
        px_per_mm: image scale [px/mm]; point (x, y) mm lands on pixel (x, y) * px_per_mm.
        heights: optional (H, W) start heights [m] (e.g. a bin from :func:`bin_heights`).

    Returns:
        (H, W) float32 height above the floor [m].
    """
    out = np.zeros(shape, np.float32) if heights is None else heights.astype(np.float32).copy()
    for wire in wires:
        pts, frac = _resample(np.asarray(wire.points, np.float64), 1.0)
        px = pts * px_per_mm
        thick = max(1, round(wire.width * px_per_mm))
        if wire.base is None:
            k = 2 * round(0.5 * wire.width * px_per_mm) + 1
            under = cv2.dilate(out, np.ones((k, k), np.uint8))
            cols = np.clip(np.rint(px[:, 0]).astype(int), 0, shape[1] - 1)
            rows = np.clip(np.rint(px[:, 1]).astype(int), 0, shape[0] - 1)
            base = _running_max(under[rows, cols].astype(np.float64), int(wire.width))
        else:
            src = np.linspace(0.0, 1.0, len(wire.base))
            base = np.interp(frac, src, np.asarray(wire.base, np.float64)) / 1000.0
        top = base + wire.thickness / 1000.0
        layer = np.zeros(shape, np.float32)
        ipx = np.rint(px * 16).astype(np.int32)
        for i in range(len(px) - 1):
            cv2.line(layer, tuple(ipx[i]), tuple(ipx[i + 1]), float(max(top[i], top[i + 1])),
                     thick, cv2.LINE_8, 4)
        np.maximum(out, layer, out=out)
    return out


def bin_heights(shape: tuple[int, int], px_per_mm: float,
                center_px: tuple[float, float] | None = None) -> tuple[np.ndarray, tuple[int, ...]]:
    """Heights of the twin bin: floor 0, walls outside the inner floor, table 8 mm lower.

    Returns:
        heights: (H, W) float32 [m].
        roi: (u0, v0, u1, v1) the inner floor [px], half-open.
    """
    h, w = shape
    cu, cv = center_px if center_px is not None else ((w - 1) / 2, (h - 1) / 2)
    half_u, half_v = (0.5 * s * px_per_mm for s in TWIN_BIN_MM)
    wall = TWIN_WALL_MM[0] * px_per_mm
    roi = (round(cu - half_u), round(cv - half_v), round(cu + half_u), round(cv + half_v))
    out = np.full(shape, -0.008, np.float32)
    out[max(0, round(roi[1] - wall)):round(roi[3] + wall),
        max(0, round(roi[0] - wall)):round(roi[2] + wall)] = TWIN_WALL_MM[1] / 1000.0
    out[roi[1]:roi[3], roi[0]:roi[2]] = 0.0
    return out, roi


def to_frame(heights: npt.NDArray[np.float32], intrinsics: Intrinsics | None = None, *,
             floor_depth: float = TWIN_FLOOR_DEPTH,
             roi: tuple[int, int, int, int] | None = None) -> DepthFrame:
    """Depth frame (camera z = floor_depth - height) of a height image."""
    depth = (floor_depth - heights).astype(np.float32)
    return DepthFrame(depth=depth, intrinsics=intrinsics, roi=roi)


def wires_frame(wires: list[Wire], shape: tuple[int, int], px_per_mm: float) -> DepthFrame:
    """Depth frame of ``wires`` on a flat floor, ``shape`` (h, w) px at ``px_per_mm``, seen by a
    pinhole camera ``TWIN_FLOOR_DEPTH`` above the floor with its principal point centred."""
    h = render_heights(wires, shape, px_per_mm)
    f = px_per_mm * 1000.0 * TWIN_FLOOR_DEPTH
    intr = Intrinsics(fx=f, fy=f, cx=(shape[1] - 1) / 2, cy=(shape[0] - 1) / 2, width=shape[1],
                      height=shape[0])
    return to_frame(h, intr)


def random_pile(n_parts: int, rng: np.random.Generator, area_mm: tuple[float, float],
                origin_mm: tuple[float, float] = (0.0, 0.0), spread: float = 0.5,
                ring_wire: float | None = None) -> list[Wire]:
    """A random pile of C-rings and S-hooks, concentrated around the centre of an area.

    Args:
        n_parts: number of parts (alternating C-ring and S-hook).
        rng: random generator.
        area_mm: (width, height) of the area [mm].
        origin_mm: top-left corner of the area [mm].
        spread: standard deviation of part centres as a fraction of the area size.
        ring_wire: draw the C-rings as round wire of this diameter [mm] instead of the strip.
    """
    wires = []
    cx, cy = origin_mm[0] + area_mm[0] / 2, origin_mm[1] + area_mm[1] / 2
    for k in range(n_parts):
        x = float(np.clip(rng.normal(cx, spread * area_mm[0] / 2), origin_mm[0] + 50,
                          origin_mm[0] + area_mm[0] - 50))
        y = float(np.clip(rng.normal(cy, spread * area_mm[1] / 2), origin_mm[1] + 50,
                          origin_mm[1] + area_mm[1] - 50))
        angle = float(rng.uniform(0, 2 * np.pi))
        if k % 2:
            wires.append(s_hook(x, y, angle))
        elif ring_wire is None:
            wires.append(c_ring(x, y, angle))
        else:
            wires.append(c_ring(x, y, angle, width=ring_wire, thickness=ring_wire))
    return wires
