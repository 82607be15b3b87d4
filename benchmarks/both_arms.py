"""Both arms at once against one arm, on the same piles (``twin pick --arm both``).

Run: python benchmarks/both_arms.py --seeds 8000:8012 [--cell config/cell-both-arms.toml]
                                    [--noise] [--physics-jitter] [--method topology]
                                    [--modes left both] [--out FILE.md]
       python benchmarks/both_arms.py --compare AFTER.md BEFORE.md

For each seed one fresh pile of ``--count`` parts is picked, with the camera check, until the
bin is empty or a stop rule of ``twin pick`` ends the run (``--cycles`` at most): once by the
left arm alone and once by both arms at once, in the same cell. Per mode the table gives the
cycles, the delivered single parts, the operator stops (faults), the parts lost (outside the
bin, the trays and the staging spots when the run ended, and of them on the floor), deliveries
of more than one part (false accepts, with the Wilson interval), cycles run alone with the
torso, and the robot time per delivered single: the makespan over the singles (one arm: the sum
of its cycles). Paired per pile: the robot time per single of ``both`` against ``left``, with a
sign test. Robot time, counts and outcomes are the same on every run of one install; wall
time is not reported.

``--carry-masses``: each mode's cell keeps the part masses it learned from one pile to the
next (``twin pick --masses``), as a cell that runs on does; ``--warm-up SEED`` first picks one
pile of that seed in each mode, unreported, so that the first measured pile starts with learned
masses too. Without them every pile starts a new cell that learns the masses again.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from planner.layout import default_cell_layout, load_cell_layout  # noqa: E402
from twin.bench.bench import sign_test, wilson  # noqa: E402
from twin.cell.registry import run_pick  # noqa: E402
from twin.cell.run import delivered_single  # noqa: E402
from twin.cell.run_config import PickRunConfig  # noqa: E402

MODES = ("left", "both")


@dataclass(frozen=True, slots=True)
class PileRun:
    """One pile picked in one mode."""

    seed: int
    mode: str
    cycles: int
    singles: int
    multi_delivered: int
    stops: int
    lost: int
    on_floor: int
    robot_s: float
    alone: int
    stop_reason: str

    @property
    def per_single(self) -> float | None:
        """Robot time [s] per delivered single (None: none)."""
        return self.robot_s / self.singles if self.singles else None


def run_pile(seed: int, mode: str, args: argparse.Namespace, logs: Path) -> PileRun:
    """Pick one pile in ``mode``; its figures from the run's summary."""
    masses = logs / f"{mode}-masses.json" if args.carry_masses else None
    cfg = PickRunConfig(masses_file=masses, method=args.method, preset=args.preset, arm="larm",
                        both_arms=mode == "both", cycles=args.cycles, logs=logs / mode,
                        parts=args.parts, count=args.count, seed=seed, noise=args.noise,
                        physics_jitter=args.physics_jitter,
                        layout=load_cell_layout(args.cell) if args.cell else default_cell_layout())
    report = run_pick(cfg)
    assert report.run_dir is not None and report.summary is not None
    data = json.loads((report.run_dir / "summary.json").read_text())
    s = report.summary
    census = data["parts_at_end"]
    robot = s.makespan_s if s.makespan_s is not None else sum(r.sim_s for r in s.results)
    return PileRun(seed=seed, mode=mode, cycles=len(s.results),
                   singles=sum(delivered_single(r) for r in s.results),
                   multi_delivered=s.counts["multi_delivered"], stops=s.operator_stops,
                   lost=census["escaped"], on_floor=census["on_floor"], robot_s=robot,
                   alone=int(data.get("cycles_alone") or 0), stop_reason=s.stop_reason)


