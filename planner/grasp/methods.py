"""The grasp methods a user can choose: one registry, from which the CLI choices, the bench
labels and the pick cycle all derive.

Each entry says how it plans (the planner algorithm and its search), which method the cycle
falls back to when none of its grasps can be reached, and whether it needs a trained model
(the model re-orders the planned candidates; ``planner.grasp.learned``). Adding a method is one
entry in ``METHODS``.

- ``graspability``: Domae et al. 2014 alone (the paper's baseline).
- ``topology``: the entanglement map, grasps in the lowest-E windows (the paper's method);
  when none of them can be reached, the cycle ranks by plain graspability over the whole bin
  (the last fallback of docs/algorithm.md §7, extended to reach).
- ``topology-rerank``: graspability's own best grasps re-ranked by G * (1 - E)
  (``SelectConfig.search = "candidates"``: they already are graspability's, so no fallback).
- ``cnn``: graspability candidates re-ordered by a trained model (``--model``).
- ``learned``: graspability candidates re-ordered by the small numpy MLP that ships with the
  package (``planner.grasp.ranker_model``; ``--model`` takes another one, e.g. from
  ``twin learn``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

from planner.config import PlannerConfig, Search
from planner.grasp.grasps import Method, PlanResult
from planner.grasp.plan import plan
from planner.grasp.ranker_model import SHIPPED_MODEL
from planner.types import DepthFrame

if TYPE_CHECKING:  # torch is an optional extra: only its type here
    from planner.grasp.learned import CnnRanker
    from planner.grasp.ranker_model import MlpRanker, ModelContext


@dataclass(frozen=True, slots=True, kw_only=True)
class GraspMethod:
    """One user-facing grasp method.

    Attributes:
        name: the name on the command line and in the bench tables.
        algorithm: the planner algorithm (``planner.grasp.plan.plan``'s ``method``).
        search: the topology search this method uses (None: the configuration's own).
        fallback: the method whose grasps the cycle tries when none of this method's can be
            reached (None: no fallback).
        needs_model: a trained ranker re-orders the candidates (``--model``).
        default_model: the model used when no ``--model`` is given (None: one is required).
    """

    name: str
    algorithm: Method
    search: Search | None = None
    fallback: str | None = None
    needs_model: bool = False
    default_model: Path | None = None

    def config(self, cfg: PlannerConfig) -> PlannerConfig:
        """The planner configuration of this method, starting from ``cfg``."""
        if self.search is None or cfg.select.search == self.search:
            return cfg
        return dataclasses.replace(cfg, select=dataclasses.replace(cfg.select,
                                                                   search=self.search))

    def plan(self, frame: DepthFrame, cfg: PlannerConfig) -> PlanResult:
        """Plan ``frame`` (see ``planner.grasp.plan.plan``) with this method from ``cfg``."""
        return plan(frame, self.algorithm, self.config(cfg))


METHODS: Mapping[str, GraspMethod] = MappingProxyType({m.name: m for m in (
    GraspMethod(name="graspability", algorithm="graspability"),
    GraspMethod(name="topology", algorithm="topology", search="regions",
                fallback="graspability"),
    GraspMethod(name="topology-rerank", algorithm="topology", search="candidates"),
    GraspMethod(name="cnn", algorithm="graspability", needs_model=True),
    GraspMethod(name="learned", algorithm="graspability", needs_model=True,
                default_model=SHIPPED_MODEL),
)})
METHOD_NAMES: tuple[str, ...] = tuple(METHODS)


def grasp_method(name: str) -> GraspMethod:
    """The registered method ``name``.

    Raises:
        ValueError: no method of that name.
    """
    if name not in METHODS:
        raise ValueError(f"method must be one of {METHOD_NAMES}, got {name!r}")
    return METHODS[name]


def load_ranker(name: str, model: Path | None,
                ctx: ModelContext | None = None) -> CnnRanker | MlpRanker | None:
    """The trained ranker of method ``name`` (None for a method that needs none).

    ``ctx`` says what the ranker will be used for (preset, camera, parts; default: the default
    preset, nothing else known); the ``learned`` method's model is refused when it was
    trained for something else, and without ``model`` it is the shipped one.

    Raises:
        ValueError: the method needs a model and ``model`` is None.
        planner.grasp.learned.ModelFileError: an unreadable or incompatible model file.
    """
    method = grasp_method(name)
    if not method.needs_model:
        return None
    if name == "learned":
        from planner.grasp.ranker_model import MlpRanker, ModelContext
        from planner.presets import DEFAULT_PRESET, preset

        ctx = ctx or ModelContext(preset=DEFAULT_PRESET, cfg=preset(DEFAULT_PRESET))
        path = model or method.default_model
        assert path is not None
        return MlpRanker.load(path, ctx)
    if model is None:
        raise ValueError(f"--method {name} needs --model PATH (train one with twin dataset + "
                         "twin train)")
    from planner.grasp.learned import CnnRanker

    return CnnRanker.load(model)
