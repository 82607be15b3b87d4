"""Product method names -> the planner method and configuration that implement them.

``graspability`` and ``topology`` are the paper's two planner methods (topology searches the
lowest-E windows). ``topology-rerank`` computes the same entanglement map but re-ranks
graspability's own best grasps by G * (1 - E) (``SelectConfig.search = "candidates"``).
``cnn`` plans graspability candidates that a trained model then re-orders (needs ``--model``).
:func:`twin_cycle` builds the twin's pick cycle for any of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from drivers.base import CellDriver
from planner.config import PlannerConfig
from planner.grasp.grasps import Method
from planner.presets import DEFAULT_PRESET, preset
from twin.cell.cycle import CycleConfig, PickCycle, Ranker
from twin.cell.observer import CycleObserver
from twin.cell.poses import drop_pose, observe_pose, staging_config
from twin.cell.verifiers import OracleVerifier
from twin.sim.collision import CellCollisionChecker
from twin.sim.world import TwinWorld

if TYPE_CHECKING:  # torch is an optional extra: only its type here
    from planner.grasp.learned import CnnRanker

METHODS = ("graspability", "topology", "topology-rerank", "cnn")


def method_setup(name: str, cfg: PlannerConfig | None = None) -> tuple[Method, PlannerConfig]:
    """(planner method, planner config) of product method ``name``, starting from ``cfg``."""
    cfg = cfg or preset(DEFAULT_PRESET)
    if name == "cnn":
        return "graspability", cfg
    if name == "topology-rerank":
        return "topology", dataclasses.replace(
            cfg, select=dataclasses.replace(cfg.select, search="candidates"))
    if name in ("graspability", "topology"):
        return name, cfg  # type: ignore[return-value]
    raise ValueError(f"method must be one of {METHODS}, got {name!r}")


def load_ranker(method: str, model: Path | None) -> CnnRanker | None:
    """The learned ranker for ``--method cnn`` (None for the other methods)."""
    if method != "cnn":
        return None
    if model is None:
        raise ValueError("--method cnn needs --model PATH (train one with twin dataset + twin "
                         "train)")
    from planner.grasp.learned import CnnRanker

    return CnnRanker.load(model)


def twin_cycle(world: TwinWorld, driver: CellDriver, name: str, arm: str = "larm", *,
               planner: PlannerConfig | None = None, rerank: Ranker | None = None,
               observers: Sequence[CycleObserver] = (), verify: bool = False) -> PickCycle:
    """The twin's pick cycle for product method ``name``.

    The oracle judges every lift, the twin collision-checks every planned motion, and
    ``rerank`` (``CnnRanker.rank`` for "cnn") re-orders the planner's candidates.
    ``planner`` is the starting configuration (default: the default preset,
    ``planner.presets.DEFAULT_PRESET``). ``verify``
    turns on the camera check at the staging spot and its recovery (the oracle then only
    measures what reached the tray).
    """
    method, cfg = method_setup(name, planner)
    return PickCycle(driver, OracleVerifier(world),
                     CycleConfig(method=method, arm=arm, planner=cfg,  # type: ignore[arg-type]
                                 verify=verify, staging=staging_config(arm)),
                     observe_pose(arm), drop_pose(arm), ranker=rerank,
                     motion_check=CellCollisionChecker(world).check, observers=observers)
