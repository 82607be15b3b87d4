"""Rerun archetypes for what the recordings show: MuJoCo primitive geoms and score-map images."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr
from scipy.spatial.transform import Rotation

from planner.grasp.grasps import PlanResult


def colormap(values: npt.NDArray[np.floating], alpha: float) -> npt.NDArray[np.uint8]:
    """(h, w) values in [0, 1] -> (h, w, 4) RGBA turbo colours, transparent where 0."""
    v = np.clip(np.nan_to_num(values), 0.0, 1.0)
    rgb = cv2.applyColorMap((v * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    a = np.where(v > 0, int(alpha * 255), 0).astype(np.uint8)
    return np.dstack([rgb, a])


def to_input_image(plan: PlanResult, work_map: npt.NDArray[np.floating],
                    shape: tuple[int, int]) -> npt.NDArray[np.float32]:
    """Paste a working-image map back into an input-sized (H, W) image (0 outside the crop)."""
    out = np.zeros(shape, np.float32)
    w = plan.working
    if w is None or work_map is None:
        return out
    h, wd = work_map.shape
    crop_w, crop_h = round(wd / w.scale[0]), round(h / w.scale[1])
    u0, v0 = w.origin_px
    u1, v1 = min(u0 + crop_w, shape[1]), min(v0 + crop_h, shape[0])
    resized = cv2.resize(work_map.astype(np.float32), (crop_w, crop_h),
                         interpolation=cv2.INTER_LINEAR)
    out[v0:v1, u0:u1] = resized[: v1 - v0, : u1 - u0]
    return out


def geom_archetype(m: mujoco.MjModel, geoms: list[int]) -> list[rr.AsComponents]:
    """Rerun shapes for MuJoCo primitive geoms, in their body frame."""
    boxes, caps, cyls = [], [], []
    for g in geoms:
        pos, quat = m.geom_pos[g], m.geom_quat[g]
        xyzw = [quat[1], quat[2], quat[3], quat[0]]
        rgba = (np.clip(m.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        kind = m.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append((m.geom_size[g], pos, xyzw, rgba))
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            caps.append((2 * m.geom_size[g, 1], m.geom_size[g, 0], pos, xyzw, rgba))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            cyls.append((2 * m.geom_size[g, 1], m.geom_size[g, 0], pos, xyzw, rgba))
    out: list[rr.AsComponents] = []
    if boxes:
        hs, c, q, col = zip(*boxes, strict=True)
        out.append(rr.Boxes3D(half_sizes=hs, centers=c, quaternions=q, colors=col,
                              fill_mode="solid"))
    if caps:
        ln, r, c, q, col = zip(*caps, strict=True)
        # rerun capsules run along +z from the translation; MuJoCo's are centred on pos.
        starts = [np.asarray(p) - rotation_xyzw(qq)[:, 2] * length / 2
                  for p, length, qq in zip(c, ln, q, strict=True)]
        out.append(rr.Capsules3D(lengths=ln, radii=r, translations=starts, quaternions=q,
                                 colors=col))
    if cyls:
        ln, r, c, q, col = zip(*cyls, strict=True)
        out.append(rr.Cylinders3D(lengths=ln, radii=r, centers=c, quaternions=q, colors=col,
                                  fill_mode="solid"))
    return out


def rotation_xyzw(xyzw: tuple[float, float, float, float]) -> npt.NDArray[np.float64]:
    """(3, 3) rotation matrix of a scalar-last unit quaternion."""
    return Rotation.from_quat(xyzw).as_matrix()
