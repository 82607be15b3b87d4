"""Settings of the camera check of the staging spot (units in every name's docstring)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np
import numpy.typing as npt

from planner.layout import CellLayout, StagingSpot, default_cell_layout
from planner.nextage import ArmName

# Where the check looks by default: the left arm's staging spot of the default cell
# (config/cell.toml); verify_config_for() gives another arm's or another cell's.
_CELL = default_cell_layout()
_SPOT = _CELL.staging["larm"]


def _more_rects(spot: StagingSpot) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
    """``spot``'s further watched rectangles as ((2,) centre, (2,) half extents) [m]."""
    return tuple((r.center, r.half) for r in spot.also_watched)


def _default_kinds() -> MappingProxyType[str, PartModel]:
    return MappingProxyType({
        # C ring: 2 x 10 mm strip, 156 mm centreline; S hook: 7 mm wire, 198 mm centreline.
        "c": PartModel(thickness=0.010, volume=3.12e-6, seen_volume=3.1e-6, seen_area=6.0e-4),
        "s": PartModel(thickness=0.007, volume=7.61e-6, seen_volume=8.6e-6, seen_area=1.6e-3),
    })


@dataclass(frozen=True, slots=True, kw_only=True)
class PartModel:
    """What one part of a kind looks like, lying flat on the staging surface.

    Attributes:
        thickness: height of the part's top above the surface [m] when lying flat.
        volume: true volume [m^3] (from models/parts/*.json).
        seen_volume: median height-field volume [m^3] the camera measures for one part
            (calibrated on the twin, tuning seeds).
        seen_area: median raised area [m^2] (pixel area scaled to the surface) of one part.
    """

    thickness: float
    volume: float
    seen_volume: float
    seen_area: float


