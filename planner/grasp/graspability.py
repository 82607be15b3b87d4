"""Graspability maps of a top-down parallel-jaw hand (Domae et al. ICRA 2014, docs/algorithm.md §6).

For each closing direction r, two max filters (cv2.dilate with the rasterised, rotated hand
footprints) give, per pixel, the highest point under the two fingers (Mf, collision region H_c)
and inside the closing region (Mc, contact region H_t). With the fingertips at level h:
``collision_ok = Mf <= h`` and ``contact_ok = Mc > h + hand_depth``. The levels form a grid
``floor_clearance + k * height_step``; the deepest collision-free level is
``h* = level_ceil(max(Mf + tip_clearance, floor_clearance))``, so the per-level test of the
paper reduces to one comparison ``Mc > h* + hand_depth`` for all levels at once, and h* is the
fingertip height of the grasp. A third max filter over the hand body's footprint (Mb) adds
``Mb <= h* + finger_height``: the body above the fingers must clear tall neighbours and the
bin walls too (the paper's hand model has fingers only; in the twin the body hit parts).
``G_r = GaussianBlur(valid_r)`` is the graspability (reference: blur of the per-level maps;
here of their union, since the hand adapts its depth per pixel).

Heights are quantised to 0.5 mm in uint8 for the filters (uint8 max filters are ~4x faster than
float32; collision heights round up and contact heights round down, so quantisation only ever
rejects grasps; heights above 127 mm saturate, which only walls reach). The blur runs on the
valid map downsampled 2x (sigma >= 3 px there), which is 5x faster than at full resolution and
differs from it by under 1 %. Invalid pixels and pixels outside the image count as infinitely
tall for the fingers and as empty for the contact, so no finger ever lands on unknown depth;
walls (``max_pile_height``) never count as contact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import GraspabilityConfig, HandConfig
from planner.grasp.depth import WorkingImage

F64 = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]
Region = Callable[[F64, F64], Mask]  # hand-frame coordinates (a, b) [px] -> inside the region

_Q = 5e-4  # m per uint8 level
_UNKNOWN = 255


# A footprint is its kernel cropped to the bounding box, and the (x, y) position of the hand
# centre relative to the crop's top-left corner (it may lie outside the crop).
Footprint = tuple[npt.NDArray[np.uint8], tuple[int, int]]


@dataclass(frozen=True, slots=True)
class HandModel:
    """The hand footprints in working pixels.

    Each footprint is a kernel cropped to its bounding box plus the offset of the hand centre,
    so axis-aligned footprints are full rectangles and take OpenCV's separable path.

    Attributes:
        angles: (R,) closing directions [rad] in the working image (from +u towards +v).
        fingers: per orientation, the two finger footprints (grown by the collision margin).
        contact: per orientation, the closing region between the fingers.
        body: per orientation, the hand body's footprint (grown by the collision margin).
        half: half side of the square that holds every footprint [px].
        span_px: extent of the open hand along the closing direction [px].
        reach: distance from the hand centre to the farthest footprint pixel [m].
    """

    angles: npt.NDArray[np.float64]
    fingers: tuple[tuple[Footprint, Footprint], ...]
    contact: tuple[Footprint, ...]
    body: tuple[Footprint, ...]
    half: int
    span_px: float
    reach: float


@dataclass(frozen=True, slots=True)
class GraspabilityMaps:
    """Per-orientation graspability.

    Attributes:
        angles: (R,) closing directions [rad] in the working image.
        valid: (R, h, w) bool, collision-free with contact at the fingertip level.
        G: (R, h, w) float32 graspability in [0, 1] (blurred valid map).
        tip_height: (R, h, w) float32 fingertip height above the floor [m] (h*).
    """

    angles: npt.NDArray[np.float64]
    valid: npt.NDArray[np.bool_]
    G: npt.NDArray[np.float32]  # noqa: N815 (paper notation)
    tip_height: npt.NDArray[np.float32]

    def best(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.intp]]:
        """(h, w) best valid graspability over orientations and (h, w) its orientation index.

        Ties go to the lowest orientation index; the graspability is 0 where no orientation
        is valid.
        """
        best = np.where(self.valid[0], self.G[0], np.float32(0.0))
        index = np.zeros(best.shape, np.intp)
        for k in range(1, len(self.angles)):
            scored = np.where(self.valid[k], self.G[k], np.float32(0.0))
            better = scored > best
            best[better] = scored[better]
            index[better] = k
        return best, index


def _footprint(angle: float, half: int, inside: Region) -> Footprint:
    c, s = round(math.cos(angle), 12), round(math.sin(angle), 12)
    y, x = np.mgrid[-half:half + 1, -half:half + 1].astype(np.float64)
    mask = inside(x * c + y * s, -x * s + y * c)
    rows, cols = np.nonzero(mask)
    kernel = np.ascontiguousarray(mask[rows.min():rows.max() + 1, cols.min():cols.max() + 1],
                                  dtype=np.uint8)
    kernel.setflags(write=False)
    return kernel, (half - int(cols.min()), half - int(rows.min()))


@lru_cache(maxsize=8)
def hand_model(cfg: HandConfig, pitch: float) -> HandModel:
    """Rasterise the hand at the working pitch (pixel centres inside the rotated rectangles).

    Pure and cached per (config, pitch); the kernels are read-only.

    Args:
        cfg: hand dimensions [m].
        pitch: working pixel pitch [m/px].

    Returns:
        The hand model in working pixels.
    """
    half_open, m = cfg.max_opening / 2 / pitch, cfg.collision_margin / pitch
    fw, half_len = cfg.finger_width / pitch, cfg.finger_length / 2 / pitch
    half_contact = (half_len if cfg.contact_length is None
                    else cfg.contact_length / 2 / pitch)  # where material is held
    outer = half_open + fw + m
    body_a, body_b = cfg.body_width / 2 / pitch + m, cfg.body_depth / 2 / pitch + m
    half = math.ceil(max(math.hypot(outer, half_len + m), math.hypot(body_a, body_b))) + 1
    eps = 1e-9

    def finger(sign: float) -> Region:
        return lambda a, b: ((sign * a >= half_open - m - eps) & (sign * a <= outer + eps)
                             & (np.abs(b) <= half_len + m + eps))

    def closing(a: F64, b: F64) -> Mask:
        return (np.abs(a) <= half_open - m + eps) & (np.abs(b) <= half_contact + eps)

    angles = np.arange(cfg.n_orientations, dtype=np.float64) * (math.pi / cfg.n_orientations)
    fingers = tuple((_footprint(t, half, finger(1.0)), _footprint(t, half, finger(-1.0)))
                    for t in angles)
    def body(a: F64, b: F64) -> Mask:
        return (np.abs(a) <= body_a + eps) & (np.abs(b) <= body_b + eps)

    contact = tuple(_footprint(t, half, closing) for t in angles)
    bodies = tuple(_footprint(t, half, body) for t in angles)
    return HandModel(angles=angles, fingers=fingers, contact=contact, body=bodies, half=half,
                     span_px=2 * outer,
                     reach=math.hypot(outer, half_len + m) * pitch)


def _max_under(padded: np.ndarray, pad: int, footprint: Footprint, border: int) -> np.ndarray:
    """Max of the unpadded image under the footprint centred on each pixel.

    ``padded`` is the image with ``pad`` >= the footprint half size of border pixels on every
    side; cv2.dilate runs with anchor (0, 0) and the result is read back shifted by the offset.
    """
    kernel, (ax, ay) = footprint
    out = cv2.dilate(padded, kernel, anchor=(0, 0), borderType=cv2.BORDER_CONSTANT,
                     borderValue=border)
    h, w = padded.shape[0] - 2 * pad, padded.shape[1] - 2 * pad
    return out[pad - ay:pad - ay + h, pad - ax:pad - ax + w]


def _body_max_filters(collide: np.ndarray, hand_cfg: HandConfig, pitch: float,
                      n: int) -> list[np.ndarray]:
    """Per orientation, the max height level under the hand body footprint, at every pixel.

    The body is large (84 x 60 mm) and its test is coarse, so it runs at half resolution: a
    2x2 max-pool, then the body footprint grown by one coarse pixel (so the result can only
    over-estimate), then nearest upsampling. About 4x cheaper than at full resolution.
    """
    h, w = collide.shape
    pooled = cv2.dilate(collide, np.ones((2, 2), np.uint8), anchor=(0, 0),
                        borderType=cv2.BORDER_CONSTANT, borderValue=_UNKNOWN)[::2, ::2]
    coarse = hand_model(replace(hand_cfg, collision_margin=hand_cfg.collision_margin + 2 * pitch),
                        2 * pitch)
    p = coarse.half
    padded = cv2.copyMakeBorder(pooled, p, p, p, p, cv2.BORDER_CONSTANT, value=_UNKNOWN)
    out = []
    for k in range(n):
        small = _max_under(padded, p, coarse.body[k], _UNKNOWN)
        out.append(np.repeat(np.repeat(small, 2, axis=0), 2, axis=1)[:h, :w])
    return out


def _blur(mask: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur of a bool map into [0, 1] (at half resolution when sigma >= 6 px)."""
    img = mask.view(np.uint8).astype(np.float32)
    if sigma_px < 6.0 or min(img.shape) < 16:
        return cv2.GaussianBlur(img, (2 * math.ceil(3 * sigma_px) + 1,) * 2, sigma_px)
    small = cv2.resize(img, ((img.shape[1] + 1) // 2, (img.shape[0] + 1) // 2),
                       interpolation=cv2.INTER_AREA)
    half = sigma_px / 2
    small = cv2.GaussianBlur(small, (2 * math.ceil(3 * half) + 1,) * 2, half)
    out = cv2.resize(small, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
    return np.clip(out, 0.0, 1.0)


def graspability_maps(work: WorkingImage, obstacles: npt.NDArray[np.bool_], hand: HandModel,
                      hand_cfg: HandConfig, cfg: GraspabilityConfig) -> GraspabilityMaps:
    """Evaluate every orientation of the hand at every working pixel.

    Args:
        work: working image, heights [m].
        obstacles: (h, w) bool walls/obstacles (never a contact).
        hand: rasterised hand.
        hand_cfg: hand parameters (hand_depth).
        cfg: levels and blur.

    Returns:
        The graspability maps.
    """
    collide = np.minimum(np.ceil(work.height / _Q), _UNKNOWN - 1).astype(np.uint8)
    collide[~work.valid] = _UNKNOWN
    contact = np.minimum(np.floor(work.height / _Q), _UNKNOWN - 1).astype(np.uint8)
    contact[~work.valid | obstacles] = 0
    r = len(hand.angles)
    shape = work.height.shape
    valid = np.empty((r, *shape), bool)
    blurred = np.empty((r, *shape), np.float32)
    tip = np.empty((r, *shape), np.float32)
    # per-level logic as 256-entry lookup tables over Mf: the fingertip level h* and the
    # contact threshold h* + hand_depth (255 = never valid, e.g. under unknown depth)
    clearance, step = round(cfg.floor_clearance / _Q), max(1, round(cfg.height_step / _Q))
    tip_gap = math.ceil(cfg.tip_clearance / _Q - 1e-9)
    levels = np.arange(256)
    lowest = np.maximum(levels + tip_gap, clearance)
    h_star = clearance + np.ceil((lowest - clearance) / step) * step
    need = h_star + round(hand_cfg.hand_depth / _Q)
    need[_UNKNOWN] = _UNKNOWN
    lut_need = np.minimum(need, _UNKNOWN).astype(np.uint8)
    lut_tip = np.minimum(h_star, _UNKNOWN).astype(np.uint8)
    # the body clears what lies below tip + finger_height; capped at 254 so that unknown
    # depth (255) under the body never counts as clear
    lut_body = np.minimum(h_star + math.floor(hand_cfg.finger_height / _Q), 254).astype(np.uint8)
    body_max = _body_max_filters(collide, hand_cfg, work.pitch, r)
    p = hand.half
    collide = cv2.copyMakeBorder(collide, p, p, p, p, cv2.BORDER_CONSTANT, value=_UNKNOWN)
    contact = cv2.copyMakeBorder(contact, p, p, p, p, cv2.BORDER_CONSTANT, value=0)
    for k in range(r):
        left, right = hand.fingers[k]
        mf = np.maximum(_max_under(collide, p, left, _UNKNOWN),
                        _max_under(collide, p, right, _UNKNOWN))
        mc = _max_under(contact, p, hand.contact[k], 0)
        ok = (mc > cv2.LUT(mf, lut_need)) & (body_max[k] <= cv2.LUT(mf, lut_body))
        valid[k] = ok
        np.multiply(cv2.LUT(mf, lut_tip), np.float32(_Q), out=tip[k])
        blurred[k] = _blur(ok, cfg.blur_sigma / work.pitch)
    return GraspabilityMaps(angles=hand.angles, valid=valid, G=blurred, tip_height=tip)
