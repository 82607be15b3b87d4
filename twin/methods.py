"""Product method names -> the planner method and configuration that implement them.

``graspability`` and ``topology`` are the paper's two planner methods (topology searches the
lowest-E windows). ``topology-rerank`` computes the same entanglement map but re-ranks
graspability's own best grasps by G * (1 - E) (``SelectConfig.search = "candidates"``).
``cnn`` plans graspability candidates that a trained model then re-orders (needs ``--model``).
"""

from __future__ import annotations

import dataclasses

from planner.config import PlannerConfig
from planner.grasps import Method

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
