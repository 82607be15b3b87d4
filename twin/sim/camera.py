"""The simulated top-down depth camera: MuJoCo depth render -> sensor-like DepthFrame.

This is the one place where MuJoCo's camera convention (x right, y up, looking along -z) is
converted to the OpenCV convention (x right, y down, looking along +z) used downstream, and
where MuJoCo's far-plane background is converted to the sensor convention 0 = invalid.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from planner.types import DepthFrame, Intrinsics, Transform
from twin.errors import CameraConfigError
from twin.sim.noise import DepthNoiseConfig, apply_depth_noise
from twin.sim.world import TwinWorld

_CV_FROM_MJ = np.diag([1.0, -1.0, -1.0])  # flips y and z: MuJoCo RUB camera -> OpenCV RDF
FULL_RESOLUTION = (2064, 1544)  # PhoXi M
DEFAULT_RESOLUTION = (1032, 772)  # PhoXi M binned mode


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraConfig:
    """Depth camera settings.

    Attributes:
        name: MJCF camera name.
        width, height: render size [px]; at most the model's offscreen framebuffer.
        noise: sensor noise model, or None for perfect depth.
        noise_seed: seed of the noise generator.
    """

    name: str = "topdown"
    width: int = DEFAULT_RESOLUTION[0]
    height: int = DEFAULT_RESOLUTION[1]
    noise: DepthNoiseConfig | None = None
    noise_seed: int = 0


def fovy_intrinsics(fovy_deg: float, width: int, height: int) -> Intrinsics:
    """Square-pixel intrinsics of a MuJoCo camera with vertical field of view ``fovy_deg``."""
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2)
    return Intrinsics(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, width=width,
                      height=height)


class SimDepthCamera:
    """Renders metric depth from the cell's top-down camera."""

    def __init__(self, world: TwinWorld, cfg: CameraConfig = CameraConfig()) -> None:
        m = world.model
        names = [m.camera(i).name for i in range(m.ncam)]
        if cfg.name not in names:
            raise CameraConfigError(f"unknown camera {cfg.name!r}; valid: {', '.join(names)}")
        max_w, max_h = int(m.vis.global_.offwidth), int(m.vis.global_.offheight)
        if not (0 < cfg.width <= max_w and 0 < cfg.height <= max_h):
            raise CameraConfigError(
                f"camera resolution {cfg.width}x{cfg.height} is outside the offscreen framebuffer; "
                f"valid: 1..{max_w} x 1..{max_h} (full PhoXi M {FULL_RESOLUTION[0]}x"
                f"{FULL_RESOLUTION[1]}, default {DEFAULT_RESOLUTION[0]}x{DEFAULT_RESOLUTION[1]})")
        self.world = world
        self.cfg = cfg
        self.camera_id = m.camera(cfg.name).id
        self.intrinsics = fovy_intrinsics(float(m.cam_fovy[self.camera_id]), cfg.width, cfg.height)
        self.far = float(m.vis.map.zfar * m.stat.extent)
        self._renderer: mujoco.Renderer | None = None
        self._rng = np.random.default_rng(cfg.noise_seed)
        self._frame_id = 0

    @property
    def world_T_cam(self) -> Transform:
        """(4, 4) pose of the OpenCV camera frame in the world [m]."""
        d = self.world.data
        mujoco.mj_kinematics(self.world.model, d)
        pose = np.eye(4)
        pose[:3, :3] = d.cam_xmat[self.camera_id].reshape(3, 3) @ _CV_FROM_MJ
        pose[:3, 3] = d.cam_xpos[self.camera_id]
        return pose

    def bin_roi(self) -> tuple[int, int, int, int]:
        """Pixel box (u0, v0, u1, v1), half-open, around the bin opening at its rim."""
        b = self.world.layout.bin
        corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * np.array(b.inner_half)
        pts = np.c_[corners + np.array(b.center_xy), np.full(4, b.rim_z), np.ones(4)]
        cam = (np.linalg.inv(self.world_T_cam) @ pts.T)[:3]
        k = self.intrinsics
        u = k.fx * cam[0] / cam[2] + k.cx
        v = k.fy * cam[1] / cam[2] + k.cy
        u0, v0 = max(int(np.floor(u.min())), 0), max(int(np.floor(v.min())), 0)
        u1, v1 = min(int(np.ceil(u.max())) + 1, k.width), min(int(np.ceil(v.max())) + 1, k.height)
        return u0, v0, u1, v1

    def render_depth(self):  # -> (H, W) float32
        """Raw metric planar depth [m], far-plane background kept (MuJoCo convention)."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.world.model, height=self.cfg.height,
                                             width=self.cfg.width)
            self._renderer.enable_depth_rendering()
        self._renderer.update_scene(self.world.data, camera=self.camera_id)
        return self._renderer.render()

    def capture(self) -> DepthFrame:
        """One sensor-like frame: float32 metres, 0 = invalid, stamped with sim time."""
        depth = np.array(self.render_depth(), dtype=np.float32)  # owns its memory
        depth[~np.isfinite(depth) | (depth >= 0.999 * self.far) | (depth <= 0)] = 0.0
        if self.cfg.noise is not None:
            depth = apply_depth_noise(depth, self._rng, self.cfg.noise)
        self._frame_id += 1
        return DepthFrame(depth=depth, intrinsics=self.intrinsics, world_T_cam=self.world_T_cam,
                          stamp=float(self.world.data.time), frame_id=self._frame_id,
                          roi=self.bin_roi())

    def close(self) -> None:
        """Release the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> SimDepthCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
