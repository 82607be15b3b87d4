"""Parts as data: a centreline polyline plus a cross-section becomes one compound MJCF body.

A new part shape is a new JSON file in models/parts/, not new code. Each polyline edge becomes
one capsule (round wire) or one box (flat strip). Convex-hull meshes would fill in the hooks
and make entanglement impossible (docs/twin-physics.md §3), so no meshes are used for collision.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
from dm_control import mjcf

from twin.errors import PartFileError
from twin.sim.part_check import check_hand, parse_part
from twin.sim.paths import PARTS_DIR, require

PART_KINDS: dict[str, str] = {"c": "c_shape", "s": "s_shape"}

# Contact classes: parts collide with everything (contype 1, conaffinity 3).
_PART_CONTYPE, _PART_CONAFFINITY = 1, 3
_OVERLAP = 0.0005  # m, extra length per box so neighbouring chords overlap (mujoco #436)


@dataclass(frozen=True, slots=True)
class PartShape:
    """A part's geometry as data.

    Attributes:
        name: shape name (file stem).
        centreline: (N, 3) polyline nodes [m], centred on the part's centre of mass.
        section: "circle" (capsules) or "rect" (boxes).
        diameter: wire diameter [m] (circle) or strip width [m] (rect, in the part's plane).
        height: strip height [m] along the part's normal (rect only).
        density: [kg/m^3].
        rgba: display colour.
        data_origin: (3,) where the data file's origin (e.g. a ring's centre) lies in the
            part frame [m].
    """

    name: str
    centreline: npt.NDArray[np.float64]
    section: Literal["circle", "rect"]
    diameter: float
    height: float
    density: float
    rgba: tuple[float, float, float, float]
    data_origin: npt.NDArray[np.float64]

    @property
    def length(self) -> float:
        """Centreline length [m]."""
        return float(np.linalg.norm(np.diff(self.centreline, axis=0), axis=1).sum())

    @property
    def area(self) -> float:
        """Cross-section area [m^2]."""
        if self.section == "circle":
            return float(np.pi * self.diameter**2 / 4)
        return self.diameter * self.height

    @property
    def mass(self) -> float:
        """Mass [kg] of the wire or strip."""
        return self.length * self.area * self.density

    @property
    def thickness(self) -> float:
        """Extent [m] along the part normal (z) when lying flat: the section for a flat part,
        plus the centreline's own z extent for a 3-D one (a coil spring on its side)."""
        section = self.diameter if self.section == "circle" else self.height
        return float(np.ptp(self.centreline[:, 2])) + section

    @property
    def min_section(self) -> float:
        """The thinnest extent [m] of the cross-section: a wire's diameter, a strip's
        thickness (the narrowest finger gap a part of this shape leaves)."""
        return self.diameter if self.section == "circle" else min(self.diameter, self.height)

    @property
    def bounding_radius(self) -> float:
        """Radius [m] of a sphere around the origin that contains the whole part."""
        r = np.linalg.norm(self.centreline, axis=1).max()
        return float(r + 0.5 * max(self.diameter, self.height))


def _segment_volumes(pts: npt.NDArray[np.float64], area: float) -> npt.NDArray[np.float64]:
    return np.linalg.norm(np.diff(pts, axis=0), axis=1) * area


def part_file(kind: str, parts_dir: Path = PARTS_DIR) -> Path:
    """The JSON file of a part kind: "c"/"s", a file stem in ``parts_dir`` ("u_hook") or a path
    to a user's part file ("my/hook.json").

    Raises:
        PartFileError: no such file.
    """
    stem = PART_KINDS.get(kind, kind)
    if stem.endswith(".json") or "/" in stem or "\\" in stem:
        path = Path(stem).expanduser()
        if not path.is_file():
            raise PartFileError(f"part file {kind}: no such file")
        return path.resolve()
    path = parts_dir / f"{stem}.json"
    if not path.is_file():
        known = sorted(set(PART_KINDS) | {p.stem for p in parts_dir.glob("*.json")})
        raise PartFileError(f"unknown part kind {kind!r}; valid kinds: {', '.join(known)}, "
                            "or a part file (.json)")
    return path


