"""Pure-numpy forward kinematics and Jacobians of the NEXTAGE OPEN arm chains.

Each arm chain has 7 DoF: CHEST_JOINT0 (torso yaw) followed by the arm's J0..J5. Poses are
computed in the WAIST frame (robot root: x forward, y left, z up); the WAIST sits at world
(0, 0, 0.97) without rotation (``WORLD_T_WAIST``).

TCP frame convention (both arms): origin ``TCP_OFFSET[arm]`` metres along -x of
``*_JOINT5_Link``; tcp z = approach direction = -x_J5; tcp x = finger closing direction = y_J5;
tcp y = z x x = -z_J5. A top-down grasp has tcp z = world -z.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from planner.nextage import TCP_OFFSET, ArmName, arm_chain
from planner.types import Transform

FloatArray = npt.NDArray[np.float64]

WAIST_HEIGHT = 0.97  # [m] WAIST above the floor (Kawada VRML)
WORLD_T_WAIST: Transform = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, WAIST_HEIGHT], [0, 0, 0, 1.0]]
)
WORLD_T_WAIST.setflags(write=False)
_WAIST_T_WORLD: FloatArray = np.linalg.inv(WORLD_T_WAIST).astype(np.float64)

J5_R_TCP: FloatArray = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Rotation of the TCP frame in ``*_JOINT5_Link``: columns are tcp x, y, z in J5 coordinates."""
J5_R_TCP.setflags(write=False)

# Right-multiplying by a rotation about axis k mixes two columns (a, b): a' = c a + s b,
# b' = -s a + c b. z: (x, y); x: (y, z); y: (z, x).
_MIXED_COLUMNS = {0: (1, 2), 1: (2, 0), 2: (0, 1)}


def _rpy_matrix(rpy: tuple[float, float, float]) -> FloatArray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]], dtype=np.float64)
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]], dtype=np.float64)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]], dtype=np.float64)
    return rz @ ry @ rx  # URDF convention: fixed-axis roll, pitch, yaw


def _compile_chain(arm: ArmName) -> tuple[tuple[FloatArray, FloatArray | None, int], ...]:
    links = []
    for joint in arm_chain(arm):
        axis = int(np.argmax(np.abs(joint.axis)))
        if joint.axis[axis] != 1.0:
            raise ValueError(f"{joint.name}: only positive principal axes are supported")
        fixed_rot = None if not any(joint.rpy) else _rpy_matrix(joint.rpy)
        links.append((np.array(joint.pos, dtype=np.float64), fixed_rot, axis))
    return tuple(links)


_CHAINS = {arm: _compile_chain(arm) for arm in ("larm", "rarm")}
_SCALAR_CHAINS = {
    arm: tuple(
        (tuple(off.tolist()), None if fr is None else fr.T.tolist(), ax) for off, fr, ax in chain
    )
    for arm, chain in _CHAINS.items()
}


def _as_q7(q_torso: float, q_arm: npt.ArrayLike) -> FloatArray:
    q_arm = np.asarray(q_arm, dtype=np.float64)
    if q_arm.shape != (6,):
        raise ValueError(f"q_arm must have shape (6,), got {q_arm.shape}")
    return np.concatenate([[float(q_torso)], q_arm])


