"""Choose the learned ranker's settings by grouped cross-validation over training piles.

For each setting (hidden widths, weight decay, epochs, pooled patch size) the MLP is fitted on
all piles but one fold and scored on the held-out fold's pile states: the *selection rate*
(share of states whose top-ranked candidate lifted exactly one part) against graspability's own
first candidate and the best of the 5, and the ROC-AUC. Folds hold out whole piles (a pile's
states share parts), every k-th pile seed in turn. Only training data is read: the held-out
benchmark piles are never seen here.

    python benchmarks/ranker_selection.py DATA_DIR... [--folds 5] [--quick] [--score-model FILE]

Prints one Markdown row per setting, best selection rate first.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from planner.grasp import candidate_features as cf
from planner.grasp.patches import PatchSpec
from planner.grasp.ranker_model import read_model
from twin.learn.dataset import MANIFEST, load_dataset, read_shard
from twin.learn.mlp import FitConfig, fit
from twin.learn.ranker import Samples, candidate_samples, selection_rates
from twin.learn.train import roc_auc


def folder_arrays(folder: Path) -> dict[str, np.ndarray]:
    """A dataset folder's arrays; a folder still being written (no manifest yet) is read
    shard by shard, so settings can be studied while the data grows."""
    if (folder / MANIFEST).is_file():
        return load_dataset(folder)[1]
    shards = sorted(folder.glob("pile_*.npz"))
    parts = [read_shard(f) for f in shards]
    keys = ("patch", "label", "graspability", "height", "width", "rank", "state")
    a = {k: np.concatenate([s[k] for s in parts]) for k in keys}
    a["pile_seed"] = np.concatenate([np.full(s["label"].size, int(f.stem.split("_")[1]))
                                     for s, f in zip(parts, shards, strict=True)])
    return a


@contextmanager
def pooled(size: int) -> Iterator[None]:
    """Patch features pooled to ``size`` x ``size`` cells while inside (the feature module reads
    its pool size at call time, in the features and in ``turned`` inside ``fit``)."""
    old = cf.POOL
    cf.POOL = size
    try:
        yield
    finally:
        cf.POOL = old


def samples(folders: list[Path], pool: int, crop: int | None = None) -> Samples:
    """The graspability candidates of ``folders`` with the patch pooled to ``pool`` cells;
    ``crop``: only the central ``crop`` x ``crop`` px of each stored patch (a wider stored patch
    then gives the default view, to compare views on the very same tries)."""
    parts = []
    with pooled(pool):
        for folder in folders:
            a = folder_arrays(folder)
            stored = PatchSpec(size_px=a["patch"].shape[1])
            view = PatchSpec(size_px=crop) if crop is not None else stored
            parts.append(candidate_samples(a, stored, view))
    return Samples.concat(parts)


def with_relative(s: Samples) -> Samples:
    """``s`` with two per-state features: G over the state's best G, and the fingertip height
    below the state's highest candidate (in the height feature's units)."""
    g, h = s.x[:, -4], s.x[:, -3]
    g_max = np.zeros_like(g)
    h_max = np.zeros_like(h)
    for k in np.unique(s.state):
        idx = s.state == k
        g_max[idx] = g[idx].max()
        h_max[idx] = h[idx].max()
    extra = np.stack([g / np.maximum(g_max, 1e-6), h - h_max], axis=1).astype(np.float32)
    return dataclasses.replace(s, x=np.concatenate([s.x, extra], axis=1))


def cross_validate(s: Samples, cfg: FitConfig, folds: int, pool: int) -> dict[str, float]:
    """Pooled held-out selection rates and AUC over ``folds`` pile folds."""
    piles = np.unique(s.pile)
    prob = np.zeros(len(s.y))
    with pooled(pool):
        for k in range(folds):
            held = np.isin(s.pile, piles[k::folds])
            w = fit(s.x[~held], s.y[~held], cfg)
            prob[held] = w.probability(s.x[held])
    sel = selection_rates(s, prob)
    return {"states": float(sel["states"]), "model": float(sel["model"]),
            "graspability": float(sel["graspability"]), "oracle": float(sel["oracle"]),
            "auc": roc_auc(s.y, prob) or float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="+", type=Path, help="twin dataset folders (training seeds)")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="a few settings only")
    ap.add_argument("--pools", type=int, nargs="+", default=[8, 16], help="pooled cells per side")
    ap.add_argument("--crop", type=int, default=None,
                    help="use only the central CROP px of the stored patches")
    ap.add_argument("--plain", action="store_true", help="no per-state features")
    ap.add_argument("--score-model", type=Path, default=None, metavar="FILE",
                    help="also score this ranker model (e.g. the shipped one), as it is, on the "
                         "same states (its own 96 mm view, pooled 8 x 8)")
    args = ap.parse_args()
    pools = tuple(args.pools)
    variants = ("plain",) if args.plain else ("plain", "relative")
    grid = [((16,), 1e-2, 60), ((32,), 1e-2, 60), ((32,), 3e-2, 60), ((64,), 3e-2, 60),
            ((32, 16), 1e-2, 60), ((32,), 1e-1, 60), ((32,), 3e-2, 120)]
    if args.quick:
        grid = grid[:2]
    feats = {(p, "plain"): samples(args.data, p, args.crop) for p in pools}
    if "relative" in variants:
        feats.update({(p, "relative"): with_relative(feats[(p, "plain")]) for p in pools})
    first = feats[(pools[0], "plain")]
    print(f"{len(first.y)} candidates, {len(np.unique(first.state))} states, "
          f"{len(np.unique(first.pile))} piles, {first.y.mean():.1%} single")
    if args.score_model is not None:
        own = samples(args.data, cf.POOL, cf.DEFAULT_PATCH.size_px)
        prob = read_model(args.score_model)[0].probability(own.x)
        rates = selection_rates(own, prob)
        print(f"{args.score_model.name} as it is: selection {rates['model']:.3f} (graspability "
              f"{rates['graspability']:.3f}, best of 5 {rates['oracle']:.3f}) auc "
              f"{roc_auc(own.y, prob) or float('nan'):.3f}")
    rows = []
    for pool, var, (hidden, wd, epochs) in itertools.product(pools, variants, grid):
        t0 = time.perf_counter()
        cfg = FitConfig(hidden=hidden, weight_decay=wd, epochs=epochs)
        r = cross_validate(feats[(pool, var)], cfg, args.folds, pool)
        rows.append((r["model"], f"{pool} {var}", hidden, wd, epochs, r,
                     time.perf_counter() - t0))
        print(f"  pool {pool} {var} hidden {hidden} wd {wd} epochs {epochs}: "
              f"selection {r['model']:.3f} auc {r['auc']:.3f} ({rows[-1][-1]:.0f} s)", flush=True)
    print("\n| pool, features | hidden | weight decay | epochs | held-out selection | graspability"
          " | best of 5 | ROC-AUC | fit s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for sel, name, hidden, wd, epochs, r, dt in sorted(rows, key=lambda t: -t[0]):
        print(f"| {name} | {hidden} | {wd} | {epochs} | {sel:.3f} | {r['graspability']:.3f} | "
              f"{r['oracle']:.3f} | {r['auc']:.3f} | {dt:.0f} |")


if __name__ == "__main__":
    main()
