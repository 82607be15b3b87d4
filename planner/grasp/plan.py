"""Entry point: one depth frame in, ranked grasps and every intermediate out.

Pipeline (docs/algorithm.md §1): sanitize -> working image -> empty check -> graspability maps
(both methods) -> [topology: segments -> T -> (w, d, c) -> entanglement map -> low-E regions]
-> ranking.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import get_args

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig
from planner.errors import InvalidDepthError
from planner.grasp.depth import (
    WorkingImage,
    check_extrinsics,
    is_bin_empty,
    obstacle_mask,
    working_image,
)
from planner.grasp.entanglement import entanglement_map
from planner.grasp.graspability import GraspabilityMaps, graspability_maps, hand_model
from planner.grasp.grasps import Grasp, Method, PlanResult, make_grasp
from planner.grasp.segments import image_segments
from planner.grasp.select import candidate_mask, choose_regions, combine, pick_grasps
from planner.grasp.topology import topology_coordinates
from planner.grasp.writhe import writhe_matrix
from planner.presets import DEFAULT_PRESET, preset
from planner.types import DepthFrame

logger = logging.getLogger(__name__)

_DEFAULT = preset(DEFAULT_PRESET)


class _Clock:
    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = (now - self._last) * 1e3
        self._last = now


def plan(frame: DepthFrame, method: Method, cfg: PlannerConfig = _DEFAULT) -> PlanResult:
    """Plan top-down parallel-jaw grasps on one depth frame.

    Args:
        frame: depth (H, W) [m] with 0/NaN/inf = invalid, optional intrinsics (nominal ones
            from ``cfg.depth.nominal_px_per_mm`` when None), optional ``world_T_cam`` (4, 4) and
            bin ROI (u0, v0, u1, v1) [px].
        method: "topology" (entanglement map + graspability, Zhang et al. 2021) or
            "graspability" (Domae et al. 2014 alone, the baseline).
        cfg: planner configuration (default: the ``planner.presets.DEFAULT_PRESET`` preset).

    Returns:
        The plan; ``grasps`` is empty with a ``reason`` when nothing can be grasped.

    Raises:
        InvalidDepthError: the frame is not a DepthFrame, or its depth has the wrong type,
            shape, dtype or units, or its ROI, intrinsics or pose are malformed.
        ValueError: unknown method.
    """
    if method not in get_args(Method):
        raise ValueError(f"method must be one of {get_args(Method)}, got {method!r}")
    if not isinstance(frame, DepthFrame):
        raise InvalidDepthError(f"frame must be a planner.types.DepthFrame, got {type(frame)}")
    clock = _Clock()
    world_T_cam = check_extrinsics(frame.world_T_cam)  # noqa: N806
    hand = hand_model(cfg.hand, cfg.depth.pitch)
    work = working_image(frame, cfg.depth, hand.reach)
    clock.lap("sanitize")
    result = PlanResult(method=method, grasps=[], working=work, timings_ms=clock.laps)
    if work is None:
        return dataclasses.replace(result, reason="invalid_frame")
    if is_bin_empty(work, cfg.depth):
        return dataclasses.replace(result, reason="bin_empty")
    if hand.span_px > max(work.height.shape):
        logger.warning("hand span %.0f px exceeds the working image %s", hand.span_px,
                       work.height.shape)
        return dataclasses.replace(result, reason="hand_too_large")
    obstacles = obstacle_mask(work, cfg.depth)
    maps = graspability_maps(work, obstacles, hand, cfg.hand, cfg.grasp)
    g_best, g_index = maps.best()
    candidates = candidate_mask(work, cfg.select)
    result = dataclasses.replace(result, graspability=maps)
    clock.lap("graspability")
    score, entangle = g_best, None
    if method == "topology":
        good = g_best >= cfg.select.min_relative_graspability * float(g_best.max(initial=0.0))
        allowed = np.where(candidates & good, g_best, np.float32(0.0))
        result = _topology(result, work, obstacles, allowed, cfg, clock)
        if result.entanglement is not None and cfg.select.search == "candidates":
            return _rerank_candidates(result, work, maps, g_index, g_best, candidates,
                                      result.entanglement.E, cfg, world_T_cam, clock)
        if result.entanglement is not None:
            entangle = result.entanglement.E
            if result.region is None:  # no window has a valid grasp: plain graspability
                result = dataclasses.replace(result, fallback_used=True, fallback="global")
            else:
                score = combine(g_best, entangle, cfg.select)
                candidates = candidates & result.region & good
    picks = pick_grasps(score, candidates, cfg.select.min_distance / work.pitch,
                        cfg.select.n_grasps)
    grasps = [_grasp(work, maps, g_index, score, entangle, int(r), int(c), cfg, world_T_cam)
              for r, c in picks]
    clock.lap("select")
    return dataclasses.replace(result, grasps=grasps,
                               reason=None if grasps else "no_valid_grasp")


def _rerank_candidates(result: PlanResult, work: WorkingImage, maps: GraspabilityMaps,
                       g_index: npt.NDArray[np.intp], g_best: npt.NDArray[np.float32],
                       candidates: npt.NDArray[np.bool_], entangle: npt.NDArray[np.float32],
                       cfg: PlannerConfig, world_T_cam: npt.NDArray[np.float64] | None,  # noqa: N803
                       clock: _Clock) -> PlanResult:
    """search="candidates": graspability's best grasps re-ranked by G * (1 - E)."""
    picks = pick_grasps(g_best, candidates, cfg.select.min_distance / work.pitch,
                        cfg.select.n_grasps)
    score = combine(g_best, entangle, dataclasses.replace(cfg.select, combine="product"))
    order = np.argsort(-score[picks[:, 0], picks[:, 1]], kind="stable")
    grasps = [_grasp(work, maps, g_index, score, entangle, int(r), int(c), cfg, world_T_cam)
              for r, c in picks[order]]
    clock.lap("select")
    return dataclasses.replace(result, grasps=grasps, region=None, fallback_used=False,
                               fallback=None, reason=None if grasps else "no_valid_grasp")


