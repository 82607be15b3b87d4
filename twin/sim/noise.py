"""A seeded structured-light depth noise model (docs/cell.md §4.3): what a PhoXi-like sensor does.

Axial noise grows with z^2 (triangulation), pixels next to depth jumps drop out (projector
shadow and edge effects), and random small holes appear. Invalid pixels become 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from planner.types import DepthImage


@dataclass(frozen=True, slots=True, kw_only=True)
class DepthNoiseConfig:
    """Noise parameters.

    Attributes:
        sigma_at_1m: axial noise standard deviation [m] at 1 m (scales with z^2).
        edge_jump: depth step [m] that counts as an edge.
        edge_dropout: probability of dropping a pixel within 1-2 px of an edge.
        hole_density: expected hole centres per pixel.
        hole_radius_px: maximum hole radius [px].
    """

    sigma_at_1m: float = 0.0004
    edge_jump: float = 0.005
    edge_dropout: float = 0.2
    hole_density: float = 2e-4
    hole_radius_px: int = 3

    def __post_init__(self) -> None:
        if self.sigma_at_1m < 0 or self.edge_jump <= 0 or not 0 <= self.edge_dropout <= 1:
            raise ValueError("noise: sigma >= 0, edge_jump > 0, 0 <= edge_dropout <= 1")
        if self.hole_density < 0 or self.hole_radius_px < 1:
            raise ValueError("noise: hole_density >= 0, hole_radius_px >= 1")


def apply_depth_noise(depth: DepthImage, rng: np.random.Generator,
                      cfg: DepthNoiseConfig = DepthNoiseConfig()) -> DepthImage:
    """Return a noisy copy of ``depth`` (H, W) float32 [m], 0 = invalid stays invalid."""
    z = depth.astype(np.float32, copy=True)
    valid = z > 0
    z += (rng.standard_normal(z.shape).astype(np.float32)
          * np.float32(cfg.sigma_at_1m) * z * z)  # fmt: skip
    # Edges: a jump to a neighbour larger than edge_jump, widened by one pixel.
    gx = np.abs(cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=1))
    gy = np.abs(cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=1))
    edge = ((gx > cfg.edge_jump) | (gy > cfg.edge_jump)).astype(np.uint8)
    edge = cv2.dilate(edge, np.ones((3, 3), np.uint8)).astype(bool)
    drop = edge & (rng.random(z.shape) < cfg.edge_dropout)
    holes = np.zeros(z.shape, np.uint8)
    n_holes = rng.poisson(cfg.hole_density * z.size)
    for v, u, r in zip(rng.integers(0, z.shape[0], n_holes), rng.integers(0, z.shape[1], n_holes),
                       rng.integers(1, cfg.hole_radius_px + 1, n_holes), strict=True):
        cv2.circle(holes, (int(u), int(v)), int(r), 1, -1)
    z[drop | holes.astype(bool) | ~valid] = 0.0
    return z
