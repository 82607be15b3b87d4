"""``twin dataset``: oracle-labelled grasp patches from twin piles, for ``twin train``."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from tqdm import tqdm

from planner.grasp.patches import PatchSpec
from twin.cli.common import add_engine_args, engine_config, usage
from twin.learn.dataset import DatasetConfig, generate
from twin.scale.engine import RunStats
from twin.sim.part_set import part_set_kind
from twin.sim.pile import PILE_KINDS

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin dataset``."""
    p = sub.add_parser("dataset", help="grasp patches labelled by the twin's oracle (CNN data)")
    p.add_argument("--piles", type=int, required=True, help="number of piles (kinds in turn)")
    p.add_argument("--seed", type=int, default=10000,
                   help="first pile seed (default 10000; the benchmark uses 0-3000)")
    p.add_argument("--out", type=Path, required=True, help="dataset folder (resumable)")
    p.add_argument("--picks", type=int, default=10, help="pick attempts per pile (default 10)")
    p.add_argument("--count", type=int, default=10, help="parts per pile (default 10)")
    p.add_argument("--top-n", type=int, default=5,
                   help="graspability candidates per pile state; one drawn uniformly is picked "
                        "for real (default 5)")
    p.add_argument("--no-probe", dest="probe", action="store_false",
                   help="label only the real pick, not every candidate from a snapshot")
    p.add_argument("--kinds", nargs="+", default=None, choices=PILE_KINDS,
                   help="built-in pile kinds, in turn (default c s mixed, or none with --parts)")
    p.add_argument("--parts", nargs="+", default=None, metavar="KIND_OR_FILE",
                   help="one more pile kind, in turn with --kinds: these part files (.json) or "
                        "shipped parts (u_hook, spring) poured together")
    p.add_argument("--patch-px", type=int, default=PatchSpec().size_px,
                   help=f"patch side [px] at {PatchSpec().pitch * 1e3:.1f} mm/px "
                        f"(default {PatchSpec().size_px})")
    p.add_argument("--noise", action="store_true", help="sensor noise on the depth frames")
    p.add_argument("--verdict", action="store_true",
                   help="also lay every labelled try on the staging spot and record the camera "
                        "check's verdict beside the oracle's label (about 2x the time)")
    add_engine_args(p, "pile")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Generate the dataset (skipping shards already written) and print its counts."""
    engine = engine_config(args)
    with usage():
        kinds = list(args.kinds or ([] if args.parts else PILE_KINDS))
        if args.parts:
            kinds.append(part_set_kind(args.parts))
        cfg = DatasetConfig(piles=args.piles, seed=args.seed, picks=args.picks,
                            count=args.count, top_n=args.top_n, probe=args.probe,
                            kinds=tuple(kinds), noise=args.noise, verdict=args.verdict,
                            patch=PatchSpec(size_px=args.patch_px))
    bar = tqdm(total=cfg.piles, unit="pile", desc="dataset")
    totals = {"samples": 0, "positive": 0, "fresh": 0}
    t0 = time.perf_counter()

    def progress(i: int, arrays: dict, fresh: bool) -> None:
        totals["samples"] += int(arrays["label"].size)
        totals["fresh"] += int(arrays["label"].size) if fresh else 0
        totals["positive"] += int(arrays["label"].sum())
        bar.update(1)
        bar.set_postfix(samples=totals["samples"], single=totals["positive"])

    status: list[RunStats] = []
    try:
        manifest = generate(cfg, args.out, engine.workers or 1, progress, engine=engine,
                            on_status=status.append)
    finally:
        bar.close()
        for line in status[0].lines() if status else []:
            print(line)
    wall = time.perf_counter() - t0
    counts = manifest["counts"]
    print(f"{counts['samples']} samples ({counts['positive']} single picks, label balance "
          f"{manifest['label_balance']}), skipped {counts['skipped']}; "
          f"outcomes {counts['outcomes']}")
    if manifest["verdict_vs_oracle"]:
        print(f"camera verdict -> oracle outcome: {manifest['verdict_vs_oracle']}")
    per = f", {wall / totals['fresh']:.1f} s per new sample" if totals["fresh"] else ""
    print(f"{wall:.0f} s wall{per}; wrote {args.out}/manifest.json and {cfg.piles} shards")
    return 0
