"""A pick run on the twin: a fresh pile, the sim driver, recorded cycles, a summary file."""

from __future__ import annotations

from collections.abc import Sequence

from planner.presets import preset
from twin.cell.attempts import AttemptLog
from twin.cell.both_arms import run_sim_both
from twin.cell.driver_factories import sim_driver
from twin.cell.mass_file import save_masses, with_saved_masses
from twin.cell.observer import CycleObserver
from twin.cell.ops import Ranker
from twin.cell.poses import observe_pose_full
from twin.cell.run import RunReport, move_to, new_run_dir, run_picks
from twin.cell.run_config import PickRunConfig
from twin.cell.sim_setup import (
    arm_cycle,
    finish,
    masses_refusal,
    pour,
    refusal,
)
from twin.cell.telemetry import RunRecorder
from twin.sim.camera import CameraConfig


def run_sim(cfg: PickRunConfig, ranker: Ranker | None = None,
            observers: Sequence[CycleObserver] = ()) -> RunReport:
    """Pick cycles on a fresh twin pile; every cycle recorded under ``cfg.logs``."""
    if cfg.both_arms:
        return run_sim_both(cfg, ranker, observers)
    pile = pour(cfg)
    world = pile.world
    run_id, run_dir = new_run_dir(cfg, pile.label, cfg.method, f"s{cfg.seed}")
    extra = {"driver": "sim", "verify": cfg.verify, "cell": cfg.layout.to_dict(),
             "parts": pile.parts}
    refused = masses_refusal(pile, cfg, (cfg.arm,), run_dir, **extra)
    if refused is not None:
        return refused
    recorder = RunRecorder(run_dir, run_id, world, cfg.arm, stream=cfg.stream)
    # the recorder samples every body while the driver steps (lifted parts move too)
    driver = sim_driver(world, CameraConfig(noise=pile.noise, noise_seed=cfg.seed),
                        on_step=recorder.sample_bodies)
    with driver:
        move_to(driver, observe_pose_full(cfg.layout))
        # the camera check could not see what it counts: nothing moves
        refused = refusal(driver.capture(), cfg, (cfg.arm,), run_dir, **extra)
        if refused is not None:
            return refused
        attempts = ((AttemptLog(run_dir, preset(cfg.preset), cfg.method),) if cfg.verify
                    else ())  # what `twin learn` learns from
        cycle = with_saved_masses(arm_cycle(pile, driver, cfg, cfg.arm, ranker,
                                            (recorder, *attempts, *observers)), cfg, cfg.arm)
        try:  # the masses learned stand even if the run ends in an error
            summary = run_picks(cycle, cfg.cycles, cfg.max_failures)
        finally:
            save_masses(cfg, {cfg.arm: cycle.ops.masses})
    return finish(run_dir, summary, pile, **extra, method=cfg.method, preset=cfg.preset)
