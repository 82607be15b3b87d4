"""How often does the verified cell empty a staging spot that a part was left on?

Run: python benchmarks/staging_clear_study.py [--scenes 60] [--seed 90000] [--near-wall 0.5]
                                              [--out F.jsonl]

Each scene is a fresh mixed pile (``--seed`` + scene) with the robot at its observe pose; one
of the pile's parts is then moved onto the left arm's staging area, lying flat at a random
yaw and a random place: x within ``PLACE_SPREAD`` of the arm's lay-down place, y over the
watched area (``config/cell.toml``) from the bin's outer wall on. With probability
``--near-wall`` the place is drawn from the strip next to the bin's outer wall (its first
5 cm, where laid parts that fall towards the bin come to rest and part of the table is
hidden from the camera by the wall); otherwise from the whole watched area. A part that would
reach into the wall is moved off it until it clears the wall by 2 mm. It is let fall 1 cm
and settles. Then one verified cycle of the shipped cell runs (``twin pick
--verify`` behaviour): its start check finds the spot not empty and picks it clear (into the
bin, or into the tray once the camera counts one part), up to ``RecoveryConfig``'s limits,
before it picks from the bin.

Per scene it writes the cycle's outcome, the spot picks it took, and the twin's truth about
the placed part at the end (in the bin, in the tray, still on the table, elsewhere). The
summary counts the cycles that ended with the staging spot not cleared (an operator stop).
Scenes are the same for any code, so two commits run on the same ``--seed`` are paired scene
by scene (``--pair A.jsonl B.jsonl`` prints the sign test).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import binomtest  # noqa: E402

from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.recovery import CANNOT_CLEAR  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import PileConfig, make_pile  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

PLACE_SPREAD = 0.06  # m either way of the lay-down place in x: about half an S-hook
NEAR_WALL_STRIP = 0.05  # m of the watched area next to the bin's outer wall
WALL_GAP = 0.002  # m a placed part's geoms keep from the bin's outer wall
DROP = 0.01  # m the placed part falls before it settles
SETTLE_STEPS = 1500


class SpotPicks(CycleObserverBase):
    """Counts the picks the cycle made from the staging spot."""

    def __init__(self) -> None:
        self.picks = 0

    def on_event(self, text: str) -> None:
        if text.startswith("recovery: return_to_bin") or text.startswith("recovery: repick"):
            self.picks += 1


def place(world: TwinWorld, part: int, rng: np.random.Generator, near_wall: float
          ) -> dict[str, float]:
    """Put ``part`` flat on the left staging area at a random place and yaw; settle."""
    spot = world.layout.staging["larm"]
    rects = spot.watched_rects
    cy, hy = rects[0].center[1], rects[0].half[1]
    wall_y = world.layout.bin.center_xy[1] + world.layout.bin.outer_half[1]
    lo_y = max(cy - hy, wall_y)
    if rng.random() < near_wall:
        y = rng.uniform(lo_y, lo_y + NEAR_WALL_STRIP)
    else:
        y = rng.uniform(lo_y, cy + hy)
    x = rng.uniform(spot.place_xy[0] - PLACE_SPREAD, spot.place_xy[0] + PLACE_SPREAD)
    yaw = rng.uniform(0.0, 2.0 * math.pi)
    z = world.layout.table.top_z + world.cell.part_shapes[part].thickness / 2 + DROP
    quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    world.set_part_pose(part, [x, y, z], quat)
    # not into the wall: moved off it until its nearest geom clears the wall by WALL_GAP
    mujoco.mj_kinematics(world.model, world.data)
    near = min(world.data.geom_xpos[g][1] - world.model.geom_rbound[g]
               for g in world.parts[part].geoms)
    if near < wall_y + WALL_GAP:
        y += wall_y + WALL_GAP - near
        world.set_part_pose(part, [x, y, z], quat)
    world.step(SETTLE_STEPS)
    return {"x": round(x, 4), "y": round(y, 4), "yaw_deg": round(math.degrees(yaw), 1)}


def where(world: TwinWorld, part: int) -> str:
    """The twin's truth: where ``part`` ended up."""
    if world.parts_in_bin()[part]:
        return "bin"
    if world.parts_in_tray("larm")[part]:
        return "tray"
    p = world.part_positions()[part]
    return "table" if p[2] > world.layout.table.top_z - 0.01 else "floor"


