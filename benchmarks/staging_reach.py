"""How much of a staging spot's watched area (or of the bin) the hand reaches: top-down
against leaned grasps.

Run: python benchmarks/staging_reach.py [--arm larm] [--step 0.02] [--yaws 4] [--bin]

For grasp positions on a grid (``--step`` [m], the first a half step in from the corner) over
each rectangle of the arm's watched staging area (``config/cell.toml``), at the height of a
staging-spot grasp (2 mm over the table), and ``--yaws`` closing directions in [0, 180) deg,
it solves the grasp IK (``planner.motion.ik.solve_grasp_ik``, seeded at the observe pose, the
torso free) first top-down, then leaned about the closing direction by each of
``RecoveryConfig.spot_leans`` in turn, and counts the (position, yaw) pairs reached top-down
and with the leans. IK only: a pick also needs its pre-grasp, its lines and the motion check,
so this is an upper bound on what the cycle can plan. ``--bin``: the same over the bin's
floor (its inner area less 2 cm along each wall, 2 mm over the floor) with
``RecoveryConfig.bin_leans``. Prints the counts and a map per
rectangle (rows: y, columns: x; "#" every yaw reached top-down, "+" some yaw only with a
lean, "." some yaw top-down, "-" none).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from planner.errors import UnreachableError
from planner.layout import default_cell_layout
from planner.motion.ik import leaned_grasp_pose, solve_grasp_ik, top_down_grasp_pose
from planner.nextage import ArmName
from twin.cell.poses import observe_pose, staging_config
from twin.cell.recovery import RecoveryConfig

GRASP_OVER_TABLE = 0.002  # m, TCP height of a grasp over the surface the part lies on
BIN_WALL_MARGIN = 0.02  # m, the bin grid keeps this far from each inner wall


def first_lean(arm: ArmName, xyz: np.ndarray, yaw: float, leans: tuple[float, ...],
               seed: np.ndarray) -> float | None:
    """The first of ``leans`` [rad] whose grasp IK at ``xyz`` (3,) [m], ``yaw`` [rad] solves."""
    for angle in leans:
        try:
            solve_grasp_ik(arm, leaned_grasp_pose(top_down_grasp_pose(xyz, yaw), angle), seed)
            return angle
        except UnreachableError:
            continue
    return None


@dataclass(frozen=True)
class Reach:
    """What the hand reaches of one watched area.

    Attributes:
        pairs: (position, yaw) grasps tried.
        top_down: of them reached by the top-down hand.
        leaned: of them reached top-down or with a lean.
        rows: one map line per grid row, the highest y first.
    """

    pairs: int
    top_down: int
    leaned: int
    rows: list[str]


def reach(arm: ArmName, step: float, n_yaws: int, leans: tuple[float, ...],
          rect: tuple[tuple[float, float], tuple[float, float]], z: float) -> Reach:
    """IK reach over ``rect`` ((centre, half size) in world xy [m]) at TCP height ``z`` [m]
    on a ``step`` [m] grid at ``n_yaws`` closing directions, top-down and with ``leans``
    [rad] (the module docstring)."""
    (cx, cy), (hx, hy) = rect
    seed = observe_pose(arm)
    xs = np.arange(cx - hx + step / 2, cx + hx, step)
    ys = np.arange(cy - hy + step / 2, cy + hy, step)
    yaws = [k * math.pi / n_yaws for k in range(n_yaws)]
    pairs = top = leaned = 0
    rows = []
    for y in ys[::-1]:
        row = ""
        for x in xs:
            found = [first_lean(arm, np.array([x, y, z]), yaw, leans, seed) for yaw in yaws]
            n_top = sum(a == 0.0 for a in found)
            n_any = sum(a is not None for a in found)
            pairs, top, leaned = pairs + len(yaws), top + n_top, leaned + n_any
            row += ("#" if n_top == len(yaws) else "+" if n_any > n_top else
                    "." if n_top else "-")
        rows.append(f"y {y:+.3f} {row}")
    return Reach(pairs=pairs, top_down=top, leaned=leaned, rows=rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="larm", choices=["larm", "rarm"])
    ap.add_argument("--step", type=float, default=0.02, help="grid step [m]")
    ap.add_argument("--yaws", type=int, default=4, help="closing directions in [0, 180) deg")
    ap.add_argument("--bin", action="store_true",
                    help="the bin's floor instead of the staging area (with the bin's leans)")
    args = ap.parse_args()
    if not (args.step > 0 and args.yaws >= 1):
        ap.error("--step must be > 0 m and --yaws >= 1")
    spot = staging_config(args.arm)
    if args.bin:
        box = default_cell_layout().bin
        half = (box.inner_half[0] - BIN_WALL_MARGIN, box.inner_half[1] - BIN_WALL_MARGIN)
        areas = [("the bin's floor", (box.center_xy, half), box.floor_z + GRASP_OVER_TABLE)]
        leans = RecoveryConfig().bin_leans
    else:
        z = spot.surface_z + GRASP_OVER_TABLE
        areas = [(f"watched rectangle {k + 1}", rect, z)
                 for k, rect in enumerate(spot.watched_rects)]
        leans = RecoveryConfig().spot_leans
    print(f"leans tried after top-down: {[round(math.degrees(a)) for a in leans[1:]]} deg")
    for name, rect, z in areas:
        r = reach(args.arm, args.step, args.yaws, leans, rect, z)
        (cx, cy), (hx, hy) = rect
        print(f"\n{args.arm} {name}: x {cx - hx:.3f}..{cx + hx:.3f}, "
              f"y {cy - hy:.3f}..{cy + hy:.3f} m, {args.yaws} yaws, {args.step} m grid: "
              f"{r.pairs} grasps at z {z:.3f} m")
        print(f"reached top-down: {r.top_down}/{r.pairs} ({100 * r.top_down / r.pairs:.0f} %);"
              f" with the leans: {r.leaned}/{r.pairs} ({100 * r.leaned / r.pairs:.0f} %)")
        print("\n".join(r.rows))
    print("columns: x from the near edge (left) to the far edge (right)")


if __name__ == "__main__":
    main()
