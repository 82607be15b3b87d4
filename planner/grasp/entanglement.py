"""The sliding-window entanglement map E (paper Eq. 4-5, docs/algorithm.md §5).

Unlike the reference, which re-detects lines and recomputes every GLI inside each window crop,
segments are detected once and T is computed once for the whole image; each segment belongs to
every window that holds its midpoint, and a window's writhe and density come from the principal
sub-matrix of its segments. All windows are evaluated in one pass over a flat list of their
member pairs (np.bincount per window). Differences from per-crop detection: a segment that
crosses a window border keeps its full length instead of being cut, and edges created by the
crop itself are not detected.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import TopologyConfig
from planner.grasp.topology import Topology


@dataclass(frozen=True, slots=True)
class EntanglementMap:
    """Window statistics and the combined map.

    Attributes:
        windows: (k, 4) int (u0, v0, u1, v1) half-open window rectangles [working px], row-major
            over a (ny, nx) grid.
        counts: (ny, nx) number of segments per window.
        W_s: (ny, nx) window writhe (raw).
        D_s: (ny, nx) window density (raw).
        C_s: (ny, nx) share of each window covered by the center mask (raw).
        E_s: (ny, nx) combined entanglement in [0, 1].
        E: (h, w) float32 E bilinearly upsampled to the working image, in [0, 1].
        weights: (sigma_W*, sigma_D*, sigma_C) actually used.
    """

    windows: npt.NDArray[np.int64]
    counts: npt.NDArray[np.int64]
    W_s: npt.NDArray[np.float64]  # noqa: N815 (paper notation)
    D_s: npt.NDArray[np.float64]  # noqa: N815
    C_s: npt.NDArray[np.float64]  # noqa: N815
    E_s: npt.NDArray[np.float64]  # noqa: N815
    E: npt.NDArray[np.float32]  # noqa: N815
    weights: tuple[float, float, float]


def _starts(lo: int, hi: int, size: int, stride: int) -> np.ndarray:
    if hi - lo <= size:
        return np.array([lo])
    s = np.arange(lo, hi - size + 1, stride)
    return s if s[-1] == hi - size else np.append(s, hi - size)


def window_grid(roi: tuple[int, int, int, int], size_px: int | tuple[int, int],
                stride_px: int | tuple[int, int]
                ) -> tuple[npt.NDArray[np.int64], tuple[int, int]]:
    """Windows of side ``size_px`` and stride ``stride_px`` covering the ROI (last one flush).

    ``size_px`` and ``stride_px`` are one value for both axes or (along u, along v) [px].

    Returns:
        windows: (ny * nx, 4) (u0, v0, u1, v1) [px], row-major.
        grid: (ny, nx).
    """
    u0, v0, u1, v1 = roi
    (size_u, size_v), (step_u, step_v) = (
        (v, v) if isinstance(v, int) else v for v in (size_px, stride_px))
    xs, ys = _starts(u0, u1, size_u, step_u), _starts(v0, v1, size_v, step_v)
    wx, wy = min(size_u, u1 - u0), min(size_v, v1 - v0)
    gx, gy = np.meshgrid(xs, ys)
    windows = np.stack([gx, gy, gx + wx, gy + wy], axis=-1).reshape(-1, 4)
    return windows.astype(np.int64), (len(ys), len(xs))


def window_sums(image: npt.NDArray[np.generic], windows: npt.NDArray[np.int64]) -> np.ndarray:
    """(k,) sums of a (h, w) bool or float image inside each window, from one integral image."""
    dtype = np.uint8 if image.dtype == np.bool_ else np.float32
    integral = cv2.integral(np.ascontiguousarray(image, dtype=dtype), sdepth=cv2.CV_64F)
    u0, v0, u1, v1 = windows.T
    sums: np.ndarray = integral[v1, u1] - integral[v0, u1] - integral[v1, u0] + integral[v0, u0]
    return sums


def _member_pairs(member: np.ndarray, writhe_matrix: np.ndarray) -> tuple[np.ndarray, ...]:
    """Flat (window id, T value) over the i < j pairs of each window's segments."""
    win, seg = np.nonzero(member)  # sorted by window, then by segment
    counts = np.bincount(win, minlength=member.shape[0])
    cmax = int(counts.max()) if counts.size else 0
    if cmax < 2:
        return counts, np.zeros(0, np.intp), np.zeros(0)
    # pair table ordered by b then a (a < b): its first c(c-1)/2 rows are the pairs of c items
    b_tab = np.repeat(np.arange(cmax), np.arange(cmax))
    a_tab = np.arange(b_tab.size) - np.repeat(np.arange(cmax) * (np.arange(cmax) - 1) // 2,
                                              np.arange(cmax))
    n_pairs = counts * (counts - 1) // 2
    pair_win = np.repeat(np.arange(member.shape[0]), n_pairs)
    local = np.arange(pair_win.size) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    offset = np.repeat(np.cumsum(counts) - counts, n_pairs)
    gi, gj = seg[offset + a_tab[local]], seg[offset + b_tab[local]]
    return counts, pair_win, writhe_matrix[gi, gj]


