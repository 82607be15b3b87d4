"""Rankers fitted on the data set's re-dropped states, scored on fresh-pour states.

The benchmark measures every pick on a freshly poured pile (``twin bench --protocol repour``);
the shipped model is fitted on ``twin dataset``'s re-dropped states. Cross-validation within
the re-dropped states flatters a setting that does not carry over to fresh pours, so this
script fits on the training folders and scores on other folders of fresh pours (``twin
dataset --picks 1``), all of training seeds (no benchmark pile is read). Per setting and test
folder: the share of states whose top-ranked candidate lifted exactly one part (mean over
``--seeds`` fit seeds, each seed's value in brackets), ROC-AUC, graspability's own first and
the best of the 5 (what no re-ranking of these candidates can beat).

    python benchmarks/fresh_transfer.py --train DIR... --test DIR... [--views 64:8 128:8 128:16]
        [--seeds 3] [--shipped] [--with-fresh] [--cnn]

``--views S:P``: the central S px of each stored patch pooled to P x P cells (the shipped
features are 64:8; a test or training folder must store patches of at least S px).
``--shipped``: also score the shipped model as it is. ``--with-fresh``: also fit on the
training folders plus four fifths of the fresh piles and score the other fifth, fold by fold.
``--cnn``: also the network of ``--method cnn`` (needs the ``learn`` extra), 20 epochs on the
training folders, the 64 px patch, G and height.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ranker_selection import pooled, samples  # noqa: E402

from planner.grasp.patches import PatchSpec  # noqa: E402
from planner.grasp.ranker_model import SHIPPED_MODEL, read_model  # noqa: E402
from twin.learn.dataset import load_dataset  # noqa: E402
from twin.learn.mlp import FitConfig, fit  # noqa: E402
from twin.learn.ranker import (  # noqa: E402
    Samples,
    candidate_samples,
    model_view,
    selection_rates,
)
from twin.learn.train import TrainConfig, roc_auc, train_epoch  # noqa: E402


def score(s: Samples, prob: npt.NDArray[np.float64]) -> tuple[float, float, float, float]:
    """(top candidate single, AUC, graspability's first single, best of 5) over ``s``'s states."""
    r = selection_rates(s, prob)
    return (float(r["model"]), roc_auc(s.y, prob) or float("nan"), float(r["graspability"]),
            float(r["oracle"]))


def cell(values: list[tuple[float, float, float, float]]) -> str:
    """Markdown cell: mean selection [per seed], mean AUC."""
    sel = [v[0] for v in values]
    return (f"{np.mean(sel):.3f} [{', '.join(f'{v:.3f}' for v in sel)}], AUC "
            f"{np.mean([v[1] for v in values]):.3f}")


def mlp_rows(train: list[Path], tests: list[Path], view: tuple[int, int], seeds: int,
             with_fresh: bool) -> list[str]:
    """Rows of the pooled-patch MLP with ``view`` (crop px, pool cells)."""
    crop, pool = view
    tr = samples(train, pool, crop)
    te = {t: samples([t], pool, crop) for t in tests}
    cells = []
    with pooled(pool):
        models = [fit(tr.x, tr.y, FitConfig(seed=k)) for k in range(seeds)]
        for t in tests:
            cells.append(cell([score(te[t], w.probability(te[t].x)) for w in models]))
    rows = [f"| MLP, {crop} px pooled {pool} x {pool}, fitted on the training folders | "
            + " | ".join(cells) + " |"]
    if with_fresh:
        fresh = Samples.concat(list(te.values()))
        piles = np.unique(fresh.pile)
        probs = [np.zeros(len(fresh.y)) for _ in range(seeds)]
        with pooled(pool):
            for k in range(5):
                held = np.isin(fresh.pile, piles[k::5])
                x = np.concatenate([tr.x, fresh.x[~held]])
                y = np.concatenate([tr.y, fresh.y[~held]])
                for s in range(seeds):
                    probs[s][held] = fit(x, y, FitConfig(seed=s)).probability(fresh.x[held])
        cells = []
        for t in tests:
            m = np.isin(fresh.pile, np.unique(te[t].pile))
            cells.append(cell([score(fresh.take(m), p[m]) for p in probs]))
        rows.append(f"| MLP, {crop} px pooled {pool} x {pool}, fitted on the training folders "
                    "and the other folds' fresh piles | " + " | ".join(cells) + " |")
    return rows


def cnn_arrays(folder: Path) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32],
                                      Samples]:
    """(64 px patches, (G, height) features, samples for scoring) of ``folder``'s
    graspability candidates, in ``candidate_samples``' order."""
    manifest, a = load_dataset(folder)
    stored = PatchSpec.from_dict(manifest["patch"])
    keep = a["rank"] >= 0
    patches = model_view(a["patch"][keep], stored, PatchSpec())
    feats = np.stack([a["graspability"][keep], a["height"][keep]], axis=1).astype(np.float32)
    return patches.astype(np.float32), feats, candidate_samples(a, stored)


def cnn_row(train: list[Path], tests: list[Path], seeds: int) -> str:
    """The row of ``--method cnn``'s network, trained as ``twin train`` trains it (its
    defaults, every training pile, no validation split)."""
    import torch

    from planner.grasp.learned import CnnRanker, build_model

    parts = [cnn_arrays(f) for f in train]
    x = torch.from_numpy(np.concatenate([p[0] for p in parts]))
    f = torch.from_numpy(np.concatenate([p[1] for p in parts]))
    y = torch.from_numpy(np.concatenate([p[2].y for p in parts]).astype(np.float32))
    te = {t: cnn_arrays(t) for t in tests}
    values: dict[Path, list[tuple[float, float, float, float]]] = {t: [] for t in tests}
    for seed in range(seeds):
        cfg = TrainConfig(seed=seed)
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        model = build_model(cfg.cnn)
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        loss_fn = torch.nn.BCEWithLogitsLoss()
        for _ in range(cfg.epochs):
            train_epoch(model, opt, loss_fn, x, f, y, cfg, gen)
        model.eval()
        ranker = CnnRanker(model, cfg.cnn, PatchSpec())
        for t, (p, feats, s) in te.items():
            values[t].append(score(s, ranker.predict_patches(p, feats)))
    return ("| CNN of `--method cnn`, 64 px, fitted on the training folders | "
            + " | ".join(cell(values[t]) for t in tests) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", nargs="+", type=Path, required=True,
                    help="twin dataset folders to fit on (training seeds)")
    ap.add_argument("--test", nargs="+", type=Path, required=True,
                    help="twin dataset folders of fresh pours to score on (training seeds)")
    ap.add_argument("--views", nargs="+", default=["64:8"], help="CROP_PX:POOL per MLP row")
    ap.add_argument("--seeds", type=int, default=3, help="fit seeds per setting")
    ap.add_argument("--shipped", action="store_true", help="also score the shipped model")
    ap.add_argument("--with-fresh", action="store_true",
                    help="also fit with the other folds' fresh piles")
    ap.add_argument("--cnn", action="store_true", help="also the CNN (needs torch)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    tests = list(args.test)
    base = [samples([t], 8, 64) for t in tests]
    print("| ranker | " + " | ".join(f"{t.name}: top candidate single [per fit seed]"
                                      for t in tests) + " |")
    print("|---|" + "---|" * len(tests))
    print("| graspability's order | " + " | ".join(
        f"{score(s, -s.rank.astype(float))[2]:.3f}" for s in base) + " |")
    print("| best of the 5 candidates | " + " | ".join(
        f"{score(s, s.y.astype(float))[3]:.3f}" for s in base) + " |")
    if args.shipped:
        w = read_model(SHIPPED_MODEL)[0]
        print("| the shipped model as it is | " + " | ".join(
            cell([score(s, w.probability(s.x))]) for s in base) + " |")
    for v in args.views:
        crop, pool = (int(k) for k in v.split(":"))
        for row in mlp_rows(list(args.train), tests, (crop, pool), args.seeds, args.with_fresh):
            print(row, flush=True)
    if args.cnn:
        print(cnn_row(list(args.train), tests, args.seeds), flush=True)
    states = ", ".join(f"{t.name} {len(np.unique(s.state))}" for t, s in zip(tests, base,
                                                                            strict=True))
    print(f"\nStates: {states}. {time.perf_counter() - t0:.0f} s wall.")


if __name__ == "__main__":
    main()
