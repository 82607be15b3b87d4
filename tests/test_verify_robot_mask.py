"""planner.verify's robot primitive table against the MJCF, and its mask against a render."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.nextage import GROUPS, JOINT_NAMES
from planner.verify.robot_geometry import ROBOT_PRIMITIVES
from planner.verify.robot_mask import link_poses, project_robot_mask
from twin.cell.poses import observe_pose, observe_pose_full
from twin.sim.camera import SimDepthCamera
from twin.sim.world import TwinWorld


@pytest.fixture(scope="module")
def world() -> TwinWorld:
    return TwinWorld(["c"])


def _with_arm(arm: str, xyz: tuple[float, float, float], yaw: float) -> np.ndarray:
    q = observe_pose_full()
    q7 = solve_grasp_ik(arm, top_down_grasp_pose(np.array(xyz), yaw), observe_pose(arm)).q
    q[0] = q7[0]
    for name, value in zip(GROUPS[arm], q7[1:], strict=True):
        q[JOINT_NAMES.index(name)] = value
    return q


def test_every_robot_geom_is_in_the_table_once(world):
    m = world.model
    robot = {m.geom(g).name.removeprefix("nextage/") for g in range(m.ngeom)
             if m.body(m.geom_bodyid[g]).name.startswith("nextage/")}
    names = [p.name for p in ROBOT_PRIMITIVES]
    assert sorted(names) == sorted(robot)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_primitives_match_the_mjcf(world, seed):
    m, d = world.model, world.data
    q = np.random.default_rng(seed).uniform(-0.8, 0.8, len(JOINT_NAMES))
    world.set_robot_pose(q)
    half_open = 0.013
    for arm in ("larm", "rarm"):
        d.qpos[world.finger_qpos[arm]] = half_open
        d.qpos[world.finger_qpos[arm] + 1] = half_open
    mujoco.mj_forward(m, d)
    poses = link_poses(world.robot_q())
    kinds = {"box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
             "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
    for p in ROBOT_PRIMITIVES:
        g = m.geom("nextage/" + p.name).id
        pose = poses[p.link]
        centre = pose[:3, :3] @ (np.array(p.pos) + half_open * np.array(p.slide)) + pose[:3, 3]
        rot = pose[:3, :3] @ np.array(p.rot)
        mj_rot = d.geom_xmat[g].reshape(3, 3)
        assert m.geom_type[g] == kinds[p.kind], p.name
        np.testing.assert_allclose(centre, d.geom_xpos[g], atol=1e-5, err_msg=p.name)
        if p.kind == "box":
            np.testing.assert_allclose(rot, mj_rot, atol=1e-5, err_msg=p.name)
            np.testing.assert_allclose(p.size, m.geom_size[g], atol=1e-7, err_msg=p.name)
        else:  # round: only the axis (up to sign) and radius / half length matter
            assert abs(abs(rot[:, 2] @ mj_rot[:, 2]) - 1) < 1e-8, p.name
            np.testing.assert_allclose(p.size[:2], m.geom_size[g][:2], atol=1e-7, err_msg=p.name)


POSES = {
    "observe": lambda: observe_pose_full(),
    "over_bin_low": lambda: _with_arm("larm", (0.55, 0.10, 0.95), 0.5),
    "over_bin_high": lambda: _with_arm("larm", (0.45, 0.00, 1.10), 1.0),
    "tray_drop": lambda: _with_arm("larm", (0.45, 0.385, 1.169), 0.0),
    "tray_low": lambda: _with_arm("larm", (0.45, 0.385, 0.98), 0.0),
    "table_patch": lambda: _with_arm("larm", (0.295, 0.385, 0.94), 0.0),
    "rarm_bin": lambda: _with_arm("rarm", (0.55, -0.05, 0.97), -0.3),
}


@pytest.mark.parametrize("name", sorted(POSES))
def test_mask_covers_rendered_robot(world, name):
    m, d = world.model, world.data
    world.set_robot_pose(POSES[name]())
    for arm in ("larm", "rarm"):  # fingers half open, somewhere in the swept range
        d.qpos[world.finger_qpos[arm]] = 0.01
        d.qpos[world.finger_qpos[arm] + 1] = 0.01
    mujoco.mj_forward(m, d)
    cam = SimDepthCamera(world)
    with mujoco.Renderer(m, height=cam.cfg.height, width=cam.cfg.width) as r:
        r.enable_segmentation_rendering()
        r.update_scene(d, camera=cam.camera_id)
        seg = r.render()
    robot_geom = np.array([m.body(m.geom_bodyid[g]).name.startswith("nextage/")
                           for g in range(m.ngeom)])
    ids = seg[..., 0]
    rendered = ((seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
                & robot_geom[np.clip(ids, 0, m.ngeom - 1)])
    mask = project_robot_mask(world.robot_q(), cam.world_T_cam, cam.intrinsics,
                              (cam.cfg.height, cam.cfg.width), margin_px=0)
    assert rendered.sum() > 1000
    assert (mask & rendered).sum() / rendered.sum() >= 0.98
    # and not absurdly larger than the robot's image (a convex-hull silhouette per primitive)
    assert mask.sum() < 3.0 * rendered.sum()
