"""``twin pick``: pick cycles on the twin (default) or a real cell, each recorded for rerun."""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

from drivers.registry import DEFAULT_DRIVER, DRIVERS, make_driver
from twin.camera import CameraConfig
from twin.cycle import CycleResult
from twin.methods import METHODS, twin_cycle
from twin.noise import DepthNoiseConfig
from twin.pile import PileConfig, new_pile
from twin.plan_cli import load_ranker
from twin.poses import observe_pose_full
from twin.run import RunSummary, move_to, run_picks, success_rate, write_summary
from twin.telemetry import CycleRecorder

log = logging.getLogger(__name__)
ARMS = {"left": "larm", "right": "rarm"}


def add_parser(sub: argparse._SubParsersAction, add_pile_args: Callable) -> None:
    """Register ``twin pick``."""
    p = sub.add_parser("pick", help="run pick cycles (the main job)")
    add_pile_args(p)
    p.add_argument("--cycles", type=int, default=20, help="maximum cycles (default 20)")
    p.add_argument("--method", default="topology", choices=METHODS)
    p.add_argument("--model", type=Path, default=None, help="trained model for --method cnn")
    p.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    p.add_argument("--driver", default=DEFAULT_DRIVER, choices=sorted(DRIVERS))
    p.add_argument("--arm", default="left", choices=sorted(ARMS), help="picking arm")
    p.add_argument("--max-failures", type=int, default=3, help="stop after K failed in a row")
    p.add_argument("--view", action="store_true", help="also stream to a live rerun viewer")
    p.add_argument("--logs", type=Path, default=Path("logs"), help="recordings folder")
    from twin.real_pick import add_real_args

    add_real_args(p)
    p.set_defaults(run=run)


def print_summary(summary: RunSummary, header: str) -> None:
    """The end-of-run table."""
    print(f"\n{header}")
    print(f"{'outcome':14} {'cycles':>6}")
    for outcome, n in summary.counts.items():
        print(f"{outcome:14} {n:6d}")
    print(f"{'picks':14} {summary.picks:6d}")
    print(f"success rate   {summary.success_rate:6.0%}  (exactly one part / picks executed)")
    print(f"median plan    {summary.median('plan_ms'):6.1f} ms   motion planning "
          f"{summary.median('motion_ms'):6.1f} ms   capture {summary.median('capture_ms'):6.1f} ms")
    print(f"median cycle   {summary.median('cycle_s'):6.2f} s wall")
    print(f"stopped: {summary.stop_reason}")


def run(args: argparse.Namespace) -> int:
    """Build the cell, run the cycles, print the summary; exit code 0 unless a fault."""
    if args.cycles < 1:
        raise ValueError(f"--cycles must be >= 1, got {args.cycles}")
    arm = ARMS[args.arm]
    pile_cfg = PileConfig(kind=args.parts, count=args.count, seed=args.seed)
    ranker = load_ranker(args.method, args.model)  # a bad model fails before anything moves
    if args.driver == "nextage":
        from twin.real_pick import run_real

        return run_real(args, ranker)
    if args.driver != "sim":
        raise ValueError(f"driver {args.driver!r} has no pick runner here")
    t0 = time.perf_counter()
    world, pile = new_pile(pile_cfg)
    log.info("pile %s x%d seed %d: %d in the bin (%.2f s)", args.parts, args.count, args.seed,
             pile.in_bin, time.perf_counter() - t0)
    noise = DepthNoiseConfig() if args.noise else None
    driver = make_driver("sim", world=world, camera=CameraConfig(noise=noise,
                                                                 noise_seed=args.seed))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_id = f"{stamp}_{args.driver}_{args.parts}_{args.method}_s{args.seed}"
    run_dir = args.logs / run_id
    if args.view:
        import rerun as rr

        rr.spawn(connect=False)
    with driver:
        move_to(driver, observe_pose_full())
        # for cnn: the same graspability candidates in the learned order
        cycle = twin_cycle(world, driver, args.method, arm,
                           rerank=ranker.rank if ranker is not None else None)
        recorder: list[CycleRecorder] = []
        done: list[CycleResult] = []
        bar = tqdm(total=args.cycles, unit="cycle", desc=f"pick {args.parts}/{args.method}")

        def start(i: int) -> None:
            rec = CycleRecorder(run_dir, run_id, i, world, arm, view=args.view)
            recorder[:] = [rec]
            driver.on_step = rec.sample_bodies
            cycle.on_plan = lambda res, frame, chosen, ms: (rec.log_frame(frame),
                                                            rec.log_plan(res, frame, chosen, ms))
            cycle.on_event = rec.log_event
            cycle.on_trajectory = lambda phase, rep: _log_report(rec, world, phase, rep)

        def result(r: CycleResult) -> None:
            done.append(r)
            recorder[0].finish(r.outcome + (f" ({r.reason})" if r.reason else ""),
                               success_rate(done), r.cycle_s)
            driver.on_step = None
            bar.update(1)
            successes = sum(d.outcome == "success" for d in done)
            bar.set_postfix(last=r.outcome, ok=f"{successes}/{len(done)}")

        summary = run_picks(cycle, args.cycles, args.max_failures, start, result)
        bar.close()
    print_summary(summary, f"twin pick --parts {args.parts} --count {args.count} --method "
                           f"{args.method} --seed {args.seed} --arm {args.arm}"
                           f"{' --noise' if args.noise else ''}")
    write_summary(run_dir, summary, driver="sim")
    print(f"recordings: {run_dir}/cycle_*.rrd  (open: rerun {run_dir}/*.rrd)")
    return 1 if any(r.outcome == "fault" for r in summary.results) else 0


def _log_report(rec: CycleRecorder, world, phase: str, report) -> None:
    """Planned and executed joint curves of one phase, on sim time."""
    from planner.nextage import JOINT_NAMES

    t_end = float(world.data.time)
    t = t_end - report.duration + report.t
    rec.log_trajectory("plan/q", JOINT_NAMES, t, report.q_commanded)
    rec.log_trajectory("exec/q", JOINT_NAMES, t, report.q_measured)
    rec.log_event(f"{phase}: {report.duration:.2f} s, tracking error "
                  f"{report.max_tracking_error * 1000:.2f} mrad")
