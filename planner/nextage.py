"""NEXTAGE OPEN robot description as plain data (kinematics, limits, groups, named poses).

Numbers are re-entered by hand from the Kawada VRML ``main.wrl`` (limits, real velocity limits
``uvlimit``) and ``NextageOpen.urdf`` (identical offsets), as tabulated in docs/cell.md (§1.2,
§1.4, §2.3). Only plain facts are copied; no model file is shipped.

Conventions:
    * Units are SI (m, rad, s). ``pos``/``rpy`` are the child frame's origin and orientation in
      the parent link frame (URDF ``<origin>``); ``axis`` is expressed in the child frame.
    * ``JOINT_NAMES`` lists the joints in table order (chest, head, left arm, right arm).
    * Flat 15-vectors (named poses) use the hrpsys ``setJointAngles`` order ``POSE_ORDER`` =
      [CHEST, HEAD0, HEAD1, RARM0..5, LARM0..5] (right arm BEFORE left arm).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np
import numpy.typing as npt

from planner.gripper import GRIPPER
from planner.types import JointGroup

ArmName = Literal["larm", "rarm"]


@dataclass(frozen=True, slots=True, kw_only=True)
class JointSpec:
    """One revolute joint of the NEXTAGE OPEN.

    Attributes:
        name: joint name (hrpsys / URDF).
        parent: parent link name.
        child: child link name (``<name>_Link``).
        pos: (3,) child origin in the parent frame [m].
        rpy: (3,) child orientation in the parent frame, roll-pitch-yaw [rad].
        axis: (3,) unit joint axis in the child frame.
        lower: lower position limit [rad].
        upper: upper position limit [rad].
        velocity: real velocity limit, VRML ``uvlimit`` [rad/s].
    """

    name: str
    parent: str
    child: str
    pos: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
_SHOULDER_ROLL = 0.261799  # 15 deg; the left J0 frame is rolled by -15 deg, the right by +15 deg


def _j(
    name: str,
    parent: str,
    pos: tuple[float, float, float],
    rpy: tuple[float, float, float],
    axis: tuple[float, float, float],
    lower: float,
    upper: float,
    velocity: float,
) -> JointSpec:
    return JointSpec(
        name=name, parent=parent, child=f"{name}_Link", pos=pos, rpy=rpy, axis=axis,
        lower=lower, upper=upper, velocity=velocity,
    )  # fmt: skip


_CHEST = "CHEST_JOINT0_Link"
# fmt: off
JOINTS: tuple[JointSpec, ...] = (
    _j("CHEST_JOINT0", "WAIST", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), _Z, -2.84489, 2.84489, 1.9199),
    _j("HEAD_JOINT0", _CHEST, (0.0, 0.0, 0.5695), (0.0, 0.0, 0.0), _Z, -1.22173, 1.22173, 2.6180),
    _j("HEAD_JOINT1", "HEAD_JOINT0_Link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), _Y,
       -0.34907, 1.22173, 4.3633),
    _j("LARM_JOINT0", _CHEST, (0.0, 0.145, 0.370296), (-_SHOULDER_ROLL, 0.0, 0.0), _Z,
       -1.53589, 1.53589, 3.0020),
    _j("LARM_JOINT1", "LARM_JOINT0_Link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), _Y,
       -2.44346, 1.04720, 2.3213),
    _j("LARM_JOINT2", "LARM_JOINT1_Link", (0.0, 0.095, -0.25), (0.0, 0.0, 0.0), _Y,
       -2.75762, 0.0, 3.9968),
    _j("LARM_JOINT3", "LARM_JOINT2_Link", (-0.03, 0.0, 0.0), (0.0, 0.0, 0.0), _Z,
       -1.83260, 2.87979, 4.6077),
    _j("LARM_JOINT4", "LARM_JOINT3_Link", (0.0, 0.0, -0.235), (0.0, 0.0, 0.0), _Y,
       -1.74533, 1.74533, 3.9095),
    _j("LARM_JOINT5", "LARM_JOINT4_Link", (-0.047, 0.0, -0.09), (0.0, 0.0, 0.0), _X,
       -2.84489, 2.84489, 5.2360),
    _j("RARM_JOINT0", _CHEST, (0.0, -0.145, 0.370296), (_SHOULDER_ROLL, 0.0, 0.0), _Z,
       -1.53589, 1.53589, 3.0020),
    _j("RARM_JOINT1", "RARM_JOINT0_Link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), _Y,
       -2.44346, 1.04720, 2.3213),
    _j("RARM_JOINT2", "RARM_JOINT1_Link", (0.0, -0.095, -0.25), (0.0, 0.0, 0.0), _Y,
       -2.75762, 0.0, 3.7525),
    _j("RARM_JOINT3", "RARM_JOINT2_Link", (-0.03, 0.0, 0.0), (0.0, 0.0, 0.0), _Z,
       -2.87979, 1.83260, 4.6077),
    _j("RARM_JOINT4", "RARM_JOINT3_Link", (0.0, 0.0, -0.235), (0.0, 0.0, 0.0), _Y,
       -1.74533, 1.74533, 3.9095),
    _j("RARM_JOINT5", "RARM_JOINT4_Link", (-0.047, 0.0, -0.09), (0.0, 0.0, 0.0), _X,
       -2.84489, 2.84489, 5.2360),
)
# fmt: on

JOINT_BY_NAME: MappingProxyType[str, JointSpec] = MappingProxyType({j.name: j for j in JOINTS})
JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)  # table order (LARM before RARM)

GROUPS: MappingProxyType[JointGroup, tuple[str, ...]] = MappingProxyType(
    {
        "torso": ("CHEST_JOINT0",),
        "head": ("HEAD_JOINT0", "HEAD_JOINT1"),
        "larm": tuple(f"LARM_JOINT{i}" for i in range(6)),
        "rarm": tuple(f"RARM_JOINT{i}" for i in range(6)),
    }
)
"""hrpsys joint groups (hironx_client.py ``Groups``), group -> joint names in command order."""

POSE_ORDER: tuple[str, ...] = (
    GROUPS["torso"] + GROUPS["head"] + GROUPS["rarm"] + GROUPS["larm"]
)
"""Order of flat 15-vectors: [CHEST, HEAD0, HEAD1, RARM0..5, LARM0..5] (hrpsys setJointAngles)."""

# Per site: the twin mounts the same smc_rcc gripper model on both arms (0.158 m). The lab's
# right hand is the smc_ft (0.191 m); a real-cell config must override the right value.
TCP_OFFSET: MappingProxyType[ArmName, float] = MappingProxyType(
    {"larm": GRIPPER.tcp_offset, "rarm": GRIPPER.tcp_offset})
"""Distance of the TCP along -x of ``*_JOINT5_Link`` [m]: smc_rcc hand on both arms (twin)."""

_POSES_DEG: dict[str, tuple[float, ...]] = {
    # torso, head0, head1, rarm J0..J5, larm J0..J5 [deg]
    "init": (0, 0, 0, -0.6, 0, -100, 15.2, 9.4, 3.2, 0.6, 0, -100, -15.2, 9.4, -3.2),
    "factory": (0, 0, 0, 0, 0, -130, 0, 0, 0, 0, 0, -130, 0, 0, 0),
    "off": (0, 0, 0, 25, -140, -150, 45, 0, 0, -25, -140, -150, -45, 0, 0),
    # the Harada lab's start pose for this cell (bpbot's initpose): goInitial's "init" puts
    # this cell's fingers ~3 cm into the table top (docs/real-robot.md, start pose)
    "lab_init": (0, 0, 0, -10, -25.7, -127.5, 0, 0, 0, 23, -25.7, -127.5, -7, 0, 0),
}
# The joint table is rounded to 5 decimals, so a pose exactly at a limit can land just outside
# it: OffPose has *ARM_JOINT1 = -140 deg = -2.44346095 rad < -2.44346 rad. Each pose is clipped
# to [lower, upper] of its joints (changes of < 1e-6 rad) so every named pose passes limit checks.
_POSE_LOWER = np.array([JOINT_BY_NAME[n].lower for n in POSE_ORDER])
_POSE_UPPER = np.array([JOINT_BY_NAME[n].upper for n in POSE_ORDER])
NAMED_POSES: MappingProxyType[str, tuple[float, ...]] = MappingProxyType(
    {
        name: tuple(float(v) for v in np.clip(np.deg2rad(deg), _POSE_LOWER, _POSE_UPPER))
        for name, deg in _POSES_DEG.items()
    }
)
"""Named poses as 15-vectors [rad] in ``POSE_ORDER``, clipped to the joint limits.

