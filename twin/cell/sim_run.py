"""A pick run on the twin: a fresh pile, the sim driver, recorded cycles, a summary file."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

from planner.presets import preset
from twin.cell.attempts import AttemptLog
from twin.cell.both_arms import run_sim_both
from twin.cell.driver_factories import sim_driver
from twin.cell.observer import CycleObserver
from twin.cell.ops import Ranker
from twin.cell.poses import observe_pose_full
from twin.cell.recovery import RecoveryConfig
from twin.cell.run import (
    RunReport,
    RunSummary,
    move_to,
    new_run_dir,
    run_picks,
    write_summary,
)
from twin.cell.run_config import PickRunConfig
from twin.cell.start_check import checked_areas, view_refusal
from twin.cell.telemetry import RunRecorder
from twin.cell.twin_wiring import twin_cycle
from twin.sim.camera import CameraConfig
from twin.sim.census import part_census
from twin.sim.jitter import jitter_or_none
from twin.sim.noise import DepthNoiseConfig
from twin.sim.part_set import part_set_identity, pile_label
from twin.sim.pile import PileConfig, new_pile, pile_kind

log = logging.getLogger(__name__)


def run_sim(cfg: PickRunConfig, ranker: Ranker | None = None,
            observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Pick cycles on a fresh twin pile; every cycle recorded under ``cfg.logs``."""
    if cfg.both_arms:
        return run_sim_both(cfg, ranker, observers)
    t0 = time.perf_counter()
    world, pile = new_pile(PileConfig(kind=pile_kind(cfg.parts), count=cfg.count, seed=cfg.seed,
                                      jitter=jitter_or_none(cfg.physics_jitter)),
                           cfg.layout)  # the twin is built from the run's cell layout
    label = pile_label(cfg.parts)
    parts = {"kind": cfg.parts, **part_set_identity(cfg.parts).as_dict()}  # as poured
    log.info("pile %s x%d seed %d: %d in the bin (%.2f s)", label, cfg.count, cfg.seed,
             pile.in_bin, time.perf_counter() - t0)
    noise = DepthNoiseConfig() if cfg.noise else None
    run_id, run_dir = new_run_dir(cfg, label, cfg.method, f"s{cfg.seed}")
    recorder = RunRecorder(run_dir, run_id, world, cfg.arm, stream=cfg.stream)
    # the recorder samples every body while the driver steps (lifted parts move too)
    driver = sim_driver(world, CameraConfig(noise=noise, noise_seed=cfg.seed),
                        on_step=recorder.sample_bodies)
    with driver:
        move_to(driver, observe_pose_full(cfg.layout))
        problem = (view_refusal(driver.capture(), checked_areas(cfg.layout, cfg.arm))
                   if cfg.verify else None)
        if problem:  # the camera check could not see what it counts: nothing moves
            log.error("refusing to pick: %s", problem)
            write_summary(run_dir, RunSummary((), f"refused before the first cycle: {problem}"),
                          driver="sim", verify=cfg.verify, cell=cfg.layout.to_dict(),
                          parts=parts)
            return RunReport(summary=None, run_dir=run_dir, exit_code=2)
        attempts = ((AttemptLog(run_dir, preset(cfg.preset), cfg.method),) if cfg.verify
                    else ())  # what `twin learn` learns from
        cycle = twin_cycle(world, driver, cfg.method, cfg.arm, planner=preset(cfg.preset),
                           rerank=ranker, observers=(recorder, *attempts, *observers),
                           verify=cfg.verify, load_check=cfg.load_check,
                           learned_masses=cfg.learned_masses,
                           recovery=RecoveryConfig(clump_shakes=cfg.clump_shakes))
        summary = run_picks(cycle, cfg.cycles, cfg.max_failures)
    physics = {"physics_jitter": pile.physics.as_dict()} if pile.physics else {}
    write_summary(run_dir, summary, driver="sim", verify=cfg.verify, cell=cfg.layout.to_dict(),
                  parts=parts, method=cfg.method, preset=cfg.preset,
                  parts_at_end=part_census(world).as_dict(), **physics)
    code = 1 if any(r.outcome == "fault" for r in summary.results) else 0
    return RunReport(summary=summary, run_dir=run_dir, exit_code=code)
