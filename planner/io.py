"""Reading and writing depth files in the formats users have (pure: numpy + cv2 only).

Formats, chosen by suffix and dtype:

- ``.npy``: float depth [m], 0/NaN = invalid.
- ``.png`` 16-bit: depth [mm] as uint16, 0 = invalid (the usual sensor SDK export).
- Grey PNGs stored as RGB or RGBA (all colour channels equal, alpha ignored) read as grey; a
  real colour image is refused.
- ``.png`` 8-bit grey: height, brighter = closer, as the reference code stores it. Grey g maps to
  ``depth = standoff - g / 255 * height_range``: grey 0 is the bottom of the height range at
  ``standoff`` (default 1.0 m, the twin's floor). Without a height range the heights are in
  relative units: 0.5 mm per level (the reference's band is 0.35-0.5 mm per level), flagged by
  ``LoadedDepth.relative_height`` and logged. Every pixel of an 8-bit image is valid.

Sidecar: ``<name>.json`` next to any depth file, a JSON object with the intrinsics ``fx``,
``fy``, ``cx``, ``cy`` [px] (all four, or none), and optionally ``roi`` [u0, v0, u1, v1] [px]
and ``world_T_cam`` (4 x 4 nested list, metres). The image size comes from the image.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TypedDict

import cv2
import numpy as np
import numpy.typing as npt

from planner.errors import InvalidDepthError
from planner.types import DepthFrame, Intrinsics

logger = logging.getLogger(__name__)

DepthKind = Literal["npy", "png16", "png8"]
SUFFIXES = (".npy", ".png")
RELATIVE_MM_PER_LEVEL = 0.5


@dataclass(frozen=True, slots=True)
class LoadedDepth:
    """A depth file turned into a frame.

    Attributes:
        frame: the depth frame [m] (intrinsics None unless a sidecar gave them).
        path: the file read.
        kind: "npy", "png16" or "png8".
        relative_height: True for an 8-bit image read without a height range.
    """

    frame: DepthFrame
    path: Path
    kind: DepthKind
    relative_height: bool = False


class _Sidecar(TypedDict, total=False):
    intrinsics: Intrinsics
    roi: tuple[int, int, int, int]
    world_T_cam: npt.NDArray[np.float64]


def sidecar_path(path: Path) -> Path:
    """The JSON sidecar of a depth file: same name, ``.json`` suffix."""
    return path.with_suffix(".json")


def _read_sidecar(path: Path, width: int, height: int) -> _Sidecar:
    side = sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        data = json.loads(side.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidDepthError(f"unreadable sidecar {side}: {exc}") from exc
    if not isinstance(data, dict):
        raise InvalidDepthError(f"sidecar {side} must hold a JSON object")
    out: _Sidecar = {}
    for key, size in (("width", width), ("height", height)):  # issue 23.15: not ignored
        if key in data and data[key] != size:
            raise InvalidDepthError(f"sidecar {side} says {key} {data[key]!r} but the image is "
                                    f"{width}x{height} px (W x H): a sidecar of another image?")
    keys = ("fx", "fy", "cx", "cy")
    present = [k for k in keys if k in data]
    if present and len(present) != 4:
        raise InvalidDepthError(f"sidecar {side} must give all of {keys}, got {present}")
    try:
        if present:
            fx, fy, cx, cy = (float(data[k]) for k in keys)
            out["intrinsics"] = Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=width,
                                           height=height)
        if data.get("roi") is not None:  # null: a full frame without a bin ROI
            u0, v0, u1, v1 = (int(x) for x in data["roi"])
            out["roi"] = (u0, v0, u1, v1)
        if "world_T_cam" in data:
            out["world_T_cam"] = np.asarray(data["world_T_cam"], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidDepthError(f"bad values in sidecar {side}: {exc}") from exc
    return out


def _grey(img: np.ndarray, path: Path) -> np.ndarray:
    """One grey channel of a PNG: grey as it is; grey stored as RGB or RGBA (all colour
    channels equal, alpha ignored) as its first channel; a real colour image is refused."""
    if img.ndim == 3:
        colour = img[..., :3] if img.shape[2] >= 3 else img[..., :1]  # BGR(A) or grey + alpha
        if not all(np.array_equal(colour[..., 0], colour[..., c])
                   for c in range(1, colour.shape[2])):
            raise InvalidDepthError(f"{path} is a colour image, not a grey depth image")
        img = colour[..., 0]
    return img


def load_depth(path: str | Path, *, height_range_mm: float | None = None,
               standoff: float = 1.0) -> LoadedDepth:
    """Read a depth file.

    Args:
        path: ``.npy`` (metres) or ``.png`` (16-bit millimetres or 8-bit grey heights).
        height_range_mm: for 8-bit images, the height [mm] that grey 255 stands for.
        standoff: for 8-bit images, the camera distance of grey 0 [m].

    Returns:
        The frame with sidecar intrinsics/ROI/pose when present.

    Raises:
        FileNotFoundError: no such file.
        InvalidDepthError: unsupported or malformed file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no depth file {path}")
    relative = False
    kind: DepthKind
    if path.suffix.lower() == ".npy":
        with path.open("rb") as fh:
            magic = fh.read(6)
        if magic != b"\x93NUMPY":
            what = "an empty file" if not magic else "no NumPy header"
            raise InvalidDepthError(f"{path} is not a .npy array file ({what})")
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            reason = "holds Python objects, not a depth array" if "pickle" in str(exc) \
                else str(exc)
            raise InvalidDepthError(f"unreadable .npy file {path}: {reason}") from exc
        if not np.issubdtype(data.dtype, np.floating):
            raise InvalidDepthError(f"{path}: .npy depth must be float metres, got {data.dtype}")
        depth, kind = (data[..., 0] if data.ndim == 3 and data.shape[2] == 1 else data), "npy"
    elif path.suffix.lower() == ".png":
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InvalidDepthError(f"unreadable PNG {path}")
        img = _grey(img, path)
        if img.dtype == np.uint16:
            depth, kind = img.astype(np.float32) / 1000.0, "png16"
        elif img.dtype == np.uint8:
            relative = height_range_mm is None
            if relative:
                logger.warning("%s: 8-bit image without a height range; heights in relative "
                               "units of %.2f mm per grey level", path, RELATIVE_MM_PER_LEVEL)
            mm_per_level = (RELATIVE_MM_PER_LEVEL if height_range_mm is None
                            else float(height_range_mm) / 255)
            if not mm_per_level > 0:
                raise InvalidDepthError(f"height_range_mm must be > 0, got {height_range_mm}")
            depth = (standoff - img.astype(np.float32) * (mm_per_level / 1000.0))
            kind = "png8"
        else:
            raise InvalidDepthError(f"{path}: PNG must be 8- or 16-bit, got {img.dtype}")
    else:
        raise InvalidDepthError(f"{path}: unsupported suffix {path.suffix!r}, use {SUFFIXES}")
    if depth.ndim != 2:
        raise InvalidDepthError(f"{path}: depth must be one 2-D channel, got shape {depth.shape}")
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    extra = _read_sidecar(path, depth.shape[1], depth.shape[0])
    frame = DepthFrame(depth=depth, **extra)
    return LoadedDepth(frame=frame, path=path, kind=kind, relative_height=relative)