def joint_frames(arm: ArmName, q: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Frames of the 7 child links of the chain, batched.

    Args:
        arm: "larm" or "rarm".
        q: (7,) or (N, 7) joint positions [torso, J0..J5] [rad].

    Returns:
        rot: (N, 7, 3, 3) orientation of each child link in the WAIST frame.
        pos: (N, 7, 3) origin of each child link (on its joint axis) in the WAIST frame [m].
    """
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    if q.ndim != 2 or q.shape[1] != 7:
        raise ValueError(f"q must have shape (7,) or (N, 7), got {q.shape}")
    n = q.shape[0]
    cos, sin = np.cos(q), np.sin(q)
    rot = np.empty((n, 7, 3, 3))
    pos = np.empty((n, 7, 3))
    r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    p = np.zeros((n, 3))
    for i, (offset, fixed_rot, axis) in enumerate(_CHAINS[arm]):
        if offset.any():
            p = p + r @ offset
        if fixed_rot is not None:
            r = r @ fixed_rot
        a, b = _MIXED_COLUMNS[axis]
        c, s = cos[:, i, None], sin[:, i, None]
        col_a, col_b = r[:, :, a].copy(), r[:, :, b].copy()
        r[:, :, a] = c * col_a + s * col_b
        r[:, :, b] = c * col_b - s * col_a
        rot[:, i] = r
        pos[:, i] = p
    return rot, pos


def fk(arm: ArmName, q_torso: float, q_arm: npt.ArrayLike) -> Transform:
    """Pose of ``*_JOINT5_Link`` in the WAIST frame.

    Args:
        arm: "larm" or "rarm".
        q_torso: CHEST_JOINT0 [rad].
        q_arm: (6,) arm joints J0..J5 [rad].

    Returns:
        (4, 4) WAIST_T_J5 [m].
    """
    rot, pos = joint_frames(arm, _as_q7(q_torso, q_arm))
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot[0, -1], pos[0, -1]
    return out


def tcp_poses(arm: ArmName, q: npt.ArrayLike, tcp_offset: float | None = None) -> FloatArray:
    """Batched TCP poses in the WAIST frame.

    Args:
        arm: "larm" or "rarm".
        q: (7,) or (N, 7) joint positions [torso, J0..J5] [rad].
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        (N, 4, 4) WAIST_T_tcp [m].
    """
    offset = TCP_OFFSET[arm] if tcp_offset is None else float(tcp_offset)
    rot, pos = joint_frames(arm, q)
    r5 = rot[:, -1]
    out = np.zeros((r5.shape[0], 4, 4))
    out[:, :3, :3] = r5 @ J5_R_TCP
    out[:, :3, 3] = pos[:, -1] - offset * r5[:, :, 0]
    out[:, 3, 3] = 1.0
    return out


def tcp_pose(
    arm: ArmName, q_torso: float, q_arm: npt.ArrayLike, tcp_offset: float | None = None
) -> Transform:
    """TCP pose in the WAIST frame (see the module docstring for the TCP axes).

    Args:
        arm: "larm" or "rarm".
        q_torso: CHEST_JOINT0 [rad].
        q_arm: (6,) arm joints J0..J5 [rad].
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        (4, 4) WAIST_T_tcp [m].
    """
    pose: Transform = tcp_poses(arm, _as_q7(q_torso, q_arm), tcp_offset)[0]
    return pose


def _scalar_frames(
    arm: ArmName, q: FloatArray
) -> tuple[list[list[float]], list[list[float]], list[list[float]]]:
    """Unbatched chain in Python floats (several times faster than numpy for one chain).

    Returns the joint axes (7 x 3) and origins (7 x 3) in WAIST, and the columns (3 x 3) of
    WAIST_R_J5.
    """
    cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # columns of WAIST_R_link
    px = py = pz = 0.0
    axes: list[list[float]] = []
    origins: list[list[float]] = []
    for (offset, fixed_rot, axis), angle in zip(_SCALAR_CHAINS[arm], q.tolist(), strict=True):
        ox, oy, oz = offset
        c0, c1, c2 = cols
        px += c0[0] * ox + c1[0] * oy + c2[0] * oz
        py += c0[1] * ox + c1[1] * oy + c2[1] * oz
        pz += c0[2] * ox + c1[2] * oy + c2[2] * oz
        if fixed_rot is not None:
            cols = [
                [c0[i] * f0 + c1[i] * f1 + c2[i] * f2 for i in range(3)]
                for f0, f1, f2 in fixed_rot
            ]
        a, b = _MIXED_COLUMNS[axis]
        c, s = math.cos(angle), math.sin(angle)
        ca, cb = cols[a], cols[b]
        cols[a] = [c * ca[0] + s * cb[0], c * ca[1] + s * cb[1], c * ca[2] + s * cb[2]]
        cols[b] = [c * cb[0] - s * ca[0], c * cb[1] - s * ca[1], c * cb[2] - s * ca[2]]
        axes.append(cols[axis])
        origins.append([px, py, pz])
    return axes, origins, cols


def tcp_kinematics(
    arm: ArmName, q: FloatArray, tcp_offset: float | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """TCP orientation, position and geometric Jacobian in one pass (the IK inner loop).

    Args:
        arm: "larm" or "rarm".
        q: (7,) joint positions [torso, J0..J5] [rad].
        tcp_offset: TCP distance along -x_J5 [m]; default ``TCP_OFFSET[arm]``.

    Returns:
        rot: (3, 3) WAIST_R_tcp.
        pos: (3,) TCP position in the WAIST frame [m].
        jac: (6, 7) geometric Jacobian, rows [linear velocity [m/s]; angular velocity [rad/s]]
            of the TCP in the WAIST frame per joint rate [rad/s].
    """
    offset = TCP_OFFSET[arm] if tcp_offset is None else float(tcp_offset)
    axes, origins, (x5, y5, z5) = _scalar_frames(arm, np.asarray(q, dtype=np.float64))
    px, py, pz = origins[-1]
    tx, ty, tz = px - offset * x5[0], py - offset * x5[1], pz - offset * x5[2]
    rows: list[list[float]] = [[], [], [], [], [], []]
    for (zx, zy, zz), (ox, oy, oz) in zip(axes, origins, strict=True):
        dx, dy, dz = tx - ox, ty - oy, tz - oz
        rows[0].append(zy * dz - zz * dy)
        rows[1].append(zz * dx - zx * dz)
        rows[2].append(zx * dy - zy * dx)
        rows[3].append(zx)
        rows[4].append(zy)
        rows[5].append(zz)
    # WAIST_R_tcp = WAIST_R_J5 @ J5_R_TCP: columns (y5, -z5, -x5)
    rot = np.array([[y5[i], -z5[i], -x5[i]] for i in range(3)])
    return rot, np.array([tx, ty, tz]), np.array(rows)


def jacobian(
    arm: ArmName, q_torso: float, q_arm: npt.ArrayLike, tcp_offset: float | None = None
) -> FloatArray:
    """Geometric TCP Jacobian (6, 7) in the WAIST frame: columns torso, J0..J5.

    Rows 0-2 are the TCP linear velocity [m/s], rows 3-5 the angular velocity [rad/s].
    """
    return tcp_kinematics(arm, _as_q7(q_torso, q_arm), tcp_offset)[2]


def waist_from_world(world_T_x: Transform) -> Transform:
    """(4, 4) world_T_x -> (4, 4) WAIST_T_x."""
    return _WAIST_T_WORLD @ np.asarray(world_T_x, dtype=np.float64)


def world_from_waist(waist_T_x: Transform) -> Transform:
    """(4, 4) WAIST_T_x -> (4, 4) world_T_x."""
    return WORLD_T_WAIST @ np.asarray(waist_T_x, dtype=np.float64)


def so3_log(rot: FloatArray) -> FloatArray:
    """Rotation vector (3,) [rad] of a (3, 3) rotation matrix, robust near 0 and pi."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot.tolist()
    vee = (r21 - r12, r02 - r20, r10 - r01)
    angle = math.acos(min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) * 0.5)))
    if angle < 1e-6:
        return 0.5 * np.array(vee)
    if angle < math.pi - 1e-4:
        return (angle / (2.0 * math.sin(angle))) * np.array(vee)
    sym = 0.5 * (np.asarray(rot) + np.eye(3))  # = axis axis^T at angle pi
    k = int(np.argmax(np.diag(sym)))
    axis = sym[:, k] / math.sqrt(max(sym[k, k], 1e-300))
    if axis @ np.array(vee) < 0.0:
        axis = -axis
    return angle * axis


