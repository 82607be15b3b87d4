"""Typed constructors of the two cell drivers, each importing its driver only when called:
choosing a driver opens no socket and loads no renderer."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from drivers.depth_source import DepthSource
    from drivers.nextage.config import NextageConfig
    from drivers.nextage.driver import NextageDriver
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver
    from twin.sim.world import TwinWorld


def sim_driver(world: TwinWorld, camera: CameraConfig | None = None,
               on_step: Callable[[float], None] | None = None) -> SimDriver:
    """The twin's driver on ``world``; ``on_step`` is called with the sim time [s]
    after every physics step."""
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver

    return SimDriver(world, camera or CameraConfig(), on_step=on_step)


def nextage_driver(config: NextageConfig, camera: DepthSource | None = None) -> NextageDriver:
    """The real NEXTAGE's driver (opens no socket until ``connect``); ``camera`` is its depth
    source (``FileCamera``, ``RosDepthCamera``), None for none."""
    from drivers.nextage.driver import NextageDriver

    return NextageDriver(config, camera=camera)
