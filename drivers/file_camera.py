"""Depth frames replayed from a folder, so the planner (and a dry run) can use captured data.

Reads what ``twin pile`` writes (``<stem>.npy`` metres + ``<stem>.json`` sidecar with the
intrinsics, ROI and ``world_T_cam``; the ``<stem>_mm.png`` copy is skipped) and any depth
files ``planner.io`` reads (.npy metres, 16-bit .png millimetres, each with an optional
sidecar). A hand-eye calibration, if given, overrides the sidecar pose.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from drivers.depth_source import CameraError
from planner.errors import InvalidDepthError
from planner.io import depth_files, load_depth
from planner.types import DepthFrame, Intrinsics, Transform

log = logging.getLogger(__name__)


def replay_files(folder: Path) -> list[Path]:
    """Depth files of ``folder`` in name order, without the ``_mm.png`` twin of a ``.npy``."""
    files = depth_files([folder])
    stems = {f.stem for f in files if f.suffix == ".npy"}
    return [f for f in files
            if not (f.suffix == ".png" and f.stem.endswith("_mm") and f.stem[:-3] in stems)]


class FileCamera:
    """A DepthSource over the depth files of a folder, one file per ``capture()``."""

    def __init__(self, folder: str | Path, *, world_T_cam: Transform | None = None,
                 loop: bool = False) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"no camera folder {self.folder}")
        self.files = replay_files(self.folder)
        if not self.files:
            raise FileNotFoundError(f"no depth files (.npy, .png) in {self.folder}")
        self.world_T_cam = None if world_T_cam is None else np.array(world_T_cam, float)
        self.loop = loop
        self.intrinsics: Intrinsics | None = None
        self._next = 0
        self._frame_id = 0

    def open(self, client: object | None = None) -> None:
        """Read the first file's intrinsics (the bridge is not needed)."""
        self.intrinsics = self._load(self.files[0]).intrinsics
        self._next = 0

    def close(self) -> None:
        """Nothing to release."""

    def _load(self, path: Path) -> DepthFrame:
        try:
            frame = load_depth(path).frame
        except InvalidDepthError as e:
            raise CameraError(f"unusable depth file {path}: {e}") from e
        if frame.intrinsics is None:
            raise CameraError(f"{path} has no intrinsics: add a sidecar {path.stem}.json with "
                              f"fx, fy, cx, cy [px]")
        return frame

    def capture(self) -> DepthFrame:
        """The next file as a frame [m], 0 = invalid, stamped with the monotonic clock."""
        if self._next >= len(self.files):
            if not self.loop:
                raise CameraError(f"all {len(self.files)} frames of {self.folder} replayed")
            self._next = 0
        path = self.files[self._next]
        self._next += 1
        frame = self._load(path)
        depth = np.array(frame.depth, dtype=np.float32)  # owns its memory
        depth[~np.isfinite(depth) | (depth < 0)] = 0.0
        pose = self.world_T_cam if self.world_T_cam is not None else frame.world_T_cam
        if pose is None:
            log.warning("%s: no world_T_cam (sidecar or --handeye); grasps get no world pose",
                        path)
        self._frame_id += 1
        self.intrinsics = frame.intrinsics
        log.info("camera: replaying %s", path.name)
        return DepthFrame(depth=depth, intrinsics=frame.intrinsics,
                          world_T_cam=None if pose is None else pose.copy(),
                          stamp=time.monotonic(), frame_id=self._frame_id, roi=frame.roi)
