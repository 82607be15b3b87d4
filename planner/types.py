"""Value types shared across the planner, the drivers and the twin.

Conventions: SI units (m, rad, s), camera frame = OpenCV (x right, y down, z forward),
transforms named ``a_T_b`` (pose of frame b in frame a, 4x4 homogeneous).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

DepthImage = npt.NDArray[np.float32]  # (H, W) metres along the optical axis, 0 = invalid
Transform = npt.NDArray[np.float64]  # (4, 4) homogeneous, metres
JointVector = npt.NDArray[np.float64]  # (dof,) rad

JointGroup = Literal["torso", "head", "larm", "rarm"]


@dataclass(frozen=True, slots=True)
class Intrinsics:
    """Pinhole intrinsics in pixel index coordinates (pixel (0, 0) centre is at 0.0, 0.0).

    Attributes:
        fx, fy: focal lengths [px].
        cx, cy: principal point [px], index coordinates.
        width, height: image size [px].
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in vals) or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics must be finite with fx, fy > 0, got {vals}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")

    @property
    def matrix(self) -> npt.NDArray[np.float64]:
        """(3, 3) camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, sx: float, sy: float) -> Intrinsics:
        """Intrinsics of the same camera after resizing the image by (sx, sy)."""
        return Intrinsics(
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            width=round(self.width * sx),
            height=round(self.height * sy),
        )

    def backproject(
        self, u: npt.ArrayLike, v: npt.ArrayLike, z: npt.ArrayLike
    ) -> npt.NDArray[np.float64]:
        """Pixels (u, v) [px] at depth z [m] -> (..., 3) points [m] in the camera frame."""
        u, v, z = (np.asarray(a, dtype=np.float64) for a in (u, v, z))
        return np.stack([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z], axis=-1)


@dataclass(frozen=True, slots=True)
class DepthFrame:
    """One depth capture, as a real sensor SDK delivers it.

    Attributes:
        depth: (H, W) float32 depth [m] along the optical axis; 0 marks invalid pixels.
        intrinsics: camera intrinsics, or None for images without calibration (plain PNGs).
        world_T_cam: (4, 4) pose of the OpenCV camera frame in the world [m], or None.
        stamp: capture time [s] (monotonic clock of the producer).
        frame_id: increasing capture counter, for stale-frame checks.
        roi: optional bin region of interest (u0, v0, u1, v1) [px], half-open.
    """

    depth: DepthImage
    intrinsics: Intrinsics | None = None
    world_T_cam: Transform | None = None
    stamp: float = 0.0
    frame_id: int = 0
    roi: tuple[int, int, int, int] | None = None


@dataclass(frozen=True, slots=True)
class JointTrajectory:
    """A sampled joint trajectory for one controller group.

    Attributes:
        group: controller group name (hrpsys vocabulary).
        joint_names: names of the group's joints, in column order of ``q``.
        t: (N,) time from start [s], t[0] == 0, strictly increasing.
        q: (N, dof) joint positions [rad].
    """

    group: JointGroup
    joint_names: tuple[str, ...]
    t: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    qd: npt.NDArray[np.float64] | None = field(default=None)  # (N, dof) rad/s, optional

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        q = np.asarray(self.q, dtype=np.float64)
        if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.shape[0] or t.shape[0] < 1:
            raise ValueError(f"trajectory shapes t{t.shape} q{q.shape} do not match")
        if q.shape[1] != len(self.joint_names):
            raise ValueError(f"{q.shape[1]} columns for {len(self.joint_names)} joint names")
        if abs(t[0]) > 1e-9 or np.any(np.diff(t) <= 0):
            raise ValueError("trajectory time must start at 0 and increase strictly")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
            raise ValueError("trajectory contains NaN or inf")

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self.t[-1])
