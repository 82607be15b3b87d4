"""The cell's layout, described once: table, bin, output trays, staging spots, camera, buffer.

``config/cell.toml`` is the one source (the twin is built from it, the cycle, the camera check
and the real run read it). This module loads and validates it; it imports no simulator, so the
real cell reads the same description. Every length is in metres, in the cell (world) frame:
floor at z = 0, x forward, y to the robot's left, z up. Boxes are axis-aligned with that frame.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar, cast

from planner.nextage import ArmName

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
ARMS: tuple[ArmName, ...] = ("larm", "rarm")
DEFAULT_CELL_FILE = "cell.toml"  # resource name of the shipped default (config/cell.toml)
T = TypeVar("T")


def nm(value: float) -> float:
    """``value`` [m] rounded to the nanometre: sums of decimal lengths (0.911 + 0.128) then equal
    the decimal value (1.039) bit for bit, as written in the MJCF and the configs."""
    return round(value, 9)


class CellLayoutError(ValueError):
    """A cell layout file or value is missing, malformed or geometrically impossible."""


def _finite(where: str, value: float, *, positive: bool = False) -> None:
    if not math.isfinite(value):
        raise CellLayoutError(f"{where} must be finite, got {value}")
    if positive and not value > 0:
        raise CellLayoutError(f"{where} must be > 0, got {value}")


@dataclass(frozen=True, slots=True)
class Rect:
    """An axis-aligned rectangle in the world x-y plane [m]: centre and half extents."""

    center: Vec2
    half: Vec2

    @property
    def lo(self) -> Vec2:
        return (nm(self.center[0] - self.half[0]), nm(self.center[1] - self.half[1]))

    @property
    def hi(self) -> Vec2:
        return (nm(self.center[0] + self.half[0]), nm(self.center[1] + self.half[1]))

    def overlaps(self, other: Rect) -> bool:
        """True when the interiors intersect (touching edges do not count)."""
        return all(abs(self.center[i] - other.center[i]) < self.half[i] + other.half[i] - 1e-12
                   for i in (0, 1))

    def contains(self, other: Rect) -> bool:
        """True when ``other`` lies inside this rectangle (edges may touch)."""
        return all(self.lo[i] - 1e-12 <= other.lo[i] and other.hi[i] <= self.hi[i] + 1e-12
                   for i in (0, 1))

    def contains_point(self, xy: Vec2) -> bool:
        return all(abs(xy[i] - self.center[i]) <= self.half[i] + 1e-12 for i in (0, 1))


@dataclass(frozen=True, slots=True, kw_only=True)
class Table:
    """The table top the containers stand on.

    Attributes:
        center_xy: (2,) centre of the top [m].
        size_xy: (2,) full extents of the top along world x and y [m].
        top_z: height of the top surface above the floor [m].
        thickness: thickness of the top slab [m].
    """

    center_xy: Vec2
    size_xy: Vec2
    top_z: float
    thickness: float

    def __post_init__(self) -> None:
        for i, v in enumerate(self.center_xy):
            _finite(f"table.center_xy_m[{i}]", v)
        for i, v in enumerate(self.size_xy):
            _finite(f"table.size_xy_m[{i}]", v, positive=True)
        _finite("table.thickness_m", self.thickness, positive=True)
        _finite("table.top_z_m", self.top_z)
        if self.top_z <= self.thickness:
            raise CellLayoutError(f"table.top_z_m ({self.top_z}) must be above its thickness "
                                  f"({self.thickness}): the top stands on legs on the floor")

    @property
    def footprint(self) -> Rect:
        return Rect(self.center_xy, (nm(self.size_xy[0] / 2), nm(self.size_xy[1] / 2)))


@dataclass(frozen=True, slots=True, kw_only=True)
class Container:
    """An open box standing on the table: the bin, an output tray or a buffer bin.

    Attributes:
        name: "bin", "tray.larm", ... (for error messages).
        center_xy: (2,) centre [m].
        inner_size_xy: (2,) inner (free) extents between the walls along x and y [m].
        wall_height: height of the walls' top (the rim) above the table top [m].
        wall_thickness: thickness of each wall [m].
        floor_thickness: thickness of the floor [m]: the inner floor is this high above the
            table top.
        base_z: height of the container's underside (the table top) [m].
    """

    name: str
    center_xy: Vec2
    inner_size_xy: Vec2
    wall_height: float
    wall_thickness: float
    floor_thickness: float
    base_z: float

    def __post_init__(self) -> None:
        for i, v in enumerate(self.center_xy):
            _finite(f"{self.name}.center_xy_m[{i}]", v)
        for i, v in enumerate(self.inner_size_xy):
            _finite(f"{self.name}.inner_size_xy_m[{i}]", v, positive=True)
        _finite(f"{self.name}.wall_height_m", self.wall_height, positive=True)
        _finite(f"{self.name}.wall_thickness_m", self.wall_thickness, positive=True)
        _finite(f"{self.name}.floor_thickness_m", self.floor_thickness, positive=True)
        _finite(f"{self.name}.base_z", self.base_z)
        if self.floor_thickness >= self.wall_height:
            raise CellLayoutError(f"{self.name}: floor_thickness_m ({self.floor_thickness}) must "
                                  f"be below wall_height_m ({self.wall_height})")

    @property
    def inner_half(self) -> Vec2:
        """(2,) half extents of the interior [m]."""
        return (nm(self.inner_size_xy[0] / 2), nm(self.inner_size_xy[1] / 2))

    @property
    def outer_half(self) -> Vec2:
        """(2,) half extents of the outside of the walls [m]."""
        return (nm(self.inner_size_xy[0] / 2 + self.wall_thickness),
                nm(self.inner_size_xy[1] / 2 + self.wall_thickness))

    @property
    def floor_z(self) -> float:
        """World z of the inner floor's surface [m]."""
        return nm(self.base_z + self.floor_thickness)

    @property
    def rim_z(self) -> float:
        """World z of the walls' top [m]."""
        return nm(self.base_z + self.wall_height)

    @property
    def interior(self) -> Rect:
        return Rect(self.center_xy, self.inner_half)

    @property
    def footprint(self) -> Rect:
        return Rect(self.center_xy, self.outer_half)


