"""Fitting the learned ranker's MLP with numpy alone: Adam on the logistic loss, seeded.

No torch: the shipped model and every fine-tuned one (``twin learn``, also on a real cell's
computer) train with numpy, deterministically for a seed (fixed batch order, float64).
Fine-tuning starts from a model's weights and keeps its input standardisation; ``anchor`` pulls
the weights back towards the starting ones (an L2 penalty on the change), so a few hundred new
labels adjust the model rather than replace what it learned from the twin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.grasp.candidate_features import turned
from planner.grasp.ranker_model import MlpWeights


@dataclass(frozen=True, kw_only=True, slots=True)
class FitConfig:
    """MLP shape and optimiser settings.

    Attributes:
        hidden: widths of the hidden ReLU layers.
        epochs: passes over the data.
        batch_size: samples per Adam step.
        lr: Adam step size.
        weight_decay: L2 penalty (wd / 2) |W|^2 on the weights (not the biases), added to the
            mean logistic loss.
        anchor: L2 penalty (anchor / 2) |W - W_start|^2 on the change from the starting
            weights (fine-tuning).
        seed: weight initialisation and batch order.
    """

    hidden: tuple[int, ...] = (16,)
    epochs: int = 60
    batch_size: int = 64
    lr: float = 3e-3
    weight_decay: float = 1e-2
    anchor: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if any(h < 1 for h in self.hidden) or self.epochs < 0 or self.batch_size < 1:
            raise ValueError("need hidden widths >= 1, epochs >= 0 and batch_size >= 1")
        if not (self.lr > 0 and self.weight_decay >= 0 and self.anchor >= 0):
            raise ValueError("need lr > 0, weight_decay >= 0 and anchor >= 0")


def init_weights(x: npt.NDArray[np.floating], cfg: FitConfig) -> MlpWeights:
    """He-initialised layers and the standardisation of features ``x`` (n, F)."""
    rng = np.random.default_rng([cfg.seed, 1])
    x = np.asarray(x, np.float64)
    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    scale = np.where(scale > 1e-6, scale, 1.0)
    sizes = [x.shape[1], *cfg.hidden, 1]
    layers = tuple((rng.normal(0.0, np.sqrt(2.0 / a), (b, a)), np.zeros(b))
                   for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    return MlpWeights(mean=mean, scale=scale, layers=layers)


def _forward(w: MlpWeights, x: npt.NDArray[np.float64]) -> list[npt.NDArray[np.float64]]:
    acts = [(x - w.mean) / w.scale]
    for i, (wi, bi) in enumerate(w.layers):
        h = acts[-1] @ wi.T + bi
        acts.append(np.maximum(h, 0.0) if i < len(w.layers) - 1 else h)
    return acts


def logistic_loss(w: MlpWeights, x: npt.NDArray[np.floating], y: npt.NDArray[np.floating]
                  ) -> float:
    """Mean logistic loss of labels ``y`` (n,) in {0, 1} on features ``x`` (n, F)."""
    z = w.logits(np.asarray(x, np.float64))
    return float(np.mean(np.logaddexp(0.0, z) - np.asarray(y, np.float64) * z))


def fit(x: npt.NDArray[np.floating], y: npt.NDArray[np.floating], cfg: FitConfig,
        start: MlpWeights | None = None) -> MlpWeights:
    """Fit P(y = 1 | x) on (n, F) features and (n,) labels in {0, 1}.

    Every sample is also seen with its closing direction reversed (the same grasp). With
    ``start`` the fit begins from those weights and standardisation (fine-tuning), else from
    :func:`init_weights`.
    """
    x64 = np.asarray(x, np.float32)
    xs = np.concatenate([x64, turned(x64)]).astype(np.float64)
    ys = np.concatenate([y, y]).astype(np.float64)
    w = start if start is not None else init_weights(xs, cfg)
    origin = [(a.copy(), b.copy()) for a, b in w.layers]
    params = [a.copy() for wb in w.layers for a in wb]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    b1, b2, eps = 0.9, 0.999, 1e-8
    rng = np.random.default_rng([cfg.seed, 2])
    n = len(ys)
    step = 0
    for _ in range(cfg.epochs):
        order = rng.permutation(n)
        for s in range(0, n, cfg.batch_size):
            idx = order[s:s + cfg.batch_size]
            cur = MlpWeights(mean=w.mean, scale=w.scale,
                             layers=tuple((params[2 * i], params[2 * i + 1])
                                          for i in range(len(w.layers))))
            acts = _forward(cur, xs[idx])
            p = 1.0 / (1.0 + np.exp(-acts[-1][:, 0]))
            delta = ((p - ys[idx]) / len(idx))[:, None]  # d loss / d logit
            grads: list[npt.NDArray[np.float64]] = []
            for i in range(len(w.layers) - 1, -1, -1):
                wi = params[2 * i]
                gw = delta.T @ acts[i] + cfg.weight_decay * wi
                if cfg.anchor:
                    gw = gw + cfg.anchor * (wi - origin[i][0])
                gb = delta.sum(axis=0)
                grads[:0] = [gw, gb]
                if i:
                    delta = (delta @ wi) * (acts[i] > 0)
            step += 1
            for j, g in enumerate(grads):
                m[j] = b1 * m[j] + (1 - b1) * g
                v[j] = b2 * v[j] + (1 - b2) * g * g
                mh = m[j] / (1 - b1 ** step)
                vh = v[j] / (1 - b2 ** step)
                params[j] = params[j] - cfg.lr * mh / (np.sqrt(vh) + eps)
    return MlpWeights(mean=w.mean, scale=w.scale,
                      layers=tuple((params[2 * i], params[2 * i + 1])
                                   for i in range(len(w.layers))))
