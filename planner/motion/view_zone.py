"""The bin's view zone: where an arm hides part of the bin from the camera, or reaches into it.

When both arms work at once, only one of them may be in this zone at a time: the one that
captured the frame it picks from. The zone is the pyramid from the camera's optical centre
through the bin's opening (its inner rim), continued down into the bin. A point is in it when
its central projection from the camera onto the rim's plane falls inside the opening, widened
by a margin for the links' thickness. The test uses only the cell layout and the arm's forward
kinematics, so the real cell runs it from its measured joints just as the twin does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.layout import CellLayout
from planner.motion.kinematics import WAIST_HEIGHT, joint_frames, tcp_poses
from planner.nextage import ArmName

LINK_SAMPLES = 4  # points per link between two joint origins
FINGER_REACH = 0.03  # m below the TCP: the fingertips, or a part held in them


@dataclass(frozen=True, slots=True)
class BinViewZone:
    """The camera's pyramid through the bin opening.

    Attributes:
        camera: (3,) optical centre of the bin camera, world frame [m] (it looks down).
        center_xy: (2,) centre of the bin opening [m].
        half_xy: (2,) half extents of the opening (inner walls) [m].
        rim_z: world z of the rim [m].
        margin: widening of the opening on the rim's plane [m], for the links' thickness.
    """

    camera: tuple[float, float, float]
    center_xy: tuple[float, float]
    half_xy: tuple[float, float]
    rim_z: float
    margin: float = 0.03

    def __post_init__(self) -> None:
        if not self.camera[2] > self.rim_z + 0.05:
            raise ValueError(f"the camera (z = {self.camera[2]:.3f} m) must look down on the "
                             f"bin's rim (z = {self.rim_z:.3f} m) from above")
        if self.margin < 0:
            raise ValueError(f"view-zone margin must be >= 0 m, got {self.margin}")

    @classmethod
    def of(cls, layout: CellLayout, margin: float = 0.03) -> BinViewZone:
        """The zone of ``layout``'s bin and camera."""
        b = layout.bin
        cam = layout.camera_position
        return cls(camera=(float(cam[0]), float(cam[1]), float(cam[2])),
                   center_xy=(float(b.center_xy[0]), float(b.center_xy[1])),
                   half_xy=b.inner_half, rim_z=b.rim_z, margin=margin)

    def contains(self, points: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """(N,) True where a world point (N, 3) [m] lies in the zone (points at or above the
        camera never do)."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        cam = np.asarray(self.camera)
        depth = cam[2] - p[:, 2]
        below = depth > 1e-6
        scale = np.divide(cam[2] - self.rim_z, depth, out=np.zeros(len(p)), where=below)
        on_rim = cam[:2] + (p[:, :2] - cam[:2]) * scale[:, None]
        off = np.abs(on_rim - np.asarray(self.center_xy))
        half = np.asarray(self.half_xy) + self.margin
        inside: npt.NDArray[np.bool_] = below & np.all(off <= half, axis=1)
        return inside


def arm_points(arm: ArmName, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """World points along the arm's links, hand and fingertips [m].

    Args:
        arm: "larm" or "rarm".
        q: (7,) or (N, 7) [torso, J0..J5] [rad].

    Returns:
        (N, K, 3) points: the joint origins from the shoulder (J0) out, ``LINK_SAMPLES`` between
        each two, the TCP and ``FINGER_REACH`` below it along the approach.
    """
    _, pos = joint_frames(arm, q)
    tcp = tcp_poses(arm, q)
    # from the shoulder (J0) out: the chest's origin is both arms' own
    chain = np.concatenate([pos[:, 1:], tcp[:, None, :3, 3],
                            (tcp[:, :3, 3] + FINGER_REACH * tcp[:, :3, 2])[:, None]], axis=1)
    s = np.linspace(0.0, 1.0, LINK_SAMPLES + 1, endpoint=False)
    between = (chain[:, :-1, None] * (1 - s)[None, None, :, None]
               + chain[:, 1:, None] * s[None, None, :, None]).reshape(len(chain), -1, 3)
    points = np.concatenate([between, chain[:, -1:]], axis=1)
    points[..., 2] += WAIST_HEIGHT  # the WAIST frame has the world's axes
    return points


def in_view_zone(zone: BinViewZone, arm: ArmName, q: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """(N,) True for each configuration of ``q`` (7,) or (N, 7) [rad] with a point of the arm
    in ``zone``."""
    pts = arm_points(arm, q)
    inside: npt.NDArray[np.bool_] = np.asarray(
        zone.contains(pts.reshape(-1, 3)).reshape(pts.shape[:2]).any(axis=1))
    return inside
