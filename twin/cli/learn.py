"""``twin learn --from RUN_DIRS... --out NEW_MODEL``: fine-tune the learned ranker on the camera
verdicts of verified runs (twin or real cell); never the oracle, never the shipped model."""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

from planner.grasp.ranker_model import SHIPPED_MODEL
from twin.cli.common import positive_int, usage
from twin.errors import UsageError
from twin.learn.from_runs import FINE_TUNE, NoVerifiedCyclesError, learn_from_runs

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin learn``."""
    p = sub.add_parser("learn", help="fine-tune the learned ranker on verified runs' camera "
                                     "verdicts (one part -> good grasp)")
    p.add_argument("--from", dest="runs", nargs="+", type=Path, required=True,
                   metavar="RUN_DIR", help="run folders of `twin pick --verify` (or a folder "
                                           "of them, e.g. logs/)")
    p.add_argument("--out", type=Path, required=True,
                   help="the new model file (never the shipped one; an existing file needs "
                        "--force)")
    p.add_argument("--base", type=Path, default=SHIPPED_MODEL,
                   help="model to start from (default: the shipped one)")
    p.add_argument("--epochs", type=positive_int, default=FINE_TUNE.epochs,
                   help=f"(default {FINE_TUNE.epochs})")
    p.add_argument("--seed", type=int, default=FINE_TUNE.seed,
                   help=f"batch order (default {FINE_TUNE.seed})")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file "
                                                        "(never the shipped model)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Fine-tune and write the new model; exit 2 when there is nothing to learn from."""
    with usage():
        cfg = dataclasses.replace(FINE_TUNE, epochs=args.epochs, seed=args.seed)
        try:
            meta = learn_from_runs(args.runs, args.out, args.base, cfg, force=args.force)
        except NoVerifiedCyclesError as e:
            raise UsageError(str(e)) from e
    ft = meta["fine_tune"]
    print(f"{ft['attempts']} camera-checked attempts ({ft['positive']} counted one part) from "
          f"{len(ft['runs'])} run(s); generation {meta['generation']}, parent "
          f"{meta['parent']['file']} ({meta['parent']['sha256'][:12]}); {meta['wall_s']} s")
    print(f"wrote {args.out}; use it with --method learned --model {args.out}")
    return 0

