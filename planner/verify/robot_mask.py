"""Project the robot's collision primitives into a depth image: a boolean robot mask.

Link poses come from the planner's pure-numpy forward kinematics; each primitive is sampled
on its surface, projected with the pinhole model and filled as the convex hull of its
projection (the image of a convex body is convex), then the mask is dilated by a margin.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from planner.motion.kinematics import WORLD_T_WAIST, joint_frames
from planner.nextage import JOINT_BY_NAME, JOINT_NAMES
from planner.types import Intrinsics, Transform
from planner.verify.robot_geometry import (
    FINGER_HALF_OPEN_MAX,
    ROBOT_PRIMITIVES,
    Primitive,
)

FloatArray = npt.NDArray[np.float64]
_N_RING = 24  # points per circle when sampling round primitives


def _rot_z(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def link_poses(q: npt.ArrayLike) -> dict[str, Transform]:
    """World poses of every robot link.

    Args:
        q: (15,) joint positions [rad] in ``planner.nextage.JOINT_NAMES`` order
            (CHEST, HEAD0, HEAD1, LARM0..5, RARM0..5).

    Returns:
        link name -> (4, 4) world_T_link [m] (``WAIST``, ``CHEST_JOINT0_Link``, head and arm
        links).
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (len(JOINT_NAMES),):
        raise ValueError(f"q must have shape ({len(JOINT_NAMES)},), got {q.shape}")
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    out: dict[str, Transform] = {"WAIST": np.array(WORLD_T_WAIST)}
    for arm, side in (("larm", "LARM"), ("rarm", "RARM")):
        names = ["CHEST_JOINT0"] + [f"{side}_JOINT{i}" for i in range(6)]
        rot, pos = joint_frames(arm, q[[idx[n] for n in names]])  # type: ignore[arg-type]
        for k, name in enumerate(names):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rot[0, k], pos[0, k]
            out[f"{name}_Link"] = WORLD_T_WAIST @ pose
    head0 = np.eye(4)
    head0[:3, 3] = JOINT_BY_NAME["HEAD_JOINT0"].pos
    head0[:3, :3] = _rot_z(q[idx["HEAD_JOINT0"]])
    out["HEAD_JOINT0_Link"] = out["CHEST_JOINT0_Link"] @ head0
    head1 = np.eye(4)
    head1[:3, :3] = _rot_y(q[idx["HEAD_JOINT1"]])
    out["HEAD_JOINT1_Link"] = out["HEAD_JOINT0_Link"] @ head1
    return out


def _circle(n: int) -> FloatArray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


_UNIT_SPHERE = np.concatenate([
    np.c_[np.cos(el) * _circle(_N_RING), np.full(_N_RING, np.sin(el))]
    for el in np.deg2rad(np.arange(-90, 91, 15))
])  # (13 * 24, 3) points on the unit sphere


def primitive_points(p: Primitive, finger_half_open: float = FINGER_HALF_OPEN_MAX
                     ) -> FloatArray:
    """Surface sample of a primitive in its link frame.

    Args:
        p: the primitive.
        finger_half_open: largest finger half-opening [m] along ``p.slide``; a finger is
            swept from closed to this opening, so the hull covers it in between.

    Returns:
        (K, 3) points [m] whose convex hull approximates the primitive.
    """
    rot = np.array(p.rot)
    a, b, c = p.size
    if p.kind == "box":
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = signs * np.array([a, b, c])
    elif p.kind == "cylinder":
        ring = np.c_[a * _circle(_N_RING), np.zeros(_N_RING)]
        local = np.concatenate([ring + [0, 0, -b], ring + [0, 0, b]])
    else:  # capsule: two spheres at the segment ends
        local = np.concatenate([a * _UNIT_SPHERE + [0, 0, -b], a * _UNIT_SPHERE + [0, 0, b]])
    pts: FloatArray = local @ rot.T + np.array(p.pos)
    if any(p.slide):  # a finger: sweep it from closed (0) to ``finger_half_open``
        pts = np.concatenate([pts, pts + finger_half_open * np.array(p.slide)])
    return pts


def project_robot_mask(q: npt.ArrayLike, world_T_cam: Transform, intr: Intrinsics,
                       shape: tuple[int, int], margin_px: int = 6,
                       finger_half_open: float = FINGER_HALF_OPEN_MAX) -> npt.NDArray[np.bool_]:
    """Pixels the robot may cover in an image.

    Args:
        q: (15,) joint positions [rad] in ``JOINT_NAMES`` order.
        world_T_cam: (4, 4) pose of the OpenCV camera frame in the world [m].
        intr: pinhole intrinsics of the image [px].
        shape: (H, W) of the mask [px].
        margin_px: dilation radius [px] added around the projected silhouette.
        finger_half_open: largest finger half-opening [m] (default: the full range).

    Returns:
        (H, W) bool, True where a robot primitive (plus margin) projects.
    """
    h, w = shape
    mask = np.zeros((h, w), np.uint8)
    cam_T_world = np.linalg.inv(np.asarray(world_T_cam, dtype=np.float64))
    poses = link_poses(q)
    for p in ROBOT_PRIMITIVES:
        pts = primitive_points(p, finger_half_open)
        world = pts @ poses[p.link][:3, :3].T + poses[p.link][:3, 3]
        cam = world @ cam_T_world[:3, :3].T + cam_T_world[:3, 3]
        cam = cam[cam[:, 2] > 1e-3]  # in front of the camera
        if len(cam) < 3:
            continue
        u = intr.fx * cam[:, 0] / cam[:, 2] + intr.cx
        v = intr.fy * cam[:, 1] / cam[:, 2] + intr.cy
        uv = np.clip(np.stack([u, v], axis=1), -4 * max(h, w), 4 * max(h, w))
        hull = cv2.convexHull(np.round(uv).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 1)
    if margin_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1, 2 * margin_px + 1))
        return np.asarray(cv2.dilate(mask, k)).astype(bool)
    return mask.astype(bool)
