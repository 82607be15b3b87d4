"""One gripper spec: the MJCF, the planner's hand, the robot mask and the twin agree with it."""

from __future__ import annotations

import dataclasses

import mujoco
import pytest

from planner.config import HandConfig
from planner.gripper import GRIPPER, GripperSpec
from planner.nextage import TCP_OFFSET
from planner.verify.robot_geometry import FINGER_HALF_OPEN_MAX, ROBOT_PRIMITIVES
from twin.sim.driver import GRIPPER_OPEN_CTRL
from twin.sim.paths import GRIPPER_XML, MODELS_DIR


@pytest.fixture(scope="module")
def hand() -> mujoco.MjModel:
    assert GRIPPER_XML == MODELS_DIR / GRIPPER.mjcf
    return mujoco.MjModel.from_xml_path(str(GRIPPER_XML))


def test_the_mjcf_is_the_spec(hand):
    """Sizes and positions compiled from gripper.xml equal the spec's numbers exactly."""
    g = GRIPPER
    fx = g.finger_half[0]
    for name, x in (("finger_left", fx), ("finger_right", -fx)):
        geom = hand.geom(name)
        assert tuple(geom.size) == g.finger_half
        assert tuple(geom.pos) == (x, 0.0, g.finger_center_z)
        joint = hand.joint(name)
        assert tuple(joint.range) == (0.0, g.half_opening)
    assert tuple(hand.geom("body").size) == g.body_half
    assert tuple(hand.geom("body").pos) == (0.0, 0.0, g.body_center_z)
    mount = hand.geom("mount")
    assert mount.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert tuple(mount.size[:2]) == (g.mount_radius, g.mount_half_length)
    assert tuple(mount.pos) == (0.0, 0.0, g.mount_center_z)
    assert tuple(hand.site("tcp").pos) == (0.0, 0.0, g.tcp_offset)
    assert hand.actuator("gripper").ctrlrange[1] == g.half_opening
    assert hand.ngeom == 4  # nothing in the MJCF that the spec does not describe


def test_planner_hand_and_twin_are_derived_from_the_spec():
    hand = HandConfig()
    assert (hand.finger_length, hand.finger_width, hand.max_opening) == (0.025, 0.008, 0.048)
    assert (hand.finger_height, hand.body_width, hand.body_depth) == (0.066, 0.084, 0.060)
    assert hand.max_opening == GRIPPER.max_opening
    assert hand.finger_width == GRIPPER.finger_width
    assert dict(TCP_OFFSET) == {"larm": GRIPPER.tcp_offset, "rarm": GRIPPER.tcp_offset}
    assert GRIPPER_OPEN_CTRL == FINGER_HALF_OPEN_MAX == GRIPPER.max_opening / 2


def test_robot_mask_hand_primitives_come_from_the_spec():
    g = GRIPPER
    for side in ("larm", "rarm"):
        prim = {p.name.split("/")[1]: p for p in ROBOT_PRIMITIVES
                if p.name.startswith(f"{side}_hand/")}
        assert sorted(prim) == ["body", "finger_left", "finger_right", "mount"]
        assert prim["finger_left"].size == g.finger_half
        assert prim["finger_left"].pos == (-g.finger_center_z, g.finger_half[0], 0.0)
        assert prim["finger_right"].pos == (-g.finger_center_z, -g.finger_half[0], 0.0)
        assert prim["body"].size == g.body_half and prim["body"].pos[0] == -g.body_center_z
        assert prim["mount"].size == (g.mount_radius, g.mount_half_length, 0.0)


def test_a_spec_that_cannot_be_is_refused():
    with pytest.raises(ValueError, match="every size and the TCP offset must be > 0"):
        dataclasses.replace(GRIPPER, max_opening=-0.048)
    with pytest.raises(ValueError, match="must sit at the fingertips"):
        dataclasses.replace(GRIPPER, tcp_offset=0.25)
    wide = dataclasses.replace(GRIPPER, name="wide", body_half=(0.05, 0.04, 0.0125))
    assert isinstance(wide, GripperSpec)
    assert (wide.body_width, wide.body_depth) == (0.1, 0.08)