def table(runs: list[PileRun], args: argparse.Namespace) -> str:
    """The markdown report."""
    cell = args.cell or "config/cell.toml"
    lines = [f"# python benchmarks/both_arms.py --seeds {args.seeds} --cell {cell} --parts "
             f"{args.parts} --count {args.count} --method {args.method} --preset {args.preset}"
             f"{' --noise' if args.noise else ''}"
             f"{' --physics-jitter' if args.physics_jitter else ''}"
             f"{' --modes ' + ' '.join(args.modes) if list(args.modes) != list(MODES) else ''}"
             f"{' --carry-masses' if args.carry_masses else ''}"
             f"{f' --warm-up {args.warm_up}' if args.warm_up is not None else ''}", "",
             "| mode | piles | cycles | delivered singles | robot s per single | parts/h | "
             "operator stops (cycles between) | parts lost (on the floor) | "
             "deliveries of 2+ (Wilson 95 %) | cycles alone |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for mode in args.modes:
        rs = [r for r in runs if r.mode == mode]
        cycles, singles = sum(r.cycles for r in rs), sum(r.singles for r in rs)
        robot = sum(r.robot_s for r in rs)
        stops, multi = sum(r.stops for r in rs), sum(r.multi_delivered for r in rs)
        per = robot / singles if singles else float("nan")
        lo, hi = wilson(multi, singles + multi) if singles + multi else (0.0, 1.0)
        between = f"{cycles / stops:.0f}" if stops else f"none in {cycles}"
        lines.append(f"| {mode} | {len(rs)} | {cycles} | {singles} | {per:.1f} | "
                     f"{3600 / per:.0f} | {stops} ({between}) | {sum(r.lost for r in rs)} "
                     f"({sum(r.on_floor for r in rs)}) | {multi}/{singles + multi} "
                     f"({lo:.1%}-{hi:.1%}) | {sum(r.alone for r in rs)} |")
    if set(MODES) <= set(args.modes):
        by = {(r.seed, r.mode): r for r in runs}
        wins = losses = 0
        for seed in sorted({r.seed for r in runs}):
            a, b = by[(seed, "left")].per_single, by[(seed, "both")].per_single
            if a is None or b is None:
                continue
            wins += b < a
            losses += b > a
        lines += ["", f"Paired by pile, robot time per single, both arms against the left arm: "
                      f"faster on {wins}, slower on {losses} (sign test p = "
                      f"{sign_test(wins, losses):.3f})."]
    lines += ["", "| seed | mode | cycles | singles | robot s | s per single | stops | lost | "
                  "alone | stopped |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(runs, key=lambda r: (r.seed, r.mode)):
        each = f"{r.per_single:.1f}" if r.per_single else "-"
        lines.append(f"| {r.seed} | {r.mode} | {r.cycles} | {r.singles} | {r.robot_s:.1f} | "
                     f"{each} | {r.stops} | {r.lost} | {r.alone} | {r.stop_reason} |")
    return "\n".join(lines) + "\n"


ROW = re.compile(r"\| (\d+) \| (left|both) \| \d+ \| \d+ \| [\d.]+ \| ([\d.]+|-) \|")


def per_single_by_pile(report: Path) -> dict[tuple[int, str], float | None]:
    """(seed, mode) -> robot s per single, from the per-pile table of a written report."""
    out: dict[tuple[int, str], float | None] = {}
    for line in report.read_text().splitlines():
        m = ROW.match(line)
        if m:
            out[(int(m[1]), m[2])] = None if m[3] == "-" else float(m[3])
    return out


def compare(after: Path, before: Path) -> str:
    """Pile by pile, robot time per single of report ``after`` against ``before`` (the same
    seeds and modes, e.g. two releases), with a sign test."""
    # piles without a single (no time per single) pair with nothing
    a = {k: v for k, v in per_single_by_pile(after).items() if v is not None}
    b = {k: v for k, v in per_single_by_pile(before).items() if v is not None}
    lines = []
    for mode in MODES:
        keys = [k for k in sorted(a) if k[1] == mode and k in b]
        if not keys:
            continue
        faster = sum(a[k] < b[k] for k in keys)
        slower = sum(a[k] > b[k] for k in keys)
        lines.append(f"{mode}: {after.name} faster on {faster}, slower on {slower} of "
                     f"{len(keys)} piles than {before.name} (two-sided sign test p = "
                     f"{sign_test(faster, slower):.3f})")
    return "\n".join(lines) or "no pile in common"


def seed_range(text: str) -> range:
    """``A:B`` (B excluded) or one seed."""
    a, sep, b = text.partition(":")
    return range(int(a), int(b)) if sep else range(int(a), int(a) + 1)


def main() -> None:
    """Parse the options, pick every pile in every mode, print (and write) the report."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="8000:8012", help="pile seeds A:B (B excluded)")
    p.add_argument("--cell", type=Path, default=None, help="cell layout TOML")
    p.add_argument("--parts", default="mixed")
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--method", default="topology")
    p.add_argument("--preset", default="metric")
    p.add_argument("--cycles", type=int, default=30, help="cycles per pile at most")
    p.add_argument("--noise", action="store_true")
    p.add_argument("--physics-jitter", action="store_true")
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--carry-masses", action="store_true",
                   help="each mode's cell keeps its learned part masses from pile to pile")
    p.add_argument("--warm-up", type=int, default=None, metavar="SEED",
                   help="with --carry-masses: first pick one unreported pile of this seed")
    p.add_argument("--logs", type=Path, default=None, help="recordings (default: a temp dir)")
    p.add_argument("--out", type=Path, default=None, help="write the report here too")
    p.add_argument("--compare", type=Path, nargs=2, metavar=("AFTER.md", "BEFORE.md"),
                   help="only pair two written reports pile by pile (sign test); no runs")
    args = p.parse_args()
    if args.warm_up is not None and (not args.carry_masses
                                     or args.warm_up in seed_range(args.seeds)):
        p.error("--warm-up needs --carry-masses and a seed outside --seeds")
    if args.compare:
        print(compare(*args.compare))
        return
    runs: list[PileRun] = []
    with tempfile.TemporaryDirectory(prefix="both-arms-") as tmp:
        logs = args.logs or Path(tmp)
        if args.warm_up is not None:
            for mode in args.modes:
                r = run_pile(args.warm_up, mode, args, logs)
                print(f"warm-up seed {args.warm_up} {mode}: {r.singles} singles in {r.cycles} "
                      "cycles (not reported)", file=sys.stderr, flush=True)
        for seed in seed_range(args.seeds):
            for mode in args.modes:
                runs.append(run_pile(seed, mode, args, logs))
                r = runs[-1]
                print(f"seed {seed} {mode}: {r.singles} singles in {r.cycles} cycles, "
                      f"{r.robot_s:.1f} s robot, {r.stops} stops, {r.lost} lost, "
                      f"{r.alone} alone", file=sys.stderr, flush=True)
    report = table(runs, args)
    print(report)
    if args.out:
        args.out.write_text(report)


if __name__ == "__main__":
    main()
