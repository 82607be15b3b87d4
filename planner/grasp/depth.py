"""Depth sanitizing: input checks, invalid pixels, the bin floor and the working image.

The working image is the ROI (grown by a margin, so that fingers near the ROI border still see
the walls) resampled to a fixed metric pitch at the bin floor. Heights are measured along the
optical axis from the floor: ``height = floor_depth - depth`` (the camera looks roughly straight
down). Downsampling takes the maximum of the valid input pixels under each working pixel, so
thin obstacles are never lost; a working pixel is invalid only when all of its input pixels are
(``DepthConfig.valid_if_any_input``; off, when any is).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import DepthConfig
from planner.errors import InvalidDepthError
from planner.types import DepthFrame, Intrinsics

logger = logging.getLogger(__name__)

_MIN_SIDE_PX = 8


@dataclass(frozen=True, slots=True)
class WorkingImage:
    """The resampled bin image every later stage works on.

    Attributes:
        height: (h, w) float32 height above the bin floor [m], 0 where invalid.
        valid: (h, w) bool, False where any input pixel under it was invalid.
        pitch: working pixel pitch at the floor [m/px].
        origin_px: (u, v) input pixel index of the crop's top-left pixel.
        scale: (sx, sy) working pixels per input pixel.
        roi: (u0, v0, u1, v1) the bin ROI in working pixels, half-open.
        floor_depth: camera z of the bin floor [m].
        intrinsics: intrinsics of the input image (nominal ones when the frame had none).
        intrinsics_assumed: True when ``intrinsics`` came from ``DepthConfig.nominal_px_per_mm``.
    """

    height: npt.NDArray[np.float32]
    valid: npt.NDArray[np.bool_]
    pitch: float
    origin_px: tuple[int, int]
    scale: tuple[float, float]
    roi: tuple[int, int, int, int]
    floor_depth: float
    intrinsics: Intrinsics
    intrinsics_assumed: bool

    def to_input(self, u: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Working pixel coordinates -> input image pixel coordinates [px] (float64)."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        return (self.origin_px[0] + (u + 0.5) / self.scale[0] - 0.5,
                self.origin_px[1] + (v + 0.5) / self.scale[1] - 0.5)

    def to_working(self, u: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Input image pixel coordinates -> working pixel coordinates [px] (float64)."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        return ((u - self.origin_px[0] + 0.5) * self.scale[0] - 0.5,
                (v - self.origin_px[1] + 0.5) * self.scale[1] - 0.5)


MAX_PITCH_RATIO = 50.0
"""Input pixels may be at most this many times finer or coarser than the working pitch."""
MAX_WORKING_PX = 4096
"""Largest side of the working image [px] (6 m at 1.5 mm/px; the memory of one image)."""


def normalize_depth(depth: object) -> npt.NDArray[np.float32]:
    """Check a depth array and return it as a C-contiguous (H, W) float32 copy.

    Args:
        depth: (H, W) or (H, W, 1) floating-point depth [m], any memory layout.

    Returns:
        (H, W) float32 depth [m].

    Raises:
        InvalidDepthError: not a NumPy array, integer/bool dtype, or not one channel 2-D.
    """
    if not isinstance(depth, np.ndarray):
        raise InvalidDepthError(f"depth must be a numpy array, got {type(depth).__name__}")
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise InvalidDepthError(
            f"depth must have shape (H, W) or (H, W, 1), got {depth.shape}; "
            "colour or multi-channel images are not depth")
    if not np.issubdtype(depth.dtype, np.floating):
        raise InvalidDepthError(
            f"depth must be floating-point metres, got dtype {depth.dtype}; load integer "
            "millimetre images with planner.io.load_depth")
    if min(depth.shape) < _MIN_SIDE_PX:
        raise InvalidDepthError(f"depth image {depth.shape} is smaller than "
                                f"{_MIN_SIDE_PX}x{_MIN_SIDE_PX} px")
    return np.ascontiguousarray(depth, dtype=np.float32)


def check_roi(roi: object, width: int, height: int) -> tuple[int, int, int, int]:
    """Validate a half-open ROI (u0, v0, u1, v1) [px]; None means the whole image."""
    if roi is None:
        return (0, 0, width, height)
    malformed = f"roi must be four integers (u0, v0, u1, v1), got {roi!r}"
    if not isinstance(roi, Iterable):
        raise InvalidDepthError(malformed)
    try:
        u0, v0, u1, v1 = (int(x) for x in roi)
    except (TypeError, ValueError) as exc:
        raise InvalidDepthError(malformed) from exc
    if not (0 <= u0 < u1 <= width and 0 <= v0 < v1 <= height):
        raise InvalidDepthError(
            f"roi {roi} must satisfy 0 <= u0 < u1 <= {width} and 0 <= v0 < v1 <= {height}")
    return (u0, v0, u1, v1)


def _intrinsics(frame: DepthFrame, width: int, height: int, floor: float,
                cfg: DepthConfig) -> tuple[Intrinsics, bool]:
    intr = frame.intrinsics
    if intr is None:
        f = cfg.nominal_px_per_mm * 1000.0 * floor
        logger.warning("frame has no intrinsics: assuming %.3f px/mm at the floor "
                       "(DepthConfig.nominal_px_per_mm)", cfg.nominal_px_per_mm)
        return Intrinsics(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2,
                          width=width, height=height), True
    if not isinstance(intr, Intrinsics):
        raise InvalidDepthError(f"intrinsics must be planner.types.Intrinsics, got {type(intr)}")
    if (intr.width, intr.height) != (width, height):
        raise InvalidDepthError(f"intrinsics are for {intr.width}x{intr.height} px but the depth "
                                f"image is {width}x{height} px (W x H)")
    return intr, False


def check_extrinsics(world_T_cam: object) -> npt.NDArray[np.float64] | None:
    """Validate an optional (4, 4) homogeneous camera pose."""
    if world_T_cam is None:
        return None
    m = np.asarray(world_T_cam, dtype=np.float64)
    if m.shape != (4, 4):
        raise InvalidDepthError(f"world_T_cam must be a finite (4, 4) homogeneous transform, "
                                f"got shape {m.shape}")
    if not np.all(np.isfinite(m)):  # issue 23.15: a NaN is not a shape problem
        bad = [f"[{i}][{j}]" for i, j in zip(*np.nonzero(~np.isfinite(m)), strict=True)]
        raise InvalidDepthError(f"world_T_cam has non-finite entries at {', '.join(bad)}")
    if not np.allclose(m[3], [0, 0, 0, 1]):
        raise InvalidDepthError(f"world_T_cam's last row must be [0, 0, 0, 1], got "
                                f"{m[3].tolist()}")
    return m


def _pool_max(img: np.ndarray, k: tuple[int, int], rows: np.ndarray,
              cols: np.ndarray) -> np.ndarray:
    if k != (1, 1):
        img = cv2.dilate(img, np.ones(k, np.uint8))
    pooled: np.ndarray = img[rows[:, None], cols[None, :]]
    return pooled


def _sample_index(n_src: int, s: float) -> tuple[np.ndarray, int]:
    n_dst = max(1, round(n_src * s))
    idx = np.rint((np.arange(n_dst) + 0.5) / s - 0.5).astype(np.intp)
    return np.clip(idx, 0, n_src - 1), 1 + 2 * math.ceil(max(0.0, 1.0 / s - 1.0) / 2.0)


def working_image(frame: DepthFrame, cfg: DepthConfig, margin: float) -> WorkingImage | None:
    """Sanitize a frame and resample its ROI (grown by ``margin`` [m]) to the working pitch.

    Args:
        frame: the capture; ``frame.depth`` (H, W) [m], 0/NaN/inf/out-of-range = invalid.
        cfg: depth configuration.
        margin: extra border around the ROI kept for collision checks [m].

    Returns:
        The working image, or None when the frame has (almost) no valid pixel in the ROI.

    Raises:
        InvalidDepthError: bad array, ROI, intrinsics, or depth that is not in metres: almost
            no positive depth (< ``min_valid_fraction``) is in range while the median lies in
            [1000 min_depth, 1000 max_depth] (millimetres). A far-plane background (e.g. MuJoCo's
            zfar) is only invalid pixels.
    """
    depth = normalize_depth(frame.depth)
    h_in, w_in = depth.shape
    u0, v0, u1, v1 = check_roi(frame.roi, w_in, h_in)
    roi_depth = depth[v0:v1, u0:u1]
    step = max(1, int(math.sqrt(roi_depth.size / 40000)))
    sample = roi_depth[::step, ::step]
    positive = sample[np.isfinite(sample) & (sample > 0)]
    if positive.size == 0:
        return None
    good = positive[(positive >= cfg.min_depth) & (positive <= cfg.max_depth)]
    median = float(np.median(positive))
    if (good.size < cfg.min_valid_fraction * positive.size
            and 1000 * cfg.min_depth <= median <= 1000 * cfg.max_depth):
        raise InvalidDepthError(
            f"median depth {median:.4g} m is outside [{cfg.min_depth}, {cfg.max_depth}] m and "
            "looks like millimetres; depth must be in metres")
    if good.size < cfg.min_valid_fraction * sample.size or good.size < 4:
        return None
    floor = float(np.percentile(good, cfg.floor_percentile))
    intr, assumed = _intrinsics(frame, w_in, h_in, floor, cfg)
    pitch_x, pitch_y = floor / intr.fx, floor / intr.fy
    sx, sy = pitch_x / cfg.pitch, pitch_y / cfg.pitch
    bad = [p for p in (pitch_x, pitch_y)
           if not (math.isfinite(p) and cfg.pitch / MAX_PITCH_RATIO <= p
                   <= cfg.pitch * MAX_PITCH_RATIO)]
    if bad:
        raise InvalidDepthError(
            f"image scale {1e-3 / bad[0]:.3g} px/mm at the floor is out of range "
            f"[{1e-3 / (cfg.pitch * MAX_PITCH_RATIO):.3g}, "
            f"{1e-3 * MAX_PITCH_RATIO / cfg.pitch:.3g}] px/mm: check the intrinsics "
            f"(or --px-per-mm)")
    mu, mv = math.ceil(margin / pitch_x), math.ceil(margin / pitch_y)
    cu0, cv0, cu1, cv1 = max(0, u0 - mu), max(0, v0 - mv), min(w_in, u1 + mu), min(h_in, v1 + mv)
    size_w, size_h = (cu1 - cu0) * sx, (cv1 - cv0) * sy
    if max(size_w, size_h) > MAX_WORKING_PX:
        raise InvalidDepthError(
            f"the working image would be {size_w:.0f} x {size_h:.0f} px at "
            f"{cfg.pitch * 1e3:g} mm/px (limit {MAX_WORKING_PX} px a side): crop the input "
            f"or check its scale")
    crop = depth[cv0:cv1, cu0:cu1]
    valid = (crop >= cfg.min_depth) & (crop <= cfg.max_depth)  # False for NaN and inf
    height = np.where(valid, np.maximum(floor - crop, 0.0), 0.0).astype(np.float32)
    cols, kx = _sample_index(cu1 - cu0, sx)
    rows, ky = _sample_index(cv1 - cv0, sy)
    height_w = _pool_max(height, (ky, kx), rows, cols)
    if cfg.valid_if_any_input:  # invalid heights are 0: the max is the valid inputs' max
        valid_w = _pool_max(valid.view(np.uint8), (ky, kx), rows, cols) > 0
    else:
        valid_w = _pool_max((~valid).view(np.uint8), (ky, kx), rows, cols) == 0
    radius = round(cfg.fill_max_width / 2 / cfg.pitch)
    if radius > 0 and not valid_w.all():
        height_w, valid_w = fill_thin_holes(height_w, valid_w, radius)
    if cfg.median_ksize:
        height_w = cv2.medianBlur(height_w, cfg.median_ksize)
        height_w[~valid_w] = 0.0
    roi_w = (int(np.searchsorted(cols, u0 - cu0)), int(np.searchsorted(rows, v0 - cv0)),
             int(np.searchsorted(cols, u1 - cu0)), int(np.searchsorted(rows, v1 - cv0)))
    if roi_w[2] <= roi_w[0] or roi_w[3] <= roi_w[1]:
        return None
    return WorkingImage(height=np.ascontiguousarray(height_w), valid=valid_w, pitch=cfg.pitch,
                        origin_px=(cu0, cv0), scale=(sx, sy), roi=roi_w, floor_depth=floor,
                        intrinsics=intr, intrinsics_assumed=assumed)


def fill_thin_holes(height: npt.NDArray[np.float32], valid: npt.NDArray[np.bool_],
                    radius: int) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
    """Fill thin invalid structures with the max of their valid neighbours.

    Thin = removed by a morphological opening of the invalid mask with a (2 radius + 1) square:
    specks and bands narrower than that. What survives the opening (a real hole, a blob)
    stays invalid in full.

    Args:
        height: (h, w) float32 heights [m], 0 where invalid.
        valid: (h, w) bool.
        radius: half width [px] of the opening.

    Returns:
        New (height, valid).
    """
    invalid = (~valid).view(np.uint8)
    kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    thick = cv2.dilate(cv2.erode(invalid, kernel, borderValue=1), kernel) > 0
    todo = ~valid & ~thick
    if not todo.any():
        return height, valid
    filled, known = height.copy(), valid.copy()
    ring_kernel = np.ones((3, 3), np.uint8)
    while todo.any():  # grow the valid heights inwards, one pixel ring at a time
        grown = cv2.dilate(np.where(known, filled, np.float32(0)), ring_kernel)
        ring = todo & (cv2.dilate(known.view(np.uint8), ring_kernel) > 0)
        if not ring.any():
            break
        filled[ring] = grown[ring]
        known |= ring
        todo &= ~ring
    return filled, known


def roi_mask(work: WorkingImage) -> npt.NDArray[np.bool_]:
    """(h, w) bool mask of the ROI in the working image."""
    mask = np.zeros(work.height.shape, bool)
    u0, v0, u1, v1 = work.roi
    mask[v0:v1, u0:u1] = True
    return mask


def obstacle_mask(work: WorkingImage, cfg: DepthConfig) -> npt.NDArray[np.bool_]:
    """(h, w) bool: walls and anything taller than ``cfg.max_pile_height``."""
    return work.valid & (work.height > cfg.max_pile_height)


def is_bin_empty(work: WorkingImage, cfg: DepthConfig) -> bool:
    """True when the pile inside the ROI is lower than ``cfg.empty_height`` everywhere.

    Pile pixels are valid ROI pixels higher than ``empty_height`` above the floor, away from
    walls (``wall_band`` around obstacles). Less than ``min_pile_area`` of them means empty.
    """
    pile = work.valid & (work.height > cfg.empty_height) & roi_mask(work)
    obstacles = obstacle_mask(work, cfg)
    if obstacles.any():
        band = 2 * math.ceil(cfg.wall_band / work.pitch) + 1
        pile &= cv2.dilate(obstacles.view(np.uint8), np.ones((band, band), np.uint8)) == 0
    return int(np.count_nonzero(pile)) * work.pitch**2 < cfg.min_pile_area
