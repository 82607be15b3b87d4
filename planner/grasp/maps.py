"""A plan's E and G maps on the input image's own pixel grid, for comparison with other code.

The planner works on a resampled crop (``WorkingImage``); these functions carry its maps back to
every pixel of the input depth image by bilinear interpolation (``cv2.remap``). Pixels outside
the working crop are 0 (no pile there, and the planner never looked at them).
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from planner.config import TopologyConfig
from planner.grasp.depth import WorkingImage
from planner.grasp.entanglement import entanglement_map
from planner.grasp.grasps import PlanResult


def to_input_grid(work: WorkingImage, image: npt.NDArray[np.floating],
                  shape: tuple[int, int]) -> npt.NDArray[np.float32]:
    """Resample a working-image map to the input image's pixel grid.

    Args:
        work: the working image the map belongs to.
        image: (h, w) map on the working image (any float unit).
        shape: (H, W) of the input depth image [px].

    Returns:
        (H, W) float32, bilinear inside the working crop, 0 outside; finite where ``image`` is.
    """
    h_in, w_in = shape
    uw, _ = work.to_working(np.arange(w_in), np.zeros(w_in))
    _, vw = work.to_working(np.zeros(h_in), np.arange(h_in))
    map_x = np.broadcast_to(uw.astype(np.float32)[None, :], shape)
    map_y = np.broadcast_to(vw.astype(np.float32)[:, None], shape)
    src = np.ascontiguousarray(image, dtype=np.float32)
    out = cv2.remap(src, np.ascontiguousarray(map_x), np.ascontiguousarray(map_y),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    h, w = src.shape
    inside = ((map_x > -0.5) & (map_x < w - 0.5)) & ((map_y > -0.5) & (map_y < h - 0.5))
    return np.where(inside, out, np.float32(0.0)).astype(np.float32)


def entanglement_of(result: PlanResult,
                    cfg: TopologyConfig) -> npt.NDArray[np.float32] | None:
    """(h, w) E on the working image; computed from the plan's T when the plan skipped the map
    (a pile under ``w_tangle``), None when the plan computed no topology (graspability)."""
    if result.E is not None:
        return result.E
    work, t, seg, topo = result.working, result.writhe_matrix, result.segments_2d, result.topology
    if work is None or t is None or seg is None or topo is None:
        return None
    if seg.shape[0] == 0:
        return np.zeros(work.height.shape, np.float32)
    return entanglement_map(t, seg, topo, work.roi, work.pitch, cfg).E


def input_grid_maps(result: PlanResult, shape: tuple[int, int], cfg: TopologyConfig,
                    ) -> tuple[npt.NDArray[np.float32] | None, npt.NDArray[np.float32] | None]:
    """(E, G) of a plan on the input grid, each (H, W) float32 in [0, 1], or None if absent.

    G is the best graspability over the closing directions; E as :func:`entanglement_of`.
    """
    work = result.working
    if work is None:
        return None, None
    e = entanglement_of(result, cfg)
    g = None if result.graspability is None else result.graspability.best()[0]
    return (None if e is None else to_input_grid(work, e, shape),
            None if g is None else to_input_grid(work, g, shape))
