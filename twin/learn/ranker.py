"""Training the shipped learned ranker (``--method learned``) on ``twin dataset`` folders.

Every graspability candidate that was tried in a pile state (probed from a snapshot, or picked
for real) is one sample: its features (``planner.grasp.candidate_features``, from the stored
patch and scalars) and the oracle's label (exactly one part lifted). Topology's own grasps
(rank -1) are not graspability candidates and are left out.

Metrics come from a fit on the training piles scored on held-out piles (every fourth pile
seed, ``twin.learn.train.split_piles``): ROC-AUC, and the state-by-state *selection rate*,
the share of pile states whose highest-ranked tried candidate lifted exactly one part, for
the model and for graspability's own order. The model that is written is then fitted on all
piles with the same settings and seed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.grasp.candidate_features import (
    DEFAULT_PATCH,
    feature_fingerprint,
    features_from_patches,
)
from planner.grasp.patches import PatchSpec
from planner.grasp.ranker_model import MlpWeights, model_bytes
from planner.presets import DEFAULT_PRESET, preset
from twin.learn.context import all_parts
from twin.learn.dataset import DatasetError, load_dataset
from twin.learn.mlp import FitConfig, fit, logistic_loss
from twin.learn.train import roc_auc, split_piles
from twin.sim.camera import DEFAULT_RESOLUTION
from twin.versions import software_versions

DATA_PRESET = DEFAULT_PRESET  # ``twin dataset`` plans with PlannerConfig(): the metric preset


@dataclass(frozen=True, slots=True)
class Samples:
    """Labelled candidates: features, labels and the state each came from."""

    x: npt.NDArray[np.float32]  # (n, F)
    y: npt.NDArray[np.float64]  # (n,) 1 = exactly one part
    rank: npt.NDArray[np.int64]  # (n,) graspability rank
    pile: npt.NDArray[np.int64]  # (n,) pile seed
    state: npt.NDArray[np.int64]  # (n,) (pile seed, pick) key

    def take(self, mask: npt.NDArray[np.bool_]) -> Samples:
        """The samples where ``mask``."""
        return Samples(*(a[mask] for a in dataclasses.astuple(self)))

    @staticmethod
    def concat(parts: Sequence[Samples]) -> Samples:
        """``parts`` one after the other (at least one)."""
        return Samples(*(np.concatenate(c) for c in zip(*map(dataclasses.astuple, parts),
                                                          strict=True)))


def model_view(patches: npt.NDArray[Any], stored: PatchSpec,
               view: PatchSpec = DEFAULT_PATCH) -> npt.NDArray[Any]:
    """(n, s, s) central ``view.size_px`` crops of (n, S, S) patches stored at ``stored``.

    A data set stored with wider patches (``twin dataset --patch-px 128``) then trains the
    model on the very view it computes at planning time (same centre, same pitch).

    Raises:
        DatasetError: another pitch, or patches narrower than the view.
    """
    if not math.isclose(stored.pitch, view.pitch, rel_tol=1e-9):
        raise DatasetError(f"the data's patches are {stored.pitch * 1e3:g} mm/px; the ranker's "
                           f"view is {view.pitch * 1e3:g} mm/px")
    if stored.size_px < view.size_px or patches.shape[1:] != (stored.size_px, stored.size_px):
        raise DatasetError(f"the data's patches are {patches.shape[1]} px; the ranker needs at "
                           f"least {view.size_px} px")
    m = (stored.size_px - view.size_px) // 2
    return patches[:, m:m + view.size_px, m:m + view.size_px]


def candidate_samples(a: Mapping[str, npt.NDArray[Any]], stored: PatchSpec = DEFAULT_PATCH,
                      view: PatchSpec = DEFAULT_PATCH) -> Samples:
    """The graspability candidates (rank >= 0) of one dataset's arrays (``load_dataset``),
    whose patches were stored at ``stored``, seen through their central ``view`` (the
    shipped ranker's by default; studies of other views pass theirs)."""
    keep = a["rank"] >= 0
    x = features_from_patches(model_view(a["patch"][keep], stored, view),
                              a["graspability"][keep],
                              a["height"][keep], a["width"][keep], a["rank"][keep])
    pile = a["pile_seed"][keep].astype(np.int64)
    return Samples(x=x, y=a["label"][keep].astype(np.float64),
                   rank=a["rank"][keep].astype(np.int64), pile=pile,
                   state=pile * 1000 + a["state"][keep].astype(np.int64))


def dataset_samples(folders: Sequence[Path]) -> tuple[Samples, list[dict[str, Any]]]:
    """The graspability candidates of dataset ``folders`` and their manifests."""
    parts, manifests = [], []
    for folder in folders:
        manifest, a = load_dataset(folder)
        manifests.append(manifest)
        try:
            stored = PatchSpec.from_dict(manifest["patch"])
        except (KeyError, TypeError, ValueError) as e:
            raise DatasetError(f"{folder}: unreadable patch record in its manifest ({e})") from e
        parts.append(candidate_samples(a, stored))
    if not parts or sum(len(p.y) for p in parts) == 0:
        raise DatasetError(f"{[str(f) for f in folders]} hold no labelled candidates")
    return Samples.concat(parts), manifests


def selection_rates(s: Samples, prob: npt.NDArray[np.float64]) -> dict[str, float | int]:
    """Per pile state: is the top candidate by ``prob`` single, is graspability's, is any?"""
    model = grasp = oracle = 0
    states = np.unique(s.state)
    for k in states:
        idx = np.flatnonzero(s.state == k)
        model += int(s.y[idx[np.argmax(prob[idx])]])
        grasp += int(s.y[idx[np.argmin(s.rank[idx])]])
        oracle += int(s.y[idx].max())
    n = max(1, len(states))
    return {"states": len(states), "model": round(model / n, 4),
            "graspability": round(grasp / n, 4), "oracle": round(oracle / n, 4)}


def evaluate(w: MlpWeights, s: Samples) -> dict[str, Any]:
    """Loss, ROC-AUC (model and plain G) and selection rates of ``w`` on ``s``."""
    prob = w.probability(s.x)
    g = s.x[:, -4]  # the graspability feature
    return {"samples": len(s.y), "single": round(float(s.y.mean()), 4) if len(s.y) else None,
            "loss": round(logistic_loss(w, s.x, s.y), 4), "auc": _r(roc_auc(s.y, prob)),
            "auc_graspability": _r(roc_auc(s.y, g)), "selection": selection_rates(s, prob)}


def _r(x: float | None) -> float | None:
    return None if x is None else round(x, 4)


def trained_on(kinds: Sequence[str], noise: Sequence[bool]) -> dict[str, Any]:
    """The ``trained_on`` record of a model made from twin data of these kinds and noise."""
    return {"preset": DATA_PRESET, "feature_fingerprint": feature_fingerprint(preset(DATA_PRESET)),
            "camera": list(DEFAULT_RESOLUTION), "parts": all_parts(tuple(kinds)),
            "noise": sorted(set(noise)), "versions": software_versions()}


def train_ranker(folders: Sequence[Path], out: Path, cfg: FitConfig | None = None,
                 val_fraction: float = 0.25) -> dict[str, Any]:
    """Fit the ranker on ``folders``, write it to ``out``; returns the model's meta record
    (and ``wall_s``, the time it took, which is not in the file)."""
    cfg = cfg or FitConfig()
    t0 = time.perf_counter()
    s, manifests = dataset_samples(folders)
    train_seeds, val_seeds = split_piles(s.pile, val_fraction)
    is_val = np.isin(s.pile, val_seeds)
    metrics: dict[str, Any] = {}
    if is_val.any():
        held = fit(s.x[~is_val], s.y[~is_val], cfg)
        metrics = {"val_piles": val_seeds, "train": evaluate(held, s.take(~is_val)),
                   "val": evaluate(held, s.take(is_val))}
    w = fit(s.x, s.y, cfg)
    metrics["all_fit"] = evaluate(w, s)
    kinds = sorted({k for m in manifests for k in m["config"]["kinds"]})
    meta = {
        "trained_on": trained_on(kinds, [bool(m["config"]["noise"]) for m in manifests]),
        "training": {"labels": "oracle (twin dataset)", "fit": asdict(cfg),
                     "val_fraction": val_fraction, "samples": len(s.y),
                     "positive": int(s.y.sum()),
                     "data": [{"folder": f.name, "seeds": m["seeds"], "config": m["config"]}
                              for f, m in zip(folders, manifests, strict=True)]},
        "metrics": metrics, "generation": 0, "parent": None,
    }
    write_model(out, w, meta)  # no wall time in the file: the same data and seed, same bytes
    return {**meta, "wall_s": round(time.perf_counter() - t0, 2)}


def write_model(out: Path, w: MlpWeights, meta: dict[str, Any]) -> None:
    """Write a model file (the folder is made)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(model_bytes(w, meta))