@dataclass(frozen=True, slots=True, kw_only=True)
class StagingSpot:
    """Where a verified pick lays parts down on the table for the camera to count them.

    Attributes:
        arm: the arm that uses this spot.
        place_xy: (2,) where the hand lays parts down [m].
        watched_center_xy: (2,) centre of the area the camera check counts parts in [m].
        watched_size_xy: (2,) full extents of that area [m]: wider than the spot, since a part
            hanging from another swings and lands a few centimetres away.
        also_watched: more rectangles the check watches besides that one (the watched area
            is their union): table the hand still reaches where laid parts come to rest.
    """

    arm: ArmName
    place_xy: Vec2
    watched_center_xy: Vec2
    watched_size_xy: Vec2
    also_watched: tuple[Rect, ...] = ()

    def __post_init__(self) -> None:
        where = f"staging.{self.arm}"
        for i, v in enumerate(self.place_xy):
            _finite(f"{where}.place_xy_m[{i}]", v)
        for i, v in enumerate(self.watched_center_xy):
            _finite(f"{where}.watched_center_xy_m[{i}]", v)
        for i, v in enumerate(self.watched_size_xy):
            _finite(f"{where}.watched_size_xy_m[{i}]", v, positive=True)
        for k, r in enumerate(self.also_watched):
            for i in (0, 1):
                _finite(f"{where}.also_watched[{k}].center_xy_m[{i}]", r.center[i])
                _finite(f"{where}.also_watched[{k}].size_xy_m[{i}]", r.half[i], positive=True)
        if not self.watched.contains_point(self.place_xy):
            raise CellLayoutError(f"{where}: place_xy_m {self.place_xy} lies outside its watched "
                                  f"area {self.watched.lo}..{self.watched.hi}")

    @property
    def watched_half(self) -> Vec2:
        """(2,) half extents of the watched area [m]."""
        return (nm(self.watched_size_xy[0] / 2), nm(self.watched_size_xy[1] / 2))

    @property
    def watched(self) -> Rect:
        """The main watched rectangle (the one ``place_xy`` lies in)."""
        return Rect(self.watched_center_xy, self.watched_half)

    @property
    def watched_rects(self) -> tuple[Rect, ...]:
        """Every rectangle of the watched area: the main one first, then ``also_watched``."""
        return (self.watched, *self.also_watched)


def _arm_map(name: str, value: Mapping[ArmName, T]) -> MappingProxyType[ArmName, T]:
    if set(value) != set(ARMS):
        raise CellLayoutError(f"{name} needs exactly one entry per arm {list(ARMS)}, "
                              f"got {sorted(value)}")
    return MappingProxyType({a: value[a] for a in ARMS})


