"""What every twin pick run does around its cycles, one arm or both: pour the pile, refuse to
start when the camera check cannot see its areas (or the learned-masses file is of another
part set), build an arm's cycle from the run's settings, and write the summary with the
pile's physics and where its parts ended."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from drivers.base import CellDriver
from planner.nextage import ArmName
from planner.presets import preset
from planner.types import DepthFrame
from planner.verify.load import LoadConfig
from planner.verify.mass_book import PartMassBook
from twin.cell.cycle import PickCycle
from twin.cell.mass_file import read_masses
from twin.cell.observer import CycleObserver
from twin.cell.ops import Ranker
from twin.cell.recovery import RecoveryConfig
from twin.cell.run import RunReport, RunSummary, write_summary
from twin.cell.run_config import PickRunConfig
from twin.cell.start_check import checked_areas, view_refusal
from twin.cell.twin_wiring import twin_cycle
from twin.sim.census import part_census
from twin.sim.jitter import jitter_or_none
from twin.sim.noise import DepthNoiseConfig
from twin.sim.part_set import part_set_identity, pile_label
from twin.sim.pile import PileConfig, PileReport, new_pile, pile_kind
from twin.sim.world import TwinWorld

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class PouredPile:
    """A run's fresh pile.

    Attributes:
        world: the twin, built from the run's cell layout, with the pile in its bin.
        report: how the pour went (parts in the bin, the physics drawn).
        label: the pile's name in run folders and tables.
        parts: the part set as poured (kind and file identity), for the summary.
        noise: the depth noise of the run's camera (None: clean frames).
    """

    world: TwinWorld
    report: PileReport
    label: str
    parts: dict[str, object]
    noise: DepthNoiseConfig | None


def pour(cfg: PickRunConfig) -> PouredPile:
    """The pile of run ``cfg`` (its kind, count, seed, physics jitter and cell layout)."""
    t0 = time.perf_counter()
    world, report = new_pile(PileConfig(kind=pile_kind(cfg.parts), count=cfg.count,
                                        seed=cfg.seed, jitter=jitter_or_none(cfg.physics_jitter)),
                             cfg.layout)  # the twin is built from the run's cell layout
    label = pile_label(cfg.parts)
    log.info("pile %s x%d seed %d: %d in the bin (%.2f s)", label, cfg.count, cfg.seed,
             report.in_bin, time.perf_counter() - t0)
    return PouredPile(world=world, report=report, label=label,
                      parts={"kind": cfg.parts, **part_set_identity(cfg.parts).as_dict()},
                      noise=DepthNoiseConfig() if cfg.noise else None)


def refusal(frame: DepthFrame, cfg: PickRunConfig, arms: Iterable[ArmName], run_dir: Path, /,
            **extra: object) -> RunReport | None:
    """None when the camera check of ``cfg`` sees what it counts for every one of ``arms`` in
    ``frame``; else the refused run (summary written, exit code 2): nothing moves."""
    for arm in arms:
        problem = view_refusal(frame, checked_areas(cfg.layout, arm)) if cfg.verify else None
        if problem:
            log.error("refusing to pick: %s", problem)
            write_summary(run_dir, RunSummary((), f"refused before the first cycle: {problem}"),
                          **extra)
            return RunReport(summary=None, run_dir=run_dir, exit_code=2)
    return None


def masses_refusal(pile: PouredPile, cfg: PickRunConfig, arms: Iterable[ArmName],
                   run_dir: Path, /, **extra: object) -> RunReport | None:
    """None when ``cfg.masses_file`` is unset, absent or learned for ``pile``'s part kinds;
    else the refused run (summary written, exit code 2): nothing moves."""
    if cfg.masses_file is None or not (cfg.verify and cfg.load_check and cfg.learned_masses):
        return None
    nominal = LoadConfig(part_masses=pile.world.nominal_part_masses())
    books: dict[str, PartMassBook | None] = {arm: PartMassBook(nominal) for arm in arms}
    problem = read_masses(cfg.masses_file, books)
    if problem is None:
        return None
    log.error("refusing to pick: %s", problem)
    write_summary(run_dir, RunSummary((), f"refused before the first cycle: {problem}"), **extra)
    return RunReport(summary=None, run_dir=run_dir, exit_code=2)


def arm_cycle(pile: PouredPile, driver: CellDriver, cfg: PickRunConfig, arm: ArmName,
              ranker: Ranker | None, observers: Sequence[CycleObserver], *,
              both_arms: bool = False) -> PickCycle:
    """``arm``'s pick cycle on ``pile`` with the run's method, preset and checks."""
    return twin_cycle(pile.world, driver, cfg.method, arm, planner=preset(cfg.preset),
                      rerank=ranker, observers=observers, verify=cfg.verify,
                      load_check=cfg.load_check, learned_masses=cfg.learned_masses,
                      recovery=RecoveryConfig(clump_shakes=cfg.clump_shakes),
                      both_arms=both_arms)


def finish(run_dir: Path, summary: RunSummary, pile: PouredPile, /,
           **extra: object) -> RunReport:
    """Write the run's summary (with the pile's physics draw and where its parts are now);
    the report, exit code 1 if a cycle faulted."""
    physics = ({"physics_jitter": pile.report.physics.as_dict()} if pile.report.physics
               else {})
    write_summary(run_dir, summary, **extra, parts_at_end=part_census(pile.world).as_dict(),
                  **physics)
    code = 1 if any(r.outcome == "fault" for r in summary.results) else 0
    return RunReport(summary=summary, run_dir=run_dir, exit_code=code)
