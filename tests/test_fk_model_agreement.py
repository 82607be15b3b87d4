"""One robot, two descriptions: planner/nextage.py's joint table and models/kawada_nextage.

The MJCF is checked against the table number by number (the same decimal strings, so the same
doubles), and MuJoCo's kinematics of the composed twin against the planner's FK at random joint
vectors, to 1e-9 m and 1e-9 rad. The TCP site of the twin gripper must sit where the planner
puts the TCP.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from planner.motion.kinematics import WORLD_T_WAIST, joint_frames, tcp_poses
from planner.nextage import JOINTS, TCP_OFFSET, arm_chain
from twin.sim.world import TwinWorld

NEXTAGE_XML = Path(__file__).resolve().parents[1] / "models" / "kawada_nextage" / "nextage.xml"
TOL = 1e-9
N_SAMPLES = 200


def _floats(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    return default if text is None else tuple(float(x) for x in text.split())


def test_mjcf_bodies_carry_the_joint_table_exactly():
    """pos, euler (= the table's rpy; only roll is used), axis and range, equal as doubles."""
    bodies = {b.get("name"): b for b in ET.parse(NEXTAGE_XML).iter("body")}
    for j in JOINTS:
        body = bodies[j.child]
        assert body.get("quat") is None, f"{j.child}: give its rotation as euler, not a quat"
        assert _floats(body.get("pos"), (0.0, 0.0, 0.0)) == j.pos, j.name
        assert _floats(body.get("euler"), (0.0, 0.0, 0.0)) == j.rpy, j.name
        (joint,) = [e for e in body.findall("joint") if e.get("name") == j.name]
        assert _floats(joint.get("axis"), (0.0, 0.0, 1.0)) == j.axis, j.name
        assert _floats(joint.get("range"), ()) == (j.lower, j.upper), j.name
        assert bodies[j.parent] is not None
    assert _floats(bodies["WAIST"].get("pos"), ()) == tuple(WORLD_T_WAIST[:3, 3])


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) angle [rad] of a^T b for (N, 3, 3) rotations; accurate near 0 (via the skew part)."""
    r = np.einsum("nji,njk->nik", a, b)
    skew = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1)
    return np.arctan2(np.linalg.norm(skew, axis=1) / 2, (np.trace(r, axis1=1, axis2=2) - 1) / 2)


@pytest.fixture(scope="module")
def twin_world() -> TwinWorld:
    return TwinWorld([])


@pytest.mark.parametrize("arm", ["larm", "rarm"])
def test_planner_fk_equals_mujoco_at_random_joint_vectors(twin_world: TwinWorld, arm: str):
    m, d = twin_world.model, twin_world.data
    chain = arm_chain(arm)
    lower = np.array([j.lower for j in chain])
    upper = np.array([j.upper for j in chain])
    q = np.random.default_rng(2024 if arm == "larm" else 2025).uniform(lower, upper,
                                                                       (N_SAMPLES, 7))
    rot, pos = joint_frames(arm, q)  # WAIST frame
    tcp = tcp_poses(arm, q)
    bodies = [twin_world.link_body[j.child] for j in chain]
    site = twin_world.tcp_site[arm]
    w_rot, w_pos = WORLD_T_WAIST[:3, :3], WORLD_T_WAIST[:3, 3]
    mj_rot = np.empty((N_SAMPLES, 7, 3, 3))
    mj_pos = np.empty((N_SAMPLES, 7, 3))
    mj_tcp = np.empty((N_SAMPLES, 4, 4))
    for k in range(N_SAMPLES):
        for j, value in zip(chain, q[k], strict=True):
            d.qpos[twin_world.joint_qpos[j.name]] = value
        mujoco.mj_kinematics(m, d)
        mj_rot[k] = d.xmat[bodies].reshape(7, 3, 3)
        mj_pos[k] = d.xpos[bodies]
        mj_tcp[k, :3, :3] = d.site_xmat[site].reshape(3, 3)
        mj_tcp[k, :3, 3] = d.site_xpos[site]
    # planner frames are in WAIST, MuJoCo's in the world: world = WORLD_T_WAIST * waist
    pos_err = np.linalg.norm(w_pos + pos @ w_rot.T - mj_pos, axis=-1)
    rot_err = _rotation_angle((w_rot @ rot).reshape(-1, 3, 3), mj_rot.reshape(-1, 3, 3))
    tcp_pos_err = np.linalg.norm(w_pos + tcp[:, :3, 3] @ w_rot.T - mj_tcp[:, :3, 3], axis=-1)
    tcp_rot_err = _rotation_angle(w_rot @ tcp[:, :3, :3], mj_tcp[:, :3, :3])
    print(f"{arm}: link origin {pos_err.max():.2e} m, link rotation {rot_err.max():.2e} rad, "
          f"TCP {tcp_pos_err.max():.2e} m, {tcp_rot_err.max():.2e} rad "
          f"(TCP offset {TCP_OFFSET[arm]} m)")
    assert pos_err.max() < TOL and rot_err.max() < TOL
    assert tcp_pos_err.max() < TOL and tcp_rot_err.max() < TOL
