"""Decision time of ``--method learned`` on rendered twin frames (a script, not a test).

The decision is what the pick cycle times as ``plan_ms``: graspability's plan of the frame,
then the shipped model's re-ranking of its best candidates (features + MLP, numpy only).
Frames: 10-part mixed piles poured and settled in the twin, seeds 0..K-1 (the benchmark's,
never training data). Wall and process CPU medians, since the machine may be shared.

Usage: python benchmarks/learned_bench.py [--repeats N] [--piles K] [--model FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.plan_bench import median_ms, twin_frame  # noqa: E402
from planner.grasp.methods import grasp_method, load_ranker  # noqa: E402
from planner.grasp.ranker_model import MlpRanker  # noqa: E402
from planner.presets import preset  # noqa: E402
from twin.learn.context import twin_context  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--piles", type=int, default=5)
    parser.add_argument("--model", type=Path, default=None, help="default: the shipped model")
    args = parser.parse_args()
    cfg = preset("metric")
    ranker = load_ranker("learned", args.model, twin_context("metric", "mixed"))
    assert isinstance(ranker, MlpRanker)
    method = grasp_method("learned")
    walls: dict[str, list[float]] = {"graspability": [], "rank": [], "decision": []}
    cpus: dict[str, list[float]] = {k: [] for k in walls}
    for seed in range(args.piles):
        frame = twin_frame(seed)
        result = method.plan(frame, cfg)
        steps = {"graspability": lambda f=frame: method.plan(f, cfg),
                 "rank": lambda f=frame, r=result: ranker.rank(f, r),
                 "decision": lambda f=frame: ranker.rank(f, method.plan(f, cfg))}
        for name, fn in steps.items():
            walls[name].append(median_ms(fn, args.repeats, cpus[name]))
    print(f"model {ranker.path} ({Path(ranker.path).stat().st_size} bytes); {args.piles} twin "
          f"mixed piles x {args.repeats} runs")
    for name in walls:
        print(f"{name:>12}: median wall {statistics.median(walls[name]):6.2f} ms, "
              f"CPU {statistics.median(cpus[name]):6.2f} ms")


if __name__ == "__main__":
    main()
