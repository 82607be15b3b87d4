"""Grasp-centred depth patches: the one feature extractor of the learned ranker.

``twin dataset`` stores these patches and :class:`planner.grasp.learned.CnnRanker` computes them at
ranking time with the same function, so training and inference see identical inputs.

A patch is a square crop of the planner's working image (height above the bin floor at a fixed
metric pitch), centred on the grasp, rotated so that the finger closing direction runs along
+column and the patch's rows run along the finger length, and expressed relative to the
grasp's fingertip height: 0 = fingertip level, > 0 = material the fingers close on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np
import numpy.typing as npt

from planner.grasp.depth import WorkingImage
from planner.grasp.grasps import Grasp

PATCH_SCHEMA = 1  # bump when the meaning of a patch changes (breaks stored datasets and models)
FEATURES = ("graspability", "height")  # scalar features per grasp, in grasp_features() order


@dataclass(frozen=True, kw_only=True, slots=True)
class PatchSpec:
    """Size and resolution of a grasp patch.

    Attributes:
        size_px: side of the square patch [px]; even, so the grasp centre lies between the two
            middle pixels.
        pitch: patch pixel pitch at the bin floor [m/px]. The default equals the planner's
            working pitch (``DepthConfig.pitch``), so no resampling happens; 64 px x 1.5 mm =
            96 mm, the size of one part plus its neighbours.
    """

    size_px: int = 64
    pitch: float = 0.0015

    def __post_init__(self) -> None:
        if not 8 <= self.size_px <= 512 or self.size_px % 2:
            raise ValueError(f"PatchSpec.size_px must be even and in [8, 512], got {self.size_px}")
        if not (math.isfinite(self.pitch) and self.pitch > 0):
            raise ValueError(f"PatchSpec.pitch must be finite and > 0, got {self.pitch}")

    @property
    def side(self) -> float:
        """Side of the patch at the bin floor [m]."""
        return self.size_px * self.pitch

    def as_dict(self) -> dict[str, object]:
        """JSON-able description, with the schema version."""
        return {**asdict(self), "schema": PATCH_SCHEMA, "dtype": "float16",
                "reference": "fingertip height", "axes": "rows = finger length, "
                "columns = closing direction"}

    @classmethod
    def from_dict(cls, d: dict[str, object]) -> PatchSpec:
        """Inverse of :meth:`as_dict`; raises ValueError on a different patch schema."""
        if d.get("schema") != PATCH_SCHEMA:
            raise ValueError(f"patch schema {d.get('schema')!r} is not the supported "
                             f"{PATCH_SCHEMA}")
        size_px, pitch = d.get("size_px"), d.get("pitch")
        if (not isinstance(size_px, int) or isinstance(size_px, bool)
                or not isinstance(pitch, int | float) or isinstance(pitch, bool)):
            raise ValueError(f"patch size_px must be an integer and pitch a number, got "
                             f"{size_px!r}, {pitch!r}")
        return cls(size_px=size_px, pitch=float(pitch))


def working_angle(work: WorkingImage, angle: float) -> float:
    """Input-image grasp angle [rad] -> the same direction in the working image [rad]."""
    sx, sy = work.scale
    return math.atan2(math.sin(angle) * sy, math.cos(angle) * sx)


def grasp_patch(work: WorkingImage, u: float, v: float, angle: float, tip_height: float,
                spec: PatchSpec) -> npt.NDArray[np.float32]:
    """One grasp patch.

    Args:
        work: the working image the grasp was planned on.
        u: grasp centre column [px] in the INPUT image (``Grasp.u``).
        v: grasp centre row [px] in the INPUT image (``Grasp.v``).
        angle: closing direction [rad] in the input image (``Grasp.angle``).
        tip_height: fingertip height above the bin floor [m] (``Grasp.height``).
        spec: patch size and pitch.

    Returns:
        (size_px, size_px) float32 height relative to the fingertips [m]; invalid working
        pixels count as the floor, and pixels beyond the working image repeat its border.
    """
    cu, cv = work.to_working(u, v)
    a = working_angle(work, angle)
    s = spec.pitch / work.pitch  # working px per patch px
    c = (spec.size_px - 1) / 2.0
    ca, sa = math.cos(a) * s, math.sin(a) * s
    # patch (x, y) -> working (cu, cv) + R(a) S ((x, y) - c): x runs along the closing direction
    m = np.array([[ca, -sa, float(cu) - ca * c + sa * c],
                  [sa, ca, float(cv) - sa * c - ca * c]])
    height = np.where(work.valid, work.height, np.float32(0.0)).astype(np.float32)
    patch = cv2.warpAffine(height, m, (spec.size_px, spec.size_px),
                           flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_REPLICATE)
    return (patch - np.float32(tip_height)).astype(np.float32)


def grasp_patches(work: WorkingImage, grasps: Sequence[Grasp],
                  spec: PatchSpec) -> npt.NDArray[np.float32]:
    """(n, size_px, size_px) float32 patches of ``grasps`` (see :func:`grasp_patch`)."""
    out = np.zeros((len(grasps), spec.size_px, spec.size_px), np.float32)
    for i, g in enumerate(grasps):
        out[i] = grasp_patch(work, g.u, g.v, g.angle, g.height, spec)
    return out


def grasp_features(grasps: Sequence[Grasp]) -> npt.NDArray[np.float32]:
    """(n, 2) float32 scalar features per grasp, in ``FEATURES`` order.

    The features are graspability G in [0, 1] and the fingertip height above the floor [m].
    """
    return np.array([[g.graspability, g.height] for g in grasps], np.float32).reshape(-1, 2)
