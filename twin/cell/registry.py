"""``--driver NAME`` -> a driver factory and the run that uses it.

The registry sits above both drivers (the sim driver lives in ``twin.sim``, the real one in
``drivers.nextage``), so neither driver package imports the other. Each factory imports its
driver lazily: building the registry opens no socket and loads no renderer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from drivers.base import CellDriver

if TYPE_CHECKING:
    from twin.cell.cycle import Ranker
    from twin.cell.observer import CycleObserver
    from twin.cell.run import RunReport
    from twin.cell.run_config import PickRunConfig


def _make_sim(**kwargs: Any) -> CellDriver:
    """Sim driver on ``world=`` (a TwinWorld), optional ``camera=`` config and ``on_step=``."""
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver

    return SimDriver(kwargs["world"], kwargs.get("camera") or CameraConfig(),
                     on_step=kwargs.get("on_step"))


def _make_nextage(**kwargs: Any) -> CellDriver:
    """Real NEXTAGE on ``config=`` (a NextageConfig) or ``host=``/``port=``; opens no socket.

    ``camera=`` is an optional drivers.nextage.driver.DepthSource (FileCamera, RosDepthCamera).
    """
    from drivers.nextage.driver import NextageConfig, NextageDriver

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


def _run_sim(cfg: PickRunConfig, ranker: Ranker | None,
             observers: Sequence[CycleObserver]) -> RunReport:
    from twin.cell.sim_run import run_sim

    return run_sim(cfg, ranker, observers)


def _run_real(cfg: PickRunConfig, ranker: Ranker | None,
              observers: Sequence[CycleObserver]) -> RunReport:
    from twin.cell.real import run_real

    return run_real(cfg, ranker, observers)


# driver name -> the pick run on that driver (the twin builds a pile; a real cell connects)
RUNS: dict[str, Callable[[PickRunConfig, Ranker | None, Sequence[CycleObserver]], RunReport]] = {
    "sim": _run_sim, "nextage": _run_real}


def run_pick(cfg: PickRunConfig, ranker: Ranker | None = None,
             observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Run ``twin pick`` on the driver ``cfg.driver`` names."""
    if cfg.driver not in RUNS:
        raise KeyError(f"unknown driver {cfg.driver!r}; valid: {', '.join(RUNS)}")
    return RUNS[cfg.driver](cfg, ranker, observers)
