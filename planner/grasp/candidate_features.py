"""Per-candidate features of the learned ranker (``--method learned``): numpy and OpenCV only.

For each of graspability's candidates the ranker sees

- the grasp-centred depth patch of :mod:`planner.grasp.patches` (64 x 64 px at 1.5 mm, rows
  along the finger length, columns along the closing direction, heights relative to the
  fingertips), clipped to [``CLIP_LOW``, ``CLIP_HIGH``] m, scaled by ``HEIGHT_SCALE`` and
  average-pooled to ``POOL`` x ``POOL`` cells: what the fingers close on and what lies beside
  and beyond them (a neighbour over the wire drags it along);
- graspability G, the fingertip height above the floor and the jaw opening;
- the candidate's rank among graspability's candidates (0 = best G).

Training data (``twin dataset``) stores the very same patches, so the features of a stored
sample are :func:`features_from_patches` of its patch and scalars, exactly what
:func:`candidate_features` computes at planning time. :func:`feature_fingerprint` names this
definition together with the planner settings that shape the candidates; a model records it
and is refused by a build whose fingerprint differs.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig
from planner.grasp.depth import WorkingImage
from planner.grasp.grasps import Grasp
from planner.grasp.patches import PATCH_SCHEMA, PatchSpec, grasp_patches

FEATURE_SCHEMA = 1  # bump when any feature's meaning changes (refuses older models)
POOL = 8  # pooled patch cells per side
CLIP_LOW, CLIP_HIGH = -0.03, 0.06  # m relative to the fingertips: deep gaps, tall neighbours
HEIGHT_SCALE = 0.02  # m per unit of feature (a 7 mm wire is 0.35)
WIDTH_SCALE = 0.05  # m per unit of the jaw-opening feature
MAX_RANK = 4  # rank feature = min(rank, MAX_RANK) / MAX_RANK
SCALARS = ("graspability", "height", "width", "rank")
N_FEATURES = POOL * POOL + len(SCALARS)
DEFAULT_PATCH = PatchSpec()  # the patches ``twin dataset`` stores


def pool_patches(patches: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.float32]:
    """(n, S, S) patches [m] -> (n, POOL * POOL) clipped, scaled cell means (row-major)."""
    n, s, _ = patches.shape
    if s % POOL:
        raise ValueError(f"patch side {s} px is not a multiple of {POOL}")
    x = np.clip(patches.astype(np.float32), CLIP_LOW, CLIP_HIGH) / np.float32(HEIGHT_SCALE)
    b = s // POOL
    pooled: npt.NDArray[np.float32] = x.reshape(n, POOL, b, POOL, b).mean(axis=(2, 4))
    return pooled.reshape(n, POOL * POOL)


def features_from_patches(patches: npt.NDArray[np.floating[Any]],
                          graspability: npt.ArrayLike, height: npt.ArrayLike,
                          width: npt.ArrayLike, rank: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """(n, N_FEATURES) float32 features.

    Args:
        patches: (n, S, S) heights relative to the fingertips [m] (float16 as stored).
        graspability: (n,) G in [0, 1].
        height: (n,) fingertip height above the floor [m].
        width: (n,) jaw opening [m].
        rank: (n,) rank among graspability's candidates (0 = best).
    """
    g = np.asarray(graspability, np.float32).reshape(-1, 1)
    h = np.asarray(height, np.float32).reshape(-1, 1) / np.float32(HEIGHT_SCALE)
    w = np.asarray(width, np.float32).reshape(-1, 1) / np.float32(WIDTH_SCALE)
    r = np.minimum(np.asarray(rank, np.float32), MAX_RANK).reshape(-1, 1) / np.float32(MAX_RANK)
    return np.concatenate([pool_patches(patches), g, h, w, r], axis=1).astype(np.float32)


def turned(features: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """The features of the same grasps with the closing direction reversed (patch turned by
    180 deg): a parallel-jaw grasp at angle a is the grasp at a + pi."""
    n = features.shape[0]
    cells = features[:, :POOL * POOL].reshape(n, POOL, POOL)[:, ::-1, ::-1].reshape(n, -1)
    return np.concatenate([cells, features[:, POOL * POOL:]], axis=1)


def candidate_features(work: WorkingImage, grasps: Sequence[Grasp],
                       spec: PatchSpec = DEFAULT_PATCH) -> npt.NDArray[np.float32]:
    """(n, N_FEATURES) features of ``grasps`` in their order, which is taken as their rank.

    The patches go through float16, as the stored training patches do, so training and
    planning see the same numbers.
    """
    patches = grasp_patches(work, grasps, spec).astype(np.float16)
    return features_from_patches(patches, [g.graspability for g in grasps],
                                 [g.height for g in grasps], [g.width for g in grasps],
                                 np.arange(len(grasps)))


def feature_fingerprint(cfg: PlannerConfig, spec: PatchSpec = DEFAULT_PATCH) -> str:
    """Short SHA-256 of the feature definition and the settings that shape the candidates
    (depth handling, hand, graspability, candidate count): equal fingerprints, equal inputs."""
    hand = asdict(cfg.hand)
    if hand["contact_length"] is None:  # a later setting enters only when set: old models hold
        del hand["contact_length"]
    depth = asdict(cfg.depth)
    if not depth["valid_if_any_input"]:  # likewise: the pooling before it holds old models
        del depth["valid_if_any_input"]
    d = {"feature_schema": FEATURE_SCHEMA, "patch_schema": PATCH_SCHEMA, "pool": POOL,
         "clip": [CLIP_LOW, CLIP_HIGH], "scales": [HEIGHT_SCALE, WIDTH_SCALE, MAX_RANK],
         "scalars": list(SCALARS), "patch": spec.as_dict(), "depth": depth,
         "hand": hand, "grasp": asdict(cfg.grasp),
         "n_grasps": cfg.select.n_grasps}
    text = json.dumps(d, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
