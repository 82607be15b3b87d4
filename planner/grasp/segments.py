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

The authors' pipeline (``SegmentConfig.detector_side_px > 0``, the ``paper`` preset): the ROI's
heights are stretched so that the highest point is grey 255, resized to a square image
(250 x 250 px), and LSD runs on it; segments are filtered and lifted in that image's pixels,
and the writhe is computed in its (px, px, grey level) units (:func:`image_segments`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import SegmentConfig
from planner.grasp.depth import WorkingImage

logger = logging.getLogger(__name__)


def _odd(n: float) -> int:
    return 2 * max(0, math.ceil((n - 1) / 2)) + 1


def roi_heights(work: WorkingImage, obstacles: npt.NDArray[np.bool_],
                cfg: SegmentConfig) -> npt.NDArray[np.float32]:
    """(v1 - v0, u1 - u0) float32 heights [m] of the ROI as the line detector sees them.

    Invalid pixels take the highest height of their 5 x 5 neighbourhood; walls, obstacles and
    a ``cfg.wall_band`` band around them are set to the floor (0).
    """
    height = work.height
    if not work.valid.all():
        filled = cv2.dilate(height, np.ones((5, 5), np.uint8))
        height = np.where(work.valid, height, filled)
    u0, v0, u1, v1 = work.roi
    roi = height[v0:v1, u0:u1].copy()
    band = math.ceil(cfg.wall_band / work.pitch)
    walls: cv2.typing.MatLike = obstacles.view(np.uint8)
    if band > 0 and walls.any():
        walls = cv2.dilate(walls, np.ones((2 * band + 1, 2 * band + 1), np.uint8))
    # a flat 0 (not a step down to 0) so that the cut-off makes no edge of its own: set the
    # band to the floor level, and leave the detector's edges to the pile
    roi[walls[v0:v1, u0:u1].astype(bool)] = 0.0
    return roi


def detector_image(work: WorkingImage, obstacles: npt.NDArray[np.bool_],
                   cfg: SegmentConfig) -> npt.NDArray[np.uint8]:
    """(h, w) uint8 height image given to the metric line detector, ``cfg.height_level`` m per
    grey level (0 outside the ROI and on walls)."""
    grey = np.zeros(work.height.shape, np.uint8)
    u0, v0, u1, v1 = work.roi
    roi = roi_heights(work, obstacles, cfg) * (1.0 / cfg.height_level)
    grey[v0:v1, u0:u1] = np.clip(roi, 0, 255).astype(np.uint8)
    return grey


def stretched_image(work: WorkingImage, obstacles: npt.NDArray[np.bool_],
                    cfg: SegmentConfig) -> npt.NDArray[np.uint8]:
    """(N, N) uint8 detector image of the authors' pipeline, N = ``cfg.detector_side_px``.

    The ROI's heights (:func:`roi_heights`) are stretched so that their maximum is grey 255
    (one linear stretch per image, floor = 0), then resized to N x N (bilinear).
    """
    roi = roi_heights(work, obstacles, cfg)
    top = float(roi.max(initial=0.0))
    grey = roi * np.float32(255.0 / top) if top > 0 else roi
    n = cfg.detector_side_px
    small = cv2.resize(grey, (n, n), interpolation=cv2.INTER_LINEAR)
    return np.clip(np.rint(small), 0, 255).astype(np.uint8)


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


def _lsd(grey: npt.NDArray[np.uint8], cfg: SegmentConfig) -> npt.NDArray[np.float32]:
    """(n, 4) float32 LSD segments (x1, y1, x2, y2) [px of ``grey``]."""
    refine = cv2.LSD_REFINE_STD if cfg.lsd_refine else cv2.LSD_REFINE_NONE
    lines = cv2.createLineSegmentDetector(refine, cfg.lsd_scale, 0.6, 2.0,
                                          cfg.lsd_angle_deg).detect(grey)[0]
    if lines is None:
        return np.zeros((0, 4), np.float32)
    return np.asarray(lines, np.float32).reshape(-1, 4)


def _cap(seg: np.ndarray, length: np.ndarray, cfg: SegmentConfig) -> tuple[np.ndarray, bool]:
    flooded = seg.shape[0] > cfg.max_segments
    if flooded:
        logger.warning("segment flood: %d segments > max_segments=%d; keeping the longest (parts "
                       "with many edges are outside the method's scope)", seg.shape[0],
                       cfg.max_segments)
        order = np.argsort(-length, kind="stable")[: cfg.max_segments]
        seg = seg[np.sort(order)]
    return seg, flooded


@dataclass(frozen=True, slots=True)
class Segments:
    """The segments of one image.

    Attributes:
        d2: (n, 4) float32 (x1, y1, x2, y2) [working px].
        d3: (n, 2, 3) float64 lifted endpoints in the writhe's units: metres (heights times
            ``height_gain``) for the metric pipeline, or (detector px, detector px,
            ``height_gain`` x grey level) for the authors' (``detector_side_px > 0``); z grows
            away from the camera.
        found: segments found before the ``max_segments`` cap (>= n).
    """

    d2: npt.NDArray[np.float32]
    d3: npt.NDArray[np.float64]
    found: int

    @property
    def flooded(self) -> bool:
        """True when the cap dropped segments."""
        return self.found > int(self.d2.shape[0])


def image_segments(work: WorkingImage, obstacles: npt.NDArray[np.bool_],
                   cfg: SegmentConfig) -> Segments:
    """Detect and lift the segments of one working image with either pipeline of ``cfg``."""
    if cfg.detector_side_px == 0:
        grey = detector_image(work, obstacles, cfg)
        d2, found = _metric_segments(grey, work, cfg)
        return Segments(d2=d2, d3=lift_segments(d2, grey, work, cfg), found=found)
    img = stretched_image(work, obstacles, cfg)
    n = cfg.detector_side_px
    seg = _lsd(img, cfg) if cfg.detector == "lsd" else _contour_segments(
        cv2.Canny(img, 50, 50, apertureSize=3), cfg.approx_tolerance / work.pitch)
    seg = np.asarray(seg, np.float32)
    u0, v0, u1, v1 = work.roi
    sx, sy = (u1 - u0) / n, (v1 - v0) / n  # working px per detector px
    length_px = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    length_m = np.hypot((seg[:, 2] - seg[:, 0]) * sx, (seg[:, 3] - seg[:, 1]) * sy) * work.pitch
    keep = (length_px >= cfg.min_length_px) & (length_m >= cfg.min_length)
    seg, length_px = seg[keep], length_px[keep]
    found = seg.shape[0]
    seg, _ = _cap(seg, length_px, cfg)
    d2 = np.empty_like(seg)
    d2[:, 0::2] = u0 + (seg[:, 0::2] + 0.5) * sx - 0.5
    d2[:, 1::2] = v0 + (seg[:, 1::2] + 0.5) * sy - 0.5
    top = cv2.dilate(img, np.ones((cfg.lift_px, cfg.lift_px), np.uint8))
    uv = seg.reshape(-1, 2, 2).astype(np.float64)
    cols = np.clip(np.rint(uv[..., 0]).astype(np.intp), 0, n - 1)
    rows = np.clip(np.rint(uv[..., 1]).astype(np.intp), 0, n - 1)
    d3 = np.empty((seg.shape[0], 2, 3))
    d3[..., :2] = uv
    d3[..., 2] = -cfg.height_gain * top[rows, cols].astype(np.float64)
    return Segments(d2=np.ascontiguousarray(d2), d3=d3, found=found)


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
    seg, found = _metric_segments(grey, work, cfg)
    return seg, found > seg.shape[0]


def _metric_segments(grey: npt.NDArray[np.uint8], work: WorkingImage,
                     cfg: SegmentConfig) -> tuple[npt.NDArray[np.float32], int]:
    """Segments of the metric pipeline [working px] and their number before the cap."""
    if cfg.detector == "lsd":
        seg = _lsd(grey, cfg)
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
    found = seg.shape[0]
    seg, _ = _cap(seg, length, cfg)
    return np.ascontiguousarray(seg), found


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
