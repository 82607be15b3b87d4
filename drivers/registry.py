"""``--driver NAME`` -> a factory. Each factory imports its SDK lazily (no socket on import)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from drivers.base import CellDriver


def _make_sim(**kwargs: Any) -> CellDriver:
    """Sim driver on ``world=`` (a twin.world.TwinWorld), optional ``camera=`` config."""
    from drivers.sim import SimDriver

    camera = kwargs.get("camera")
    return SimDriver(kwargs["world"]) if camera is None else SimDriver(kwargs["world"], camera)


def _make_nextage(**kwargs: Any) -> CellDriver:
    """Real NEXTAGE on ``config=`` (a NextageConfig) or ``host=``/``port=``; opens no socket.

    ``camera=`` is an optional drivers.nextage.DepthSource (FileCamera, RosDepthCamera).
    """
    from drivers.nextage import NextageConfig, NextageDriver

    config = kwargs.get("config")
    if config is None:
        config = NextageConfig(host=kwargs["host"], port=int(kwargs.get("port", 9090)))
    return NextageDriver(config, camera=kwargs.get("camera"))


DRIVERS: dict[str, Callable[..., CellDriver]] = {"sim": _make_sim, "nextage": _make_nextage}
DEFAULT_DRIVER = "sim"  # the real robot is never the default


def make_driver(name: str, **kwargs: Any) -> CellDriver:
    """Build the driver registered as ``name`` (keyword arguments go to its factory)."""
    if name not in DRIVERS:
        raise KeyError(f"unknown driver {name!r}; valid: {', '.join(DRIVERS)}")
    return DRIVERS[name](**kwargs)
