"""``twin train``: fit the CNN ranker (torch) or the learned ranker (``--ranker learned``, numpy)
on ``twin dataset`` folders (CPU, deterministic)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from tqdm import tqdm

from twin.cli.common import usage
from twin.errors import UsageError
from twin.learn.mlp import FitConfig
from twin.learn.ranker import train_ranker
from twin.learn.train import TrainConfig, train

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``twin train``."""
    d = TrainConfig()
    f = FitConfig()
    p = sub.add_parser("train", help="train the CNN grasp ranker (needs torch) or the learned "
                                     "ranker (numpy) on twin data")
    p.add_argument("--ranker", choices=("cnn", "learned"), default="cnn",
                   help="cnn: the torch CNN of --method cnn (default); learned: the numpy MLP "
                        "of --method learned (docs/model-card.md)")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="folder(s) written by `twin dataset` (one for --ranker cnn)")
    p.add_argument("--out", type=Path, default=Path("model.pt"), help="model file (model.pt)")
    p.add_argument("--epochs", type=int, default=None,
                   help=f"(default {d.epochs}; learned {f.epochs})")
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
    if args.ranker == "learned":
        return run_learned(args)
    if len(args.data) != 1:
        raise UsageError("--ranker cnn trains on one --data folder")
    args.data = args.data[0]
    args.epochs = TrainConfig().epochs if args.epochs is None else args.epochs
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


def run_learned(args: argparse.Namespace) -> int:
    """Fit the numpy MLP ranker, write it, print its held-out metrics."""
    with usage():
        cfg = FitConfig(seed=args.seed, epochs=FitConfig().epochs if args.epochs is None
                        else args.epochs)
    meta = train_ranker(args.data, args.out, cfg, val_fraction=args.val_fraction)
    m = meta["metrics"]
    if "val" in m:
        v, sel = m["val"], m["val"]["selection"]
        print(f"held-out piles {m['val_piles']}: {v['samples']} candidates, ROC-AUC "
              f"{_fmt(v['auc'])} (graspability alone {_fmt(v['auc_graspability'])}); "
              f"top candidate single in {sel['model']:.1%} of {sel['states']} states "
              f"(graspability's order {sel['graspability']:.1%}, best possible "
              f"{sel['oracle']:.1%})")
    t = meta["training"]
    print(f"fitted on {t['samples']} candidates ({t['positive']} single) in {meta['wall_s']} s; "
          f"wrote {args.out}")
    return 0
