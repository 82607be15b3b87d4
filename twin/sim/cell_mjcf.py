"""Fit the cell's MJCF to a :class:`planner.layout.CellLayout` (through dm_control.mjcf).

``models/cell/cell.xml`` holds the cell's bodies with the default layout's numbers (so that it
stays viewable on its own). :func:`apply_layout` rewrites every position and size taken from
the layout: the table top and its legs, the bin's and trays' floors and walls, the staging
areas, the top-down camera; an optional buffer bin is generated. With the default layout every
rewritten number equals the one in cell.xml bit for bit (tests/test_cell_mjcf.py compiles both).
"""

from __future__ import annotations

from collections.abc import Sequence

from dm_control import mjcf

from planner.layout import ARMS, CellLayout, Container, nm

# MJCF names of each arm's tray and staging site (cell.xml calls the arms' sides left/right).
TRAY_BODY = {"larm": "tray_left", "rarm": "tray_right"}
STAGING_SITE = {"larm": "staging_left", "rarm": "staging_right"}
BUFFER_BODY = "buffer"
BIN_WALLS = ("bin_wall_front", "bin_wall_back", "bin_wall_left", "bin_wall_right")  # +x -x +y -y
LEGS = ("table_leg0", "table_leg1", "table_leg2", "table_leg3")
CAMERA = "topdown"
_SITE_HALF_HEIGHT = 0.0005  # m; the staging sites are flat boxes on the table top


def _vec(*values: float) -> list[float]:
    return [nm(v) for v in values]


def container_boxes(c: Container) -> list[tuple[list[float], list[float]]]:
    """(pos, half size) [m] of the floor and the walls +x, -x, +y, -y in the container's frame
    (origin: centre of its underside). The x walls span the full outer width, the y walls fit
    between them; every wall stands on the table, around the floor."""
    (ix, iy), (ox, oy) = c.inner_half, c.outer_half
    t, h = c.wall_thickness / 2, c.wall_height / 2
    floor = (_vec(0, 0, c.floor_thickness / 2), _vec(ox, oy, c.floor_thickness / 2))
    walls = [(_vec(s * (ix + t), 0, h), _vec(t, oy, h)) for s in (1, -1)]
    walls += [(_vec(0, s * (iy + t), h), _vec(ix, t, h)) for s in (1, -1)]
    return [floor, *walls]


def _fit_container(body: mjcf.Element, c: Container, geoms: Sequence[str], site: str) -> None:
    body.pos = _vec(*c.center_xy, c.base_z)
    for name, (pos, size) in zip(geoms, container_boxes(c), strict=True):
        geom = body.find("geom", name)
        geom.pos, geom.size = pos, size
    body.find("site", site).pos = _vec(0, 0, c.floor_thickness)


def _add_container(arena: mjcf.RootElement, name: str, c: Container, dclass: str) -> None:
    body = arena.worldbody.add("body", name=name, childclass="cell")
    geoms = [f"{name}_floor", *(f"{name}_wall{i}" for i in range(4))]
    for g in geoms:
        body.add("geom", name=g, dclass=dclass)
    body.add("site", name=f"{name}_center", size=[0.005], group=4)
    _fit_container(body, c, geoms, f"{name}_center")


def apply_layout(arena: mjcf.RootElement, layout: CellLayout) -> None:
    """Move and size the cell's bodies in ``arena`` (cell.xml's root) to match ``layout``."""
    t = layout.table
    top = arena.find("geom", "table_top")
    old_center, old_half = top.pos[:2].copy(), top.size[:2].copy()
    top.pos = _vec(*t.center_xy, t.top_z - t.thickness / 2)
    top.size = _vec(t.size_xy[0] / 2, t.size_xy[1] / 2, t.thickness / 2)
    leg_h = (t.top_z - t.thickness) / 2  # legs reach from the floor to the top's underside
    for name in LEGS:
        leg = arena.find("geom", name)
        # legs keep their place relative to the top's edges, scaled with the top's size
        xy = [t.center_xy[i] + (leg.pos[i] - old_center[i]) * (t.size_xy[i] / 2) / old_half[i]
              for i in (0, 1)]
        leg.pos = _vec(*xy, leg_h)
        leg.size = _vec(leg.size[0], leg.size[1], leg_h)
    _fit_container(arena.find("body", "bin"), layout.bin, ("bin_floor", *BIN_WALLS),
                   "bin_floor_center")
    for arm in ARMS:
        body = TRAY_BODY[arm]
        _fit_container(arena.find("body", body), layout.trays[arm],
                       [f"{body}_floor", *(f"{body}_wall{i}" for i in range(4))],
                       f"{body}_center")
        spot = layout.staging[arm]
        site = arena.find("site", STAGING_SITE[arm])
        site.pos = _vec(*spot.watched_center_xy, t.top_z + _SITE_HALF_HEIGHT)
        site.size = _vec(*spot.watched_half, _SITE_HALF_HEIGHT)
    if layout.buffer is not None:
        _add_container(arena, BUFFER_BODY, layout.buffer, "bin")
    arena.find("camera", CAMERA).pos = _vec(*layout.camera_position)


def cell_bodies(layout: CellLayout) -> tuple[str, ...]:
    """MJCF names of the fixed cell's bodies (what the robot must not touch)."""
    extra = () if layout.buffer is None else (BUFFER_BODY,)
    return ("table", "bin", *(TRAY_BODY[a] for a in ARMS), *extra)
