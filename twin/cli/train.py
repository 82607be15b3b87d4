"""``twin train``: fit the CNN ranker on a ``twin dataset`` folder (CPU, deterministic)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from tqdm import tqdm

from twin.cli.common import usage
from twin.learn.train import TrainConfig, train

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin train``."""
    d = TrainConfig()
    p = sub.add_parser("train", help="train the CNN grasp ranker on twin data (needs torch)")
    p.add_argument("--data", type=Path, required=True, help="folder written by `twin dataset`")
    p.add_argument("--out", type=Path, default=Path("model.pt"), help="model file (model.pt)")
    p.add_argument("--epochs", type=int, default=d.epochs, help=f"(default {d.epochs})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"(default {d.seed})")
    p.add_argument("--batch-size", type=int, default=d.batch_size,
                   help=f"(default {d.batch_size})")
    p.add_argument("--lr", type=float, default=d.lr, help=f"Adam step size (default {d.lr})")
    p.add_argument("--val-fraction", type=float, default=d.val_fraction,
                   help=f"share of piles held out (default {d.val_fraction})")
    p.add_argument("--threads", type=int, default=d.threads,
                   help=f"torch CPU threads (default {d.threads})")
    p.set_defaults(run=run)


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def run(args: argparse.Namespace) -> int:
    """Train, save the model, print the validation metrics."""
    with usage():
        cfg = TrainConfig(epochs=args.epochs, seed=args.seed, batch_size=args.batch_size,
                          lr=args.lr, val_fraction=args.val_fraction, threads=args.threads)
    bar = tqdm(total=cfg.epochs, unit="epoch", desc="train")

    def progress(epoch: int, row: dict) -> None:
        bar.update(1)
        bar.set_postfix(loss=f"{row['loss']:.3f}", acc=_fmt(row["val_accuracy"]),
                        auc=_fmt(row["val_auc"]))

    report = train(args.data, args.out, cfg, progress)
    bar.close()
    print(f"train {report.n_train} samples ({len(report.train_piles)} piles), validation "
          f"{report.n_val} samples (piles {report.val_piles}, {_fmt(report.val_balance)} single)")
    print(f"validation accuracy {_fmt(report.val_accuracy)}  ROC-AUC {_fmt(report.val_auc)}  "
          f"(graspability alone: AUC {_fmt(report.val_auc_graspability)})")
    print(f"{report.wall_s:.1f} s; wrote {args.out}")
    return 0