@dataclass(frozen=True, slots=True, kw_only=True)
class CellLayout:
    """The cell, described once (SI units, world frame).

    Attributes:
        table: the table top.
        bin: the main bin the parts are picked from.
        trays: arm -> its output tray.
        staging: arm -> its staging spot (verified picks).
        observe_tcp: arm -> (3,) TCP position [m] where the hand waits, out of the camera's
            view of the bin, while a frame is taken.
        camera_position: (3,) optical centre of the bin camera [m]; it looks straight down.
        buffer: an optional buffer bin (None: the cell has none).
    """

    table: Table
    bin: Container
    trays: Mapping[ArmName, Container]
    staging: Mapping[ArmName, StagingSpot]
    observe_tcp: Mapping[ArmName, Vec3]
    camera_position: Vec3
    buffer: Container | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "trays", _arm_map("trays", self.trays))
        object.__setattr__(self, "staging", _arm_map("staging", self.staging))
        object.__setattr__(self, "observe_tcp", _arm_map("observe_tcp", self.observe_tcp))
        boxes = self.containers
        top = self.table.footprint
        for box in boxes:
            if box.base_z != self.table.top_z:
                raise CellLayoutError(f"{box.name} stands at z = {box.base_z}, not on the table "
                                      f"top (z = {self.table.top_z})")
            if not top.contains(box.footprint):
                raise CellLayoutError(f"{box.name} (outer {box.footprint.lo}..{box.footprint.hi})"
                                      f" does not fit on the table top ({top.lo}..{top.hi})")
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                if a.footprint.overlaps(b.footprint):
                    raise CellLayoutError(f"{b.name} overlaps {a.name} (outer footprints "
                                          f"{b.footprint.lo}..{b.footprint.hi} and "
                                          f"{a.footprint.lo}..{a.footprint.hi})")
        for arm, spot in self.staging.items():
            for rect in spot.watched_rects:
                if not top.contains(rect):
                    raise CellLayoutError(f"staging.{arm}: the watched area {rect.lo}.."
                                          f"{rect.hi} lies outside the table top "
                                          f"({top.lo}..{top.hi})")
                for box in boxes:
                    if rect.overlaps(box.footprint):
                        raise CellLayoutError(f"staging.{arm}: the watched area {rect.lo}.."
                                              f"{rect.hi} overlaps {box.name}: the camera "
                                              f"check needs free table")
        for arm, tcp in self.observe_tcp.items():
            if len(tcp) != 3 or not all(math.isfinite(v) for v in tcp):
                raise CellLayoutError(f"observe.{arm}.tcp_m: three finite numbers, got {tcp}")
            if tcp[2] <= self.bin.rim_z:
                raise CellLayoutError(f"observe.{arm}.tcp_m z = {tcp[2]} must be above the bin rim "
                                      f"(z = {self.bin.rim_z})")
        if len(self.camera_position) != 3 or not all(math.isfinite(v)
                                                     for v in self.camera_position):
            raise CellLayoutError(f"camera.position_m: three finite numbers, got "
                                  f"{self.camera_position}")
        if self.camera_position[2] <= self.bin.rim_z:
            raise CellLayoutError(f"camera.position_m z = {self.camera_position[2]} must be above "
                                  f"the bin rim (z = {self.bin.rim_z})")

    @property
    def containers(self) -> tuple[Container, ...]:
        """The bin, the trays (larm, rarm) and the buffer if there is one."""
        return (self.bin, *self.trays.values(), *(() if self.buffer is None else (self.buffer,)))

    def to_dict(self) -> dict[str, Any]:
        """The layout as the file's nested tables (keys with units): for summaries and tests."""
        def box(c: Container) -> dict[str, Any]:
            return {"center_xy_m": list(c.center_xy), "inner_size_xy_m": list(c.inner_size_xy),
                    "wall_height_m": c.wall_height, "wall_thickness_m": c.wall_thickness,
                    "floor_thickness_m": c.floor_thickness}

        t = self.table
        out: dict[str, Any] = {
            "table": {"center_xy_m": list(t.center_xy), "size_xy_m": list(t.size_xy),
                      "top_z_m": t.top_z, "thickness_m": t.thickness},
            "bin": box(self.bin),
            "tray": {a: box(c) for a, c in self.trays.items()},
            "staging": {a: {"place_xy_m": list(s.place_xy),
                            "watched_center_xy_m": list(s.watched_center_xy),
                            "watched_size_xy_m": list(s.watched_size_xy),
                            **({"also_watched": [
                                {"center_xy_m": list(r.center),
                                 "size_xy_m": [nm(2 * r.half[0]), nm(2 * r.half[1])]}
                                for r in s.also_watched]} if s.also_watched else {})}
                        for a, s in self.staging.items()},
            "observe": {a: {"tcp_m": list(p)} for a, p in self.observe_tcp.items()},
            "camera": {"position_m": list(self.camera_position)},
        }
        if self.buffer is not None:
            out["buffer"] = box(self.buffer)
        return out


