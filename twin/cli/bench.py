"""``twin bench``: Table I in the twin (CSV, markdown with Wilson intervals, bar chart)."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from tqdm import tqdm

from planner.grasp.methods import METHOD_NAMES, METHODS, load_ranker
from twin.bench.bench import PROTOCOLS, PickRow, trials_for, variant_label
from twin.bench.report import bar_chart, markdown_table, rates, write_csv
from twin.bench.sweep import JOURNAL, run_sweep
from twin.cli.common import (
    add_engine_args,
    add_physics_jitter_arg,
    add_preset_arg,
    engine_config,
    positive_int,
    usage,
    writable_folder,
)
from twin.errors import UsageError
from twin.learn.context import twin_context
from twin.sim.part_set import part_set_kind, pile_label
from twin.sim.pile import PILE_KINDS
from twin.versions import software_versions

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin bench``."""
    p = sub.add_parser("bench", help="the paper's Table I protocol in the twin")
    p.add_argument("--piles", nargs="+", default=None, choices=PILE_KINDS,
                   help="built-in pile kinds (default c s mixed, or none with --parts)")
    p.add_argument("--parts", nargs="+", default=None, metavar="KIND_OR_FILE",
                   help="one more pile kind: these part files (.json) or shipped parts "
                        "(u_hook, spring) poured together in turn")
    p.add_argument("--methods", nargs="+", default=["graspability", "topology"],
                   choices=METHOD_NAMES)
    p.add_argument("--model", type=Path, default=None,
                   help="trained model for " + " and ".join(
                       f"method {m.name}" for m in METHODS.values() if m.needs_model)
                   + " (learned: default the shipped model)")
    add_preset_arg(p)
    p.add_argument("--trials", type=positive_int, default=3, help="trials per pile (default 3)")
    p.add_argument("--picks", type=positive_int, default=20, help="picks per trial (default 20)")
    p.add_argument("--count", type=positive_int, default=10, help="parts per pile (default 10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (tuning used 500+)")
    p.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    add_physics_jitter_arg(p)
    p.add_argument("--protocol", choices=PROTOCOLS, default="redrop",
                   help="between picks: redrop the lifted parts (the paper's, default) or "
                        "repour a fresh pile, the same for every method (paired picks)")
    p.add_argument("--verify", action="store_true",
                   help="also run every method with the camera check and recovery (a verify "
                        f"column; labelled <method>{variant_label('', True)} in the tables) on "
                        "the very same piles, and report them paired")
    p.add_argument("--verified-only", action="store_true",
                   help="run every method with the camera check only (no unverified column)")
    p.add_argument("--no-load-check", dest="load_check", action="store_false",
                   help="verified picks do not weigh each lift with the wrist force sensor "
                        "(the camera alone decides)")
    add_engine_args(p, "trial: pile, trial, method")
    p.add_argument("--out", type=Path, default=Path("logs/bench"),
                   help=f"results folder; finished trials are kept in its {JOURNAL}, and a "
                        "rerun with the same settings runs only the others")
    p.add_argument("--force", action="store_true",
                   help=f"drop the trials of other settings from --out's {JOURNAL} (without "
                        "it such a folder is refused)")
    p.set_defaults(run=run)


def _short(method: str) -> str:
    """Progress-bar label: short but distinct (topology vs topology-rerank)."""
    return method.replace("graspability", "grasp").replace("topology", "topo")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark (resuming from the results folder) and write its results."""
    if args.trials < 1 or args.picks < 1:
        raise UsageError("--trials and --picks must be >= 1")
    engine = engine_config(args)
    checks = (True,) if args.verified_only else (False, True) if args.verify else (False,)
    labels = [variant_label(m, v) for m in args.methods for v in checks]
    with usage():
        piles = list(args.piles or ([] if args.parts else PILE_KINDS))
        if args.parts:
            piles.append(part_set_kind(args.parts))
        for m in args.methods:  # a bad model fails here, before any worker starts
            for pile in piles:
                load_ranker(m, args.model, twin_context(args.preset, pile))
        trials = trials_for(piles, args.methods, args.trials, args.picks, args.seed,
                            noise=args.noise, count=args.count,
                            model=str(args.model) if args.model else None,
                            protocol=args.protocol, preset=args.preset, checks=checks,
                            physics_jitter=args.physics_jitter, load_check=args.load_check)
    done: list[PickRow] = []
    bar = tqdm(total=len(trials) * args.picks, unit="pick", desc="bench")
    t0 = time.perf_counter()

    def progress(rows: list[PickRow]) -> None:
        done.extend(rows)
        bar.update(len(rows))
        bar.set_postfix({_short(m): f"{rates(done, None, m)[0]}/{rates(done, None, m)[1]}"
                         for m in labels})

    writable_folder(args.out, "--out")
    try:
        result = run_sweep(trials, engine, args.out / JOURNAL, progress, force=args.force)
    finally:
        bar.close()
    rows = result.rows
    if rows:
        write_csv(rows, args.out / "picks.csv")
        title = (f"twin bench{pile_flags(args)} --trials {args.trials} --picks "
                 f"{args.picks} --seed {args.seed} --preset {args.preset}"
                 f"{' --noise' if args.noise else ''}"
                 f"{' --physics-jitter' if args.physics_jitter else ''}"
                 f"{' --protocol repour' if args.protocol == 'repour' else ''}"
                 f"{' --verify' if args.verify else ''}"
                 f"{' --verified-only' if args.verified_only else ''}"
                 f"{' --no-load-check' if not args.load_check else ''}")
        labelled = [pile_label(k) for k in piles]
        table = markdown_table(rows, labelled, labels, title)
        (args.out / "table.md").write_text(f"{versions_header()}\n\n{table}")
        bar_chart(rows, labelled, labels, args.out / "success.png")
        print(table)
    resumed = f" ({result.resumed} trials from {JOURNAL})" if result.resumed else ""
    wrote = f"wrote {args.out}/picks.csv, table.md, success.png" if rows else "no rows to write"
    print(f"{len(rows)} picks{resumed} in {time.perf_counter() - t0:.0f} s; {wrote}")
    for line in result.stats.lines():
        print(line)
    if result.stats.failed:
        print(f"{len(result.stats.failed)} of {len(trials)} trials failed: the table lacks "
              "them; rerun the same command to retry only those")
        return 1
    return 0


def pile_flags(args: argparse.Namespace) -> str:
    """The ``--piles``/``--parts`` part of the command line in the table's title."""
    flags = f" --piles {' '.join(args.piles)}" if args.piles else ""
    if args.parts:
        flags += f" --parts {' '.join(args.parts)}"
    return flags or f" --piles {' '.join(PILE_KINDS)}"


def versions_header() -> str:
    """The ``table.md`` header line: what the table was measured with."""
    return "Measured with " + ", ".join(f"{k} {v}" for k, v in software_versions().items()) + "."
