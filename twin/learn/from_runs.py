"""Learning from the cell's own camera-checked picks (``twin learn``): no oracle anywhere.

A verified run (``twin pick --verify``, twin or real cell) leaves ``summary.json`` and
``attempts.jsonl`` (``twin.cell.attempts``) in its folder. Each attempt is labelled by its camera
verdict alone: "one" part counted -> positive; "several" or "none" -> negative. The lift
judge's count stored beside it (the twin's oracle) is never read here. The starting model's
weights are fine-tuned on these labels (``twin.learn.mlp.fit`` with an anchor to the starting
weights) into a new model file whose ``meta`` names its parent (file name and SHA-256), its
generation, the runs and the label counts. The shipped model is never overwritten.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.grasp.candidate_features import N_FEATURES
from planner.grasp.ranker_model import SHIPPED_MODEL, read_model
from twin.cell.attempts import ATTEMPTS
from twin.errors import TwinError
from twin.learn.context import part_set
from twin.learn.mlp import FitConfig, fit
from twin.learn.ranker import write_model

SUMMARY = "summary.json"
VERDICT_LABEL = {"one": 1, "several": 0, "none": 0}
FINE_TUNE = FitConfig(epochs=40, lr=1e-3, batch_size=32, weight_decay=1e-4, anchor=1e-2)


class NoVerifiedCyclesError(TwinError, ValueError):
    """The folders hold no verified cycle with a usable attempt record."""


class ShippedModelError(TwinError, ValueError):
    """``--out`` would overwrite the shipped model, or another existing file."""


@dataclass(frozen=True, slots=True)
class RunRecords:
    """The usable attempts of one verified run."""

    folder: Path
    x: np.ndarray  # (n, F) features
    y: np.ndarray  # (n,) 1 = the camera counted one part
    parts: str | None  # the twin pile's kind (None: a real cell)
    skipped: int  # attempts without features or of another feature fingerprint / camera


def run_folders(paths: Sequence[Path]) -> list[Path]:
    """Run folders among ``paths``: each path itself if it holds ``summary.json``, else its
    sub-folders that do (one level: ``logs/`` of many runs)."""
    out: list[Path] = []
    for p in paths:
        if (p / SUMMARY).is_file():
            out.append(p)
        elif p.is_dir():
            out.extend(sorted(q.parent for q in p.glob(f"*/{SUMMARY}")))
    return out


def read_run(folder: Path, fingerprint: str, camera: Sequence[int]) -> RunRecords | None:
    """The labelled attempts of a verified run; None for an unverified run or no records."""
    try:
        summary = json.loads((folder / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    path = folder / ATTEMPTS
    if not summary.get("verify") or not path.is_file():
        return None
    xs, ys, skipped = [], [], 0
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:  # a line cut short by a killed run
            skipped += 1
            continue
        feats = rec.get("features")
        label = VERDICT_LABEL.get(rec.get("verdict"))
        if (label is None or feats is None or len(feats) != N_FEATURES
                or rec.get("feature_fingerprint") != fingerprint
                or list(rec.get("camera") or []) != list(camera)):
            skipped += 1
            continue
        xs.append(feats)
        ys.append(label)
    if not ys:
        return None
    recorded = summary.get("parts") if summary.get("driver") == "sim" else None
    parts = recorded.get("kind") if isinstance(recorded, dict) else recorded
    return RunRecords(folder=folder, x=np.asarray(xs, np.float32), y=np.asarray(ys, np.float64),
                      parts=parts, skipped=skipped)


def check_out(out: Path, force: bool = False) -> None:
    """Refuse to write over the shipped model (always) or an existing file (without force).

    Raises:
        ShippedModelError: ``out`` is the shipped model, or exists and ``force`` is False.
    """
    if out.resolve() == SHIPPED_MODEL.resolve():
        raise ShippedModelError(f"--out {out} is the shipped model, which twin learn never "
                                "overwrites; name a new file (e.g. models/learned_v2.npz)")
    if out.exists() and not force:
        raise ShippedModelError(f"--out {out} exists; name a new file (or --force)")


def learn_from_runs(paths: Sequence[Path], out: Path, base: Path = SHIPPED_MODEL,
                    cfg: FitConfig = FINE_TUNE, force: bool = False) -> dict[str, Any]:
    """Fine-tune ``base`` on the camera verdicts of the verified runs under ``paths``.

    Returns the new model's meta record (and ``wall_s``, not in the file).

    Raises:
        ShippedModelError: see :func:`check_out`.
        NoVerifiedCyclesError: no verified cycle with a usable attempt under ``paths``.
        planner.grasp.learned.ModelFileError: ``base`` is unreadable or incompatible.
    """
    check_out(out, force)
    t0 = time.perf_counter()
    weights, meta = read_model(base)
    on = dict(meta.get("trained_on") or {})
    folders = run_folders(paths)
    runs = [r for f in folders
            if (r := read_run(f, str(on.get("feature_fingerprint")), on.get("camera") or []))
            is not None]
    if not runs:
        raise NoVerifiedCyclesError(
            f"no verified cycles in {', '.join(str(p) for p in paths)} ({len(folders)} run "
            f"folder(s) found): twin learn needs runs of `twin pick --verify` with "
            f"{ATTEMPTS} records of this build's features, camera {on.get('camera')}")
    x = np.concatenate([r.x for r in runs])
    y = np.concatenate([r.y for r in runs])
    tuned = fit(x, y, cfg, start=weights)
    parts = dict(on.get("parts") or {})
    for r in runs:
        if r.parts is not None:
            parts.update(part_set(r.parts))
    new_meta = {
        **{k: v for k, v in meta.items() if k not in ("format", "format_version")},
        "trained_on": {**on, "parts": parts},
        "generation": int(meta.get("generation") or 0) + 1,
        "parent": {"file": base.name, "sha256": hashlib.sha256(base.read_bytes()).hexdigest()},
        "fine_tune": {"labels": "camera verdict (one -> 1; several, none -> 0)",
                      "fit": asdict(cfg), "attempts": len(y), "positive": int(y.sum()),
                      "runs": [{"folder": r.folder.name, "attempts": len(r.y),
                                "positive": int(r.y.sum()), "skipped": r.skipped,
                                "parts": r.parts} for r in runs]},
    }
    write_model(out, tuned, new_meta)  # no wall time in the file: same runs, same bytes
    return {**new_meta, "wall_s": round(time.perf_counter() - t0, 2)}
