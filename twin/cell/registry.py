"""``--driver NAME`` -> the pick run on that driver.

The registry sits above both runs (the twin's builds a pile and the sim driver; the real one
connects to the NEXTAGE), so neither imports the other, and neither imports this module. Each
run is imported when it is chosen: building the registry opens no socket and loads no renderer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from twin.cell.observer import CycleObserver
    from twin.cell.ops import Ranker
    from twin.cell.run import RunReport
    from twin.cell.run_config import PickRunConfig

PickRun = Callable[["PickRunConfig", "Ranker | None", "Sequence[CycleObserver]"], "RunReport"]


def _run_sim(cfg: PickRunConfig, ranker: Ranker | None,
             observers: Sequence[CycleObserver]) -> RunReport:
    from twin.cell.sim_run import run_sim

    return run_sim(cfg, ranker, observers)


def _run_real(cfg: PickRunConfig, ranker: Ranker | None,
              observers: Sequence[CycleObserver]) -> RunReport:
    from twin.cell.real import run_real

    return run_real(cfg, ranker, observers)


# driver name -> the pick run on that driver (the twin builds a pile; a real cell connects)
RUNS: dict[str, PickRun] = {"sim": _run_sim, "nextage": _run_real}
DRIVERS: tuple[str, ...] = tuple(RUNS)
DEFAULT_DRIVER = "sim"  # the real robot is never the default


def run_pick(cfg: PickRunConfig, ranker: Ranker | None = None,
             observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Run ``twin pick`` on the driver ``cfg.driver`` names."""
    if cfg.driver not in RUNS:
        raise KeyError(f"unknown driver {cfg.driver!r}; valid: {', '.join(RUNS)}")
    return RUNS[cfg.driver](cfg, ranker, observers)
