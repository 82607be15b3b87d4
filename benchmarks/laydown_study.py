"""Where does a laid part come to rest on the staging spot, and can the cell then take it?

Run: python benchmarks/laydown_study.py [--scenes 60] [--seed 91000] [--fixed-yaw] [--out F.jsonl]
     python benchmarks/laydown_study.py --pair A.jsonl B.jsonl

Each scene holds one S-hook alone in the bin (the other parts of a mixed cell parked), lying
flat at a random place and yaw within 8 cm of the bin's centre; the robot at its observe pose.
One verified cycle of the shipped cell runs (``twin pick --verify`` behaviour): the S-hook's
load weighs "one" but not "surely one" in a mixed cell (two C-rings weigh as much), so the
hand lays it down on the staging spot and the camera counts it; then the cycle re-picks it
into the tray, or clears it, or stops. The lay-down is the shipped one (turned by the wrist's
torque so the part lies along the bin's wall, ``VerifyConfig.lay_along_wall``), or with
``--fixed-yaw`` the one planned before the grasp.

At the camera check after the lay-down the twin's truth about the part is kept (the oracle
measures only; the cell decides by the camera): how high its top stands over the table, its
nearest approach to the bin's outer wall, whether any of it lies on the strip of table next
to the wall that the wall hides from the camera (``HIDDEN_STRIP``), whether all of it lies
within the watched area, and its centre. At the end: the cycle's outcome and where the part
is (tray, bin, staging area, elsewhere on the table, floor). Scenes are the same for any
code, so two commits are paired scene by scene (``--pair``, sign tests on stops and on
parts laid into the hidden strip).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from twin.bench.bench import sign_test  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.poses import observe_pose_full, staging_config  # noqa: E402
from twin.cell.recovery import CANNOT_CLEAR  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.census import at_staging  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

KINDS = ["c", "s"] * 5  # a mixed cell: the load thresholds of C-rings and S-hooks
PART = 1  # the S-hook laid out alone
HIDDEN_STRIP = 0.038  # m of table next to the bin's outer wall the wall hides from the camera
SPREAD = 0.08  # m around the bin's centre where the part lies
SETTLE_STEPS = 1500


class AtLaydown(CycleObserverBase):
    """The twin's truth about the part at the first camera check after a lay-down."""

    def __init__(self, world: TwinWorld) -> None:
        self.world, self.laid = world, None  # type: dict[str, object] | None

    def on_event(self, text: str) -> None:
        if self.laid is None and text.startswith("staging check (laid)"):
            self.laid = measure(self.world)
            self.laid["camera"] = text.split(": ", 1)[1].split(",")[0]


def corners(world: TwinWorld) -> npt.NDArray[np.float64]:
    """(8 n, 3) world corners of the part's geoms' bounding boxes [m]."""
    d, m = world.data, world.model
    out = []
    for g in world.parts[PART].geoms:
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        out.append((c + local * h) @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])
    return np.concatenate(out)


def measure(world: TwinWorld) -> dict[str, object]:
    """Height, wall distance, hidden and watched share of the part, from its geoms' boxes."""
    lay = world.layout
    xyz = corners(world)
    wall_y = lay.bin.center_xy[1] + lay.bin.outer_half[1]
    inside = staging_config("larm").over_watched(xyz[:, 0], xyz[:, 1])
    com = world.part_positions()[PART]
    return {"top_mm": round((float(xyz[:, 2].max()) - lay.table.top_z) * 1e3, 1),
            "wall_gap_mm": round((float(xyz[:, 1].min()) - wall_y) * 1e3, 1),
            "hidden": bool(xyz[:, 1].min() < wall_y + HIDDEN_STRIP),
            "all_watched": bool(inside.all()), "com": [round(float(v), 3) for v in com[:2]],
            "x": [round(float(xyz[:, 0].min()), 3), round(float(xyz[:, 0].max()), 3)],
            "y": [round(float(xyz[:, 1].min()), 3), round(float(xyz[:, 1].max()), 3)]}


def where(world: TwinWorld) -> str:
    """The twin's truth: where the part ended up."""
    p = world.part_positions()[PART]
    if world.parts_in_bin()[PART]:
        return "bin"
    if world.parts_in_tray("larm")[PART]:
        return "tray"
    if p[2] < world.layout.table.top_z - 0.01:
        return "floor"
    return "staging" if at_staging(world, "larm")[PART] else "table"


