"""What a part file must hold, and the checks that refuse a part the cell cannot use.

A part file (models/parts/README.md) is JSON: ``name``, ``centreline_mm`` (N x 3 polyline),
``section`` (round wire ``{"type": "circle", "diameter": d}`` or ``{"type": "round", "radius":
r}``, or a flat strip ``{"type": "rect", "width": w, "height": h}``, mm), optionally
``density_kg_m3`` (default steel, 7850) and ``rgba``. Every refusal is a one-line
:class:`~twin.errors.PartFileError` that names the file and the reason.

Limits and why:
- at least 3 nodes and 20 mm of wire: anything shorter can neither hook another part nor be
  told from noise by the planner;
- at most 200 nodes: every edge is one collision primitive, and a pile of ten 200-edge parts
  already steps several times slower than the C and S piles;
- no two edges closer than the wire's thickness unless they are within two thicknesses of
  each other along the wire (the bend between neighbours): a self-intersecting centreline
  gives a part that MuJoCo cannot separate from itself (its geoms do not collide), a knot
  that no real wire makes;
- the section's width at most half the gripper's opening, so the open fingers pass either
  side of the wire with room for an off-centre grasp (``planner.gripper.GRIPPER``);
- the part's largest extent at most half the bin's shorter inner side, and its height when
  lying flat below the bin's walls (``planner.layout``): otherwise a pile does not fit in the
  bin, and the pour cannot find spawn poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from planner.gripper import GRIPPER
from planner.layout import CellLayout
from twin.errors import PartFileError


class PartShape(Protocol):
    """What the checks read of a ``twin.sim.parts.PartShape`` (in metres)."""

    @property
    def centreline(self) -> npt.NDArray[np.float64]: ...  # (N, 3) nodes [m]
    @property
    def diameter(self) -> float: ...  # wire diameter or strip width [m]
    @property
    def height(self) -> float: ...  # strip height or wire diameter [m]
    @property
    def thickness(self) -> float: ...  # extent along z lying flat [m]

MIN_POINTS = 3
MAX_POINTS = 200
MIN_LENGTH_MM = 20.0
STEEL_DENSITY = 7850.0  # kg/m^3
NEIGHBOUR_SPAN = 2.0  # wire thicknesses along the centreline within which edges may be close
Section = Literal["circle", "rect"]


@dataclass(frozen=True, slots=True)
class PartSpec:
    """A part file's contents, checked, in the file's units.

    Attributes:
        name: the part's name.
        centreline_mm: (N, 3) polyline nodes [mm].
        section: "circle" (round wire) or "rect" (flat strip).
        width_mm: wire diameter, or strip width in the part's plane [mm].
        height_mm: strip height along the part's normal; the diameter for round wire [mm].
        density: [kg/m^3].
        rgba: display colour.
    """

    name: str
    centreline_mm: npt.NDArray[np.float64]
    section: Section
    width_mm: float
    height_mm: float
    density: float
    rgba: tuple[float, float, float, float]

    @property
    def thickness_mm(self) -> float:
        """The wire's largest cross-section extent [mm] (what two edges must keep apart)."""
        return max(self.width_mm, self.height_mm)


def _positive(source: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PartFileError(f"part file {source}: {key} must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise PartFileError(f"part file {source}: {key} must be > 0, got {value}")
    return float(value)


def _section(source: str, sec: object) -> tuple[Section, float, float]:
    if not isinstance(sec, dict) or "type" not in sec:
        raise PartFileError(f"part file {source}: section must be an object with a type "
                            "(circle, round or rect)")
    kind = sec["type"]
    if kind in ("circle", "round"):
        has = [k for k in ("diameter", "radius") if k in sec]
        if len(has) != 1:
            raise PartFileError(f"part file {source}: a {kind} section needs exactly one of "
                                "diameter or radius (mm)")
        d = _positive(source, f"section.{has[0]}", sec[has[0]])
        d = d if has[0] == "diameter" else 2 * d
        return "circle", d, d
    if kind == "rect":
        missing = [k for k in ("width", "height") if k not in sec]
        if missing:
            raise PartFileError(f"part file {source}: a rect section needs width and height "
                                f"(mm); missing {', '.join(missing)}")
        return ("rect", _positive(source, "section.width", sec["width"]),
                _positive(source, "section.height", sec["height"]))
    raise PartFileError(f"part file {source}: section type must be circle, round or rect, "
                        f"got {kind!r}")


def _centreline(source: str, raw: object) -> npt.NDArray[np.float64]:
    try:
        pts = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        pts = np.empty((0,))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PartFileError(f"part file {source}: centreline_mm must be a list of [x, y, z] "
                            "points in mm")
    if not np.isfinite(pts).all():
        raise PartFileError(f"part file {source}: centreline_mm has a non-finite coordinate")
    return pts


def parse_part(data: object, source: str) -> PartSpec:
    """Check a part file's parsed JSON and its geometry.

    Args:
        data: the parsed JSON.
        source: the file (for the error messages).

    Raises:
        PartFileError: a key is missing or malformed, or the centreline is too short, has
            too many nodes, repeats a node or intersects itself.
    """
    if not isinstance(data, dict):
        raise PartFileError(f"part file {source}: must hold a JSON object")
    missing = [k for k in ("name", "centreline_mm", "section") if k not in data]
    if missing:
        raise PartFileError(f"part file {source}: missing key(s) {', '.join(missing)}")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise PartFileError(f"part file {source}: name must be a non-empty string")
    section, width, height = _section(source, data["section"])
    density = _positive(source, "density_kg_m3", data.get("density_kg_m3", STEEL_DENSITY))
    rgba_raw = data.get("rgba", (0.8, 0.6, 0.3, 1.0))
    try:
        rgba = tuple(float(c) for c in rgba_raw)
    except (TypeError, ValueError):
        rgba = ()
    if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
        raise PartFileError(f"part file {source}: rgba must be 4 numbers in 0..1")
    spec = PartSpec(name=name, centreline_mm=_centreline(source, data["centreline_mm"]),
                    section=section, width_mm=width, height_mm=height, density=density,
                    rgba=(rgba[0], rgba[1], rgba[2], rgba[3]))
    check_centreline(spec, source)
    return spec


def segment_distances(a0: npt.NDArray[np.float64], a1: npt.NDArray[np.float64],
                      b0: npt.NDArray[np.float64], b1: npt.NDArray[np.float64]
                      ) -> npt.NDArray[np.float64]:
    """Closest distance between segments (a0, a1) and (b0, b1), vectorised over pairs.

    Args:
        a0, a1, b0, b1: (..., 3) endpoints [any length unit]; segments of non-zero length.

    Returns:
        (...,) distances, in the endpoints' unit.
    """
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    denom = a * e - b * b
    # Ericson, Real-Time Collision Detection 5.1.9: clamp s, derive t, re-clamp s.
    s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / np.where(denom > 0, denom, 1),
                                                 0, 1), 0.0)
    t = (b * s + f) / e
    t_c = np.clip(t, 0, 1)
    s = np.where(t != t_c, np.clip((b * t_c - c) / a, 0, 1), s)
    diff = (a0 + d1 * s[..., None]) - (b0 + d2 * t_c[..., None])
    return np.sqrt(np.einsum("...i,...i", diff, diff))


