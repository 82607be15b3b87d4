"""Choosing grasps: candidate masks, low-entanglement regions, scores and non-maximum ranking.

The topology method (docs/algorithm.md §7) searches the ``k_regions`` windows with the lowest E
that hold some pile; if none of them has a valid grasp it falls back to the next ``k_regions``
windows, and so on, and finally to the global graspability. Both methods rank the same
candidates (the valid pixels of the same graspability maps) and differ only in the score and
the search region.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import SelectConfig
from planner.grasp.depth import WorkingImage
from planner.grasp.entanglement import EntanglementMap, window_sums


def candidate_mask(work: WorkingImage, cfg: SelectConfig) -> npt.NDArray[np.bool_]:
    """(h, w) bool: pixels where a grasp may be centred.

    Inside the ROI shrunk by ``border_margin``, on valid depth, and at least ``invalid_margin``
    away from any invalid pixel.
    """
    mask = np.zeros(work.height.shape, bool)
    b = math.ceil(cfg.border_margin / work.pitch)
    u0, v0, u1, v1 = work.roi
    mask[v0 + b:v1 - b, u0 + b:u1 - b] = True
    r = math.ceil(cfg.invalid_margin / work.pitch)
    invalid: cv2.typing.MatLike = (~work.valid).view(np.uint8)
    if r > 0 and invalid.any():
        invalid = cv2.dilate(invalid, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    candidates: npt.NDArray[np.bool_] = mask & (invalid == 0)
    return candidates


def choose_regions(emap: EntanglementMap, pile: npt.NDArray[np.bool_],
                   graspability: npt.NDArray[np.float32], cfg: SelectConfig,
                   ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.intp], int] | None:
    """Pick the lowest-E windows that hold pile, batch by batch, until one has a valid grasp.

    Windows are ordered by E_s rounded to ``cfg.e_tolerance`` and then by their summed
    graspability, so among equally untangled windows (many hold only the tip of a part and
    have E_s = 0) the one holding the most graspable material comes first.

    Args:
        emap: entanglement map (windows and E_s).
        pile: (h, w) bool pile pixels; windows without any are skipped.
        graspability: (h, w) best valid graspability of allowed centres (0 elsewhere).
        cfg: ``k_regions`` windows per batch, ``e_tolerance``.

    Returns:
        (region mask (h, w), chosen window indices, batch number: 0 = the K lowest, > 0 = a
        fallback to later batches), or None when no window has a valid grasp.
    """
    windows, k = emap.windows, cfg.k_regions
    g_sum = window_sums(graspability, windows)
    order = np.lexsort((-g_sum, np.round(emap.E_s.ravel() / cfg.e_tolerance)))
    order = order[window_sums(pile, windows)[order] > 0]
    has_grasp = g_sum[order] > 0
    if not has_grasp.any():
        return None
    batch = int(np.flatnonzero(has_grasp)[0]) // k
    chosen = order[batch * k:(batch + 1) * k]
    mask = np.zeros(pile.shape, bool)
    for u0, v0, u1, v1 in windows[chosen]:
        mask[v0:v1, u0:u1] = True
    return mask, chosen, batch


def combine(graspability: npt.NDArray[np.float32], entanglement: npt.NDArray[np.float32],
            cfg: SelectConfig) -> npt.NDArray[np.float32]:
    """Score of valid candidates from graspability G and entanglement E (both (h, w), [0, 1])."""
    g = graspability.astype(np.float32)
    if cfg.combine == "product":
        return g * (1.0 - entanglement)
    if cfg.combine == "weighted_sum":
        return np.where(g > 0, cfg.alpha * g + (1.0 - cfg.alpha) * (1.0 - entanglement), 0.0)
    return g


def pick_grasps(score: npt.NDArray[np.float32], mask: npt.NDArray[np.bool_],
                min_distance_px: float, n: int) -> npt.NDArray[np.intp]:
    """Greedy non-maximum suppression over the local maxima of a score map.

    Args:
        score: (h, w) candidate scores (> 0 where a grasp is valid).
        mask: (h, w) bool allowed centres.
        min_distance_px: minimum distance between picked centres [px].
        n: number of picks.

    Returns:
        (m, 2) int (row, col) of up to n picks, best first; ties break by raster order.
    """
    s = np.where(mask, score, 0.0).astype(np.float32)
    peaks = (s > 0) & (s >= cv2.dilate(s, np.ones((3, 3), np.uint8)))
    rows, cols = np.nonzero(peaks)
    values = s[rows, cols]
    order = np.argsort(-values, kind="stable")
    rows, cols = rows[order], cols[order]
    picked: list[tuple[int, int]] = []
    alive = np.ones(rows.size, bool)
    r2 = min_distance_px**2
    while len(picked) < n and alive.any():
        i = int(np.argmax(alive))
        picked.append((int(rows[i]), int(cols[i])))
        alive &= (rows - rows[i]) ** 2 + (cols - cols[i]) ** 2 >= r2
        alive[i] = False
    return np.array(picked, dtype=np.intp).reshape(-1, 2)
