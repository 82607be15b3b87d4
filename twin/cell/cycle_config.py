"""Settings of the pick cycle (both strategies; the camera check's and recovery's included)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from planner.config import PlannerConfig
from planner.grasp.methods import grasp_method
from planner.layout import CellLayout, default_cell_layout
from planner.motion.pick import LineSpeeds
from planner.verify.config import VerifyConfig
from planner.verify.load import LoadConfig
from twin.cell.recovery import RecoveryConfig


@dataclass(frozen=True, slots=True, kw_only=True)
class CycleConfig:
    """Pick cycle settings.

    Whether picks are checked with the camera is not a setting here: it is the strategy the
    cycle is given (``twin.cell.plain.PlainPicking`` or ``twin.cell.verified.VerifiedPicking``).

    Attributes:
        method: grasp method (a name of ``planner.grasp.methods.METHODS``).
        arm: picking arm.
        max_candidates: ranked grasps tried for reachability before giving up.
        speed_scale: joint-space speed scaling in (0, 1].
        pregrasp_height: pre-grasp height above the grasp [m]; raised to ``rim_clearance``
            above the bin rim when that is higher, since a pre-grasp inside the bin makes the
            joint-space approach clip the walls.
        lift_height: straight lift after closing [m] (the lift judge judges at its top).
        rim_clearance: TCP clearance over the bin rim [m].
        transfer_height: world z [m] the hand rises to before moving to the tray.
        tray_release_height: the highest TCP height above the output tray's floor [m] where
            the hand opens: the transfer ends over the tray, clear of its walls, and a
            straight line lowers the hand to the release height (the TCP is the fingertips).
            Released from 0.22 m, 21 of 60 parts bounced out of the tray
            (benchmarks/tray_drop.py). The hand opens here when ``tray_release_lowest`` is
            None or the camera did not see the tray's contents.
        tray_release_lowest: the lowest release height [m] over the tray's floor, or None
            (default): always ``tray_release_height``. Set, the hand opens
            ``tray_fill_clearance`` over the top of the parts already in the tray as the last
            frame showed them (``planner.verify.tray_contents``), between this and
            ``tray_release_height``. Measured at 0.06 and shipped off (README, "The unattended
            cell, an earlier release: a release over what the tray holds"): in two one-arm
            soaks it kept most rings that bounced out from 0.10 m (3 parts lost in 2 000
            cycles against 5), but with both arms 12 parts were lost on 12 noisy piles
            against 4: a part re-picked across its curls hangs wide, and lowered deep it
            swings over the tray's wall. Lower with no fill known, the fingers pushed into
            the parts already delivered (a 10-part `twin pick` run at 0.05 m pushed two out).
        tray_release_low_gap: with ``tray_release_lowest`` set, only a hold whose fingers
            closed at most this far apart [m] is lowered over the tray's contents: a part held
            by a wire (7-17 mm), carried by a delivery by load (planned after the close, so
            the gap is known); re-picks, plain picks and wider holds open at
            ``tray_release_height``. None: every release is lowered (the variant measured at
            0.06 m, where parts held across their curls, 28-40 mm, swung over the wall).
        tray_fill_clearance: the fingertips' height over the tray contents' top at the
            release [m].
        release_rise: straight rise of the open hand after a release into the tray [m]
            before the joint move home; 0 (default) = none: the move home (the observe pose
            is above the tray) starts upwards and clears the walls (the collision check
            checks it; the staging lay-down keeps its rise, ``VerifyConfig.clear_height``).
        lines: TCP speed and acceleration [m/s, m/s^2] of each straight line (descent, lift,
            raise, lowering, rise), gentle near the grasp.
        planner: planner parameters (the method adjusts its search, see ``GraspMethod``).
        staging: the camera check's settings (staging spot, thresholds).
        recovery: what a verified cycle does when a check fails.
        layout: the cell (the bin's rim and interior; default: the shipped
            ``config/cell.toml``).
        load: the wrist load check of verified picks (None: not checked; it also needs a
            driver with a wrist force sensor on the picking arm).
        use_torso: let the arm's plans turn the shared torso (CHEST_JOINT0). False when
            both arms work at once: the chest carries both shoulders, so it stays where it
            is (the observe poses keep it straight).
    """

    method: str = "topology"
    arm: Literal["larm", "rarm"] = "larm"
    max_candidates: int = 5
    speed_scale: float = 1.0
    pregrasp_height: float = 0.10
    lift_height: float = 0.15
    rim_clearance: float = 0.08
    transfer_height: float = 1.17
    tray_release_height: float = 0.10
    tray_release_lowest: float | None = None
    tray_release_low_gap: float | None = 0.02
    tray_fill_clearance: float = 0.03
    release_rise: float = 0.0
    lines: LineSpeeds = field(default_factory=LineSpeeds)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    staging: VerifyConfig = field(default_factory=VerifyConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    layout: CellLayout = field(default_factory=default_cell_layout)
    load: LoadConfig | None = None
    use_torso: bool = True

    def __post_init__(self) -> None:
        if self.arm not in ("larm", "rarm"):
            raise ValueError(f"arm must be larm or rarm, got {self.arm!r}")
        grasp_method(self.method)  # an unknown name fails here
        if not 0 < self.speed_scale <= 1 or self.max_candidates < 1:
            raise ValueError("speed_scale must be in (0, 1] and max_candidates >= 1")
        if not (self.tray_release_height > 0 and self.release_rise >= 0):
            raise ValueError("tray_release_height must be > 0 m and release_rise >= 0 m, got "
                             f"{self.tray_release_height} and {self.release_rise}")
        lowest = self.tray_release_lowest
        if lowest is not None and not 0 < lowest <= self.tray_release_height:
            raise ValueError(f"tray_release_lowest must be in (0, tray_release_height = "
                             f"{self.tray_release_height}] m, got {lowest}")
        if self.tray_release_low_gap is not None and not self.tray_release_low_gap > 0:
            raise ValueError(f"tray_release_low_gap must be > 0 m or None, got "
                             f"{self.tray_release_low_gap}")
        if not self.tray_fill_clearance >= 0:
            raise ValueError(f"tray_fill_clearance must be >= 0 m, got {self.tray_fill_clearance}")

    @property
    def rim_z(self) -> float:
        """World z of the bin rim [m] (from the layout)."""
        return self.layout.bin.rim_z

    def pregrasp_for(self, grasp_z: float) -> float:
        """Pre-grasp height [m] above a grasp at world z ``grasp_z`` [m] in the bin."""
        return max(self.pregrasp_height, self.rim_z + self.rim_clearance - grasp_z)
