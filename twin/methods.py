"""Product method names -> the planner method and configuration that implement them.

``graspability`` and ``topology`` are the paper's two planner methods (topology searches the
lowest-E windows). ``topology-rerank`` computes the same entanglement map but re-ranks
graspability's own best grasps by G * (1 - E) (``SelectConfig.search = "candidates"``).
``cnn`` plans graspability candidates that a trained model then re-orders (needs ``--model``).
:func:`twin_cycle` builds the twin's pick cycle for any of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from drivers.base import CellDriver
from planner.config import PlannerConfig
from planner.grasps import Method, PlanResult
from planner.types import DepthFrame
from twin.collision import CellCollisionChecker
from twin.cycle import CycleConfig, PickCycle
from twin.oracle import OracleVerifier
from twin.poses import drop_pose, observe_pose
from twin.world import TwinWorld

METHODS = ("graspability", "topology", "topology-rerank", "cnn")


def method_setup(name: str, cfg: PlannerConfig | None = None) -> tuple[Method, PlannerConfig]:
    """(planner method, planner config) of product method ``name``, starting from ``cfg``."""
    cfg = cfg or PlannerConfig()
    if name == "cnn":
        return "graspability", cfg
    if name == "topology-rerank":
        return "topology", dataclasses.replace(
            cfg, select=dataclasses.replace(cfg.select, search="candidates"))
    if name in ("graspability", "topology"):
        return name, cfg  # type: ignore[return-value]
    raise ValueError(f"method must be one of {METHODS}, got {name!r}")


def twin_cycle(world: TwinWorld, driver: CellDriver, name: str, arm: str = "larm", *,
               planner: PlannerConfig | None = None,
               rerank: Callable[[DepthFrame, PlanResult], PlanResult] | None = None
               ) -> PickCycle:
    """The twin's pick cycle for product method ``name``.

    The oracle judges every lift, the twin collision-checks every planned motion, and
    ``rerank`` (``CnnRanker.rank`` for "cnn") re-orders the planner's candidates.
    ``planner`` is the starting configuration (default ``PlannerConfig()``).
    """
    method, cfg = method_setup(name, planner)
    cycle = PickCycle(driver, OracleVerifier(world),
                      CycleConfig(method=method, arm=arm, planner=cfg),  # type: ignore[arg-type]
                      observe_pose(arm), drop_pose(arm))
    cycle.check_motion = CellCollisionChecker(world).check
    cycle.rerank = rerank
    return cycle