def write_sidecar(path: str | Path, frame: DepthFrame) -> None:
    """Write the intrinsics, ROI and pose of ``frame`` next to ``path`` (nothing if none)."""
    data: dict[str, object] = {}
    if frame.intrinsics is not None:
        i = frame.intrinsics
        data.update(fx=i.fx, fy=i.fy, cx=i.cx, cy=i.cy)
    if frame.roi is not None:
        data["roi"] = [int(x) for x in frame.roi]
    if frame.world_T_cam is not None:
        data["world_T_cam"] = np.asarray(frame.world_T_cam, dtype=float).tolist()
    if data:
        sidecar_path(Path(path)).write_text(json.dumps(data, indent=1))


def save_depth_npy(path: str | Path, frame: DepthFrame) -> None:
    """Save depth [m] as float32 ``.npy`` plus the sidecar."""
    np.save(Path(path), np.asarray(frame.depth, dtype=np.float32))
    write_sidecar(path, frame)


def save_depth_png16(path: str | Path, depth: npt.NDArray[np.floating]) -> None:
    """Save depth [m] as a 16-bit PNG in millimetres (invalid -> 0)."""
    d = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(d) & (d > 0)
    if np.any(d[ok] * 1000 > 65535):
        raise InvalidDepthError("depth beyond 65.535 m does not fit a 16-bit millimetre PNG")
    mm = np.where(ok, np.rint(d * 1000), 0).astype(np.uint16)
    if not cv2.imwrite(str(path), mm):
        raise OSError(f"could not write {path}")


def save_depth_png8(path: str | Path, depth: npt.NDArray[np.floating], *, height_range_mm: float,
                    standoff: float = 1.0) -> None:
    """Save depth [m] as an 8-bit grey height PNG (brighter = closer), see :func:`load_depth`."""
    d = np.asarray(depth, dtype=np.float64)
    grey = (standoff - np.where(np.isfinite(d) & (d > 0), d, standoff)) * 1000 / height_range_mm
    if not cv2.imwrite(str(path), np.clip(np.rint(grey * 255), 0, 255).astype(np.uint8)):
        raise OSError(f"could not write {path}")


def depth_files(paths: Iterable[str | Path]) -> list[Path]:
    """Expand files and folders into the depth files (``.npy``, ``.png``) they hold, sorted."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out.extend(sorted(f for f in p.iterdir()
                              if f.is_file() and f.suffix.lower() in SUFFIXES))
        else:
            out.append(p)
    return out
