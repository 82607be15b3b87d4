"""Grasp and plan result types, and the grasp pose.

Grasp frame (``cam_T_grasp``): origin at the midpoint between the fingertips at the bottom of
the grasp; z axis = approach direction = camera +z (into the scene, i.e. down for the twin's
top-down camera); x axis = finger closing direction, in the camera x-y plane at the grasp angle;
y = z x x. The angle is measured in the image plane from +u towards +v (clockwise on screen)
and lies in [0, pi): a parallel-jaw grasp at angle a equals the one at a + pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from planner.grasp.depth import WorkingImage
from planner.grasp.entanglement import EntanglementMap
from planner.grasp.graspability import GraspabilityMaps
from planner.grasp.topology import Topology
from planner.types import Intrinsics, Transform

Method = Literal["topology", "graspability"]


@dataclass(frozen=True, slots=True)
class Grasp:
    """One top-down parallel-jaw grasp (after gqcnn's Grasp2D).

    Attributes:
        u, v: grasp centre [px] in the INPUT image.
        angle: closing direction in the image plane [rad], in [0, pi).
        depth: camera z of the fingertips at the bottom of the grasp [m].
        width: opening width of the fingers [m].
        score: ranking score (graspability, or graspability combined with entanglement).
        graspability: graspability G at the centre, in [0, 1].
        entanglement: entanglement E at the centre in [0, 1], or None (not computed).
        height: fingertip height above the bin floor [m].
        cam_T_grasp: (4, 4) grasp pose in the camera frame (see module docstring).
        world_T_grasp: (4, 4) grasp pose in the world, when the frame had ``world_T_cam``.
    """

    u: float
    v: float
    angle: float
    depth: float
    width: float
    score: float
    graspability: float
    entanglement: float | None
    height: float
    cam_T_grasp: Transform = field(repr=False)
    world_T_grasp: Transform | None = field(default=None, repr=False)

    @property
    def center_px(self) -> tuple[float, float]:
        """(u, v) grasp centre [px] in the input image."""
        return (self.u, self.v)

    @property
    def angle_deg(self) -> float:
        """Closing direction in the image plane [deg], in [0, 180)."""
        return math.degrees(self.angle)


@dataclass(frozen=True, slots=True)
class PlanResult:
    """Everything :func:`planner.grasp.plan.plan` computed, for ranking, display and debugging.

    Attributes:
        method: "topology" or "graspability".
        grasps: ranked grasps, best first; empty when there is none (see ``reason``).
        reason: why there is no grasp ("invalid_frame", "bin_empty", "hand_too_large",
            "no_valid_grasp"), else None.
        fallback_used: True when the topology method could not use its K lowest-E regions.
        fallback: "next_regions" (a later batch of windows) or "global" (plain graspability).
        tangle_free: True when the global writhe was below ``w_tangle`` (topology method ranked
            by plain graspability, as the paper prescribes; not a fallback).
        working: the working image and its mapping back to input pixels.
        segments_2d: (n, 4) float32 (x1, y1, x2, y2) segments [working px].
        segments_3d: (n, 2, 3) float64 lifted segments in the writhe's units: metres with
            z = -height_gain * height (metric pipeline), or detector px and grey levels (the
            authors' pipeline; ``planner.grasp.segments.Segments``).
        writhe_matrix: (n, n) upper-triangular unsigned writhe matrix T.
        topology: global topology coordinates (w, d, center, center mask).
        entanglement: windows, W_s, D_s, C_s, E_s and the upsampled E.
        graspability: per-orientation valid / G / fingertip-height maps.
        region: (h, w) bool search region of the topology method, or None.
        segment_flood: more segments than ``max_segments`` (parts with many edges).
        n_segments_found: segments found before the ``max_segments`` cap.
        timings_ms: wall time of each stage [ms].
    """

    method: Method
    grasps: list[Grasp]
    reason: str | None = None
    fallback_used: bool = False
    fallback: Literal["next_regions", "global"] | None = None
    tangle_free: bool = False
    working: WorkingImage | None = None
    segments_2d: npt.NDArray[np.float32] | None = None
    segments_3d: npt.NDArray[np.float64] | None = None
    writhe_matrix: npt.NDArray[np.float64] | None = None
    topology: Topology | None = None
    entanglement: EntanglementMap | None = None
    graspability: GraspabilityMaps | None = None
    region: npt.NDArray[np.bool_] | None = None
    segment_flood: bool = False
    n_segments_found: int = 0
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def writhe(self) -> float | None:
        """Global writhe w, or None when the topology was not computed."""
        return None if self.topology is None else self.topology.writhe

    @property
    def density(self) -> float | None:
        """Global density d, or None when the topology was not computed."""
        return None if self.topology is None else self.topology.density

    @property
    def n_segments(self) -> int:
        """Number of detected segments (0 when not computed)."""
        return 0 if self.segments_2d is None else int(self.segments_2d.shape[0])

    @property
    def E(self) -> npt.NDArray[np.float32] | None:  # noqa: N802 (paper notation)
        """(h, w) entanglement map on the working image, or None."""
        return None if self.entanglement is None else self.entanglement.E

    def segments_input_px(self) -> npt.NDArray[np.float64]:
        """(n, 4) segments mapped to input image pixels."""
        if self.segments_2d is None or self.working is None:
            return np.zeros((0, 4))
        u1, v1 = self.working.to_input(self.segments_2d[:, 0], self.segments_2d[:, 1])
        u2, v2 = self.working.to_input(self.segments_2d[:, 2], self.segments_2d[:, 3])
        return np.stack([u1, v1, u2, v2], axis=1)


def grasp_pose(intr: Intrinsics, u: float, v: float, angle: float,
               depth: float) -> npt.NDArray[np.float64]:
    """(4, 4) cam_T_grasp of a grasp at input pixel (u, v), image angle [rad], fingertip z [m]."""
    x = np.array([math.cos(angle) / intr.fx, math.sin(angle) / intr.fy, 0.0])
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, np.cross(z, x), z
    pose[:3, 3] = intr.backproject(u, v, depth)
    return pose


def make_grasp(work: WorkingImage, row: int, col: int, angle_work: float, tip_height: float,
               width: float, score: float, graspability: float, entanglement: float | None,
               world_T_cam: npt.NDArray[np.float64] | None) -> Grasp:
    """Build a grasp from a working-image candidate (row, col, angle [rad], tip height [m])."""
    u, v = work.to_input(col, row)
    sx, sy = work.scale
    angle = math.atan2(math.sin(angle_work) / sy, math.cos(angle_work) / sx) % math.pi
    if angle > math.pi - 1e-9:  # -0 and -1e-17 wrap to pi
        angle = 0.0
    tip_height = round(tip_height, 6)  # levels are 0.5 mm apart; drop float32 noise
    depth = work.floor_depth - tip_height
    pose = grasp_pose(work.intrinsics, float(u), float(v), angle, depth)
    return Grasp(u=float(u), v=float(v), angle=angle, depth=depth, width=width, score=score,
                 graspability=graspability, entanglement=entanglement, height=tip_height,
                 cam_T_grasp=pose,
                 world_T_grasp=None if world_T_cam is None else world_T_cam @ pose)
