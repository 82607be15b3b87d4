"""Choose the camera check's one-vs-several threshold from recorded checks of tuning seeds.

Reads the ``checks_*.jsonl`` files that ``benchmarks/verifier_study.py`` writes (each check's
8 mm voxel count, height-field volume and the oracle's truth), and for each volume discount
on a grid finds the largest ``max_single_voxels`` that still calls "several" for at least
``--recall`` of the truly-several checks (a check taller than ``--tall-mm`` is "several"
whatever its score); prints the precision and the single parts rejected at each, best
first. Use only tuning seeds (30000-30999); report on others.

    python benchmarks/verifier_calibrate.py logs/verifier_study/checks_30000_30030*.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np


def scores(rows: list[dict[str, object]], discount: float, ref: float) -> np.ndarray:
    """Score of each check: voxels less the volume discount."""
    return np.array([float(r["voxels"]) - discount  # type: ignore[arg-type]
                     * math.log(max(float(r["volume"]), 1e-12) / ref)  # type: ignore[arg-type]
                     for r in rows])


def main() -> int:
    """Print the best (discount, threshold) pairs."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+", type=Path)
    p.add_argument("--recall", type=float, default=0.98, help="required recall of 'several'")
    p.add_argument("--ref", type=float, default=1e-5, help="volume_ref [m^3]")
    p.add_argument("--tall-mm", type=float, default=17.0, help="tall_height [mm]")
    args = p.parse_args()
    rows = [json.loads(line) for f in args.files for line in f.read_text().splitlines()
            if line.strip()]
    rows = [r for r in rows if r["stage"] == "laid" and int(r["truth"]) > 0 and r["voxels"]]
    truth = np.array([int(r["truth"]) >= 2 for r in rows])
    tall = np.array([float(r.get("top_mm", 0.0)) > args.tall_mm for r in rows])
    print(f"{len(rows)} lay-down checks with parts: {truth.sum()} several, "
          f"{(~truth).sum()} one")
    out = []
    for discount in np.arange(0.0, 20.5, 1.0):
        s = scores(rows, float(discount), args.ref)
        need = int(math.ceil(args.recall * truth.sum())) - int(np.sum(tall & truth))
        flat = np.sort(s[truth & ~tall])  # the several the tall rule misses
        if need <= 0:
            threshold = float(np.max(s)) if len(s) else 0.0
        elif need > len(flat):
            threshold = -np.inf
        else:
            threshold = float(flat[len(flat) - need]) - 1e-6  # "one" when score <= threshold
        called = tall | (s > threshold)
        tp = int(np.sum(called & truth))
        fp = int(np.sum(called & ~truth))
        out.append((tp / max(tp + fp, 1), float(discount), threshold, tp, fp,
                    int(np.sum(~called & truth))))
    for prec, d, t, tp, fp, fn in sorted(out, reverse=True)[:8]:
        print(f"discount {d:4.1f}  max_single_voxels {t:7.2f}  precision {prec:.3f}  "
              f"several caught {tp}/{tp + fn}  singles rejected {fp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
