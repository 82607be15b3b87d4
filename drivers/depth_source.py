"""What the real driver expects of a depth camera, and the camera error type."""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np
import numpy.typing as npt

from drivers.errors import DriverError
from planner.types import DepthFrame, Intrinsics, Transform


class CameraError(DriverError):
    """No usable depth frame (missing, stale, malformed, or without intrinsics)."""


class DepthSource(Protocol):
    """A depth camera the driver owns: opened on connect (with the bridge), closed after.

    ``open`` receives the driver's ``drivers.nextage.rosbridge.RosbridgeClient`` (None-safe for
    sources that do not need it, such as ``drivers.file_camera.FileCamera``).
    """

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The camera's intrinsics (None until known)."""

    def open(self, client: object | None) -> None:
        """Start (subscribe, open files); raise DriverError if impossible."""

    def close(self) -> None:
        """Stop (idempotent)."""

    def capture(self) -> DepthFrame:
        """One fresh frame: float32 metres, 0 = invalid, owns its array, stamped."""


def project_roi(world_points: npt.ArrayLike, world_T_cam: Transform, intrinsics: Intrinsics,
                margin_px: int = 4) -> tuple[int, int, int, int] | None:
    """Pixel box (u0, v0, u1, v1), half-open, around world points seen by a camera.

    Args:
        world_points: (N, 3) points in the world [m] (e.g. the bin's inner corners at floor
            and rim height).
        world_T_cam: (4, 4) OpenCV camera pose in the world [m].
        intrinsics: the camera's intrinsics [px].
        margin_px: the box grows this much on each side [px].

    Returns:
        The box clipped to the image, or None if a point is behind the camera or the box is
        empty in the image.
    """
    pts = np.asarray(world_points, dtype=np.float64).reshape(-1, 3)
    cam_T_world = np.linalg.inv(np.asarray(world_T_cam, dtype=np.float64))
    cam = pts @ cam_T_world[:3, :3].T + cam_T_world[:3, 3]
    if np.any(cam[:, 2] <= 1e-6):
        return None
    k = intrinsics
    u = k.fx * cam[:, 0] / cam[:, 2] + k.cx
    v = k.fy * cam[:, 1] / cam[:, 2] + k.cy
    u0 = max(int(np.floor(u.min())) - margin_px, 0)
    v0 = max(int(np.floor(v.min())) - margin_px, 0)
    u1 = min(int(np.ceil(u.max())) + 1 + margin_px, k.width)
    v1 = min(int(np.ceil(v.max())) + 1 + margin_px, k.height)
    return (u0, v0, u1, v1) if u1 > u0 and v1 > v0 else None


class WrappedSource:
    """A DepthSource that passes ``intrinsics``, ``open`` and ``close`` to the one it wraps;
    subclasses change what ``capture`` returns.

    Args:
        source: the wrapped depth source.
    """

    def __init__(self, source: DepthSource) -> None:
        self.source = source

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The wrapped source's intrinsics."""
        return self.source.intrinsics

    def open(self, client: object | None) -> None:
        """Open the wrapped source."""
        self.source.open(client)

    def close(self) -> None:
        """Close the wrapped source."""
        self.source.close()

    def capture(self) -> DepthFrame:
        """The wrapped source's frame."""
        return self.source.capture()


class WithBinRoi(WrappedSource):
    """A DepthSource whose frames always carry the bin ROI, from the cell's bin corners.

    A camera topic sends full frames without a ROI; planned that way, the floor around the
    bin sets the floor estimate and a full bin reads as empty. Frames that already have a ROI
    (a replayed file with its sidecar) keep it.

    Args:
        source: the wrapped depth source.
        bin_corners: (N, 3) world points of the bin's interior [m].
    """

    def __init__(self, source: DepthSource, bin_corners: npt.ArrayLike) -> None:
        super().__init__(source)
        self.bin_corners = np.asarray(bin_corners, dtype=np.float64)

    def capture(self) -> DepthFrame:
        """A frame of the wrapped source, with the projected bin ROI when it had none."""
        frame = self.source.capture()
        if frame.roi is not None:
            return frame
        if frame.world_T_cam is None or frame.intrinsics is None:
            raise CameraError("a frame without a bin ROI needs the camera pose and intrinsics "
                              "to find the bin (hand-eye calibration)")
        roi = project_roi(self.bin_corners, frame.world_T_cam, frame.intrinsics)
        if roi is None:
            raise CameraError("the bin is not in the camera's image (check the hand-eye "
                              "calibration)")
        return dataclasses.replace(frame, roi=roi)
