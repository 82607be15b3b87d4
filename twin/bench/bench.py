"""The paper's Table I protocol in the twin: piles x methods x trials x picks.

Every (pile, trial) gets one seed, shared by all methods, so methods start from the same piles.
Between picks, protocol "redrop" (the paper's) puts the lifted parts back into the bin
(``twin.sim.redrop``), so the pile keeps its size; protocol "repour" pours a fresh pile of the
same parts before every pick, from a seed of (trial seed, pick), so every method meets the very
same pile at every pick (paired picks; no carry-over from a method's own earlier picks).
Trials are independent seeded jobs (``twin.bench.sweep``, which imports this module and not
the other way round), run on the local process pool or on a Ray cluster; the rows do not
depend on the engine or the worker count, except the wall-clock timings (the columns ending
in ``_ms`` and ``_wall_s``).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.stats import binomtest

from planner.grasp.methods import grasp_method, load_ranker
from planner.presets import DEFAULT_PRESET
from planner.presets import preset as planner_preset
from twin.cell.poses import observe_pose_full
from twin.cell.twin_wiring import twin_cycle
from twin.errors import PartFileError
from twin.learn.context import twin_context
from twin.sim.camera import CameraConfig
from twin.sim.jitter import jitter_or_none
from twin.sim.noise import DepthNoiseConfig
from twin.sim.part_set import part_set_identity, pile_label
from twin.sim.pile import (
    PILE_KINDS,
    PileConfig,
    PileKind,
    PileReport,
    make_pile,
    new_pile,
    pile_kind,
)
from twin.sim.redrop import redrop_parts
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)

Protocol = Literal["redrop", "repour"]
PROTOCOLS: tuple[Protocol, ...] = ("redrop", "repour")

PAPER_TABLE = {  # Zhang et al. CASE 2021, Table I: exactly-one-part picks out of 20
    "c": {"graspability": 11, "cnn": 14, "topology": 15},
    "s": {"graspability": 6, "cnn": 8, "topology": 10},
    "mixed": {"graspability": 8, "cnn": 10, "topology": 14},
}
PAPER_DECISION_S = {"graspability": 2.1, "cnn": 2.7, "topology": 7.8}


@dataclass(frozen=True, slots=True)
class Trial:
    """One trial: a pile, a method with or without the camera check, a seed, a number of picks."""

    pile: PileKind
    method: str  # a name of planner.grasp.methods.METHODS
    trial: int
    seed: int
    picks: int
    verify: bool  # the camera check and recovery (the VerifiedPicking strategy)
    noise: bool = False
    count: int = 10
    arm: str = "larm"
    model: str | None = None  # trained ranker for method "cnn" (and "learned": None = shipped)
    protocol: Protocol = "redrop"  # between picks: "redrop" the lifted parts, or "repour" the pile
    preset: str = DEFAULT_PRESET  # planner preset (planner.presets)
    physics_jitter: bool = False  # perturb each pile's physics from its seed (twin.sim.jitter)
    parts_sha256: str = ""  # part_set_identity(pile).sha256 when the trial was made ("": unchecked)
    load_check: bool = True  # verified picks weigh each lift with the wrist sensor


def pour_seed(seed: int, pick: int) -> int:
    """Pile seed of pick ``pick`` > 0 of a "repour" trial (pick 0 uses the trial seed)."""
    return int(np.random.SeedSequence([seed, pick, 2021]).generate_state(1)[0])


def repour(world: TwinWorld, trial: Trial, k: int) -> PileReport:
    """Pile of pick ``k`` of a "repour" trial: the same for every method, whatever came before."""
    world.reset(observe_pose_full())
    return make_pile(world, PileConfig(kind=trial.pile, count=trial.count,
                                       seed=pour_seed(trial.seed, k),
                                       jitter=jitter_or_none(trial.physics_jitter)))


@dataclass(frozen=True, slots=True)
class PickRow:
    """One benchmark pick (a CSV row).

    Every column is fixed by the trial's seed, except the wall-clock timings: ``plan_ms`` and
    ``motion_ms`` (decision and motion-planning time [ms]) and ``cycle_wall_s`` (the whole
    cycle [s]). ``robot_s`` is simulated robot time [s], as reproducible as the outcome.
    ``part_friction``, ``part_mass`` and ``pad_friction`` are the pile's physics-jitter scales
    (1.0: the nominal model; with "redrop" the trial's first pile's draw holds throughout).
    """

    seed: int
    pile: str
    method: str
    verify: bool
    trial: int
    pick: int
    outcome: str
    n_lifted: int
    plan_ms: float
    motion_ms: float
    cycle_wall_s: float
    reason: str
    protocol: str = "redrop"
    tries: int = 1
    verdict: str = ""
    delivered: int = 0
    robot_s: float = 0.0
    preset: str = DEFAULT_PRESET
    part_friction: float = 1.0
    part_mass: float = 1.0
    pad_friction: float = 1.0
    parts_sha256: str = ""  # the pile's part set (twin.sim.part_set.part_set_identity)
    load_check: bool = True


VERIFY_LABEL = "+verify"
"""Shown after a method's name in tables and progress bars when its picks were camera-checked
(a display label only: the rows carry ``verify`` as a column)."""


def variant_label(method: str, verify: bool) -> str:
    """The table label of ``method`` with or without the camera check."""
    return f"{method}{VERIFY_LABEL}" if verify else method


def row_label(row: PickRow) -> str:
    """The table label of a row's method and camera-check setting."""
    return variant_label(row.method, row.verify)


