"""Learned grasp ranker: the CNN baseline of the paper (Matsumura et al., IROS 2019).

A small CNN predicts, for each graspability candidate, the probability that picking it lifts
exactly one part; :meth:`CnnRanker.rank` re-orders the candidates by that probability. It is
trained on twin picks labelled by the oracle (``twin dataset``, ``twin train``).

PyTorch is an optional dependency (extra ``learn``) and is imported lazily, inside functions,
so ``import planner.grasp.learned`` works without it; using the model without it raises
:class:`TorchMissingError`. Inference runs on the CPU.

Usage::

    ranker = CnnRanker.load("model.pt")
    result = ranker.rank(frame, plan(frame, "graspability", cfg))
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.errors import PlannerError
from planner.grasp.grasps import PlanResult
from planner.grasp.patches import FEATURES, PatchSpec, grasp_features, grasp_patches
from planner.types import DepthFrame

MODEL_FORMAT = "tangle-twin-cnn-ranker"
MODEL_VERSION = 1  # bump when the checkpoint layout or the network changes
INSTALL_HINT = "pip install -e '.[learn]' (or pip install torch==2.13.0, the CPU build)"


class LearnedRankerError(PlannerError):
    """Base class of the learned ranker's errors."""


class TorchMissingError(LearnedRankerError, ImportError):
    """PyTorch is not installed."""


class ModelFileError(LearnedRankerError, ValueError):
    """A model file is unreadable, not a ranker checkpoint, or of an incompatible version."""


class ModelNotFoundError(ModelFileError, FileNotFoundError):
    """The model file does not exist."""


def import_torch() -> ModuleType:
    """Import PyTorch, or raise :class:`TorchMissingError` saying how to install it."""
    try:
        import torch
    except ImportError as e:
        raise TorchMissingError(f"the CNN ranker needs PyTorch, which is not installed: "
                                f"{INSTALL_HINT}") from e
    return torch


@dataclass(frozen=True, kw_only=True, slots=True)
class CnnConfig:
    """Network shape and input scaling (stored in the checkpoint).

    Attributes:
        channels: output channels of the three conv layers (5x5, 3x3, 3x3; max-pool 2 after
            the first two, then average-pooled to 4x4).
        hidden: width of the hidden layer of the MLP head over conv features + scalar features.
        height_scale: patch heights [m] per unit of network input (a 7 mm wire is 0.35).
        height_clip: patch heights are clipped to +-this [m] (bin walls, deep gaps).
    """

    channels: tuple[int, int, int] = (16, 32, 32)
    hidden: int = 64
    height_scale: float = 0.02
    height_clip: float = 0.06

    def __post_init__(self) -> None:
        if len(self.channels) != 3 or min(self.channels) < 1 or self.hidden < 1:
            raise ValueError(f"need three conv widths >= 1 and hidden >= 1, got "
                             f"{self.channels}, {self.hidden}")
        if not (self.height_scale > 0 and self.height_clip > 0):
            raise ValueError("height_scale and height_clip must be > 0")


