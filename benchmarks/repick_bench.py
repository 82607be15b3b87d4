"""How often does a method's single pick take the part the operator had just dropped back?

    python benchmarks/repick_bench.py graspability mixed 2500 [--picks 20]

Runs one benchmark trial (protocol "redrop", as ``twin bench``) and compares, pick by pick, the
oracle's lifted parts with the parts ``redrop_parts`` had put back before that pick. A high
share means the method keeps re-picking the freshly dropped (untangled, on top) part, which
makes the redrop protocol easier for it than for a method that avoids that part.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from planner.grasp.methods import METHODS  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import PILE_KINDS, PileConfig, new_pile  # noqa: E402
from twin.sim.redrop import redrop_parts  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=[m for m in METHODS if not METHODS[m].needs_model])
    ap.add_argument("pile", choices=PILE_KINDS)
    ap.add_argument("seed", type=int)
    ap.add_argument("--picks", type=int, default=20)
    args = ap.parse_args()
    world, _ = new_pile(PileConfig(kind=args.pile, count=10, seed=args.seed))
    rng = np.random.default_rng([args.seed, 7])  # the benchmark's redrop randomness
    lifted: list[tuple[int, ...]] = []
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, args.method, verify=False)
        judge = cycle.judge.after_lift

        def after_lift(arm: str, width: float):  # record who came up, then judge as usual
            verdict = judge(arm, width)
            lifted.append(verdict.lifted)
            return verdict

        # wraps the verifier's method in place on purpose (benchmark-only instrumentation)
        cycle.judge.after_lift = after_lift  # type: ignore[method-assign]
        dropped: list[int] = []
        repicks = singles = 0
        for k in range(args.picks):
            lifted.clear()
            r = cycle.run_once(k)
            if r.outcome == "success":
                singles += 1
                repicks += bool(set(lifted[0]) & set(dropped))
            dropped = redrop_parts(world, rng)
    print(f"{args.method} {args.pile} seed {args.seed}: {repicks} of {singles} single picks "
          f"took a part dropped back just before")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
