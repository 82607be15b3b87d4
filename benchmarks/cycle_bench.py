"""Pick-cycle speed in the twin: capture, plan, motion planning, sim execution; real-time factor.

Run: python benchmarks/cycle_bench.py [--cycles 10] [--method topology]. Reports medians.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import PileConfig, new_pile  # noqa: E402
from twin.sim.redrop import redrop_parts  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--method", default="topology", choices=["topology", "graspability"])
    args = ap.parse_args()
    world, _ = new_pile(PileConfig(kind="mixed", count=10, seed=3))
    rng = np.random.default_rng(0)
    rows = []
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, args.method, verify=False)
        for k in range(args.cycles):
            t_sim = world.data.time
            r = cycle.run_once(k)
            rows.append((r.capture_ms, r.plan_ms, r.motion_ms, r.execute_s, r.cycle_s,
                         world.data.time - t_sim, r.outcome))
            redrop_parts(world, rng)  # not part of the cycle: the operator's job
    a = np.array([row[:6] for row in rows], dtype=float)
    med = np.median(a, axis=0)
    print(f"{args.cycles} cycles, {args.method}: outcomes "
          f"{dict(zip(*np.unique([row[6] for row in rows], return_counts=True), strict=True))}")
    print(f"median capture {med[0]:.1f} ms | plan {med[1]:.1f} ms | motion planning (IK + "
          f"ruckig + twin collision check) {med[2]:.1f} ms | sim execution {med[3]:.2f} s wall | "
          f"cycle {med[4]:.2f} s wall")
    print(f"planning + motion planning: median {np.median(a[:, 1] + a[:, 2]):.1f} ms")
    print(f"robot motion per cycle {med[5]:.1f} s sim; real-time factor during execution "
          f"{np.median(a[:, 5] / a[:, 3]):.1f}x")


if __name__ == "__main__":
    main()
