"""Training the CNN ranker on ``twin dataset`` data: CPU only, deterministic for a seed.

The validation split holds out whole piles (by pile seed), never single samples: picks of one
pile share parts and poses, so a per-sample split would leak. Metrics: accuracy at p = 0.5 and
ROC-AUC (rank statistic, computed here), next to the AUC of plain graspability on the same
validation picks, the ranking the CNN has to beat.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.stats import rankdata

from planner.grasp.learned import CnnConfig, CnnRanker, build_model, import_torch, save_model
from planner.grasp.patches import FEATURES, PatchSpec
from twin.learn.dataset import DatasetError, load_dataset
from twin.versions import software_versions

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True, slots=True)
class TrainConfig:
    """Training settings.

    Attributes:
        epochs: passes over the training piles.
        batch_size: samples per Adam step.
        lr, weight_decay: Adam step size and L2 weight decay.
        val_fraction: share of piles held out for validation (at least one when there are two
            or more piles, none with one pile).
        seed: seeds weight init, shuffling and augmentation.
        threads: torch CPU threads (1 keeps results bit-identical and the machine responsive).
        augment: turn patches by 180 deg at random (the same parallel-jaw grasp).
        cnn: network shape.
    """

    epochs: int = 20
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-4
    val_fraction: float = 0.25
    seed: int = 0
    threads: int = 1
    augment: bool = True
    cnn: CnnConfig = field(default_factory=CnnConfig)

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.batch_size < 1 or self.threads < 1:
            raise ValueError("need epochs >= 0, batch_size >= 1 and threads >= 1")
        if not (self.lr > 0 and self.weight_decay >= 0 and 0 <= self.val_fraction < 1):
            raise ValueError("need lr > 0, weight_decay >= 0 and val_fraction in [0, 1)")


@dataclass(frozen=True, slots=True)
class TrainReport:
    """What training did and how the model scores on the held-out piles."""

    n_train: int
    n_val: int
    train_piles: list[int]
    val_piles: list[int]
    val_balance: float | None  # share of single picks among validation samples
    val_accuracy: float | None
    val_auc: float | None
    val_auc_graspability: float | None  # AUC of plain graspability G on the same samples
    history: list[dict[str, float | None]]  # per epoch: loss, val_accuracy, val_auc
    wall_s: float


def split_piles(seeds: npt.ArrayLike, val_fraction: float) -> tuple[list[int], list[int]]:
    """(train, validation) pile seeds: every k-th of the sorted seeds is held out.

    With kinds in turn (c, s, mixed) and k = 4, the held-out piles cover every kind.
    """
    unique = sorted({int(s) for s in np.asarray(seeds).ravel()})
    n_val = min(len(unique) - 1, round(val_fraction * len(unique))) if len(unique) > 1 else 0
    if val_fraction > 0 and len(unique) > 1:
        n_val = max(1, n_val)
    step = len(unique) / n_val if n_val else 0.0
    val_idx = {int(step * (j + 1)) - 1 for j in range(n_val)}
    return ([s for i, s in enumerate(unique) if i not in val_idx],
            [s for i, s in enumerate(unique) if i in val_idx])


def roc_auc(labels: npt.ArrayLike, scores: npt.ArrayLike) -> float | None:
    """ROC-AUC = P(score of a random positive > that of a random negative), ties count 1/2.

    Mann-Whitney U with average ranks; None when only one class is present.
    """
    y = np.asarray(labels).astype(bool).ravel()
    s = np.asarray(scores, np.float64).ravel()
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    ranks = rankdata(s)  # 1-based, ties share their average rank
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _accuracy(labels: np.ndarray, prob: np.ndarray) -> float | None:
    return float(np.mean((prob >= 0.5) == labels.astype(bool))) if labels.size else None


def train_epoch(model: Any, opt: Any, loss_fn: Any, x: Any, f: Any, y: Any, cfg: TrainConfig,
                gen: Any) -> float:
    """One pass of Adam over (n, S, S) patches ``x``, (n, 2) features ``f`` and (n,) labels
    ``y`` (torch tensors) in a random order drawn from ``gen``, each patch turned by 180 deg
    at random when ``cfg.augment``; returns the summed loss. Leaves ``model`` in train mode."""
    torch = import_torch()
    model.train()
    perm = torch.randperm(len(y), generator=gen)
    total = 0.0
    for b in range(0, len(y), cfg.batch_size):
        idx = perm[b:b + cfg.batch_size]
        xb = x[idx]
        if cfg.augment:
            turn = torch.rand(len(idx), generator=gen) < 0.5
            xb = torch.where(turn[:, None, None], torch.flip(xb, dims=(1, 2)), xb)
        loss = loss_fn(model(xb, f[idx]), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += float(loss.item()) * len(idx)
    return total


def train(data: Path, out: Path, cfg: TrainConfig = TrainConfig(),
          on_epoch: Callable[[int, dict[str, float | None]], None] | None = None) -> TrainReport:
    """Train on dataset folder ``data``, validate on held-out piles, save the model to ``out``."""
    torch = import_torch()
    t0 = time.perf_counter()
    manifest, a = load_dataset(data)
    spec = PatchSpec.from_dict(manifest["patch"])
    if a["label"].size == 0:
        raise DatasetError(f"{data} holds no labelled samples")
    train_seeds, val_seeds = split_piles(a["pile_seed"], cfg.val_fraction)
    is_val = np.isin(a["pile_seed"], val_seeds)
    feats = np.stack([a[f] for f in FEATURES], axis=1).astype(np.float32)
    labels = a["label"].astype(np.float32)

    torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    model = build_model(cfg.cnn)
    ranker = CnnRanker(model, cfg.cnn, spec)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    x = torch.from_numpy(a["patch"][~is_val].astype(np.float32))
    f = torch.from_numpy(feats[~is_val])
    y = torch.from_numpy(labels[~is_val])
    history: list[dict[str, float | None]] = []
    for epoch in range(cfg.epochs):
        total = train_epoch(model, opt, loss_fn, x, f, y, cfg, gen)
        model.eval()
        prob = ranker.predict_patches(a["patch"][is_val], feats[is_val])
        row = {"epoch": epoch + 1, "loss": total / max(1, len(y)),
               "val_accuracy": _accuracy(labels[is_val], prob),
               "val_auc": roc_auc(labels[is_val], prob)}
        history.append(row)
        if on_epoch:
            on_epoch(epoch, row)
    model.eval()
    prob = ranker.predict_patches(a["patch"][is_val], feats[is_val])
    y_val = labels[is_val]
    report = TrainReport(
        n_train=int((~is_val).sum()), n_val=int(is_val.sum()), train_piles=train_seeds,
        val_piles=val_seeds, val_balance=float(y_val.mean()) if y_val.size else None,
        val_accuracy=_accuracy(y_val, prob), val_auc=roc_auc(y_val, prob),
        val_auc_graspability=roc_auc(y_val, a["graspability"][is_val]), history=history,
        wall_s=time.perf_counter() - t0)
    meta = {"train": {k: v for k, v in asdict(cfg).items() if k != "cnn"},
            "dataset": {"folder": data.name, "config": manifest["config"],
                        "counts": manifest["counts"]},
            "torch": str(torch.__version__), "versions": software_versions(),
            **{k: v for k, v in asdict(report).items() if k not in ("history", "wall_s")}}
    out.parent.mkdir(parents=True, exist_ok=True)
    save_model(out, model, cfg.cnn, spec, meta)
    return report