def row_from_dict(record: Mapping[str, object]) -> PickRow:
    """A row from its dict (``as_dict``, a journal line).

    Records written before ``verify`` was a column carry it as a ``"+verify"`` suffix of the
    method instead; they are read as the same row.
    """
    d = dict(record)
    if "verify" not in d:
        method = str(d["method"])
        d["verify"] = method.endswith(VERIFY_LABEL)
        d["method"] = method.removesuffix(VERIFY_LABEL)
    return PickRow(**d)  # type: ignore[arg-type]


def is_single(row: PickRow) -> bool:
    """The pick put exactly one part in the tray (unverified: the oracle saw one lifted)."""
    if row.verify:
        return row.outcome in ("success", "success_after_retry") and row.delivered == 1
    return row.outcome == "success"


def run_trial(trial: Trial) -> list[PickRow]:
    """Run one trial in this process (builds its own world, driver and renderer)."""
    from twin.cell.run import move_to
    from twin.sim.driver import SimDriver

    parts_sha = part_set_identity(trial.pile).sha256
    if trial.parts_sha256 and parts_sha != trial.parts_sha256:
        raise PartFileError(f"the part files of pile {pile_label(trial.pile)} changed since the "
                            "trial was set up: rerun the bench")
    jitter = jitter_or_none(trial.physics_jitter)
    world, report = new_pile(PileConfig(kind=trial.pile, count=trial.count, seed=trial.seed,
                                        jitter=jitter))
    noise = DepthNoiseConfig() if trial.noise else None
    driver = SimDriver(world, CameraConfig(noise=noise, noise_seed=trial.seed))
    rng = np.random.default_rng([trial.seed, 7])
    rows: list[PickRow] = []
    with driver:
        move_to(driver, observe_pose_full())
        rerank = None
        method = grasp_method(trial.method)
        if method.needs_model:
            if trial.model is None and method.default_model is None:
                raise ValueError(f"method {trial.method!r} needs a trained model (Trial.model)")
            ranker = load_ranker(trial.method, Path(trial.model) if trial.model else None,
                                 twin_context(trial.preset, trial.pile))
            assert ranker is not None
            rerank = ranker.rank  # same candidates, learned order
        cycle = twin_cycle(world, driver, trial.method, trial.arm,
                           planner=planner_preset(trial.preset), rerank=rerank,
                           verify=trial.verify, load_check=trial.load_check)
        for k in range(trial.picks):
            if trial.protocol == "repour" and k > 0:
                report = repour(world, trial, k)
                if trial.physics_jitter:  # each pile its own material: another batch
                    cycle.ops.new_batch()
            draw = report.physics
            scales = ({"part_friction": round(draw.part_friction, 6),
                       "part_mass": round(draw.part_mass, 6),
                       "pad_friction": round(draw.pad_friction, 6)} if draw else {})
            r = cycle.run_once(k)
            rows.append(PickRow(seed=trial.seed, pile=pile_label(trial.pile), method=trial.method,
                                verify=trial.verify,
                                trial=trial.trial, pick=k, outcome=r.outcome,
                                n_lifted=r.n_lifted or 0, plan_ms=round(r.plan_ms, 3),
                                motion_ms=round(r.motion_ms, 3), cycle_wall_s=round(r.cycle_s, 3),
                                reason=(r.reason or "").replace("\n", " ")[:200],
                                protocol=trial.protocol, tries=r.tries,
                                verdict=r.verdict or "", delivered=r.delivered or 0,
                                robot_s=round(r.sim_s, 3), preset=trial.preset,
                                parts_sha256=parts_sha, load_check=trial.load_check,
                                **scales))
            if r.outcome == "fault":  # the operator clears the fault and resets the arm
                world.set_robot_pose(observe_pose_full())
                world.step(10)
            if trial.protocol == "redrop":
                redrop_parts(world, rng)
    return rows


def trials_for(piles: Sequence[str], methods: Sequence[str], n_trials: int, picks: int,
               seed0: int, noise: bool = False, count: int = 10, model: str | None = None,
               protocol: str = "redrop", preset: str = DEFAULT_PRESET,
               checks: Sequence[bool] = (False,), physics_jitter: bool = False,
               load_check: bool = True) -> list[Trial]:
    """All trials: every method once per camera-check setting in ``checks`` (in that order);
    seeds depend on pile and trial only (shared by methods and settings)."""
    chosen = next((p for p in PROTOCOLS if p == protocol), None)
    if chosen is None:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    planner_preset(preset)  # an unknown name fails here, before any trial runs
    out: list[Trial] = []
    for p_i, pile in enumerate(piles):
        kind = pile_kind(pile)
        sha = "" if kind in PILE_KINDS else part_set_identity(kind).sha256
        for t in range(n_trials):
            seed = seed0 + 1000 * p_i + t
            out.extend(Trial(pile=kind, method=m, trial=t, seed=seed, picks=picks,
                             verify=v, noise=noise, count=count, model=model,
                             protocol=chosen, preset=preset, physics_jitter=physics_jitter,
                             parts_sha256=sha, load_check=load_check)
                       for m in methods for v in checks)
    return out


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate k/n (95 % by default); (0, 1) for no picks."""
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def sign_test(wins: int, losses: int) -> float:
    """Two-sided sign-test p of ``wins`` against ``losses`` paired picks (ties dropped)."""
    return float(binomtest(wins, wins + losses, 0.5).pvalue) if wins + losses else 1.0


def as_dict(row: PickRow) -> dict[str, object]:
    """CSV dict of a row."""
    return asdict(row)