def so3_exp(rotvec: npt.ArrayLike) -> FloatArray:
    """Rotation matrices of rotation vectors (Rodrigues), batched.

    Args:
        rotvec: (3,) or (N, 3) rotation vectors [rad].

    Returns:
        (3, 3) or (N, 3, 3) rotation matrices.
    """
    vec = np.asarray(rotvec, dtype=np.float64)
    flat = vec.reshape(-1, 3)
    angle = np.linalg.norm(flat, axis=1)
    x, y, z = flat.T
    zero = np.zeros_like(x)
    skew = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    small = angle < 1e-9
    safe = np.where(small, 1.0, angle)
    first = np.where(small, 1.0, np.sin(angle) / safe)
    second = np.where(small, 0.5, (1.0 - np.cos(angle)) / safe**2)
    out = np.eye(3) + first[:, None, None] * skew + second[:, None, None] * (skew @ skew)
    return out.reshape(vec.shape[:-1] + (3, 3))


def quaternion_wxyz(rot: FloatArray) -> FloatArray:
    """Unit quaternion (w, x, y, z) of a (3, 3) rotation matrix, with w >= 0."""
    rotvec = so3_log(rot)
    angle = float(np.linalg.norm(rotvec))
    axis = rotvec / angle if angle > 0 else np.zeros(3)
    quat = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    return quat if quat[0] >= 0 else -quat
