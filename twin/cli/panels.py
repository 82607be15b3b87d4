"""The picture ``twin plan`` writes per image: four panels a reader can use without the code.

Panels, left to right: the depth (heights above the bin floor, scaled over the pile, with the
detected segments), the writhe matrix T, the entanglement map E (or graspability G for a plan
without E) with the chosen low-E search region outlined, and the ranked grasps. Every panel has
a footer: a colour bar with its units, or a legend. Shared by the CLI subcommands (not one).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from planner.config import PlannerConfig
from planner.grasp.depth import obstacle_mask
from planner.grasp.grasps import PlanResult

IMAGE_PX = 360
"""Height of each panel's image area [px]."""
FOOTER_PX = 82
"""Height of each panel's footer (colour bar or legend) [px]."""
PANEL_PX = IMAGE_PX + FOOTER_PX
"""Height of the whole picture [px]."""

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_WHITE, _RED, _GREEN, _AMBER = (255, 255, 255), (60, 60, 255), (0, 230, 0), (0, 200, 255)
Image = np.ndarray  # (h, w, 3) uint8 BGR


def _colour(img: np.ndarray, lo: float, hi: float, cmap: int) -> Image:
    norm = np.clip((img - lo) / max(hi - lo, 1e-12), 0, 1)
    out: Image = cv2.applyColorMap((norm * 255).astype(np.uint8), cmap)
    return out


def _text(img: Image, text: str, org: tuple[int, int], scale: float = 0.5,
          colour: tuple[int, int, int] = _WHITE, thickness: int = 1) -> None:
    """Text with a black outline, legible on any background."""
    cv2.putText(img, text, org, _FONT, scale, (0, 0, 0), thickness + 2, cv2.LINE_AA)
    cv2.putText(img, text, org, _FONT, scale, colour, thickness, cv2.LINE_AA)


def _scaled(img: Image) -> tuple[Image, float]:
    scale = IMAGE_PX / img.shape[0]
    out = cv2.resize(img, (max(1, round(img.shape[1] * scale)), IMAGE_PX),
                     interpolation=cv2.INTER_NEAREST)
    return out, scale


def _framed(img: Image, title: str, footer: Image) -> Image:
    """Title over the image, footer under it; ``img`` is IMAGE_PX tall."""
    img = img.copy()
    cv2.rectangle(img, (0, 0), (min(img.shape[1], 10 + 9 * len(title)), 24), (0, 0, 0), -1)
    cv2.putText(img, title, (6, 17), _FONT, 0.5, _WHITE, 1, cv2.LINE_AA)
    foot = np.zeros((FOOTER_PX, img.shape[1], 3), np.uint8)
    w = min(img.shape[1], footer.shape[1])
    foot[: footer.shape[0], :w] = footer[:FOOTER_PX, :w]
    return np.concatenate([img, foot], axis=0)


def colour_bar(width: int, lo: float, hi: float, cmap: int, label: str,
               note: tuple[str, tuple[int, int, int]] | None = None) -> Image:
    """(FOOTER_PX, width, 3) footer: a horizontal colour bar from ``lo`` to ``hi``, ticks at
    both ends and the middle, ``label`` (what the colours mean, with units) and an optional
    coloured ``note`` line under it."""
    foot = np.zeros((FOOTER_PX, width, 3), np.uint8)
    x0, x1 = 12, max(13, width - 12)
    ramp = np.linspace(0, 255, x1 - x0).astype(np.uint8)[None, :].repeat(14, axis=0)
    foot[8:22, x0:x1] = cv2.applyColorMap(ramp, cmap)
    for frac in (0.0, 0.5, 1.0):
        x = round(x0 + frac * (x1 - x0 - 1))
        cv2.line(foot, (x, 22), (x, 27), _WHITE, 1)
        value = f"{lo + frac * (hi - lo):.3g}"
        tx = min(max(0, x - 4 * len(value)), width - 8 * len(value))
        _text(foot, value, (tx, 40), 0.42)
    _text(foot, label, (x0, 57), 0.42)
    if note is not None:
        _text(foot, note[0], (x0, 76), 0.42, note[1])
    return foot


def legend(width: int, lines: list[tuple[str, tuple[int, int, int]]]) -> Image:
    """(FOOTER_PX, width, 3) footer with up to three coloured text lines."""
    foot = np.zeros((FOOTER_PX, width, 3), np.uint8)
    for k, (text, colour) in enumerate(lines[:3]):
        _text(foot, text, (8, 20 + 22 * k), 0.45, colour)
    return foot


def pile_height_range(result: PlanResult, cfg: PlannerConfig) -> float:
    """Top of the depth colour scale [m]: the 99.5th percentile of pile heights inside the ROI,
    walls and obstacles (and a band along them) left out, at least 10 mm."""
    work = result.working
    assert work is not None
    u0, v0, u1, v1 = work.roi
    obstacles = obstacle_mask(work, cfg.depth).view(np.uint8)
    band = 2 * math.ceil(cfg.depth.wall_band / work.pitch) + 1
    if obstacles.any():
        obstacles = cv2.dilate(obstacles, np.ones((band, band), np.uint8)).astype(np.uint8)
    roi = (slice(v0, v1), slice(u0, u1))
    pile = work.valid[roi] & (obstacles[roi] == 0) & (work.height[roi] > cfg.depth.empty_height)
    heights = work.height[roi][pile]
    return max(float(np.percentile(heights, 99.5)) if heights.size else 0.0, 0.01)


