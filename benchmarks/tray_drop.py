"""How often a part released over the output tray ends outside it, by release height.

Run: python benchmarks/tray_drop.py [--heights 0.25 0.15 0.10 0.06] [--drops 60] [--seed 83000]
                                    [--offset 0.01] [--pairs]

Each drop places one part (or, with ``--pairs``, a C and an S together: a multi-pick) at a
random orientation, its centre ``height`` above the left tray's floor (the unverified cycle
releases with the TCP 0.25 m above it, a verified single 0.15 m; the part hangs a few cm under
the TCP, so a TCP height h puts the part's centre at about h - 0.03), offset from the tray's
centre by up to ``--offset`` in x and y (hand position error, a part swinging), at rest, with
the robot at its observe pose (the opening fingers are not modelled: a lower bound on what a
swinging part does). After 2 s it reports the share in the tray, on the table and on the floor.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.sim.pile import random_quaternion  # noqa: E402
from twin.sim.world import TRAY_CENTER, TwinWorld  # noqa: E402

TABLE_TOP = 0.911  # m, world z of the table (models/cell/cell.xml)


def drop_once(world: TwinWorld, height: float, offset: float, rng: np.random.Generator,
              indices: list[int]) -> list[str]:
    """Release the parts ``indices`` over the left tray; returns where each came to rest."""
    world.reset(observe_pose_full())
    c = TRAY_CENTER["larm"]
    for n, i in enumerate(indices):
        xy = c[:2] + rng.uniform(-offset, offset, 2)
        world.set_part_pose(i, [*xy, c[2] + height + 0.025 * n], random_quaternion(rng))
    world.step(round(2.0 / world.model.opt.timestep))
    world.check_health()
    in_tray = world.parts_in_tray("larm")
    z = world.part_positions()[:, 2]
    out = []
    for i in indices:
        out.append("tray" if in_tray[i] else "floor" if z[i] < TABLE_TOP - 0.02 else "table")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heights", type=float, nargs="+", default=[0.22, 0.12, 0.07, 0.04],
                    help="part-centre heights above the tray floor [m] (TCP 0.25, 0.15, "
                         "0.10, 0.07 minus a 3 cm hang)")
    ap.add_argument("--drops", type=int, default=60, help="drops per height (default 60)")
    ap.add_argument("--seed", type=int, default=83000)
    ap.add_argument("--offset", type=float, default=0.01, help="max xy offset [m] (0.01)")
    ap.add_argument("--pairs", action="store_true", help="drop a C and an S together")
    args = ap.parse_args()
    world = TwinWorld(("c", "s"))
    print(f"tray drop, seed {args.seed}, {args.drops} drops per height, offset "
          f"+-{args.offset * 100:.0f} cm, {'C+S pairs' if args.pairs else 'one part, C or S'}")
    print(f"{'centre height':>13} {'parts':>5} {'in tray':>7} {'table':>5} {'floor':>5}  "
          "out of tray (C / S)")
    for h in args.heights:
        rng = np.random.default_rng([args.seed, round(h * 1000)])
        where: list[tuple[str, str]] = []
        for k in range(args.drops):
            idx = [0, 1] if args.pairs else [k % 2]
            where += [(world.parts[i].kind, w)
                      for i, w in zip(idx, drop_once(world, h, args.offset, rng, idx),
                                      strict=True)]
        n = len(where)
        tray = sum(w == "tray" for _, w in where)
        table = sum(w == "table" for _, w in where)
        floor = sum(w == "floor" for _, w in where)
        by_kind = " / ".join(f"{sum(w != 'tray' for k2, w in where if k2 == k)}"
                             f"/{sum(k2 == k for k2, _ in where)}" for k in ("c", "s"))
        print(f"{h:13.2f} {n:5d} {tray:7d} {table:5d} {floor:5d}  {by_kind}", flush=True)


if __name__ == "__main__":
    main()
