"""``twin bench``: Table I in the twin (CSV, markdown with Wilson intervals, bar chart)."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from tqdm import tqdm

from twin.bench.bench import PROTOCOLS, VERIFY_SUFFIX, run_trials, trials_for
from twin.bench.report import bar_chart, markdown_table, rates, write_csv
from twin.cell.methods import METHODS
from twin.cli.common import add_preset_arg, cap_workers
from twin.sim.pile import PILE_KINDS

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin bench``."""
    p = sub.add_parser("bench", help="the paper's Table I protocol in the twin")
    p.add_argument("--piles", nargs="+", default=list(PILE_KINDS), choices=PILE_KINDS)
    p.add_argument("--methods", nargs="+", default=["graspability", "topology"],
                   choices=METHODS)
    p.add_argument("--model", type=Path, default=None, help="trained model for method cnn")
    add_preset_arg(p)
    p.add_argument("--trials", type=int, default=3, help="trials per pile (default 3)")
    p.add_argument("--picks", type=int, default=20, help="picks per trial (default 20)")
    p.add_argument("--count", type=int, default=10, help="parts per pile (default 10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (tuning used 500+)")
    p.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    p.add_argument("--protocol", choices=PROTOCOLS, default="redrop",
                   help="between picks: redrop the lifted parts (the paper's, default) or "
                        "repour a fresh pile, the same for every method (paired picks)")
    p.add_argument("--verify", action="store_true",
                   help="also run every method with the camera check and recovery (labelled "
                        "<method>+verify) on the very same piles, and report them paired")
    p.add_argument("--workers", type=int, default=1, help="parallel processes")
    p.add_argument("--out", type=Path, default=Path("logs/bench"), help="results folder")
    p.set_defaults(run=run)


def _short(method: str) -> str:
    """Progress-bar label: short but distinct (topology vs topology-rerank)."""
    return method.replace("graspability", "grasp").replace("topology", "topo")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and write its results folder."""
    if args.trials < 1 or args.picks < 1 or args.workers < 1:
        raise ValueError("--trials, --picks and --workers must be >= 1")
    args.workers = cap_workers(args.workers)
    if "cnn" in args.methods:
        from twin.cell.methods import load_ranker

        load_ranker("cnn", args.model)  # a bad model fails here, before any worker starts
    methods = list(args.methods)
    if args.verify:
        methods = [label for m in args.methods for label in (m, f"{m}{VERIFY_SUFFIX}")]
    args.methods = methods
    trials = trials_for(args.piles, methods, args.trials, args.picks, args.seed,
                        noise=args.noise, count=args.count,
                        model=str(args.model) if args.model else None,
                        protocol=args.protocol, preset=args.preset)
    total = len(trials) * args.picks
    done: list = []
    bar = tqdm(total=total, unit="pick", desc="bench")
    t0 = time.perf_counter()

    def progress(rows: list) -> None:
        done.extend(rows)
        bar.update(len(rows))
        bar.set_postfix({_short(m): f"{rates(done, None, m)[0]}/{rates(done, None, m)[1]}"
                         for m in args.methods})

    rows = run_trials(trials, args.workers, progress)
    bar.close()
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "picks.csv")
    title = (f"twin bench --piles {' '.join(args.piles)} --trials {args.trials} --picks "
             f"{args.picks} --seed {args.seed} --preset {args.preset}"
             f"{' --noise' if args.noise else ''}"
             f"{' --protocol repour' if args.protocol == 'repour' else ''}"
             f"{' --verify' if args.verify else ''}")
    table = markdown_table(rows, args.piles, args.methods, title)
    (args.out / "table.md").write_text(table)
    bar_chart(rows, args.piles, args.methods, args.out / "success.png")
    print(table)
    print(f"{len(rows)} picks in {time.perf_counter() - t0:.0f} s; wrote {args.out}/picks.csv, "
          f"table.md, success.png")
    return 0