``init`` = hironx ``_InitialPose`` (goInitial default), ``factory`` = ``_InitialPose_Factory``
(elbows -130 deg), ``off`` = NEXTAGE ``NextageClient.OffPose``, ``lab_init`` = the Harada lab's
start pose for its bin-picking cell (arms raised over the table; the one to start from here).
"""

# No public source gives acceleration or jerk limits (docs/cell.md §1.2). Planning defaults:
# acceleration = 2 x velocity limit per second, jerk = 10 x acceleration per second. The MoveIt
# config uses the much slower 1.0 rad/s and 1.5 rad/s^2 on all arm joints; lower
# ``speed_scale`` to match it.
ACCELERATION_PER_VELOCITY = 2.0  # [1/s]
JERK_PER_ACCELERATION = 10.0  # [1/s]


def named_pose(name: str, group: JointGroup | None = None) -> npt.NDArray[np.float64]:
    """A named pose, either as the full 15-vector or for one group.

    Args:
        name: one of ``NAMED_POSES`` ("init", "factory", "off", "lab_init").
        group: None for the (15,) vector in ``POSE_ORDER``, else a group of ``GROUPS``.

    Returns:
        (15,) or (dof,) joint positions [rad]; for a group in the group's joint order.

    Raises:
        KeyError: unknown pose or group name (the message lists the valid ones).
    """
    if name not in NAMED_POSES:
        raise KeyError(f"unknown pose {name!r}; valid: {sorted(NAMED_POSES)}")
    full = np.array(NAMED_POSES[name], dtype=np.float64)
    if group is None:
        return full
    if group not in GROUPS:
        raise KeyError(f"unknown group {group!r}; valid: {sorted(GROUPS)}")
    return full[[POSE_ORDER.index(n) for n in GROUPS[group]]]


def arm_chain(arm: ArmName) -> tuple[JointSpec, ...]:
    """The 7 joints from WAIST to ``*_JOINT5_Link``: CHEST_JOINT0 then the arm's J0..J5."""
    if arm not in ("larm", "rarm"):
        raise KeyError(f"unknown arm {arm!r}; valid: ['larm', 'rarm']")
    return (JOINT_BY_NAME["CHEST_JOINT0"],) + tuple(JOINT_BY_NAME[n] for n in GROUPS[arm])


def arm_chain_index(arm: ArmName) -> tuple[int, ...]:
    """Where the 7 joints of ``arm_chain(arm)`` sit in ``JOINT_NAMES`` order (the full (15,)
    joint vectors of drivers and the twin)."""
    return tuple(JOINT_NAMES.index(j.name) for j in arm_chain(arm))


def arm_pose(name: str, arm: ArmName) -> npt.NDArray[np.float64]:
    """A named pose for the 7-DoF chain [torso, arm J0..J5] of ``arm`` [rad], shape (7,)."""
    return np.concatenate([named_pose(name, "torso"), named_pose(name, arm)])