@dataclass(frozen=True, slots=True, kw_only=True)
class VerifyConfig:
    """Camera check settings (the staging spot).

    Attributes:
        surface_z: world z of the staging surface (the table top) [m].
        staging_xy: (2,) world x, y of the watched staging area's centre [m].
        staging_half: (2,) half extents of the watched staging area on the surface [m]:
            larger than the spot where parts are laid, since a part hanging from another
            swings and lands a few centimetres away, and what lands must be seen.
        staging_more: more rectangles of the watched area, each ((2,) centre, (2,) half
            extents) [m]; the area is the union of the main one and these.
        place_xy: (2,) world x, y where the hand lays parts down [m].
        drop_height: TCP (fingertip) height above the surface where the hand opens [m]: low
            enough that a hanging part touches the table first and is set down, not dropped
            (released at 0.10 m, laid parts bounced off the table's edge or behind the bin
            wall, where the camera cannot see them, about one in 40 verified cycles).
        lower: straight TCP descent [m] onto ``drop_height`` after the transfer (0: the
            joint-space transfer itself ends at ``drop_height``; from the bin that sweeps the
            fingers through its wall, so the transfer stays above and a line goes down). The
            transfer ends 0.10 m above the bin's rim: a part hanging 8 cm below the fingers
            clears the wall on the way (ending 1 cm above the rim, parts were knocked off
            onto the wall's top).
        clear_height: straight TCP rise after opening, before the joint move home, and the
            shortest straight descent of a pick from the staging spot [m].
        spot_approach: TCP height above the surface [m] where a pick from the staging spot
            ends its joint-space approach, to descend straight from there; 0 (default): the
            approach ends ``clear_height`` over the grasp, as before. The approach starts at
            the observe pose, over the output tray, and ending low it can sweep the fingers
            diagonally down past the tray's wall, through delivered parts standing above its
            rim (one soak approach pulled four parts out, three onto the floor). 0.11 m (over
            the walls and an S-hook standing in the tray) was measured and is off: the longer
            straight descent left joint limits on some grasps and closed on the wire on
            others, so an isolated S-hook laid on the spot was no longer re-picked, and two
            soaks had more operator stops (README, "The unattended cell, an earlier
            release: what the hand knows").
        lay_along_wall: a part laid down on the staging spot is first turned by what the
            wrist felt at the top of the lift, so that it lies along the bin's wall with its
            body away from it, ``along_wall_shift`` nearer the wall than ``place_xy``
            (``planner.verify.laydown``); False, or no torque to tell by: the lay-down planned
            before the grasp (yaw 0 at ``place_xy``), where a lifted S-hook pointed at the
            wall and came to rest on the table the wall hides from the camera.
        along_wall_shift: how much nearer the bin's wall than ``place_xy`` a part turned
            along the wall is laid down [m]: it spans from about 1 cm on the wall's side of the
            TCP to 6 cm on the other, and so lies between the strip the wall hides and the
            watched area's far edge (at 0 shift, 48 of 60 laid S-hooks reached past that
            edge; at 0.012, none: ``benchmarks/laydown_study.py``).
        load_release_along_tray: a delivery by load opens over the output tray with the
            closing direction along the tray's longer side (``planner.verify.tray_fit``);
            False: along world x, as a re-pick does.
        load_transfer_speed: speed scale (0, 1] of the joint move that carries a load
            delivered by its weight alone from the bin to the tray: the part is carried as it
            was grasped in the pile, often by one wire or across a hook (times the cycle's
            ``speed_scale``; the straight lowering into the tray keeps its line speeds).
        load_max_gap: a load weighed as surely one part whose fingers closed wider than
            this [m] is laid down and counted by the camera instead of going straight to the
            tray: the hand holds the part across its curls (S-hooks: 26-35 mm), not on a wire
            (7-17 mm), and the part swings and slides in the hand. None (default): not
            checked; 0.025 was measured and is off, since in paired soaks it lost more parts
            than it saved (docs/verify.md). Never checked on a hand that does not measure its
            gap.
        load_drop_back_gap: a bin lift that weighs one part but whose fingers closed wider
            than this [m] opens over the bin at the top of the lift, as one that weighs
            several does, and the cycle tries another grasp: held across its curls (S-hooks:
            26-35 mm) the part slips out of the hand in any transfer, to the tray or to the
            staging spot (noisy soaks: 12 of 12 parts lost in a transfer by load had closed
            26.9-37.7 mm apart; README, "The unattended cell, this release": learned masses
            kept between runs, and the noisy cell's losses). None: not
            checked. Never checked on a hand that does not measure its gap.
        tray_drop_lowering: a verified single part is dropped this much lower over the
            output tray than a plain pick drops its parts [m].
        tray_rise: a part re-picked from the staging spot rises straight to this height above
            the surface before it moves over the tray (its walls stand 50 mm) [m].
        max_height: raised pixels higher than this above the surface are not parts (the
            robot's margin, a wall seen past the mask) [m].
        bin_xy, bin_outer_half: the bin's centre and outer half extents (x, y) in the world [m].
        bin_margin: points within this distance outside the bin's walls are never counted [m]:
            parts of the pile that lie over the wall and move when a pick disturbs them.
        tray_xy, tray_outer_half: the arm's output tray beside the staging spot, centre and
            outer half extents (x, y) in the world [m]; None: not known. The re-pick's view
            keeps its real depth, so that no finger lands on its wall (``staging_view``).
        tall_height: one part lying flat on the open table is never taller than this [m]; a
            higher 99th percentile means a part stands hooked in another or lies on top of
            one (or leans on the bin wall: a false reject, which is safe).
        min_height: a pixel is raised when it is this much above the surface [m].
        min_change: and this much higher than in the before frame (if valid there) [m].
        robot_margin_px: dilation of the projected robot mask [px].
        close_px: closing radius [px] joining a part's pixels split by sensor dropout.
        min_component_area: smaller raised blobs are noise [m^2].
        empty_area: total raised area below this means nothing was staged [m^2].
        c_height: a component whose 95th-percentile height exceeds this is a C part [m]
            (C stands 10 mm, S 7 mm).
        multi_ratio: a component is more than one part when its volume exceeds this
            multiple of one part's seen volume (of its kind).
        voxel: voxel edge [m] of the tilt-independent size measure.
        max_single_voxels: rule "voxels": one part when ``voxels - volume_discount *
            ln(volume / volume_ref)`` is at most this (calibrated on tuning seeds
            30000-30019, clean and noisy depth, parts dropped into the tray as today).
        volume_discount: voxels forgiven per e-fold of height-field volume [voxels]: a part
            leaning on a wall shows its flank (more voxels) but also a large filled volume.
        volume_ref: volume [m^3] at which no voxels are forgiven.
        rule: "volume" (per-component volume ratio) or "voxels" (occupied voxel count).
        kinds: part kind -> :class:`PartModel`.
    """

    surface_z: float = _CELL.table.top_z
    staging_xy: tuple[float, float] = _SPOT.watched_center_xy
    staging_half: tuple[float, float] = _SPOT.watched_half
    staging_more: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
        _more_rects(_SPOT))
    place_xy: tuple[float, float] = _SPOT.place_xy
    drop_height: float = 0.05
    lower: float = 0.18
    clear_height: float = 0.04
    spot_approach: float = 0.0
    lay_along_wall: bool = True
    along_wall_shift: float = 0.012
    load_release_along_tray: bool = True
    load_transfer_speed: float = 1.0
    load_max_gap: float | None = None
    load_drop_back_gap: float | None = 0.025
    tray_drop_lowering: float = 0.10
    tray_rise: float = 0.15
    max_height: float = 0.12
    tall_height: float = 0.017
    bin_xy: tuple[float, float] = _CELL.bin.center_xy
    bin_outer_half: tuple[float, float] = _CELL.bin.outer_half
    bin_margin: float = 0.03
    tray_xy: tuple[float, float] | None = None
    tray_outer_half: tuple[float, float] = (0.0, 0.0)
    min_height: float = 0.002
    min_change: float = 0.002
    robot_margin_px: int = 6
    close_px: int = 2
    min_component_area: float = 3.0e-5
    empty_area: float = 1.0e-4
    c_height: float = 0.0085
    multi_ratio: float = 1.5
    voxel: float = 0.008
    max_single_voxels: float = 67.0
    volume_discount: float = 9.0
    volume_ref: float = 1.0e-5
    rule: Literal["volume", "voxels"] = "voxels"
    kinds: MappingProxyType[str, PartModel] = field(default_factory=_default_kinds)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.along_wall_shift) and 0 <= self.along_wall_shift < 0.05):
            raise ValueError(f"along_wall_shift must be in [0, 0.05) m, got "
                             f"{self.along_wall_shift}")
        if self.min_height <= 0 or self.multi_ratio <= 1 or self.close_px < 0:
            raise ValueError("min_height > 0, multi_ratio > 1 and close_px >= 0 required")
        if (any(h <= 0 for h in self.staging_half)
                or any(h <= 0 for _, half in self.staging_more for h in half)
                or self.robot_margin_px < 0):
            raise ValueError("staging_half > 0 (and staging_more's) and robot_margin_px >= 0 "
                             "required")
        if self.rule not in ("volume", "voxels") or self.voxel <= 0:
            raise ValueError("rule must be 'volume' or 'voxels' and voxel > 0")
        if not (math.isfinite(self.spot_approach) and self.spot_approach >= 0):
            raise ValueError(f"spot_approach must be >= 0 m, got {self.spot_approach}")
        if not (math.isfinite(self.load_transfer_speed) and 0 < self.load_transfer_speed <= 1):
            raise ValueError(f"load_transfer_speed must be in (0, 1], got "
                             f"{self.load_transfer_speed}")
        if self.load_drop_back_gap is not None and not (
                math.isfinite(self.load_drop_back_gap) and self.load_drop_back_gap > 0):
            raise ValueError(f"load_drop_back_gap must be > 0 m or None, got "
                             f"{self.load_drop_back_gap}")
        if self.load_max_gap is not None and not (math.isfinite(self.load_max_gap)
                                                  and self.load_max_gap > 0):
            raise ValueError(f"load_max_gap must be > 0 m or None, got {self.load_max_gap}")
        if not {"c", "s"} <= set(self.kinds):
            raise ValueError("kinds must describe both 'c' and 's'")

    @property
    def watched_rects(self) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
        """Every rectangle of the watched area, ((2,) centre, (2,) half extents) [m]: the main
        one first."""
        return ((self.staging_xy, self.staging_half), *self.staging_more)

    def over_watched(self, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """True where world points (``x``, ``y``) [m] (same shapes) lie over the watched area."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        out = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for (cx, cy), (hx, hy) in self.watched_rects:
            out |= (np.abs(x - cx) <= hx) & (np.abs(y - cy) <= hy)
        return out


def verify_config_for(layout: CellLayout, arm: ArmName, base: VerifyConfig | None = None
                      ) -> VerifyConfig:
    """``base`` (default: the defaults) with ``arm``'s staging spot and output tray, the table
    top and the bin of ``layout``: what the camera check of that cell and arm needs."""
    spot = layout.staging[arm]
    return dataclasses.replace(base or VerifyConfig(), surface_z=layout.table.top_z,
                               staging_xy=spot.watched_center_xy, staging_half=spot.watched_half,
                               staging_more=_more_rects(spot),
                               place_xy=spot.place_xy, bin_xy=layout.bin.center_xy,
                               bin_outer_half=layout.bin.outer_half,
                               tray_xy=layout.trays[arm].center_xy,
                               tray_outer_half=layout.trays[arm].outer_half)