def scene(seed: int, near_wall: float) -> dict[str, object]:
    """One scene: pile, placed part, one verified cycle; its record."""
    rng = np.random.default_rng(seed)
    world = TwinWorld(["c", "s"] * 5)
    world.reset(observe_pose_full())
    make_pile(world, PileConfig(kind="mixed", count=10, seed=seed))
    part = int(rng.integers(len(world.parts)))
    where_placed = place(world, part, rng, near_wall)
    driver = SimDriver(world)
    driver.connect()
    picks = SpotPicks()
    cycle = twin_cycle(world, driver, "topology-rerank", "larm", verify=True, observers=[picks])
    t0 = time.perf_counter()
    result = cycle.run_once(0)
    return {"seed": seed, "part": part, "kind": world.cell.part_kinds[part], **where_placed,
            "outcome": result.outcome, "reason": result.reason,
            "stop": result.outcome == "fault" and result.reason == CANNOT_CLEAR,
            "spot_picks": picks.picks, "part_ends": where(world, part),
            "wall_s": round(time.perf_counter() - t0, 1)}


def summarize(rows: list[dict[str, object]]) -> dict[str, object]:
    """Counts over scenes."""
    n = len(rows)
    ends: dict[str, int] = {}
    for r in rows:
        ends[str(r["part_ends"])] = ends.get(str(r["part_ends"]), 0) + 1
    return {"scenes": n, "stops": sum(bool(r["stop"]) for r in rows),
            "other_faults": sum(r["outcome"] == "fault" and not r["stop"] for r in rows),
            "spot_picks_mean": round(float(np.mean([float(str(r["spot_picks"])) for r in rows])), 2)
            if n else 0.0, "part_ends": ends}


def pair(a_path: Path, b_path: Path) -> None:
    """Scene-by-scene: which of two runs stopped where the other did not; sign test."""
    a = {r["seed"]: r for r in map(json.loads, a_path.read_text().splitlines())}
    b = {r["seed"]: r for r in map(json.loads, b_path.read_text().splitlines())}
    common = sorted(set(a) & set(b))
    b_better = sum(a[s]["stop"] and not b[s]["stop"] for s in common)
    a_better = sum(b[s]["stop"] and not a[s]["stop"] for s in common)
    p = binomtest(b_better, b_better + a_better).pvalue if b_better + a_better else 1.0
    print(f"{len(common)} paired scenes; stops {a_path.name}: "
          f"{sum(a[s]['stop'] for s in common)}, {b_path.name}: "
          f"{sum(b[s]['stop'] for s in common)}; {b_path.name} better in {b_better}, "
          f"worse in {a_better}; sign test p = {p:.3g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=90000, help="first scene's seed (90000)")
    ap.add_argument("--near-wall", type=float, default=0.5,
                    help="share of scenes placed in the strip next to the bin's wall (0.5)")
    ap.add_argument("--out", type=Path, help="JSON lines, one per scene")
    ap.add_argument("--pair", type=Path, nargs=2, metavar=("A", "B"),
                    help="compare two earlier --out files scene by scene instead")
    args = ap.parse_args()
    if args.pair:
        pair(*args.pair)
        return
    rows = []
    for k in range(args.scenes):
        row = scene(args.seed + k, args.near_wall)
        rows.append(row)
        print(json.dumps(row), flush=True)
        if args.out:
            with args.out.open("a") as f:
                f.write(json.dumps(row) + "\n")
    print(json.dumps(summarize(rows)))


if __name__ == "__main__":
    main()
