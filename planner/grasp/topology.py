"""Topology coordinates of a segment set: writhe, density and center.

The paper's §III; docs/algorithm.md §4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt


@dataclass(frozen=True, slots=True)
class Topology:
    """Topology coordinates G = (w, d, c) of one image.

    Attributes:
        writhe: w = sum_{i<j} T_ij / n.
        density: share of the non-zero T_ij above their mean (the paper's definition; the
            reference code counts all pairs, zeros included, with >=).
        center: (i, j) indices of the pair with the largest T_ij, or None if T is all zero.
        center_mask: (h, w) bool mask over both center segments, drawn ``center_width`` wide.
    """

    writhe: float
    density: float
    center: tuple[int, int] | None
    center_mask: npt.NDArray[np.bool_]


def writhe_of(upper: npt.NDArray[np.float64], n: int) -> float:
    """Writhe w = sum / n of the upper-triangle entries ``upper`` of an n-segment T."""
    return float(upper.sum() / n) if n > 0 else 0.0


def density_of(upper: npt.NDArray[np.float64]) -> float:
    """Density: share of the non-zero entries above the mean of the non-zero entries."""
    nonzero = upper[upper > 0]
    if nonzero.size == 0:
        return 0.0
    return float(np.count_nonzero(nonzero > nonzero.mean()) / nonzero.size)


def topology_coordinates(writhe_matrix: npt.NDArray[np.float64],
                         segments_2d: npt.NDArray[np.float32], shape: tuple[int, int],
                         center_width_px: float) -> Topology:
    """Global topology coordinates and the center mask.

    Args:
        writhe_matrix: (n, n) upper-triangular unsigned writhe matrix T.
        segments_2d: (n, 4) (x1, y1, x2, y2) segments [working px].
        shape: (h, w) of the working image [px].
        center_width_px: line width of the center mask [px].

    Returns:
        The topology coordinates.
    """
    n = writhe_matrix.shape[0]
    mask = np.zeros(shape, np.uint8)
    if n < 2:
        return Topology(writhe=0.0, density=0.0, center=None, center_mask=mask.astype(bool))
    i, j = np.triu_indices(n, k=1)
    upper = writhe_matrix[i, j]
    best = int(np.argmax(upper))
    center = None
    if upper[best] > 0:
        center = (int(i[best]), int(j[best]))
        thickness = max(1, math.ceil(center_width_px))
        for k in center:
            x1, y1, x2, y2 = (int(round(float(c))) for c in segments_2d[k])
            cv2.line(mask, (x1, y1), (x2, y2), 1, thickness)
    return Topology(writhe=writhe_of(upper, n), density=density_of(upper), center=center,
                    center_mask=mask.astype(bool))
