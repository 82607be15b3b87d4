"""Motion-planning benchmark: IK solve time, plan_pick time, IK reachability over the bin.

Run: ``python benchmarks/motion_bench.py [--runs 50]``. Prints medians over the runs and a
reachability table of the bin corners and centre per grasp height, for both arms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from planner.errors import UnreachableError
from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from planner.motion.pick import plan_pick
from planner.motion.trajectory import arm_limits
from planner.nextage import arm_pose

BIN_X, BIN_Y = (0.3325, 0.7275), (-0.179, 0.299)  # bin inner floor in the world [m]
HEIGHTS = (0.92, 0.94, 0.96, 0.98, 1.0)  # grasp heights in the world [m]
SIDE = {"larm": 1.0, "rarm": -1.0}


def _median_ms(durations: list[float]) -> float:
    return 1e3 * statistics.median(durations)


def bench_ik(arm: str, runs: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """Median solve time [ms], success rate and largest |torso| [deg] over random bin grasps."""
    seed = arm_pose("init", arm)
    durations, solved, torso = [], 0, 0.0
    for _ in range(runs):
        position = (rng.uniform(*BIN_X), rng.uniform(*BIN_Y), rng.uniform(0.92, 1.0))
        target = top_down_grasp_pose(position, rng.uniform(-math.pi, math.pi))
        start = time.perf_counter()
        try:
            q = solve_grasp_ik(arm, target, seed).q
            solved += 1
            torso = max(torso, abs(math.degrees(q[0])))
        except UnreachableError:
            pass
        durations.append(time.perf_counter() - start)
    return _median_ms(durations), solved / runs, torso


def bench_pick(arm: str, runs: int, rng: np.random.Generator) -> tuple[float, float, int]:
    """Median plan_pick time [ms], median motion duration [s], failures."""
    home_target = top_down_grasp_pose((0.30, SIDE[arm] * 0.35, 1.20), math.pi / 2)
    home = solve_grasp_ik(arm, home_target, arm_pose("init", arm), use_torso=False).q
    drop = top_down_grasp_pose((0.45, SIDE[arm] * 0.40, 1.15), math.pi / 2)
    limits = arm_limits(arm)
    durations, motion, failures = [], [], 0
    for _ in range(runs):
        position = (rng.uniform(0.40, 0.62), rng.uniform(-0.12, 0.24), rng.uniform(0.92, 1.0))
        grasp = top_down_grasp_pose(position, rng.uniform(-math.pi, math.pi))
        start = time.perf_counter()
        try:
            plan = plan_pick(arm, home, grasp, drop, limits)
            motion.append(plan.duration)
        except UnreachableError:
            failures += 1
            continue
        durations.append(time.perf_counter() - start)
    return _median_ms(durations), statistics.median(motion), failures


def reachability(arm: str, use_torso: bool) -> list[str]:
    """Rows "z: corner results" with the number of 8 yaws solved at each bin corner/centre."""
    points = {
        "near-left": (BIN_X[0], BIN_Y[1]), "near-right": (BIN_X[0], BIN_Y[0]),
        "far-left": (BIN_X[1], BIN_Y[1]), "far-right": (BIN_X[1], BIN_Y[0]),
        "centre": (sum(BIN_X) / 2, sum(BIN_Y) / 2),
    }  # fmt: skip
    rows = []
    for z in HEIGHTS:
        cells = []
        for name, (x, y) in points.items():
            solved = 0
            for yaw in np.linspace(0, math.pi, 8, endpoint=False):
                try:
                    solve_grasp_ik(arm, top_down_grasp_pose((x, y, z), yaw), arm_pose("init", arm),
                                   use_torso)  # fmt: skip
                    solved += 1
                except UnreachableError:
                    pass
            cells.append(f"{name} {solved}/8")
        rows.append(f"    z={z:.2f}: " + ", ".join(cells))
    return rows


def main() -> None:
    """Run all benchmarks and print the results."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=50)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for arm in ("larm", "rarm"):
        ik_ms, rate, torso_deg = bench_ik(arm, max(args.runs, 200), rng)
        pick_ms, motion_s, failures = bench_pick(arm, args.runs, rng)
        print(f"{arm}: IK median {ik_ms:.2f} ms (bin success {100 * rate:.1f} %, "
              f"max |torso| {torso_deg:.0f} deg), "
              f"plan_pick median {pick_ms:.1f} ms over {args.runs - failures} plans "
              f"({failures} unreachable), motion {motion_s:.2f} s")  # fmt: skip
    for arm in ("larm", "rarm"):
        for use_torso in (True, False):
            print(f"  reachability {arm} use_torso={use_torso} (yaws solved of 8):")
            print("\n".join(reachability(arm, use_torso)))


if __name__ == "__main__":
    main()
