"""NEXTAGE description and forward kinematics against docs/cell.md §1 (typed again here)."""

import subprocess
import sys

import numpy as np
import pytest

from planner import nextage
from planner.motion import kinematics
from planner.motion.kinematics import (
    WORLD_T_WAIST,
    fk,
    jacobian,
    quaternion_wxyz,
    so3_exp,
    so3_log,
    tcp_pose,
    tcp_poses,
    waist_from_world,
    world_from_waist,
)

# docs/cell.md §1.2: name -> (parent, pos, rpy, axis, lower, upper [rad], velocity [rad/s]).
# Typed independently of planner/nextage.py so a typo in either place fails.
TABLE = {
    "CHEST_JOINT0": ("WAIST", (0, 0, 0), (0, 0, 0), "z", -2.84489, 2.84489, 1.9199),
    "HEAD_JOINT0": ("CHEST_JOINT0_Link", (0, 0, 0.5695), (0, 0, 0), "z", -1.22173, 1.22173, 2.6180),
    "HEAD_JOINT1": ("HEAD_JOINT0_Link", (0, 0, 0), (0, 0, 0), "y", -0.34907, 1.22173, 4.3633),
    "LARM_JOINT0": ("CHEST_JOINT0_Link", (0, 0.145, 0.370296), (-0.261799, 0, 0), "z",
                    -1.53589, 1.53589, 3.0020),
    "LARM_JOINT1": ("LARM_JOINT0_Link", (0, 0, 0), (0, 0, 0), "y", -2.44346, 1.04720, 2.3213),
    "LARM_JOINT2": ("LARM_JOINT1_Link", (0, 0.095, -0.25), (0, 0, 0), "y", -2.75762, 0.0, 3.9968),
    "LARM_JOINT3": ("LARM_JOINT2_Link", (-0.03, 0, 0), (0, 0, 0), "z", -1.83260, 2.87979, 4.6077),
    "LARM_JOINT4": ("LARM_JOINT3_Link", (0, 0, -0.235), (0, 0, 0), "y", -1.74533, 1.74533, 3.9095),
    "LARM_JOINT5": ("LARM_JOINT4_Link", (-0.047, 0, -0.09), (0, 0, 0), "x",
                    -2.84489, 2.84489, 5.2360),
    "RARM_JOINT0": ("CHEST_JOINT0_Link", (0, -0.145, 0.370296), (0.261799, 0, 0), "z",
                    -1.53589, 1.53589, 3.0020),
    "RARM_JOINT1": ("RARM_JOINT0_Link", (0, 0, 0), (0, 0, 0), "y", -2.44346, 1.04720, 2.3213),
    "RARM_JOINT2": ("RARM_JOINT1_Link", (0, -0.095, -0.25), (0, 0, 0), "y",
                    -2.75762, 0.0, 3.7525),
    "RARM_JOINT3": ("RARM_JOINT2_Link", (-0.03, 0, 0), (0, 0, 0), "z", -2.87979, 1.83260, 4.6077),
    "RARM_JOINT4": ("RARM_JOINT3_Link", (0, 0, -0.235), (0, 0, 0), "y", -1.74533, 1.74533, 3.9095),
    "RARM_JOINT5": ("RARM_JOINT4_Link", (-0.047, 0, -0.09), (0, 0, 0), "x",
                    -2.84489, 2.84489, 5.2360),
}  # fmt: skip
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}

# docs/cell.md §1.4 named poses [deg]: torso, head0, head1, rarm J0..5, larm J0..5.
POSES_DEG = {
    "init": [0, 0, 0, -0.6, 0, -100, 15.2, 9.4, 3.2, 0.6, 0, -100, -15.2, 9.4, -3.2],
    "factory": [0, 0, 0, 0, 0, -130, 0, 0, 0, 0, 0, -130, 0, 0, 0],
    "off": [0, 0, 0, 25, -140, -150, 45, 0, 0, -25, -140, -150, -45, 0, 0],
}

# docs/cell.md §1.4 FK vectors: (pose, arm, J5 origin, J5 quat wxyz, point 0.199 along -x,
# 0.158 along -x)
FK_VECTORS = [
    ("zeros", "larm", (-0.0770, 0.0879, -0.2097), (0.9914, -0.1305, 0, 0),
     (-0.2760, 0.0879, -0.2097), (-0.2350, 0.0879, -0.2097)),
    ("zeros", "rarm", (-0.0770, -0.0879, -0.2097), (0.9914, 0.1305, 0, 0), None, None),
    ("factory", "larm", (0.2985, 0.2109, 0.2490), (0.4190, -0.0552, -0.8986, 0.1183),
     (0.4264, 0.1714, 0.1018), (0.4000, 0.1795, 0.1321)),
    ("init", "larm", (0.3256, 0.1824, 0.0676), (0.7065, -0.0001, -0.7077, 0),
     (0.3259, 0.1823, -0.1314), (0.3259, 0.1823, -0.0904)),
    ("init", "rarm", (0.3256, -0.1824, 0.0676), (0.7065, 0.0001, -0.7077, 0),
     (0.3259, -0.1823, -0.1314), None),
    ("off", "larm", (-0.0966, 0.3613, 0.4570), (0.6523, -0.1863, 0.4987, -0.5396), None, None),
]  # fmt: skip