def _topology(result: PlanResult, work: WorkingImage, obstacles: npt.NDArray[np.bool_],
              allowed: npt.NDArray[np.float32], cfg: PlannerConfig, clock: _Clock) -> PlanResult:
    """Segments, T, topology coordinates, E and the low-E search region.

    ``allowed`` is the best valid graspability at allowed grasp centres (0 elsewhere).
    """
    segs = image_segments(work, obstacles, cfg.segments)
    seg2d, seg3d = segs.d2, segs.d3
    clock.lap("segments")
    t = writhe_matrix(seg3d)
    clock.lap("writhe")
    topo = topology_coordinates(t, seg2d, work.height.shape,
                                cfg.topology.center_width / work.pitch)
    result = dataclasses.replace(result, segments_2d=seg2d, segments_3d=seg3d, writhe_matrix=t,
                                 topology=topo, segment_flood=segs.flooded,
                                 n_segments_found=segs.found)
    if seg2d.shape[0] < 2 or topo.writhe < cfg.topology.w_tangle:
        return dataclasses.replace(result, tangle_free=True)
    emap = entanglement_map(t, seg2d, topo, work.roi, work.pitch, cfg.topology)
    pile = work.valid & (work.height > cfg.depth.empty_height) & ~obstacles
    chosen = choose_regions(emap, pile, allowed, cfg.select)
    clock.lap("entanglement")
    if chosen is None:
        return dataclasses.replace(result, entanglement=emap)
    region, _, batch = chosen
    return dataclasses.replace(result, entanglement=emap, region=region, fallback_used=batch > 0,
                               fallback="next_regions" if batch > 0 else None)


def _grasp(work: WorkingImage, maps: GraspabilityMaps, g_index: npt.NDArray[np.intp],
           score: npt.NDArray[np.float32], entangle: npt.NDArray[np.float32] | None,
           row: int, col: int, cfg: PlannerConfig,
           world_T_cam: npt.NDArray[np.float64] | None) -> Grasp:  # noqa: N803
    k = int(g_index[row, col])
    return make_grasp(work, row, col, float(maps.angles[k]), float(maps.tip_height[k, row, col]),
                      cfg.hand.max_opening, float(score[row, col]), float(maps.G[k, row, col]),
                      None if entangle is None else float(entangle[row, col]), world_T_cam)
