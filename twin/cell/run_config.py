"""Typed settings of a pick run, built by the CLI (or by code) and read by the run functions."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from drivers.nextage.config import DIO_SERVICE
from planner.presets import DEFAULT_PRESET, PRESET_NAMES

REAL_SPEED_SCALE = 0.25  # joint speed scale of real-robot runs unless the user raises it


@dataclass(frozen=True, slots=True, kw_only=True)
class RealCellConfig:
    """How to reach and drive the real NEXTAGE (``--driver nextage``).

    Attributes:
        host, port: robot PC running rosbridge_server (websocket).
        camera_topic: ROS depth image topic, or None.
        camera_dir: folder of depth files to replay instead of a topic, or None.
        camera_loop: replay the folder in a loop.
        handeye: hand-eye TOML with ``world_T_cam`` (required with a topic).
        speed_scale: joint speed scale in (0, 1].
        confirmed: the operator confirmed that the cell is clear and the e-stop at hand.
        dio_service, dio_bytes: digital-output service and its width [bytes].
        dio_pins: arm -> (CLOSE, OPEN) output numbers.
        gripper_settle: valve stroke time [s].
        proxy: HTTP/SOCKS proxy URL to the robot PC (None: connect directly, ignoring the
            environment's proxy variables).
        state_max_age: joint states older than this stop the robot [s] (the watchdog).
    """

    host: str | None = None
    port: int = 9090
    camera_topic: str | None = None
    camera_dir: Path | None = None
    camera_loop: bool = False
    handeye: Path | None = None
    speed_scale: float = REAL_SPEED_SCALE
    confirmed: bool = False
    dio_service: str = DIO_SERVICE
    dio_bytes: int = 4
    dio_pins: dict[str, tuple[int, int]] = field(
        default_factory=lambda: {"larm": (23, 24), "rarm": (21, 22)})
    gripper_settle: float = 0.5
    proxy: str | None = None
    state_max_age: float = 0.5


@dataclass(frozen=True, slots=True, kw_only=True)
class PickRunConfig:
    """One ``twin pick`` run.

    Attributes:
        driver: registered driver name ("sim" or "nextage").
        method: product method (see ``twin.cell.methods.METHODS``).
        preset: planner preset (``planner.presets.PRESET_NAMES``).
        arm: picking arm.
        cycles: maximum cycles; max_failures: stop after this many failed cycles in a row.
        logs: recordings folder (a run folder is made inside).
        stream: also stream every cycle to this rerun gRPC URL (a viewer or server); the
            ``.rrd`` files are written either way.
        parts, count, seed: the twin's pile (sim only).
        noise: sensor noise on the twin's depth frames (sim only).
        verify: check every pick with the bin camera at the staging spot and recover.
        physics_jitter: perturb the twin's physics, drawn from the pile seed (sim only).
        real: real-cell settings (``driver == "nextage"`` only).
    """

    driver: str = "sim"
    method: str = "topology"
    preset: str = DEFAULT_PRESET
    arm: Literal["larm", "rarm"] = "larm"
    cycles: int = 20
    max_failures: int = 3
    logs: Path = Path("logs")
    stream: str | None = None
    parts: str = "mixed"
    count: int = 10
    seed: int = 0
    noise: bool = False
    verify: bool = True
    physics_jitter: bool = False
    real: RealCellConfig = field(default_factory=RealCellConfig)

    def __post_init__(self) -> None:
        if self.cycles < 1:
            raise ValueError(f"--cycles must be >= 1, got {self.cycles}")
        if self.preset not in PRESET_NAMES:
            raise ValueError(f"preset must be one of {PRESET_NAMES}, got {self.preset!r}")
        if self.arm not in ("larm", "rarm"):
            raise ValueError(f"arm must be larm or rarm, got {self.arm!r}")
        if self.physics_jitter and self.driver != "sim":
            raise ValueError("--physics-jitter perturbs the twin's physics: --driver sim only")