def scene(seed: int, along_wall: bool = True) -> dict[str, object]:
    """One scene: the S-hook alone in the bin, one verified cycle; its record. ``along_wall``
    False: the lay-down as planned before the grasp (``VerifyConfig.lay_along_wall``)."""
    rng = np.random.default_rng(seed)
    world = TwinWorld(KINDS)
    world.reset(observe_pose_full())
    for i in range(len(KINDS)):
        if i != PART:
            world.park_part(i)
    (bx, by), yaw = world.layout.bin.center_xy, rng.uniform(0.0, 2.0 * math.pi)
    z = world.layout.bin.floor_z + world.cell.part_shapes[PART].thickness / 2 + 0.01
    world.set_part_pose(PART, [bx + rng.uniform(-SPREAD, SPREAD), by + rng.uniform(-SPREAD, SPREAD),
                               z], [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    world.step(SETTLE_STEPS)
    driver = SimDriver(world)
    driver.connect()
    laid = AtLaydown(world)
    cycle = twin_cycle(world, driver, "topology-rerank", "larm", verify=True, observers=[laid])
    cfg = cycle.ops.cfg
    cycle.ops.cfg = dataclasses.replace(cfg, staging=dataclasses.replace(
        cfg.staging, lay_along_wall=along_wall))
    t0 = time.perf_counter()
    result = cycle.run_once(0)
    return {"seed": seed, "laid": laid.laid, "outcome": result.outcome, "reason": result.reason,
            "stop": result.outcome == "fault" and result.reason == CANNOT_CLEAR,
            "part_ends": where(world), "wall_s": round(time.perf_counter() - t0, 1)}


def summarize(rows: list[dict[str, object]]) -> dict[str, object]:
    """Counts over scenes."""
    laid = [r["laid"] for r in rows if isinstance(r["laid"], dict)]
    ends: dict[str, int] = {}
    for r in rows:
        ends[str(r["part_ends"])] = ends.get(str(r["part_ends"]), 0) + 1
    return {"scenes": len(rows), "laid": len(laid),
            "laid_hidden": sum(bool(x["hidden"]) for x in laid),
            "laid_standing_20mm": sum(float(x["top_mm"]) > 20 for x in laid),
            "laid_not_all_watched": sum(not x["all_watched"] for x in laid),
            "stops": sum(bool(r["stop"]) for r in rows),
            "faults": sum(r["outcome"] == "fault" for r in rows), "part_ends": ends}


def pair(a_path: Path, b_path: Path) -> None:
    """Scene by scene: stops and hidden lay-downs of B against A; sign tests."""
    a = {r["seed"]: r for r in map(json.loads, a_path.read_text().splitlines())}
    b = {r["seed"]: r for r in map(json.loads, b_path.read_text().splitlines())}
    common = sorted(set(a) & set(b))

    def bad(r: dict[str, object], key: str) -> bool:
        if key == "stop":
            return bool(r["stop"])
        laid = r["laid"]
        return isinstance(laid, dict) and bool(laid["hidden"])

    for key in ("stop", "hidden"):
        better = sum(bad(a[s], key) and not bad(b[s], key) for s in common)
        worse = sum(bad(b[s], key) and not bad(a[s], key) for s in common)
        p = sign_test(better, worse)
        print(f"{key}: {len(common)} paired scenes; {a_path.name} "
              f"{sum(bad(a[s], key) for s in common)}, {b_path.name} "
              f"{sum(bad(b[s], key) for s in common)}; B better in {better}, worse in {worse}; "
              f"sign test p = {p:.3g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=91000, help="first scene's seed (91000)")
    ap.add_argument("--out", type=Path, help="JSON lines, one per scene")
    ap.add_argument("--fixed-yaw", action="store_true",
                    help="lay down as planned before the grasp, not along the wall")
    ap.add_argument("--pair", type=Path, nargs=2, metavar=("A", "B"),
                    help="compare two earlier --out files scene by scene instead")
    args = ap.parse_args()
    if args.pair:
        pair(*args.pair)
        return
    rows = []
    for k in range(args.scenes):
        row = scene(args.seed + k, along_wall=not args.fixed_yaw)
        rows.append(row)
        print(json.dumps(row), flush=True)
        if args.out:
            with args.out.open("a") as f:
                f.write(json.dumps(row) + "\n")
    print(json.dumps(summarize(rows)))


if __name__ == "__main__":
    main()
