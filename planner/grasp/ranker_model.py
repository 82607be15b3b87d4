"""The learned ranker of ``--method learned``: a small MLP over per-candidate features, numpy only.

The model file (``.npz``, no pickled objects) holds the layer weights, the input
standardisation and a JSON ``meta`` record of what the model was trained on: the planner
preset, the feature fingerprint (:func:`planner.grasp.candidate_features.feature_fingerprint`),
the camera size, the part set (shape name -> SHA-256 of its definition), the software
versions, the data seeds and the training seed, and its validation metrics. A model for
another preset, fingerprint, camera size or part set, a truncated file, or one of another
format version is refused with :class:`ModelFileError` / :class:`ModelMismatchError`: one line
saying why, and no plan.

The shipped model is ``planner/assets/learned_ranker.npz`` (``SHIPPED_MODEL``); how it is
made is in docs/model-card.md. Prediction is deterministic for a given model and input:
fixed-order float64 matmuls, the mean over the grasp and the same grasp with the closing
direction reversed.

Usage::

    ranker = MlpRanker.load(SHIPPED_MODEL, ModelContext(preset="metric", cfg=cfg))
    result = ranker.rank(frame, plan(frame, "graspability", cfg))
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig
from planner.grasp.candidate_features import (
    N_FEATURES,
    candidate_features,
    feature_fingerprint,
    turned,
)
from planner.grasp.grasps import PlanResult
from planner.grasp.learned import LearnedRankerError, ModelFileError, ModelNotFoundError
from planner.types import DepthFrame

MODEL_FORMAT = "tangle-twin-mlp-ranker"
MODEL_VERSION = 1  # bump when the file layout or the network changes
SHIPPED_MODEL = Path(__file__).resolve().parents[1] / "assets" / "learned_ranker.npz"
RERANK_TOP = 5  # graspability candidates the model re-orders (the rest keep their order)


class ModelMismatchError(LearnedRankerError, ValueError):
    """A readable model trained for another preset, feature fingerprint, camera or part set."""


@dataclass(frozen=True, slots=True)
class ModelContext:
    """What a model is about to be used for (checked against what it was trained on).

    Attributes:
        preset: planner preset name.
        cfg: that preset's planner configuration (fixes the feature fingerprint).
        camera: (width, height) [px] of the depth frames, None if not known yet (each frame
            is checked then).
        parts: shape name -> SHA-256 of its definition, of the parts in the bin; None when
            not known (``twin plan`` on depth files).
    """

    preset: str
    cfg: PlannerConfig
    camera: tuple[int, int] | None = None
    parts: Mapping[str, str] | None = None


@dataclass(frozen=True, slots=True)
class MlpWeights:
    """Standardisation and dense layers: x -> (x - mean) / scale -> [W h + b, ReLU]* -> logit.

    Attributes:
        mean, scale: (F,) input standardisation.
        layers: (W (out, in), b (out,)) per layer; ReLU between layers, none after the last,
            whose single output is the logit of P(exactly one part).
    """

    mean: npt.NDArray[np.float64]
    scale: npt.NDArray[np.float64]
    layers: tuple[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], ...]

    def logits(self, x: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.float64]:
        """(n,) logits of (n, F) features."""
        h = (np.asarray(x, np.float64) - self.mean) / self.scale
        for i, (w, b) in enumerate(self.layers):
            h = h @ w.T + b
            if i < len(self.layers) - 1:
                h = np.maximum(h, 0.0)
        return h[:, 0]

    def probability(self, x: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.float64]:
        """(n,) P(exactly one part): the mean of the grasp and its reversed twin's sigmoid."""
        x = np.asarray(x, np.float32)
        if x.shape[0] == 0:
            return np.zeros(0)
        z = np.stack([self.logits(x), self.logits(turned(x))])
        p: npt.NDArray[np.float64] = (1.0 / (1.0 + np.exp(-z))).mean(axis=0)
        return p


def model_bytes(weights: MlpWeights, meta: Mapping[str, object]) -> bytes:
    """The ``.npz`` bytes of a model (fixed member timestamps: same model, same bytes)."""
    arrays: dict[str, np.ndarray] = {"mean": weights.mean, "scale": weights.scale,
                                     "meta": np.array(json.dumps(
                                         {"format": MODEL_FORMAT, "format_version": MODEL_VERSION,
                                          **meta}, sort_keys=True))}
    for i, (w, b) in enumerate(weights.layers):
        arrays[f"w{i}"], arrays[f"b{i}"] = w, b
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, buf.getvalue())
    return out.getvalue()


