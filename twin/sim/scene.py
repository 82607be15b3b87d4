"""Compose the cell with dm_control.mjcf: cell + NEXTAGE + one gripper per wrist + parts.

Scoped names after composition (dm_control attaches with a "<model>/" prefix):
    robot joints      "nextage/LARM_JOINT0", ...        (actuators have the joint's name)
    grippers          "nextage/larm_hand/..." and "nextage/rarm_hand/..."
    TCP sites         "nextage/larm_hand/tcp", "nextage/rarm_hand/tcp"
    parts             free bodies "part0/", "part1/", ... (each a compound of capsules/boxes)
    lifter            a mocap body with one inactive weld per part, for the tangle oracle
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
from dm_control import mjcf

from twin.sim.parts import PartShape, load_shape, part_mjcf
from twin.sim.paths import CELL_XML, GRIPPER_XML, NEXTAGE_XML, require

ARMS = ("larm", "rarm")
PARKING_Z = 0.0005  # m; parts not in play lie on the floor (this high), 10 m from the cell
PARKING_XY = (10.0, 10.0)


@dataclass(frozen=True, slots=True)
class CellModel:
    """A compiled cell.

    Attributes:
        model: the compiled MuJoCo model.
        xml: the composed MJCF (for export and debugging).
        part_kinds: kind of each part slot, e.g. ("s", "c", ...).
        part_shapes: geometry of each part slot.
    """

    model: mujoco.MjModel
    xml: str
    part_kinds: tuple[str, ...]
    part_shapes: tuple[PartShape, ...]


def part_name(i: int) -> str:
    """Scoped free-body name of part slot ``i``."""
    return f"part{i}/"


def compose_cell(part_kinds: Sequence[str]) -> mjcf.RootElement:
    """Return the MJCF root of the full cell with one free part per entry of ``part_kinds``."""
    arena = mjcf.from_path(str(require(CELL_XML)))
    robot = mjcf.from_path(str(require(NEXTAGE_XML)))
    for arm in ARMS:
        hand = mjcf.from_path(str(require(GRIPPER_XML)))
        hand.model = f"{arm}_hand"
        robot.find("site", f"{arm}_mount").attach(hand)
    arena.worldbody.attach(robot)

    lifter = arena.worldbody.add("body", name="lifter", mocap=True, pos=[0, 0, 3.0])
    lifter.add("site", name="lifter", size=[0.005], group=4)
    shapes = {kind: load_shape(kind) for kind in set(part_kinds)}
    for i, kind in enumerate(part_kinds):
        part = part_mjcf(shapes[kind], f"part{i}")
        frame = arena.worldbody.attach(part)
        frame.pos = [PARKING_XY[0] + 0.3 * i, PARKING_XY[1], PARKING_Z]
        frame.add("freejoint")
        # Weld the massive child body, not the massless attachment frame: MuJoCo sizes the
        # constraint's softness from the body's inverse weight, which is huge for a frame
        # with no mass of its own.
        arena.equality.add("weld", name=f"lift{i}", body1=lifter, body2=part.find("body", "part"),
                           active=False, solref=[0.004, 1])
    return arena


def build_cell(part_kinds: Sequence[str]) -> CellModel:
    """Compose and compile the cell."""
    arena = compose_cell(part_kinds)
    xml = arena.to_xml_string()
    model = mujoco.MjModel.from_xml_string(xml, arena.get_assets())
    return CellModel(
        model=model,
        xml=xml,
        part_kinds=tuple(part_kinds),
        part_shapes=tuple(load_shape(k) for k in part_kinds),
    )