def load_shape(kind: str, parts_dir: Path = PARTS_DIR) -> PartShape:
    """Load and check a part shape by kind ("c", "s"), file stem ("c_shape") or file path.

    Raises:
        PartFileError: unknown kind, unreadable file, or a part the twin cannot use
            (``twin.sim.part_check``; the message is one line and says why).
    """
    path = part_file(kind, parts_dir)
    try:
        data = json.loads(require(path).read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise PartFileError(f"part file {path}: cannot be read ({e})") from None
    except json.JSONDecodeError as e:
        raise PartFileError(f"part file {path}: not JSON ({e.msg}, line {e.lineno})") from None
    return shape_from_data(data, str(path))


def shape_from_data(data: object, source: str) -> PartShape:
    """A checked PartShape from a part file's parsed JSON (``source`` names it in errors).

    Raises:
        PartFileError: missing or malformed keys, or geometry the twin cannot use.
    """
    spec = parse_part(data, source)
    pts = spec.centreline_mm / 1000.0
    section = spec.section
    diameter, height = spec.width_mm / 1000.0, spec.height_mm / 1000.0
    area = np.pi * diameter**2 / 4 if section == "circle" else diameter * height
    # Centre on the centre of mass (segment midpoints weighted by volume) so that the free
    # joint's origin is the COM and spawn rotations do not swing the part around.
    vol = _segment_volumes(pts, area)
    com = ((pts[1:] + pts[:-1]) / 2 * vol[:, None]).sum(0) / vol.sum()
    shape = PartShape(
        name=spec.name,
        centreline=pts - com,
        section=section,
        diameter=diameter,
        height=height,
        density=spec.density,
        rgba=spec.rgba,
        data_origin=-com,
    )
    check_hand(shape, source)
    return shape


def part_mjcf(shape: PartShape, model_name: str) -> mjcf.RootElement:
    """Build a joint-free MJCF model of one part (attach it with a freejoint frame).

    The body is named "part"; once attached as ``model_name`` it is ``"<model_name>/part"``.
    """
    root = mjcf.RootElement(model=model_name)
    body = root.worldbody.add("body", name="part")
    pts = shape.centreline
    common = dict(
        contype=_PART_CONTYPE,
        conaffinity=_PART_CONAFFINITY,
        rgba=list(shape.rgba),
        friction=[0.5, 0.005, 0.0001],  # steel on steel, dry
        solref=[0.005, 1],
        condim=3,
    )
    # Geom masses from the wire's own volume: capsule end caps overlap at every node, so
    # density alone would make the part ~35 % too heavy.
    masses = _segment_volumes(pts, shape.area) * shape.density
    for i, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
        if shape.section == "circle":
            body.add("geom", name=f"g{i}", type="capsule", fromto=list(np.r_[a, b]),
                     size=[shape.diameter / 2], mass=float(masses[i]), **common)
        else:
            d = b - a
            length = float(np.linalg.norm(d))
            yaw = float(np.arctan2(d[1], d[0]))
            body.add("geom", name=f"g{i}", type="box", pos=list((a + b) / 2),
                     euler=[0, 0, yaw],
                     size=[length / 2 + _OVERLAP, shape.diameter / 2, shape.height / 2],
                     mass=float(masses[i]), **common)
    return root


def write_part_models(parts_dir: Path = PARTS_DIR) -> list[Path]:
    """Regenerate models/parts/<shape>.xml and models/parts/scene.xml from the JSON files."""
    written = []
    arena = mjcf.RootElement(model="parts scene")
    arena.worldbody.add("light", pos=[0, 0, 1], dir=[0, 0, -1], directional=True)
    arena.worldbody.add("geom", name="floor", type="plane", size=[0.5, 0.5, 0.05])
    for i, json_path in enumerate(sorted(parts_dir.glob("*.json"))):
        shape = load_shape(json_path.stem, parts_dir)
        model = part_mjcf(shape, shape.name)
        out = parts_dir / f"{shape.name}.xml"
        out.write_text(model.to_xml_string(pretty_print=True))
        written.append(out)
        frame = arena.worldbody.attach(part_mjcf(shape, shape.name))
        frame.pos = [0.12 * i, 0, 0.05]
        frame.add("freejoint")
    scene = parts_dir / "scene.xml"
    scene.write_text(arena.to_xml_string(pretty_print=True))
    written.append(scene)
    return written


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for p in write_part_models():
        logging.getLogger(__name__).info("wrote %s", p)
