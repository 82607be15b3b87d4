"""The NEXTAGE OPEN's collision primitives (with the smc_rcc hand) as plain data.

Copied once from ``models/kawada_nextage/nextage.xml``; the hand's boxes come from the gripper
spec ``planner.gripper.GRIPPER`` (tests/test_verify_robot_mask.py compares every entry with the
compiled MJCF), so that the planner can draw the robot into a camera image without MuJoCo.

Conventions: every primitive is expressed in the frame of one link of ``planner.nextage``
(``WAIST``, ``CHEST_JOINT0_Link``, ``HEAD_JOINT*_Link``, ``LARM_JOINT*_Link``,
``RARM_JOINT*_Link``); the hand's geoms are expressed in ``*_JOINT5_Link`` (the hand mount
rotation ``planner.kinematics.J5_R_TCP`` is folded in). Units are metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from planner.gripper import GRIPPER, GripperSpec

PrimitiveKind = Literal["box", "capsule", "cylinder"]
Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

_I: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_FLIP: Mat3 = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))  # MJCF fromto along -z
_HAND: Mat3 = ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0))  # J5_R_TCP
_ZERO: Vec3 = (0.0, 0.0, 0.0)
FINGER_HALF_OPEN_MAX = GRIPPER.half_opening  # m; finger slide range 0..0.024 (gripper.xml)


@dataclass(frozen=True, slots=True)
class Primitive:
    """One collision primitive rigidly attached to a link (or sliding, for a finger).

    Attributes:
        name: MJCF geom name without the ``nextage/`` prefix.
        link: planner link frame the primitive is expressed in.
        kind: "box", "capsule" or "cylinder".
        pos: (3,) centre in the link frame [m].
        size: box: (3,) half extents [m]; capsule/cylinder: (radius, half length, 0) [m],
            the axis being the primitive's local z.
        rot: (3, 3) rows of the primitive's orientation in the link frame (columns = its axes).
        slide: (3,) unit direction in the link frame along which a finger moves by the finger
            half-opening [m]; zeros for rigid primitives.
    """

    name: str
    link: str
    kind: PrimitiveKind
    pos: Vec3
    size: Vec3
    rot: Mat3 = _I
    slide: Vec3 = _ZERO


def _hand(j5: str, h: str, g: GripperSpec) -> tuple[Primitive, ...]:
    """The hand's primitives in the J5 link (gripper z = -x_J5, gripper x = +y_J5)."""
    fx = g.finger_half[0]  # finger centre off the closing axis, at zero opening
    return (
        Primitive(f"{h}/mount", j5, "cylinder", (-g.mount_center_z, 0.0, 0.0),
                  (g.mount_radius, g.mount_half_length, 0.0), _HAND),
        Primitive(f"{h}/body", j5, "box", (-g.body_center_z, 0.0, 0.0), g.body_half, _HAND),
        Primitive(f"{h}/finger_left", j5, "box", (-g.finger_center_z, fx, 0.0), g.finger_half,
                  _HAND, (0.0, 1.0, 0.0)),
        Primitive(f"{h}/finger_right", j5, "box", (-g.finger_center_z, -fx, 0.0), g.finger_half,
                  _HAND, (0.0, -1.0, 0.0)),
    )


def _arm(side: str, s: float) -> tuple[Primitive, ...]:
    """The primitives of one arm; ``s`` = +1 left, -1 right (mirror in link y)."""
    j = f"{side}_JOINT"
    h = side.lower() + "_hand"
    return (
        Primitive(f"{side}_shoulder", f"{j}0_Link", "capsule", (-0.00135, s * 0.0074, 0.0166),
                  (0.04335, 0.03465, 0.0), _FLIP),
        Primitive(f"{side}_upperarm", f"{j}1_Link", "capsule", (-0.02235, s * 0.11475, -0.1245),
                  (0.05865, 0.10185, 0.0), _FLIP),
        Primitive(f"{side}_elbow", f"{j}2_Link", "capsule", (-0.017, s * 0.0214, -0.05915),
                  (0.0519, 0.04195, 0.0), _FLIP),
        Primitive(f"{side}_forearm", f"{j}3_Link", "capsule", (-5e-05, s * 0.01325, -0.1991),
                  (0.03595, 0.02315, 0.0), _FLIP),
        Primitive(f"{side}_wrist", f"{j}4_Link", "capsule", (-0.00375, s * 0.0224, -0.0459),
                  (0.03725, 0.03305, 0.0), _FLIP),
        Primitive(f"{side}_flange", f"{j}5_Link", "box", (0.019, 0.0, 0.0), (0.019, 0.022, 0.022)),
        *_hand(f"{j}5_Link", h, GRIPPER),
    )


ROBOT_PRIMITIVES: tuple[Primitive, ...] = (
    Primitive("WAIST_column", "WAIST", "box", (-5e-05, 0.0002, 0.1148), (0.06295, 0.0628, 0.1148)),
    Primitive("WAIST_stand", "WAIST", "box", (-0.1829, 0.0, -0.485), (0.2937, 0.2939, 0.485)),
    Primitive("CHEST_body", "CHEST_JOINT0_Link", "box", (-0.05095, 0.00045, 0.39175),
              (0.13585, 0.22215, 0.16215)),
    Primitive("HEAD_neck", "HEAD_JOINT0_Link", "box", (-0.0125, 0.007, -0.00225),
              (0.0415, 0.036, 0.02525)),
    Primitive("HEAD_head", "HEAD_JOINT1_Link", "box", (-0.03535, 0.0, 0.08395),
              (0.11925, 0.1091, 0.10395)),
    *_arm("LARM", 1.0),
    *_arm("RARM", -1.0),
)
"""Every collision geom of the robot and both hands (25 primitives)."""
