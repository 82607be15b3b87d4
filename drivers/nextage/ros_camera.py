"""A ROS depth camera over rosbridge: ``sensor_msgs/Image`` + ``sensor_msgs/CameraInfo``.

Encodings: ``32FC1`` (metres) and ``16UC1``/``mono16`` (millimetres), either byte order;
rosbridge (ROS 1) sends ``uint8[] data`` as a base64 string. Intrinsics come from the
camera_info ``K`` (rectified images are assumed: a non-zero distortion is logged). Frames are
converted to the planner convention (float32 metres, 0 = invalid) and refused when stale: a
capture waits for a frame received after the call with a header stamp newer than the last
frame returned, so a frame taken while the arm was still moving, or a repeated frame, is
never planned on. ``DepthFrame.stamp`` is the local monotonic receive time (the clock of the
joint states); the header stamp (robot PC clock) is only used to spot repeated frames.

A frozen camera (new header stamps, the same pixels bit for bit) is refused too: a depth
sensor's noise never repeats a whole image exactly, so a frame whose pixels equal those of the
frame received just before it is a driver replaying a stale image (issue 23.2).
"""

from __future__ import annotations

import base64
import binascii
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.depth_source import CameraError
from drivers.nextage import ros_msgs as rm
from drivers.nextage.rosbridge import RosbridgeClient
from planner.types import DepthFrame, Intrinsics, Transform

log = logging.getLogger(__name__)
IMAGE_TYPE = "sensor_msgs/Image"
INFO_TYPE = "sensor_msgs/CameraInfo"
_DTYPES = {"32FC1": ("f4", 1.0), "16UC1": ("u2", 1e-3), "mono16": ("u2", 1e-3)}


@dataclass(frozen=True, slots=True, kw_only=True)
class RosCameraConfig:
    """Topics and deadlines.

    Attributes:
        image_topic: depth image topic.
        info_topic: camera_info topic; default: ``camera_info`` next to the image topic.
        frame_timeout: longest wait for a fresh frame [s].
        throttle: rosbridge throttle_rate [ms] (0 = every frame).
    """

    image_topic: str = "/camera/depth/image"
    info_topic: str | None = None
    frame_timeout: float = 3.0
    throttle: int = 0

    @property
    def camera_info(self) -> str:
        """The camera_info topic in use."""
        return self.info_topic or self.image_topic.rsplit("/", 1)[0] + "/camera_info"


def decode_depth(msg: dict[str, Any]) -> tuple[npt.NDArray[np.float32], float]:
    """sensor_msgs/Image -> ((H, W) float32 metres with 0 = invalid, header stamp [s])."""
    stamp = rm.parse_time(rm.as_dict(msg.get("header"), "header").get("stamp"))
    h, w, step = (rm.as_int(msg.get(k), k) for k in ("height", "width", "step"))
    enc = rm.as_str(msg.get("encoding"), "encoding")
    if enc not in _DTYPES:
        raise ValueError(f"depth encoding {enc!r} not supported; valid: {', '.join(_DTYPES)}")
    kind, scale = _DTYPES[enc]
    big = msg.get("is_bigendian", 0)
    dtype = np.dtype((">" if big else "<") + kind)
    try:
        data = base64.b64decode(rm.as_str(msg.get("data"), "data"), validate=True)
    except binascii.Error as e:
        raise ValueError(f"image data is not base64: {e}") from e
    if h <= 0 or w <= 0 or step < w * dtype.itemsize or len(data) != h * step:
        raise ValueError(f"image {w}x{h} step {step} does not match {len(data)} data bytes")
    rows = np.frombuffer(data, np.uint8).reshape(h, step)[:, : w * dtype.itemsize]
    depth = rows.copy().view(dtype).reshape(h, w).astype(np.float32) * np.float32(scale)
    depth[~np.isfinite(depth) | (depth <= 0)] = 0.0
    return depth, stamp


def encode_depth(depth: npt.NDArray[np.floating], encoding: str, hdr: dict[str, Any]
                 ) -> dict[str, Any]:
    """(H, W) depth [m] -> sensor_msgs/Image as rosbridge sends it (little-endian, base64)."""
    kind, scale = _DTYPES[encoding]
    raw = np.asarray(depth, dtype=np.float64) / scale
    data = (np.round(raw) if kind == "u2" else raw).astype("<" + kind).tobytes()
    h, w = depth.shape
    return {"header": hdr, "height": h, "width": w, "encoding": encoding, "is_bigendian": 0,
            "step": w * np.dtype(kind).itemsize, "data": base64.b64encode(data).decode()}


