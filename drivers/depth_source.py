"""What the real driver expects of a depth camera, and the camera error type."""

from __future__ import annotations

from typing import Protocol

from drivers.errors import DriverError
from planner.types import DepthFrame, Intrinsics


class CameraError(DriverError):
    """No usable depth frame (missing, stale, malformed, or without intrinsics)."""


class DepthSource(Protocol):
    """A depth camera the driver owns: opened on connect (with the bridge), closed after.

    ``open`` receives the driver's ``drivers.nextage.rosbridge.RosbridgeClient`` (None-safe for
    sources that do not need it, such as ``drivers.file_camera.FileCamera``).
    """

    intrinsics: Intrinsics | None

    def open(self, client: object | None) -> None:
        """Start (subscribe, open files); raise DriverError if impossible."""

    def close(self) -> None:
        """Stop (idempotent)."""

    def capture(self) -> DepthFrame:
        """One fresh frame: float32 metres, 0 = invalid, owns its array, stamped."""