def _arm_q(pose: str, arm: str) -> tuple[float, np.ndarray]:
    if pose == "zeros":
        return 0.0, np.zeros(6)
    deg = POSES_DEG[pose]
    arm_deg = deg[3:9] if arm == "rarm" else deg[9:15]
    return float(np.radians(deg[0])), np.radians(arm_deg)


def test_joint_table_matches_cell_notes() -> None:
    assert nextage.JOINT_NAMES == tuple(TABLE)
    for name, (parent, pos, rpy, axis, lower, upper, velocity) in TABLE.items():
        joint = nextage.JOINT_BY_NAME[name]
        assert joint.parent == parent and joint.child == f"{name}_Link"
        np.testing.assert_allclose(joint.pos, pos, atol=1e-12)
        np.testing.assert_allclose(joint.rpy, rpy, atol=1e-12)
        assert joint.axis == AXES[axis]
        assert (joint.lower, joint.upper, joint.velocity) == pytest.approx((lower, upper, velocity))


def test_groups_and_pose_order() -> None:
    assert nextage.GROUPS["torso"] == ("CHEST_JOINT0",)
    assert nextage.GROUPS["head"] == ("HEAD_JOINT0", "HEAD_JOINT1")
    assert nextage.GROUPS["larm"] == tuple(f"LARM_JOINT{i}" for i in range(6))
    assert nextage.GROUPS["rarm"] == tuple(f"RARM_JOINT{i}" for i in range(6))
    expected = ("CHEST_JOINT0", "HEAD_JOINT0", "HEAD_JOINT1") + tuple(
        f"{side}ARM_JOINT{i}" for side in "RL" for i in range(6)
    )
    assert nextage.POSE_ORDER == expected