def _normalized(x: np.ndarray) -> np.ndarray:
    top = float(x.max()) if x.size else 0.0
    return x / top if top > 0 else np.zeros_like(x)


def _interp_matrix(n_out: int, centers: np.ndarray) -> np.ndarray:
    pos = np.interp(np.arange(n_out, dtype=np.float64), centers, np.arange(centers.size))
    i0 = np.minimum(np.floor(pos).astype(np.intp), centers.size - 1)
    i1 = np.minimum(i0 + 1, centers.size - 1)
    frac = pos - i0
    out = np.zeros((n_out, centers.size))
    rows = np.arange(n_out)
    out[rows, i0] = 1.0 - frac
    out[rows, i1] += frac  # i1 == i0 only at the last centre, where frac == 0
    return out


def window_size_px(roi: tuple[int, int, int, int], pitch: float,
                   cfg: TopologyConfig) -> tuple[tuple[int, int], tuple[int, int]]:
    """((side along u, along v), (stride along u, along v)) of the windows [working px].

    Metric (``cfg.window``, ``cfg.stride`` [m]) or, when ``cfg.window_of_roi`` is set, fractions
    of the ROI's own width and height (the authors' windows on their square ROI image).
    """
    if cfg.window_of_roi:
        w, h = roi[2] - roi[0], roi[3] - roi[1]
        return ((max(2, round(cfg.window_of_roi * w)), max(2, round(cfg.window_of_roi * h))),
                (max(1, round(cfg.stride_of_roi * w)), max(1, round(cfg.stride_of_roi * h))))
    size, step = max(2, round(cfg.window / pitch)), max(1, round(cfg.stride / pitch))
    return (size, size), (step, step)


def entanglement_map(writhe_matrix: npt.NDArray[np.float64],
                     segments_2d: npt.NDArray[np.float32], topology: Topology,
                     roi: tuple[int, int, int, int], pitch: float,
                     cfg: TopologyConfig) -> EntanglementMap:
    """Compute W_s, D_s, the center term and E over sliding windows of the ROI.

    Args:
        writhe_matrix: (n, n) upper-triangular T of the whole image.
        segments_2d: (n, 4) segments [working px].
        topology: global topology coordinates (density d and the center mask).
        roi: (u0, v0, u1, v1) [working px].
        pitch: working pitch [m/px].
        cfg: window sizes and weights.

    Returns:
        The entanglement map, with E of the center mask's shape.
    """
    windows, grid = window_grid(roi, *window_size_px(roi, pitch, cfg))
    mid = np.stack([(segments_2d[:, 0] + segments_2d[:, 2]) / 2,
                    (segments_2d[:, 1] + segments_2d[:, 3]) / 2], axis=1).astype(np.float64)
    member = ((mid[None, :, 0] >= windows[:, None, 0]) & (mid[None, :, 0] < windows[:, None, 2])
              & (mid[None, :, 1] >= windows[:, None, 1]) & (mid[None, :, 1] < windows[:, None, 3]))
    counts, pair_win, vals = _member_pairs(member, writhe_matrix)
    k = windows.shape[0]
    w_s = np.bincount(pair_win, vals, minlength=k) / np.maximum(counts, 1)
    nz = vals > 0
    nz_win, nz_val = pair_win[nz], vals[nz]
    nz_cnt = np.bincount(nz_win, minlength=k)
    thr = np.bincount(nz_win, nz_val, minlength=k) / np.maximum(nz_cnt, 1)
    above = np.bincount(nz_win[nz_val > thr[nz_win]], minlength=k)
    d_s = above / np.maximum(nz_cnt, 1)
    areas = (windows[:, 2] - windows[:, 0]) * (windows[:, 3] - windows[:, 1])
    c_s = window_sums(topology.center_mask, windows) / areas
    sigma_c, sigma_d = cfg.sigma_c, cfg.sigma_d
    if cfg.density_adjust and topology.density > 0 and d_s.mean() > topology.density:
        sigma_d = min(d_s.mean() / topology.density * cfg.sigma_d, 1.0 - sigma_c)
    sigma_w = 1.0 - sigma_d - sigma_c
    e_s = sigma_w * _normalized(w_s) + sigma_d * _normalized(d_s) + sigma_c * _normalized(c_s)
    shape = topology.center_mask.shape
    cx = (windows[: grid[1], 0] + windows[: grid[1], 2] - 1) / 2.0
    cy = (windows[:: grid[1], 1] + windows[:: grid[1], 3] - 1) / 2.0
    e_grid = e_s.reshape(grid)
    e_img = _interp_matrix(shape[0], cy) @ e_grid @ _interp_matrix(shape[1], cx).T
    return EntanglementMap(windows=windows, counts=counts.reshape(grid), W_s=w_s.reshape(grid),
                           D_s=d_s.reshape(grid), C_s=c_s.reshape(grid), E_s=e_grid,
                           E=np.clip(e_img, 0.0, 1.0).astype(np.float32),
                           weights=(sigma_w, sigma_d, sigma_c))
