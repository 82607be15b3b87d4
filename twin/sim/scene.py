"""Compose the cell with dm_control.mjcf: cell + NEXTAGE + one gripper per wrist + parts.

Attachment scopes the names (dm_control prefixes "<model>/"): robot joints become
"nextage/LARM_JOINT0", the grippers "nextage/larm_hand/...", parts are free bodies "part0/",
"part1/", ... (each a compound of capsules/boxes), and "lifter" is a mocap body with one
inactive weld per part, for the tangle oracle. Nothing downstream types these scoped names:
``compose_cell`` keeps the mjcf elements it composes and ``CellNames`` holds their
``full_identifier`` strings, from which ``TwinWorld`` resolves every id.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import mujoco
from dm_control import mjcf

from planner.layout import CellLayout, default_cell_layout
from planner.nextage import JOINTS
from twin.sim.cell_mjcf import apply_layout
from twin.sim.part_check import check_fits_bin
from twin.sim.parts import PartShape, load_shape, part_mjcf
from twin.sim.paths import CELL_XML, GRIPPER_XML, NEXTAGE_XML, require

ARMS = ("larm", "rarm")
PARKING_Z = 0.0005  # m; parts not in play lie on the floor (this high), 10 m from the cell
PARKING_XY = (10.0, 10.0)


@dataclass(frozen=True, slots=True)
class CellNames:
    """Full MJCF identifiers (``element.full_identifier``) of what the twin looks up by name.

    Attributes:
        robot: the robot's attachment frame (the body all robot links hang from).
        links: link name (``WAIST``, ``LARM_JOINT5_Link``, ...) -> body.
        joints: hrpsys joint name -> robot joint.
        actuators: hrpsys joint name -> its position actuator.
        gripper: arm -> gripper actuator.
        fingers: arm -> (left, right) finger joints.
        finger_geoms: arm -> (left, right) finger pad geoms.
        tcp: arm -> TCP site.
        lifter: the tangle oracle's mocap body.
        parts: per part slot, its free body (the attachment frame).
        part_links: per part slot, the child body with the geoms and the mass.
        welds: per part slot, its lifter weld.
    """

    robot: str
    links: Mapping[str, str]
    joints: Mapping[str, str]
    actuators: Mapping[str, str]
    gripper: Mapping[str, str]
    fingers: Mapping[str, tuple[str, str]]
    finger_geoms: Mapping[str, tuple[str, str]]
    tcp: Mapping[str, str]
    lifter: str
    parts: tuple[str, ...]
    part_links: tuple[str, ...]
    welds: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class CellModel:
    """A compiled cell.

    Attributes:
        model: the compiled MuJoCo model.
        xml: the composed MJCF (for export and debugging).
        part_kinds: kind of each part slot, e.g. ("s", "c", ...).
        part_shapes: geometry of each part slot.
        names: identifiers of the robot, hands, parts and lifter in ``model``.
        layout: the cell layout the model was built from.
    """

    model: mujoco.MjModel
    xml: str
    part_kinds: tuple[str, ...]
    part_shapes: tuple[PartShape, ...]
    names: CellNames
    layout: CellLayout


def compose_cell(part_kinds: Sequence[str], layout: CellLayout | None = None
                 ) -> mjcf.RootElement:
    """Return the MJCF root of the full cell with one free part per entry of ``part_kinds``,
    its table, bin, trays and camera placed by ``layout`` (default: config/cell.toml)."""
    return _compose(part_kinds, layout or default_cell_layout())[0]


def _compose(part_kinds: Sequence[str], layout: CellLayout
             ) -> tuple[mjcf.RootElement, CellNames]:
    arena = mjcf.from_path(str(require(CELL_XML)))
    apply_layout(arena, layout)
    robot = mjcf.from_path(str(require(NEXTAGE_XML)))
    hands = {}
    for arm in ARMS:
        hand = mjcf.from_path(str(require(GRIPPER_XML)))
        hand.model = f"{arm}_hand"
        robot.find("site", f"{arm}_mount").attach(hand)
        hands[arm] = hand
    robot_frame = arena.worldbody.attach(robot)

    lifter = arena.worldbody.add("body", name="lifter", mocap=True, pos=[0, 0, 3.0])
    lifter.add("site", name="lifter", size=[0.005], group=4)
    shapes = {kind: load_shape(kind) for kind in set(part_kinds)}
    for kind, shape in shapes.items():
        check_fits_bin(shape, layout, kind)  # a user's part file may not fit this cell's bin
    frames, links, welds = [], [], []
    for i, kind in enumerate(part_kinds):
        part = part_mjcf(shapes[kind], f"part{i}")
        frame = arena.worldbody.attach(part)
        frame.pos = [PARKING_XY[0] + 0.3 * i, PARKING_XY[1], PARKING_Z]
        frame.add("freejoint")
        # Weld the massive child body, not the massless attachment frame: MuJoCo sizes the
        # constraint's softness from the body's inverse weight, which is huge for a frame
        # with no mass of its own.
        link = part.find("body", "part")
        welds.append(arena.equality.add("weld", name=f"lift{i}", body1=lifter, body2=link,
                                        active=False, solref=[0.004, 1]))
        frames.append(frame)
        links.append(link)

    def ids(elements: Mapping[str, mjcf.Element]) -> Mapping[str, str]:
        return MappingProxyType({k: e.full_identifier for k, e in elements.items()})

    def pair(arm: str, kind: str) -> tuple[str, str]:
        left, right = (hands[arm].find(kind, f"finger_{s}") for s in ("left", "right"))
        return (left.full_identifier, right.full_identifier)

    robot_names = [j.name for j in JOINTS]
    names = CellNames(
        robot=robot_frame.full_identifier,
        links=ids({n: robot.find("body", n) for n in ("WAIST", *(j.child for j in JOINTS))}),
        joints=ids({n: robot.find("joint", n) for n in robot_names}),
        actuators=ids({n: robot.find("actuator", n) for n in robot_names}),
        gripper=ids({a: hands[a].find("actuator", "gripper") for a in ARMS}),
        fingers=MappingProxyType({a: pair(a, "joint") for a in ARMS}),
        finger_geoms=MappingProxyType({a: pair(a, "geom") for a in ARMS}),
        tcp=ids({a: hands[a].find("site", "tcp") for a in ARMS}),
        lifter=lifter.full_identifier,
        parts=tuple(f.full_identifier for f in frames),
        part_links=tuple(b.full_identifier for b in links),
        welds=tuple(w.full_identifier for w in welds),
    )
    return arena, names


def build_cell(part_kinds: Sequence[str], layout: CellLayout | None = None) -> CellModel:
    """Compose and compile the cell laid out as ``layout`` (default: config/cell.toml)."""
    layout = layout or default_cell_layout()
    arena, names = _compose(part_kinds, layout)
    xml = arena.to_xml_string()
    model = mujoco.MjModel.from_xml_string(xml, arena.get_assets())
    return CellModel(
        model=model,
        xml=xml,
        part_kinds=tuple(part_kinds),
        part_shapes=tuple(load_shape(k) for k in part_kinds),
        names=names,
        layout=layout,
    )
