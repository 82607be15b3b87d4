"""Where a top-down hand reaches the bin floor with the torso straight, for each arm.

Run: python benchmarks/both_arms_reach.py [--z 0.93] [--torso 0.0] [--cell FILE]

A grid of 4 cm over x in [0.12, 0.76) m and y in [-0.16, 0.32) m at height ``--z``; each cell
prints how many of 4 grasp yaws (0, 45, 90, 135 deg) have an IK solution within the joint limits
with CHEST_JOINT0 held at ``--torso`` [rad] (`planner.motion.ik.solve_grasp_ik`, seeded at the
arm's observe pose). Rows are x, columns y; the cell's bin interior is marked with brackets.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from planner.errors import UnreachableError
from planner.layout import default_cell_layout, load_cell_layout
from planner.motion.ik import solve_grasp_ik, top_down_grasp_pose
from twin.cell.poses import observe_pose

YAWS = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)


def main() -> None:
    """Print the reach map of both arms."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--z", type=float, default=0.93, help="TCP height [m] (the bin floor)")
    p.add_argument("--torso", type=float, default=0.0, help="CHEST_JOINT0 [rad]")
    p.add_argument("--cell", type=Path, default=None)
    args = p.parse_args()
    layout = load_cell_layout(args.cell) if args.cell else default_cell_layout()
    b = layout.bin
    xs, ys = np.arange(0.12, 0.76, 0.04), np.arange(-0.16, 0.32, 0.04)
    for arm in ("larm", "rarm"):
        home = observe_pose(arm, layout).copy()
        home[0] = args.torso
        print(f"{arm}, torso {args.torso:+.2f} rad, z = {args.z:.3f} m: yaws reached of 4 "
              f"(rows x [m], columns y from {ys[0]:+.2f} by 0.04)")
        for x in xs:
            row = []
            for y in ys:
                ok = 0
                for yaw in YAWS:
                    try:
                        solve_grasp_ik(arm, top_down_grasp_pose(np.array([x, y, args.z]), yaw),
                                       home, use_torso=False)
                        ok += 1
                    except UnreachableError:
                        pass
                inside = (abs(x - b.center_xy[0]) <= b.inner_half[0]
                          and abs(y - b.center_xy[1]) <= b.inner_half[1])
                row.append(f"[{ok}]" if inside else f" {ok} ")
            print(f"{x:.2f} {''.join(row)}")


if __name__ == "__main__":
    main()