def decode_intrinsics(msg: dict[str, Any]) -> Intrinsics:
    """sensor_msgs/CameraInfo ``K`` (row-major 3 x 3) -> Intrinsics."""
    k = rm.as_floats(msg.get("K"), 9, "CameraInfo.K")
    d = msg.get("D") or []
    if isinstance(d, list) and any(isinstance(v, (int, float)) and v != 0 for v in d):
        log.warning("camera_info has distortion %s; the planner assumes a rectified image", d)
    return Intrinsics(fx=float(k[0]), fy=float(k[4]), cx=float(k[2]), cy=float(k[5]),
                      width=rm.as_int(msg.get("width"), "width"),
                      height=rm.as_int(msg.get("height"), "height"))


class RosDepthCamera:
    """A DepthSource on a ROS depth topic, stamped frames, stale ones refused."""

    def __init__(self, cfg: RosCameraConfig = RosCameraConfig(),
                 world_T_cam: Transform | None = None) -> None:
        self.cfg = cfg
        self.world_T_cam = None if world_T_cam is None else np.array(world_T_cam, float)
        self.intrinsics: Intrinsics | None = None
        self._client: RosbridgeClient | None = None
        self._cond = threading.Condition()
        # (depth [m], header stamp [s], monotonic receive time [s], same pixels as the frame
        # received before it)
        self._latest: tuple[npt.NDArray[np.float32], float, float, bool] | None = None
        self._last_stamp = -np.inf
        self._frame_id = 0

    def open(self, client: object | None) -> None:
        """Subscribe to the image and camera_info topics on the driver's bridge client."""
        if not isinstance(client, RosbridgeClient):
            raise CameraError("a ROS camera needs the rosbridge connection")
        self._client = client
        client.subscribe(self.cfg.camera_info, INFO_TYPE, self._on_info, throttle_rate=1000)
        client.subscribe(self.cfg.image_topic, IMAGE_TYPE, self._on_image,
                         throttle_rate=self.cfg.throttle)

    def close(self) -> None:
        """Unsubscribe (idempotent)."""
        client, self._client = self._client, None
        if client is not None and client.connected:
            for topic in (self.cfg.image_topic, self.cfg.camera_info):
                try:
                    client.unsubscribe(topic)
                except Exception:  # noqa: BLE001 (closing anyway)
                    log.debug("unsubscribe %s failed", topic, exc_info=True)

    def _on_info(self, msg: dict[str, Any]) -> None:
        intr = decode_intrinsics(msg)
        with self._cond:
            self.intrinsics = intr

    def _on_image(self, msg: dict[str, Any]) -> None:
        depth, stamp = decode_depth(msg)
        with self._cond:
            prev = self._latest
            frozen = (prev is not None and prev[1] != stamp and prev[0].shape == depth.shape
                      and prev[0].tobytes() == depth.tobytes())
            self._latest = (depth, stamp, time.monotonic(), frozen)
            self._cond.notify_all()

    def capture(self) -> DepthFrame:
        """Wait for a frame received after this call, newer than the last one returned.

        Raises:
            CameraError: none within ``frame_timeout`` (nothing arrived after the call, or only
                repeated header stamps), no camera_info yet, a frozen camera (new stamps, the
                same pixels), or an image whose size differs from camera_info.
        """
        t_call = time.monotonic()
        deadline = t_call + self.cfg.frame_timeout
        with self._cond:
            while True:
                f = self._latest
                if (f is not None and f[2] >= t_call and f[1] > self._last_stamp
                        and self.intrinsics is not None):
                    break
                now = time.monotonic()
                if now >= deadline:
                    why = self._why(f, t_call, now)
                    raise CameraError(f"{self.cfg.image_topic}: no fresh depth frame within "
                                      f"{self.cfg.frame_timeout:.1f} s ({why})")
                self._cond.wait(min(deadline - now, 0.05))
            depth, stamp, received, frozen = f
            intr = self.intrinsics
            self._last_stamp = stamp
        if frozen:
            raise CameraError(f"{self.cfg.image_topic}: camera frozen: new header stamps but "
                              "the same pixels, bit for bit, as the frame before (a depth "
                              "sensor's noise never repeats); check the camera driver")
        if depth.shape != (intr.height, intr.width):
            raise CameraError(f"image {depth.shape[::-1]} does not match camera_info "
                              f"{intr.width}x{intr.height}")
        self._frame_id += 1
        return DepthFrame(depth=depth.copy(), intrinsics=intr,
                          world_T_cam=None if self.world_T_cam is None else self.world_T_cam.copy(),
                          stamp=received, frame_id=self._frame_id)

    def _why(self, f: tuple[npt.NDArray[np.float32], float, float, bool] | None,
             t_call: float, now: float) -> str:
        """Why no frame was fresh: camera_info missing, nothing arrived, or repeated stamps."""
        if self.intrinsics is None:
            return "no camera_info"
        if f is None:
            return "no frame received yet"
        if f[2] < t_call:
            return f"nothing arrived: the last frame came {now - f[2]:.1f} s ago"
        return "only frames with an already seen header stamp"
