"""The MJCF models: kinematics, limits, gripper, and that every scene steps cleanly."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.errors import ModelNotFoundError
from twin.sim.paths import MODELS_DIR, require
from twin.sim.world import TwinWorld

SCENES = sorted(MODELS_DIR.glob("*/scene.xml"))

# docs/cell.md §1.2, typed again here (not imported) so a typo in either place fails the test.
LIMITS_DEG = {
    "CHEST_JOINT0": (-163, 163), "HEAD_JOINT0": (-70, 70), "HEAD_JOINT1": (-20, 70),
    "LARM_JOINT0": (-88, 88), "LARM_JOINT1": (-140, 60), "LARM_JOINT2": (-158, 0),
    "LARM_JOINT3": (-105, 165), "LARM_JOINT4": (-100, 100), "LARM_JOINT5": (-163, 163),
    "RARM_JOINT0": (-88, 88), "RARM_JOINT1": (-140, 60), "RARM_JOINT2": (-158, 0),
    "RARM_JOINT3": (-165, 105), "RARM_JOINT4": (-100, 100), "RARM_JOINT5": (-163, 163),
}  # fmt: skip

# docs/cell.md §1.4 FK test vectors: (pose, arm) -> J5 origin in WAIST, J5 quat (w, x, y, z).
_INIT_L = [0.6, 0, -100, -15.2, 9.4, -3.2]
_INIT_R = [-0.6, 0, -100, 15.2, 9.4, 3.2]
FK_VECTORS = [
    ({}, "LARM", (-0.0770, 0.0879, -0.2097), (0.9914, -0.1305, 0, 0)),
    ({}, "RARM", (-0.0770, -0.0879, -0.2097), (0.9914, 0.1305, 0, 0)),
    ({"LARM_JOINT2": -130}, "LARM", (0.2985, 0.2109, 0.2490), (0.4190, -0.0552, -0.8986, 0.1183)),
    ({f"LARM_JOINT{i}": v for i, v in enumerate(_INIT_L)}, "LARM", (0.3256, 0.1824, 0.0676),
     (0.7065, -0.0001, -0.7077, 0)),
    ({f"RARM_JOINT{i}": v for i, v in enumerate(_INIT_R)}, "RARM", (0.3256, -0.1824, 0.0676),
     (0.7065, 0.0001, -0.7077, 0)),
    ({"LARM_JOINT0": -25, "LARM_JOINT1": -140, "LARM_JOINT2": -150, "LARM_JOINT3": -45}, "LARM",
     (-0.0966, 0.3613, 0.4570), (0.6523, -0.1863, 0.4987, -0.5396)),
]  # fmt: skip


@pytest.fixture(scope="module")
def nextage():
    return mujoco.MjModel.from_xml_path(str(MODELS_DIR / "kawada_nextage" / "scene.xml"))


@pytest.mark.parametrize("pose,arm,pos,quat", FK_VECTORS)
def test_forward_kinematics_matches_reference_vectors(nextage, pose, arm, pos, quat):
    d = mujoco.MjData(nextage)
    for name, deg in pose.items():
        d.qpos[nextage.joint(name).qposadr[0]] = np.deg2rad(deg)
    mujoco.mj_kinematics(nextage, d)
    body = nextage.body(f"{arm}_JOINT5_Link").id
    waist = nextage.body("WAIST").id
    got = d.xpos[body] - d.xpos[waist]
    assert np.allclose(got, pos, atol=1e-3), got
    q = d.xquat[body] * np.sign(d.xquat[body][0])
    assert np.allclose(q, quat, atol=2e-3), q


def test_joint_limits_equal_the_table(nextage):
    assert nextage.njnt == 15
    for name, (lo, hi) in LIMITS_DEG.items():
        rng = nextage.jnt_range[nextage.joint(name).id]
        assert np.allclose(np.rad2deg(rng), (lo, hi), atol=0.01), name
        act = nextage.actuator(name)
        assert np.allclose(nextage.actuator_ctrlrange[act.id], rng)


def test_named_keyframes_exist_and_are_inside_limits(nextage):
    names = {nextage.key(i).name for i in range(nextage.nkey)}
    assert {"init", "factory", "off"} <= names
    for i in range(nextage.nkey):
        q = nextage.key_qpos[i]
        assert np.all(q >= nextage.jnt_range[:, 0] - 1e-9)
        assert np.all(q <= nextage.jnt_range[:, 1] + 1e-9)


@pytest.mark.parametrize("scene", SCENES, ids=[p.parent.name for p in SCENES])
def test_every_scene_steps_under_random_control_without_warnings(scene):
    m = mujoco.MjModel.from_xml_path(str(scene))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T if m.nu else (np.zeros(0), np.zeros(0))
    for _ in range(10):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, nstep=50)
    assert np.all(np.isfinite(d.qpos))
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]


def test_gripper_opens_to_48mm_and_closes_force_limited():
    world = TwinWorld([])
    m, d = world.model, world.data
    for arm in ("larm", "rarm"):
        d.ctrl[world.gripper_act[arm]] = 0.024
    world.step(300)
    assert world.finger_opening("larm") == pytest.approx(0.048, abs=5e-4)
    d.ctrl[world.gripper_act["larm"]] = m.actuator_ctrlrange[world.gripper_act["larm"], 0]
    world.step(300)
    assert world.finger_opening("larm") < 0.001
    assert abs(d.actuator_force[world.gripper_act["larm"]]) <= 40.0 + 1e-6


def test_tcp_site_is_at_the_documented_offset():
    world = TwinWorld([])
    m, d = world.model, world.data
    mujoco.mj_kinematics(m, d)
    for arm, offset in (("larm", 0.158), ("rarm", 0.158)):
        j5 = world.link_body[f"{arm.upper()}_JOINT5_Link"]
        tcp = d.site_xpos[world.tcp_site[arm]]
        x_axis = d.xmat[j5].reshape(3, 3)[:, 0]
        assert np.allclose(tcp, d.xpos[j5] - offset * x_axis, atol=1e-9)


def test_missing_model_file_names_what_exists(tmp_path: Path):
    with pytest.raises(ModelNotFoundError, match="not found"):
        require(MODELS_DIR / "kawada_nextage" / "no_such_robot.xml")


def test_part_models_are_up_to_date_with_their_centreline_data(tmp_path: Path):
    import shutil

    from twin.sim.parts import write_part_models

    for p in (MODELS_DIR / "parts").glob("*.json"):
        shutil.copy(p, tmp_path / p.name)
    for path in write_part_models(tmp_path):
        committed = MODELS_DIR / "parts" / path.name
        assert committed.read_text() == path.read_text(), f"regenerate {committed}"
