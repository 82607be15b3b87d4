"""Per-attempt records of verified runs: the grasp tried, its ranker features, the camera verdict.

Every attempt of a verified cycle ends in the camera check of the staging spot; that verdict
("one", "several", "none") labels the grasp without any oracle, on the twin and on a real cell
alike. ``AttemptLog`` appends one JSON line per attempt to ``<run>/attempts.jsonl`` as it ends
(a killed run keeps the attempts so far); ``twin learn`` reads them.

A line holds the grasp (pixel position, angle, heights, G), its rank in the plan, the features
of the learned ranker (``planner.grasp.candidate_features``, computed in graspability's order
of the plan's best candidates, as the ranker sees them) with their fingerprint, the depth
frame's size, the verdict, what the hand felt at the top of the lift (``lift``: the wrist's
payload [g] and the closed fingers' gap [mm], each null when not measured), and
``judge_n_lifted``: the lift judge's count (the twin's oracle in simulation, a finger-gap
reading on a real cell), kept for studies only; ``twin learn`` never reads it.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from planner.config import PlannerConfig
from planner.grasp.candidate_features import candidate_features, feature_fingerprint
from planner.grasp.grasps import Grasp, PlanResult
from planner.grasp.ranker_model import RERANK_TOP
from twin.cell.attempt import Attempt
from twin.cell.observer import CycleObserverBase

log = logging.getLogger(__name__)

ATTEMPTS = "attempts.jsonl"
ATTEMPT_SCHEMA = 1


def attempt_features(result: PlanResult, grasp: Grasp) -> list[float] | None:
    """The learned ranker's features of ``grasp`` among ``result``'s best candidates, ranked by
    G as graspability ranks them; None without a working image."""
    if result.working is None:
        return None
    top = list(result.grasps[:RERANK_TOP])
    if not any(g is grasp for g in top):  # a later candidate (the first ones unreachable)
        top.append(grasp)
    ordered = sorted(top, key=lambda g: -g.graspability)  # stable: ties keep the plan's order
    x = candidate_features(result.working, ordered)
    i = next(k for k, g in enumerate(ordered) if g is grasp)
    return [round(float(v), 6) for v in x[i]]


def attempt_record(a: Attempt, cfg: PlannerConfig, method: str) -> dict[str, object]:
    """The JSON record of attempt ``a`` (see the module docstring)."""
    g = a.grasp
    work = a.result.working
    return {"schema": ATTEMPT_SCHEMA, "cycle": a.cycle, "attempt": a.attempt, "rank": a.rank,
            "method": method, "verdict": a.verdict, "judge_n_lifted": a.judge_n_lifted,
            "grasp": {"u": g.u, "v": g.v, "angle": g.angle, "height": g.height,
                      "width": g.width, "graspability": g.graspability, "score": g.score},
            "camera": ([work.intrinsics.width, work.intrinsics.height]
                       if work is not None else None),
            "lift": {"payload_g": None if a.payload is None else round(a.payload * 1e3, 2),
                     "gap_mm": None if a.finger_gap is None else round(a.finger_gap * 1e3, 2)},
            "feature_fingerprint": feature_fingerprint(cfg),
            "features": attempt_features(a.result, g)}


class AttemptLog(CycleObserverBase):
    """Appends every verified attempt to ``<run_dir>/attempts.jsonl``."""

    def __init__(self, run_dir: Path, cfg: PlannerConfig, method: str) -> None:
        self.path = run_dir / ATTEMPTS
        self.cfg, self.method = cfg, method
        self.failed = False

    def on_attempt(self, attempt: Attempt) -> None:
        """Write the attempt's line (a write error is logged once; the run goes on)."""
        line = json.dumps(attempt_record(attempt, self.cfg, self.method), default=float)
        try:
            with self.path.open("a") as f:
                f.write(line + "\n")
        except OSError as e:
            if not self.failed:
                log.error("attempt records not written: %s (%s)", self.path, e.strerror or e)
            self.failed = True
