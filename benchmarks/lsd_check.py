"""The `paper` preset's LSD segments and E map on this install, for comparing installs.

Runs the `paper` (and `metric`) topology plan on the 8 drawn 10-part piles the LSD settings
were tuned on (``benchmarks/plan_bench.py`` scenes, seeds 0-7) and prints, per preset, the
median segment count, the median writhe sum and one SHA-256 over every segment array and E map
(rounded to 1e-9). Two installs whose digests agree give the same segments and maps bit for bit.

Usage: python benchmarks/lsd_check.py [--seeds 8]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan_bench import pile_frame  # noqa: E402

from planner.grasp.plan import plan  # noqa: E402
from planner.presets import PRESET_NAMES, preset  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    args = parser.parse_args()
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    for name in PRESET_NAMES:
        digest = hashlib.sha256()
        counts, writhes = [], []
        for seed in range(args.seeds):
            result = plan(pile_frame(seed), "topology", preset(name))
            assert result.segments_2d is not None and result.entanglement is not None
            counts.append(len(result.segments_2d))
            writhes.append(float(np.abs(result.writhe_matrix).sum()) / 2
                           if result.writhe_matrix is not None else 0.0)
            digest.update(np.round(result.segments_2d.astype(np.float64), 9).tobytes())
            digest.update(np.round(result.entanglement.E.astype(np.float64), 9).tobytes())
        print(f"{name:<7} segments median {statistics.median(counts):5.1f} "
              f"(per pile {counts}), |writhe| sum median {statistics.median(writhes):.3f}, "
              f"sha256 {digest.hexdigest()[:16]}")


if __name__ == "__main__":
    main()