def build_model(cfg: CnnConfig) -> Any:
    """The untrained network (a ``torch.nn.Module``) returning one logit per grasp.

    ``forward(patches, features)``: patches (n, S, S) float32 heights relative to the
    fingertips [m] (:func:`planner.grasp.patches.grasp_patches`), features (n, 2) float32
    (:func:`planner.grasp.patches.grasp_features`); returns (n,) logits of P(exactly one part).
    """
    torch = import_torch()
    nn = torch.nn
    c1, c2, c3 = cfg.channels

    # torch is imported at call time (the planner must import without it), so ``nn`` is a
    # plain value here, not a module mypy can resolve a base class from.
    class GraspCnn(nn.Module):  # type: ignore[misc, name-defined]
        def __init__(self) -> None:
            super().__init__()
            self.trunk = nn.Sequential(
                nn.Conv2d(1, c1, 5, padding=2), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(c1, c2, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(c2, c3, 3, padding=1), nn.ReLU(), nn.AdaptiveAvgPool2d(4),
                nn.Flatten())
            self.head = nn.Sequential(nn.Linear(c3 * 16 + len(FEATURES), cfg.hidden), nn.ReLU(),
                                      nn.Linear(cfg.hidden, 1))

        def forward(self, patches: Any, features: Any) -> Any:
            x = patches.clamp(-cfg.height_clip, cfg.height_clip) / cfg.height_scale
            f = torch.stack([features[:, 0], features[:, 1] / cfg.height_scale], dim=1)
            return self.head(torch.cat([self.trunk(x[:, None]), f], dim=1))[:, 0]

    return GraspCnn()


def save_model(path: str | Path, model: Any, cfg: CnnConfig, spec: PatchSpec,
               meta: dict[str, object]) -> None:
    """Write a checkpoint: format and version, patch spec, network config, weights, ``meta``."""
    torch = import_torch()
    torch.save({"format": MODEL_FORMAT, "format_version": MODEL_VERSION,
                "patch": spec.as_dict(), "features": list(FEATURES),
                "cnn": {**asdict(cfg), "channels": list(cfg.channels)},
                "state_dict": model.state_dict(), "meta": meta}, str(path))


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read and check a checkpoint (weights only: no code is unpickled)."""
    torch = import_torch()
    path = Path(path)
    if not path.is_file():
        raise ModelNotFoundError(f"no model file at {path}; train one with "
                                 "`twin train --data DIR --out model.pt`")
    try:
        ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises RuntimeError, UnpicklingError, EOFError, ...
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
        raise ModelFileError(f"{path} is not a readable PyTorch checkpoint ({first})") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path} is not a {MODEL_FORMAT} model")
    if ckpt.get("format_version") != MODEL_VERSION:
        raise ModelFileError(f"{path} has model format version {ckpt.get('format_version')!r}; "
                             f"this build reads version {MODEL_VERSION}: retrain with "
                             "`twin train`")
    if list(ckpt.get("features", [])) != list(FEATURES):
        raise ModelFileError(f"{path} uses features {ckpt.get('features')}, this build "
                             f"computes {list(FEATURES)}")
    return ckpt


class CnnRanker:
    """Re-ranks planned grasps by the CNN's predicted probability of a single-part pick."""

    def __init__(self, model: Any, cfg: CnnConfig, spec: PatchSpec,
                 meta: dict[str, object] | None = None) -> None:
        """Wrap a network built by :func:`build_model` (use :meth:`load` for a file)."""
        self.model = model.eval()
        self.cfg = cfg
        self.spec = spec
        self.meta = dict(meta or {})

    @classmethod
    def load(cls, path: str | Path, threads: int | None = 1) -> CnnRanker:
        """Load a checkpoint written by ``twin train``.

        Args:
            path: model file.
            threads: if not None, ``torch.set_num_threads(threads)`` (process-wide): one
                thread suffices for a handful of 64x64 patches and keeps benchmark worker
                processes from oversubscribing the cores.

        Raises:
            TorchMissingError: PyTorch is not installed.
            ModelNotFoundError: no file at ``path``.
            ModelFileError: not a ranker checkpoint, or an incompatible version or patch schema.
        """
        ckpt = load_checkpoint(path)
        torch = import_torch()
        if threads is not None:
            torch.set_num_threads(threads)
        try:
            spec = PatchSpec.from_dict(ckpt["patch"])
            c = dict(ckpt["cnn"])
            cfg = CnnConfig(**{**c, "channels": tuple(c["channels"])})
            model = build_model(cfg)
            model.load_state_dict(ckpt["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise ModelFileError(f"{path} does not match this build's network: {e}") from e
        return cls(model, cfg, spec, ckpt.get("meta"))

    def predict_patches(self, patches: npt.NDArray[np.floating[Any]],
                        features: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.float64]:
        """(n,) P(exactly one part) for (n, S, S) patches [m] and (n, 2) features.

        A parallel-jaw grasp at angle a is the grasp at a + pi, whose patch is this one turned
        by 180 deg; the prediction is the mean over both, so it does not depend on the choice.
        """
        torch = import_torch()
        p = torch.from_numpy(np.ascontiguousarray(patches, dtype=np.float32))
        f = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
        if p.shape[0] == 0:
            return np.zeros(0)
        with torch.inference_mode():
            logits = (self.model(p, f) + self.model(torch.flip(p, dims=(1, 2)), f)) / 2
            probability: npt.NDArray[np.float64] = torch.sigmoid(logits).double().numpy()
            return probability

    def predict(self, result: PlanResult) -> npt.NDArray[np.float64]:
        """(n,) P(exactly one part) for each of ``result.grasps``, in their order."""
        if not result.grasps:
            return np.zeros(0)
        if result.working is None:
            raise ValueError("the plan result has grasps but no working image")
        patches = grasp_patches(result.working, result.grasps, self.spec)
        # the float16 round trip of the stored training patches, so both see the same numbers
        return self.predict_patches(patches.astype(np.float16), grasp_features(result.grasps))

    def rank(self, frame: DepthFrame, result: PlanResult) -> PlanResult:
        """``result`` with its grasps re-scored and re-ordered by P(exactly one part).

        Each grasp's ``score`` becomes its predicted probability (``graspability`` keeps G);
        the order is by decreasing probability (ties keep the planner's order). ``frame`` is
        the depth frame ``result`` was planned on (checked against its working image).
        """
        if not result.grasps:
            return result
        t0 = time.perf_counter()
        work = result.working
        if work is not None and frame.depth.shape != (work.intrinsics.height,
                                                      work.intrinsics.width):
            raise ValueError(f"frame {frame.depth.shape} is not the one the plan was made on "
                             f"({work.intrinsics.height}, {work.intrinsics.width})")
        prob = self.predict(result)
        order = np.argsort(-prob, kind="stable")
        grasps = [dataclasses.replace(result.grasps[i], score=float(prob[i])) for i in order]
        timings = {**result.timings_ms, "cnn": (time.perf_counter() - t0) * 1e3}
        return dataclasses.replace(result, grasps=grasps, timings_ms=timings)