def check_centreline(spec: PartSpec, source: str) -> None:
    """Refuse a centreline that is too short or intersects itself (see the module docstring).

    Raises:
        PartFileError: with the reason.
    """
    pts = spec.centreline_mm
    n = len(pts)
    if n < MIN_POINTS:
        raise PartFileError(f"part file {source}: centreline too short: {n} point(s), need at "
                            f"least {MIN_POINTS}")
    if n > MAX_POINTS:
        raise PartFileError(f"part file {source}: {n} centreline points, at most {MAX_POINTS} "
                            "(one collision primitive per edge; resample it coarser)")
    edges = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if (edges <= 1e-6).any():
        i = int(np.argmax(edges <= 1e-6))
        raise PartFileError(f"part file {source}: centreline points {i} and {i + 1} coincide")
    length = float(edges.sum())
    if length < MIN_LENGTH_MM:
        raise PartFileError(f"part file {source}: centreline too short: {length:.1f} mm of "
                            f"wire, need at least {MIN_LENGTH_MM:.0f} mm")
    t = spec.thickness_mm
    s = np.r_[0.0, np.cumsum(edges)]  # arc length at each node [mm]
    ii, jj = np.triu_indices(n - 1, k=2)
    far = s[jj] - s[ii + 1] >= NEIGHBOUR_SPAN * t  # wire between the end of i and start of j
    ii, jj = ii[far], jj[far]
    if ii.size == 0:
        return
    dist = segment_distances(pts[ii], pts[ii + 1], pts[jj], pts[jj + 1])
    k = int(np.argmin(dist))
    if dist[k] < t:
        raise PartFileError(f"part file {source}: self-intersecting centreline: edges {ii[k]} "
                            f"and {jj[k]} are {dist[k]:.2f} mm apart, closer than the wire's "
                            f"{t:g} mm thickness")


def check_hand(shape: PartShape, source: str) -> None:
    """Refuse a wire too thick for the gripper (``planner.gripper.GRIPPER``).

    Raises:
        PartFileError: the section's width is over half the open gripper.
    """
    limit = GRIPPER.max_opening / 2
    if shape.diameter > limit + 1e-12:
        raise PartFileError(
            f"part file {source}: too big for the hand: a {shape.diameter * 1e3:g} mm wide "
            f"section, the {GRIPPER.name} gripper opens {GRIPPER.max_opening * 1e3:g} mm "
            f"(at most {limit * 1e3:g} mm)")


def part_extent(shape: PartShape) -> float:
    """The part's largest extent [m]: the farthest two centreline nodes plus the section."""
    pts = shape.centreline
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    return float(d.max() + max(shape.diameter, shape.height))


def check_fits_bin(shape: PartShape, layout: CellLayout, source: str) -> None:
    """Refuse a part too big for ``layout``'s bin (see the module docstring).

    Raises:
        PartFileError: with the part's size and the bin's.
    """
    inner = min(layout.bin.inner_size_xy)
    extent = part_extent(shape)
    if extent > inner / 2:
        raise PartFileError(
            f"part file {source}: too big for the bin: {extent * 1e3:.0f} mm across, at most "
            f"{inner / 2 * 1e3:.0f} mm (half the bin's shorter inner side, "
            f"{inner * 1e3:.0f} mm)")
    depth = layout.bin.wall_height - layout.bin.floor_thickness
    if shape.thickness > depth:
        raise PartFileError(
            f"part file {source}: too big for the bin: {shape.thickness * 1e3:.0f} mm high "
            f"lying flat, the bin is {depth * 1e3:.0f} mm deep")