def _draw_grasps(img: Image, scale: float, result: PlanResult, cfg: PlannerConfig) -> None:
    """Grasps drawn on the scaled panel: finger boxes, closing line and rank number."""
    work = result.working
    assert work is not None
    half_open = cfg.hand.max_opening / 2 / work.pitch * scale
    fw, fl = cfg.hand.finger_width / work.pitch * scale, cfg.hand.finger_length / work.pitch * scale
    for rank, g in reversed(list(enumerate(result.grasps))):
        uw, vw = work.to_working(g.u, g.v)
        u, v = (float(uw) + 0.5) * scale - 0.5, (float(vw) + 0.5) * scale - 0.5
        a = math.atan2(math.sin(g.angle) * work.scale[1], math.cos(g.angle) * work.scale[0])
        colour = _GREEN if rank == 0 else _AMBER
        thick = 2 if rank == 0 else 1
        d = (half_open + fw) * math.cos(a), (half_open + fw) * math.sin(a)
        cv2.line(img, (round(u - d[0]), round(v - d[1])), (round(u + d[0]), round(v + d[1])),
                 colour, thick, cv2.LINE_AA)
        for side in (-1, 1):
            c = (float(u + side * (half_open + fw / 2) * math.cos(a)),
                 float(v + side * (half_open + fw / 2) * math.sin(a)))
            box = np.rint(cv2.boxPoints((c, (fw, fl), math.degrees(a)))).astype(np.int32)
            cv2.polylines(img, [box], True, colour, thick, cv2.LINE_AA)
        cv2.circle(img, (round(u), round(v)), 3, colour, -1, cv2.LINE_AA)
        _text(img, str(rank + 1), (round(u) + 6, round(v) - 6), 0.6, colour, 2)


def panel(result: PlanResult, cfg: PlannerConfig, method: str | None = None) -> Image:
    """(PANEL_PX, W, 3) uint8 BGR picture of a plan: depth + segments, T, E (or G), grasps.

    ``method`` names the grasps panel (default: the planner method of ``result``).
    """
    work = result.working
    if work is None:
        blank = np.zeros((IMAGE_PX, IMAGE_PX, 3), np.uint8)
        return _framed(blank, f"no image: {result.reason}", legend(IMAGE_PX, []))
    top = pile_height_range(result, cfg)
    depth = _colour(work.height, 0.0, top, cv2.COLORMAP_BONE)
    depth[~work.valid] = (0, 0, 128)
    depth_s, scale = _scaled(depth)
    width = depth_s.shape[1]
    segs = depth_s.copy()
    for x1, y1, x2, y2 in (result.segments_2d if result.segments_2d is not None else []):
        p1 = (round((x1 + 0.5) * scale - 0.5), round((y1 + 0.5) * scale - 0.5))
        p2 = (round((x2 + 0.5) * scale - 0.5), round((y2 + 0.5) * scale - 0.5))
        cv2.line(segs, p1, p2, _RED, 1, cv2.LINE_AA)
    if result.segment_flood:
        _text(segs, f"segment cap: kept the {result.n_segments} longest of "
              f"{result.n_segments_found}", (6, IMAGE_PX - 10), 0.55, _RED, 2)
    depth_bar = colour_bar(width, 0.0, top * 1e3, cv2.COLORMAP_BONE,
                           "height above bin floor [mm], pile range", (
                               "red: segments; dark red: no depth; white: walls", _WHITE))
    t = result.writhe_matrix
    t_max = 0.0
    if t is not None and t.shape[0] > 1:
        full = t + t.T
        t_max = max(float(full.max()), 1e-9)
        tm = _colour(full, 0.0, t_max, cv2.COLORMAP_INFERNO)
    else:
        tm = np.zeros((64, 64, 3), np.uint8)
    tm = cv2.resize(tm, (IMAGE_PX, IMAGE_PX), interpolation=cv2.INTER_NEAREST)
    t_bar = colour_bar(IMAGE_PX, 0.0, t_max, cv2.COLORMAP_INFERNO,
                       "T_ij = |Gauss linking integral| (unitless)")
    if result.E is not None:
        emap, e_title = _colour(result.E, 0.0, 1.0, cv2.COLORMAP_JET), "entanglement E"
        e_bar = colour_bar(width, 0.0, 1.0, cv2.COLORMAP_JET, "E: 0 free .. 1 most entangled",
                           None if result.region is None else
                           (f"white outline: search region, the {cfg.select.k_regions} "
                            "lowest-E windows", _WHITE))
    else:
        emap = _colour(result.graspability.best()[0], 0.0, 1.0, cv2.COLORMAP_VIRIDIS) \
            if result.graspability is not None else np.zeros_like(depth)
        e_title = "graspability G"
        e_bar = colour_bar(width, 0.0, 1.0, cv2.COLORMAP_VIRIDIS,
                           "G: 0 no grasp .. 1 best (blurred valid share)")
    emap_s, _ = _scaled(emap)
    if result.region is not None:
        region = cv2.resize(result.region.astype(np.uint8), (width, IMAGE_PX),
                            interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(emap_s, contours, -1, _WHITE, 2)
    grasp = depth_s.copy()
    if result.grasps:
        _draw_grasps(grasp, scale, result, cfg)
    label = f"grasps ({method or result.method})" if result.grasps else f"no grasp: {result.reason}"
    notes = [("1 (green): best grasp; 2.. (amber): next", _GREEN),
             ("boxes: fingers, line: closing direction", _WHITE)]
    if result.fallback or result.tangle_free:
        notes.append((f"note: {'untangled pile, plain G' if result.tangle_free else ''}"
                      f"{'fallback: ' + str(result.fallback) if result.fallback else ''}", _AMBER))
    return np.concatenate([
        _framed(segs, f"depth + {result.n_segments} segments", depth_bar),
        _framed(tm, "writhe matrix T", t_bar),
        _framed(emap_s, e_title, e_bar),
        _framed(grasp, label, legend(width, notes))], axis=1)