def read_model(path: str | Path) -> tuple[MlpWeights, dict[str, Any]]:
    """(weights, meta) of a model file, checked for format, version and consistent shapes.

    Raises:
        ModelNotFoundError: no file at ``path``.
        ModelFileError: unreadable (e.g. truncated), not a ranker model, or another version.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelNotFoundError(f"no model file at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:160]
        raise ModelFileError(f"{path} is not a readable ranker model ({first})") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path} is not a {MODEL_FORMAT} model")
    if meta.get("format_version") != MODEL_VERSION:
        raise ModelFileError(f"{path} has model format version {meta.get('format_version')!r}; "
                             f"this build reads version {MODEL_VERSION}")
    try:
        n = len([k for k in arrays if k.startswith("w")])
        layers = tuple((arrays[f"w{i}"].astype(np.float64), arrays[f"b{i}"].astype(np.float64))
                       for i in range(n))
        weights = MlpWeights(mean=arrays["mean"].astype(np.float64),
                             scale=arrays["scale"].astype(np.float64), layers=layers)
        ok = (n >= 1 and weights.mean.shape == weights.scale.shape == (N_FEATURES,)
              and layers[0][0].shape[1] == N_FEATURES and layers[-1][0].shape[0] == 1
              and all(w.shape[0] == b.shape[0] for w, b in layers)
              and all(layers[i][0].shape[0] == layers[i + 1][0].shape[1] for i in range(n - 1))
              and np.all(weights.scale > 0)
              and all(np.all(np.isfinite(a)) for wb in layers for a in wb))
    except KeyError as e:
        raise ModelFileError(f"{path} lacks the array {e}") from None
    if not ok:
        raise ModelFileError(f"{path} does not hold a {N_FEATURES}-feature MLP with one output")
    return weights, meta


def check_context(meta: Mapping[str, Any], ctx: ModelContext, path: str | Path) -> None:
    """Refuse a model trained for something else than ``ctx`` (one line per reason).

    Raises:
        ModelMismatchError: another preset, feature fingerprint, camera size or part set.
    """
    on = meta.get("trained_on") or {}
    if on.get("preset") != ctx.preset:
        raise ModelMismatchError(f"{path} was trained for preset {on.get('preset')!r}, not "
                                 f"{ctx.preset!r}")
    fp = feature_fingerprint(ctx.cfg)
    if on.get("feature_fingerprint") != fp:
        raise ModelMismatchError(f"{path} was trained with feature fingerprint "
                                 f"{on.get('feature_fingerprint')!r}; this build and preset "
                                 f"compute {fp!r}: retrain it (docs/model-card.md)")
    if ctx.camera is not None:
        check_camera(meta, ctx.camera, path)
    if ctx.parts is not None:
        trained = on.get("parts") or {}
        unknown = sorted(k for k, v in ctx.parts.items() if trained.get(k) != v)
        if unknown:
            raise ModelMismatchError(f"{path} was trained on parts {sorted(trained)}; it does "
                                     f"not know {unknown} (or their definition changed)")


def check_camera(meta: Mapping[str, Any], camera: tuple[int, int], path: str | Path) -> None:
    """Refuse a model trained on frames of another size.

    Raises:
        ModelMismatchError: the camera size differs.
    """
    trained = (meta.get("trained_on") or {}).get("camera")
    if trained is None or tuple(trained) != tuple(camera):
        raise ModelMismatchError(f"{path} was trained on {trained} px frames, not "
                                 f"{list(camera)} px")


@dataclass(slots=True)
class MlpRanker:
    """Re-ranks graspability's candidates by the MLP's P(exactly one part)."""

    weights: MlpWeights
    meta: dict[str, Any]
    ctx: ModelContext
    path: str = "model"
    checked_cameras: set[tuple[int, int]] = field(default_factory=set)

    @classmethod
    def load(cls, path: str | Path, ctx: ModelContext) -> MlpRanker:
        """Read ``path`` and check it against ``ctx`` (see :func:`read_model`,
        :func:`check_context`)."""
        weights, meta = read_model(path)
        check_context(meta, ctx, path)
        return cls(weights=weights, meta=meta, ctx=ctx, path=str(path))

    @property
    def sha256(self) -> str:
        """SHA-256 of the model file (what a fine-tuned model names as its parent)."""
        return hashlib.sha256(Path(self.path).read_bytes()).hexdigest()

    def predict(self, result: PlanResult) -> npt.NDArray[np.float64]:
        """(n,) P(exactly one part) of the first ``RERANK_TOP`` of ``result.grasps``."""
        grasps = result.grasps[:RERANK_TOP]
        if not grasps:
            return np.zeros(0)
        if result.working is None:
            raise ValueError("the plan result has grasps but no working image")
        return self.weights.probability(candidate_features(result.working, grasps))

    def rank(self, frame: DepthFrame, result: PlanResult) -> PlanResult:
        """``result`` with its first ``RERANK_TOP`` grasps re-scored (score = P) and re-ordered
        by decreasing P (ties keep graspability's order); later grasps follow unchanged.

        Raises:
            ModelMismatchError: ``frame`` is not of the camera size the model was trained on.
        """
        h, w = frame.depth.shape
        if (w, h) not in self.checked_cameras:
            check_camera(self.meta, (w, h), self.path)
            self.checked_cameras.add((w, h))
        if not result.grasps:
            return result
        t0 = time.perf_counter()
        prob = self.predict(result)
        order = np.argsort(-prob, kind="stable")
        top = [dataclasses.replace(result.grasps[i], score=float(prob[i])) for i in order]
        timings = {**result.timings_ms, "learned": (time.perf_counter() - t0) * 1e3}
        return dataclasses.replace(result, grasps=top + list(result.grasps[RERANK_TOP:]),
                                   timings_ms=timings)