# ---- the file ---------------------------------------------------------------------------------
_BOX_KEYS = ("center_xy_m", "inner_size_xy_m", "wall_height_m", "wall_thickness_m",
             "floor_thickness_m")
_SECTIONS = {"table": True, "bin": True, "tray": True, "staging": True, "observe": True,
             "camera": True, "buffer": False}  # name -> required


class _Reader:
    """Typed access to the parsed TOML with one-line errors naming the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, message: str) -> CellLayoutError:
        return CellLayoutError(f"{self.source}: {message}")

    def table(self, parent: Mapping[str, Any], key: str, where: str,
              keys: tuple[str, ...]) -> Mapping[str, Any]:
        if key not in parent:
            raise self.fail(f"[{where}] missing")
        value = parent[key]
        if not isinstance(value, dict):
            raise self.fail(f"{where} must be a table ([{where}]), got {type(value).__name__}")
        self.exact(value, where, keys)
        return cast(Mapping[str, Any], value)

    def exact(self, value: Mapping[str, Any], where: str, keys: tuple[str, ...]) -> None:
        missing = [k for k in keys if k not in value]
        if missing:
            raise self.fail(f"{where}.{missing[0]} missing (needed: {', '.join(keys)})")
        extra = sorted(set(value) - set(keys))
        if extra:
            raise self.fail(f"unknown key {where}.{extra[0]} (known: {', '.join(keys)})")

    def number(self, parent: Mapping[str, Any], key: str, where: str) -> float:
        value = parent[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(f"{where}.{key} must be a number, got {value!r} "
                            f"({type(value).__name__})")
        return float(value)

    def vector(self, parent: Mapping[str, Any], key: str, where: str, n: int) -> tuple[float, ...]:
        value = parent[key]
        if not (isinstance(value, list) and len(value) == n and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
            raise self.fail(f"{where}.{key} must be a list of {n} numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def vec2(self, parent: Mapping[str, Any], key: str, where: str) -> Vec2:
        x, y = self.vector(parent, key, where, 2)
        return (x, y)

    def vec3(self, parent: Mapping[str, Any], key: str, where: str) -> Vec3:
        x, y, z = self.vector(parent, key, where, 3)
        return (x, y, z)

    def container(self, parent: Mapping[str, Any], key: str, where: str,
                  base_z: float) -> Container:
        t = self.table(parent, key, where, _BOX_KEYS)
        return Container(name=where, center_xy=self.vec2(t, "center_xy_m", where),
                         inner_size_xy=self.vec2(t, "inner_size_xy_m", where),
                         wall_height=self.number(t, "wall_height_m", where),
                         wall_thickness=self.number(t, "wall_thickness_m", where),
                         floor_thickness=self.number(t, "floor_thickness_m", where),
                         base_z=base_z)

    def rects(self, parent: Mapping[str, Any], key: str, where: str) -> tuple[Rect, ...]:
        """A list of ``{center_xy_m = [x, y], size_xy_m = [sx, sy]}`` tables as rectangles."""
        value = parent[key]
        if not isinstance(value, list):
            raise self.fail(f"{where}.{key} must be a list of tables "
                            f"{{center_xy_m = [x, y], size_xy_m = [sx, sy]}}, got {value!r}")
        out = []
        for k, item in enumerate(value):
            at = f"{where}.{key}[{k}]"
            if not isinstance(item, dict):
                raise self.fail(f"{at} must be a table, got {item!r}")
            self.exact(item, at, ("center_xy_m", "size_xy_m"))
            (sx, sy) = self.vec2(item, "size_xy_m", at)
            out.append(Rect(self.vec2(item, "center_xy_m", at), (nm(sx / 2), nm(sy / 2))))
        return tuple(out)

    def per_arm(self, root: Mapping[str, Any], key: str) -> Mapping[str, Any]:
        return self.table(root, key, key, ARMS)


def cell_layout_from_dict(data: Mapping[str, Any], source: str = "cell layout") -> CellLayout:
    """Build and validate a layout from the file's nested tables (as ``tomllib`` returns them).

    Raises:
        CellLayoutError: a key is missing, unknown or of the wrong type, or the geometry is
            impossible; the message starts with ``source`` and names the key.
    """
    r = _Reader(source)
    extra = sorted(set(data) - set(_SECTIONS))
    if extra:
        raise r.fail(f"unknown section [{extra[0]}] (known: {', '.join(_SECTIONS)})")
    missing = [s for s, required in _SECTIONS.items() if required and s not in data]
    if missing:
        raise r.fail(f"[{missing[0]}] missing")
    t = r.table(data, "table", "table", ("center_xy_m", "size_xy_m", "top_z_m", "thickness_m"))
    try:
        table = Table(center_xy=r.vec2(t, "center_xy_m", "table"),
                      size_xy=r.vec2(t, "size_xy_m", "table"),
                      top_z=r.number(t, "top_z_m", "table"),
                      thickness=r.number(t, "thickness_m", "table"))
        base = table.top_z
        trays = r.per_arm(data, "tray")
        staging = r.per_arm(data, "staging")
        observe = r.per_arm(data, "observe")
        spot_keys = ("place_xy_m", "watched_center_xy_m", "watched_size_xy_m")

        def spot(arm: ArmName) -> StagingSpot:
            where = f"staging.{arm}"
            raw = staging.get(arm)  # r.table refuses a missing or non-table entry below
            optional = ("also_watched",) if isinstance(raw, dict) and "also_watched" in raw \
                else ()
            s = r.table(staging, arm, where, spot_keys + optional)
            return StagingSpot(arm=arm, place_xy=r.vec2(s, "place_xy_m", where),
                               watched_center_xy=r.vec2(s, "watched_center_xy_m", where),
                               watched_size_xy=r.vec2(s, "watched_size_xy_m", where),
                               also_watched=r.rects(s, "also_watched", where) if optional
                               else ())

        cam = r.table(data, "camera", "camera", ("position_m",))
        return CellLayout(
            table=table,
            bin=r.container(data, "bin", "bin", base),
            trays={a: r.container(trays, a, f"tray.{a}", base) for a in ARMS},
            staging={a: spot(a) for a in ARMS},
            observe_tcp={a: r.vec3(r.table(observe, a, f"observe.{a}", ("tcp_m",)), "tcp_m",
                                   f"observe.{a}") for a in ARMS},
            camera_position=r.vec3(cam, "position_m", "camera"),
            buffer=r.container(data, "buffer", "buffer", base) if "buffer" in data else None,
        )
    except CellLayoutError as e:
        if str(e).startswith(source):
            raise
        raise r.fail(str(e)) from None


def load_cell_layout(path: str | Path) -> CellLayout:
    """Read and validate a cell layout TOML file (``config/cell.toml`` is the format).

    Raises:
        CellLayoutError: one line naming the file and, where it applies, the key: no such
            file, a directory, not UTF-8, not TOML, a missing/unknown/wrong-typed key, or an
            impossible geometry (a negative size, a tray overlapping the bin, a staging area
            off the table, ...).
    """
    p = Path(path)
    if p.is_dir():
        raise CellLayoutError(f"{p}: is a directory, not a cell layout file")
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise CellLayoutError(f"{p}: no such cell layout file") from None
    except OSError as e:
        raise CellLayoutError(f"{p}: cannot read the cell layout ({e.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise CellLayoutError(f"{p}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset "
                              f"{e.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CellLayoutError(f"{p}: not valid TOML ({e})") from None
    return cell_layout_from_dict(data, source=str(p))


def default_cell_file() -> Path:
    """Path of the shipped default layout: packaged in the wheel, else the checkout's config/."""
    packaged = resources.files("planner") / "assets" / DEFAULT_CELL_FILE
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[1] / "config" / DEFAULT_CELL_FILE


@cache
def default_cell_layout() -> CellLayout:
    """The twin's cell (the shipped ``config/cell.toml``), loaded once."""
    return load_cell_layout(default_cell_file())