@pytest.mark.parametrize("name", sorted(POSES_DEG))
def test_named_poses(name: str) -> None:
    # atol 1e-6: poses are clipped to the 5-decimal limit table (off: -140 deg -> -2.44346 rad).
    expected = np.radians(POSES_DEG[name])
    np.testing.assert_allclose(nextage.named_pose(name), expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(nextage.named_pose(name, "larm"), expected[9:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(nextage.named_pose(name, "rarm"), expected[3:9], rtol=0, atol=1e-6)
    with pytest.raises(KeyError, match="valid"):
        nextage.named_pose("nope")


@pytest.mark.parametrize("name", sorted(POSES_DEG))
def test_named_poses_are_within_the_joint_limits(name: str) -> None:
    pose = nextage.named_pose(name)
    for joint_name, value in zip(nextage.POSE_ORDER, pose, strict=True):
        joint = nextage.JOINT_BY_NAME[joint_name]
        assert joint.lower <= value <= joint.upper, f"{name}: {joint_name}={value!r}"
    for arm in ("larm", "rarm"):  # the 7-DoF chains the planner checks against
        chain = nextage.arm_chain(arm)
        q = nextage.arm_pose(name, arm)
        assert np.all(q >= [j.lower for j in chain]) and np.all(q <= [j.upper for j in chain])


def test_off_pose_is_clipped_onto_the_shoulder_limit() -> None:
    off = dict(zip(nextage.POSE_ORDER, nextage.named_pose("off"), strict=True))
    for joint_name in ("LARM_JOINT1", "RARM_JOINT1"):  # -140 deg = -2.44346095 rad < -2.44346
        assert off[joint_name] == nextage.JOINT_BY_NAME[joint_name].lower


def test_tcp_offsets() -> None:
    # The twin's smc_rcc hand on both arms; the lab's right smc_ft (0.191 m) is a site value.
    assert nextage.TCP_OFFSET == {"larm": 0.158, "rarm": 0.158}


@pytest.mark.parametrize(("pose", "arm", "origin", "quat", "tip199", "tip158"), FK_VECTORS)
def test_fk_vectors(pose, arm, origin, quat, tip199, tip158) -> None:
    q_torso, q_arm = _arm_q(pose, arm)
    waist_T_j5 = fk(arm, q_torso, q_arm)
    np.testing.assert_allclose(waist_T_j5[:3, 3], origin, atol=1e-3)
    got = quaternion_wxyz(waist_T_j5[:3, :3])
    assert min(np.abs(got - quat).max(), np.abs(got + quat).max()) < 1e-3
    approach = -waist_T_j5[:3, 0]
    for distance, expected in ((0.199, tip199), (0.158, tip158)):
        if expected is not None:
            np.testing.assert_allclose(waist_T_j5[:3, 3] + distance * approach, expected, atol=1e-3)
    if tip158 is not None:  # the TCP is the smc_rcc point at 0.158 m (both arms in the twin)
        np.testing.assert_allclose(tcp_pose(arm, q_torso, q_arm)[:3, 3], tip158, atol=1e-3)


def test_init_pose_tool_axis_points_down() -> None:
    for arm in ("larm", "rarm"):
        q_torso, q_arm = _arm_q("init", arm)
        tcp_z = tcp_pose(arm, q_torso, q_arm)[:3, 2]
        np.testing.assert_allclose(tcp_z, (0.002, 0, -1.0), atol=2e-3)


@pytest.mark.parametrize("arm", ["larm", "rarm"])
def test_tcp_frame_convention(arm: str) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, 7)
    j5 = fk(arm, q[0], q[1:])
    tcp = tcp_pose(arm, q[0], q[1:])
    offset = nextage.TCP_OFFSET[arm]
    np.testing.assert_allclose(tcp[:3, 2], -j5[:3, 0], atol=1e-12)  # approach = -x_J5
    np.testing.assert_allclose(tcp[:3, 0], j5[:3, 1], atol=1e-12)  # closing = y_J5
    np.testing.assert_allclose(tcp[:3, 1], np.cross(tcp[:3, 2], tcp[:3, 0]), atol=1e-12)
    np.testing.assert_allclose(tcp[:3, 3], j5[:3, 3] - offset * j5[:3, 0], atol=1e-12)
    assert np.linalg.det(tcp[:3, :3]) == pytest.approx(1.0)


@pytest.mark.parametrize("arm", ["larm", "rarm"])
def test_batched_fk_equals_single(arm: str) -> None:
    q = np.random.default_rng(4).uniform(-1.5, 1.5, (5, 7))
    batched = tcp_poses(arm, q)
    for i in range(5):
        np.testing.assert_allclose(batched[i], tcp_pose(arm, q[i, 0], q[i, 1:]), atol=1e-12)


@pytest.mark.parametrize("arm", ["larm", "rarm"])
def test_jacobian_matches_finite_differences(arm: str) -> None:
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 7)
        jac = jacobian(arm, q[0], q[1:])
        assert jac.shape == (6, 7)
        base = tcp_pose(arm, q[0], q[1:])
        numeric = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = 1e-7
            moved = tcp_pose(arm, q[0] + dq[0], q[1:] + dq[1:])
            numeric[:3, i] = (moved[:3, 3] - base[:3, 3]) / 1e-7
            numeric[3:, i] = so3_log(moved[:3, :3] @ base[:3, :3].T) / 1e-7
        np.testing.assert_allclose(jac, numeric, atol=1e-5)


def test_world_waist_helpers() -> None:
    assert WORLD_T_WAIST[2, 3] == 0.97 and np.allclose(WORLD_T_WAIST[:3, :3], np.eye(3))
    pose = np.eye(4)
    pose[:3, 3] = (0.5, 0.06, 0.919)
    waist = waist_from_world(pose)
    np.testing.assert_allclose(waist[:3, 3], (0.5, 0.06, -0.051), atol=1e-12)
    np.testing.assert_allclose(world_from_waist(waist), pose, atol=1e-12)


def test_so3_log_exp_round_trip_including_pi() -> None:
    rng = np.random.default_rng(6)
    for vec in [*rng.normal(size=(10, 3)), np.array([0, 0, np.pi]), np.array([1e-9, 0, 0])]:
        vec = vec if np.linalg.norm(vec) <= np.pi else vec / np.linalg.norm(vec) * 3.0
        rot = so3_exp(vec)
        np.testing.assert_allclose(so3_exp(so3_log(rot)), rot, atol=1e-9)


def test_kinematics_and_ik_are_pure() -> None:
    code = (
        "import sys, planner.motion.kinematics, planner.motion.ik, planner.motion.ik_lm, "
        "planner.motion.ik_seeds, planner.nextage; "
        "bad = [m for m in ('mujoco', 'mink', 'rerun', 'ruckig') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=kinematics.__file__.rsplit(
        "/planner/", 1)[0])  # fmt: skip
