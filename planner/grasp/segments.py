"""Edge line segments of the height image and their 3-D lift (docs/algorithm.md §2).

Detector (the paper's Fast Line Detector is contrib-only): by default Canny edges of the height
image, traced into pixel chains (cv2.findContours; a pixel already traced is not traced again, so
an open edge is not walked back) and split into straight pieces with cv2.approxPolyDP; this is
what FLD does internally (Canny, edge linking, line splitting at a distance threshold) and it
follows curved wires with chords. OpenCV's Line Segment Detector (LSD) is the alternative; it
splits arcs into short pieces and finds fewer segments on wire parts. Both run on the working
image's heights quantised to ``SegmentConfig.height_level`` per grey level (the reference also
works on an 8-bit height image), inside the ROI, with walls and obstacles flattened to the floor.
Neither has a random step, so segments are deterministic for a given image.

Lift: every endpoint takes the maximum height in a ``lift_size`` square around it, from one max
filter (cv2.dilate) over the whole image, so an edge between a part and the floor takes the
height of the part on top.
"""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import SegmentConfig
from planner.grasp.depth import WorkingImage

logger = logging.getLogger(__name__)


def _odd(n: float) -> int:
    return 2 * max(0, math.ceil((n - 1) / 2)) + 1


def detector_image(work: WorkingImage, obstacles: npt.NDArray[np.bool_],
                   cfg: SegmentConfig) -> npt.NDArray[np.uint8]:
    """(h, w) uint8 height image given to the line detector (0 outside the ROI and on walls)."""
    height = work.height
    if not work.valid.all():
        filled = cv2.dilate(height, np.ones((5, 5), np.uint8))
        height = np.where(work.valid, height, filled)
    grey = np.zeros(height.shape, np.uint8)
    u0, v0, u1, v1 = work.roi
    roi = height[v0:v1, u0:u1] * (1.0 / cfg.height_level)
    band = math.ceil(cfg.wall_band / work.pitch)
    walls: cv2.typing.MatLike = obstacles.view(np.uint8)
    if band > 0 and walls.any():
        walls = cv2.dilate(walls, np.ones((2 * band + 1, 2 * band + 1), np.uint8))
    # a flat 0 (not a step down to 0) so that the cut-off makes no edge of its own: set the
    # band to the floor level, and leave the detector's edges to the pile
    roi[walls[v0:v1, u0:u1].astype(bool)] = 0.0
    grey[v0:v1, u0:u1] = np.clip(roi, 0, 255).astype(np.uint8)
    return grey


def _contour_segments(edges: np.ndarray, tolerance_px: float) -> np.ndarray:
    contours, _ = cv2.findContours(edges, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 4), np.float32)
    lengths = np.array([len(c) for c in contours])
    contour_id = np.repeat(np.arange(len(contours)), lengths)
    pts = np.concatenate(contours).reshape(-1, 2)
    _, first = np.unique(pts[:, 1].astype(np.int64) * edges.shape[1] + pts[:, 0],
                         return_index=True)
    keep = np.zeros(len(pts), bool)
    keep[first] = True
    starts = keep.copy()
    starts[1:] &= ~keep[:-1] | (contour_id[1:] != contour_id[:-1])
    kept = np.flatnonzero(keep)
    run = (np.cumsum(starts) - 1)[kept]
    pieces = []
    for chain in np.split(kept, np.flatnonzero(np.diff(run)) + 1):
        if len(chain) < 2:
            continue
        vertices = cv2.approxPolyDP(pts[chain].reshape(-1, 1, 2), tolerance_px, False)
        vertices = vertices.reshape(-1, 2)
        pieces.append(np.concatenate([vertices[:-1], vertices[1:]], axis=1))
    return np.concatenate(pieces) if pieces else np.zeros((0, 4), np.float32)


def detect_segments(grey: npt.NDArray[np.uint8], work: WorkingImage,
                    cfg: SegmentConfig) -> tuple[npt.NDArray[np.float32], bool]:
    """Detect 2-D line segments.

    Args:
        grey: (h, w) uint8 detector image from :func:`detector_image`.
        work: the working image (for pitch and ROI).
        cfg: segment configuration.

    Returns:
        segments: (n, 4) float32 (x1, y1, x2, y2) in working pixels, longest first when capped.
        flooded: True when more than ``cfg.max_segments`` were found and the list was capped.
    """
    if cfg.detector == "lsd":
        lines = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD, 1.0).detect(grey)[0]
        seg = np.zeros((0, 4), np.float32) if lines is None else lines.reshape(-1, 4)
    else:
        threshold = 4.0 * cfg.edge_step / cfg.height_level  # L1 Sobel response of that step
        seg = _contour_segments(cv2.Canny(grey, threshold, threshold, apertureSize=3),
                                cfg.approx_tolerance / work.pitch)
    seg = seg.astype(np.float32)
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    mid_u, mid_v = (seg[:, 0] + seg[:, 2]) / 2, (seg[:, 1] + seg[:, 3]) / 2
    u0, v0, u1, v1 = work.roi
    keep = ((length >= cfg.min_length / work.pitch) & (mid_u >= u0) & (mid_u < u1)
            & (mid_v >= v0) & (mid_v < v1))
    seg, length = seg[keep], length[keep]
    flooded = seg.shape[0] > cfg.max_segments
    if flooded:
        logger.warning("segment flood: %d segments > max_segments=%d; keeping the longest (parts "
                       "with many edges are outside the method's scope)", seg.shape[0],
                       cfg.max_segments)
        order = np.argsort(-length, kind="stable")[: cfg.max_segments]
        seg = seg[np.sort(order)]
    return np.ascontiguousarray(seg), flooded


def lift_segments(segments: npt.NDArray[np.float32], grey: npt.NDArray[np.uint8],
                  work: WorkingImage, cfg: SegmentConfig) -> npt.NDArray[np.float64]:
    """Lift 2-D segments to 3-D with the local top height.

    Heights come from the detector image (walls flattened, small holes filled), so a part lying
    against a wall is not lifted to the wall's top.

    Args:
        segments: (n, 4) (x1, y1, x2, y2) [working px].
        grey: (h, w) uint8 detector image, ``cfg.height_level`` metres per level.
        work: working image (pitch).
        cfg: segment configuration (lift_size, height_gain).

    Returns:
        (n, 2, 3) float64 endpoints [m] in camera-aligned axes of the working image:
        x = u * pitch, y = v * pitch, z = -height_gain * height (z grows away from the camera).
    """
    n = segments.shape[0]
    if n == 0:
        return np.zeros((0, 2, 3))
    k = _odd(cfg.lift_size / work.pitch)
    top = cv2.dilate(grey, np.ones((k, k), np.uint8))
    h, w = top.shape
    uv = segments.reshape(n, 2, 2).astype(np.float64)
    cols = np.clip(np.rint(uv[..., 0]).astype(np.intp), 0, w - 1)
    rows = np.clip(np.rint(uv[..., 1]).astype(np.intp), 0, h - 1)
    out = np.empty((n, 2, 3))
    out[..., :2] = uv * work.pitch
    out[..., 2] = -cfg.height_gain * cfg.height_level * top[rows, cols].astype(np.float64)
    return out
