"""Typed settings of a pick run, built by the CLI (or by code) and read by the run functions."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from drivers.nextage.config import NextageConfig
from planner.layout import CellLayout, default_cell_layout
from planner.presets import DEFAULT_PRESET, PRESET_NAMES

REAL_SPEED_SCALE: float = NextageConfig(host="robot-pc").speed_scale
"""Joint speed scale of real-robot runs unless the user raises it (``NextageConfig``'s)."""
DEFAULT_VERIFY = True
"""Whether a pick run checks every pick with the camera (``--verify``/``--no-verify``): the one
default of the setting; code that builds a cycle itself says which it wants."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RealCellConfig:
    """How to reach and drive the real NEXTAGE (``--driver nextage``).

    Attributes:
        robot: the driver's settings (host, port, speed scale, watchdog, hand DIO pins, ...);
            None when no host was given (the run then refuses to start).
        camera_topic: ROS depth image topic, or None.
        camera_dir: folder of depth files to replay instead of a topic, or None.
        camera_loop: replay the folder in a loop.
        handeye: hand-eye TOML with ``world_T_cam`` (required with a topic).
        confirmed: the operator confirmed that the cell is clear and the e-stop at hand.
    """

    robot: NextageConfig | None = None
    camera_topic: str | None = None
    camera_dir: Path | None = None
    camera_loop: bool = False
    handeye: Path | None = None
    confirmed: bool = False

    @property
    def speed_scale(self) -> float:
        """The joint speed scale in (0, 1] the run moves at."""
        return self.robot.speed_scale if self.robot is not None else REAL_SPEED_SCALE


@dataclass(frozen=True, slots=True, kw_only=True)
class PickRunConfig:
    """One ``twin pick`` run.

    Attributes:
        driver: registered driver name ("sim" or "nextage").
        method: grasp method (a name of ``planner.grasp.methods.METHODS``).
        preset: planner preset (``planner.presets.PRESET_NAMES``).
        arm: picking arm (with ``both_arms``, unused).
        both_arms: both arms pick at once, each to its own tray (twin only;
            ``twin.cell.both_arms``).
        cycles: maximum cycles; max_failures: stop after this many failed cycles in a row.
        logs: recordings folder (a run folder is made inside).
        stream: also stream every cycle to this rerun gRPC URL (a viewer or server); the
            ``.rrd`` files are written either way.
        parts, count, seed: the twin's pile (sim only).
        noise: sensor noise on the twin's depth frames (sim only).
        verify: check every pick with the bin camera at the staging spot and recover
            (default ``DEFAULT_VERIFY``).
        physics_jitter: perturb the twin's physics, drawn from the pile seed (sim only).
        load_check: verified picks weigh each lift with the wrist force sensor and drop a
            load of nothing or of more than one part back at once (needs a sensor on the arm).
        learned_masses: with the load check, learn each part kind's mass from the run's own
            single lifts and judge by it where the nominal masses cannot tell one part from
            two (``planner.verify.mass_book``).
        masses_file: with learned masses, read the masses an earlier run learned from this
            file at the start (when it exists) and write the run's back at the end
            (``twin.cell.mass_file``); None: every run learns them again.
        clump_shakes: with the load check, wrist shakes over the bin for a lift that weighs
            more than one part before it is dropped back (``RecoveryConfig.clump_shakes``).
        real: real-cell settings (``driver == "nextage"`` only).
        layout: the cell (``--cell FILE``; default: the shipped ``config/cell.toml``).
    """

    driver: str = "sim"
    method: str = "topology"
    preset: str = DEFAULT_PRESET
    arm: Literal["larm", "rarm"] = "larm"
    both_arms: bool = False
    cycles: int = 20
    max_failures: int = 3
    logs: Path = Path("logs")
    stream: str | None = None
    parts: str = "mixed"
    count: int = 10
    seed: int = 0
    noise: bool = False
    verify: bool = DEFAULT_VERIFY
    physics_jitter: bool = False
    load_check: bool = True
    learned_masses: bool = True
    masses_file: Path | None = None
    clump_shakes: int = 0
    real: RealCellConfig = field(default_factory=RealCellConfig)
    layout: CellLayout = field(default_factory=default_cell_layout)

    def __post_init__(self) -> None:
        if self.cycles < 1:
            raise ValueError(f"--cycles must be >= 1, got {self.cycles}")
        if self.preset not in PRESET_NAMES:
            raise ValueError(f"preset must be one of {PRESET_NAMES}, got {self.preset!r}")
        if self.arm not in ("larm", "rarm"):
            raise ValueError(f"arm must be larm or rarm, got {self.arm!r}")
        if self.clump_shakes < 0:
            raise ValueError(f"--clump-shakes must be >= 0, got {self.clump_shakes}")
        if self.both_arms and self.driver != "sim":
            raise ValueError("--arm both runs on the twin only in this release: the real "
                             "driver executes one arm's motion at a time (docs/real-robot.md)")
        if self.physics_jitter and self.driver != "sim":
            raise ValueError("--physics-jitter perturbs the twin's physics: --driver sim only")
