"""What a wrist shake over the bin makes of a clump: the states where a bin lift weighed
"several", replayed with and without shakes.

Run: python benchmarks/clump_shake_study.py [--seed 68000] [--cycles 60]
                                            [--variants 0:0.5 1:0.5 2:0.5 1:0.3:pitch] [--out F]

1. Collect: the product's verified soak (``benchmarks/soak.py``) with the shake off runs
   ``--cycles`` cycles and keeps MuJoCo's state at every bin lift that weighed "several"
   (the hand at the top of the lift, the closed gripper's measured width).
2. Replay: each state, for each variant ``SHAKES:ROLL[:JOINT]`` (shakes, the turn each way
   [rad], of the wrist roll J5 as the cell does or, ``pitch``, of J4, which swings what
   hangs; 0 shakes = the hand opens over the bin at once, as without the shake), runs
   ``VerifiedCycle._shake_clump`` and reads the twin's truth afterwards: the parts still
   hanging from the hand (above the bin's rim less 6 cm), the parts outside the bin, and
   the load verdict the cell would go on by.

Reported per variant: clumps left as exactly one part in the hand with a "one" verdict (the
shake worked), clumps the load then calls one although two or more still hang (they would be
laid down and counted by the camera), hands left empty, parts thrown out of the bin, and the
robot time of the shakes and readings. The twin's oracle only measures here; the cell's
decision is the load reading's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Literal

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
import soak  # noqa: E402

from drivers.base import GripperState  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.cell.ops import Grasped  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.cell.verified import VerifiedCycle  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

HANG_BELOW_RIM = 0.06  # m; a part above the rim less this hangs from the hand (the pile is lower)


@dataclasses.dataclass
class Clump:
    """A captured "several" lift: the state, the part kinds and the closed gripper's width."""

    state: npt.NDArray[np.float64]
    kinds: list[str]
    width: float
    cycle: int


class Collect(CycleObserverBase):
    """Keeps the state at each "several" reading of a bin lift."""

    def __init__(self, world: TwinWorld, clumps: list[Clump]) -> None:
        self.world, self.clumps, self.cycle, self.width = world, clumps, -1, 0.0

    def on_cycle_start(self, cycle: int) -> None:
        self.cycle = cycle

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        if command == "close":
            self.width = state.width

    def on_event(self, text: str) -> None:
        w = self.world
        tcp = w.data.site_xpos[w.tcp_site["larm"]]
        if (text.startswith("wrist load") and ": several" in text
                and w.layout.bin.interior.contains_point((float(tcp[0]), float(tcp[1])))):
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(w.model, spec))
            mujoco.mj_getState(w.model, w.data, state, spec)
            self.clumps.append(Clump(state, list(w.cell.part_kinds), self.width, self.cycle))


def collect(seed: int, cycles: int, shakes: int = 0,
            observer: Callable[[TwinWorld, list[Clump]], Collect] = Collect) -> list[Clump]:
    """Run the soak with ``shakes`` clump shakes (default off) and ``observer`` (a
    ``Collect``) on every pile; the "several" lifts it kept."""
    clumps: list[Clump] = []
    original = soak.twin_cycle

    def with_shakes(world, driver, method, arm, observers=(), **kw):  # type: ignore[no-untyped-def]
        cycle = original(world, driver, method, arm,
                         observers=(*observers, observer(world, clumps)), **kw)
        cfg = cycle.ops.cfg
        cycle.ops.cfg = dataclasses.replace(cfg, recovery=dataclasses.replace(
            cfg.recovery, clump_shakes=shakes))
        return cycle

    soak.twin_cycle = with_shakes  # type: ignore[assignment]
    try:
        soak.run_soak(cycles, Path("/tmp/clump_shake_study"), seed=seed,
                      method="topology-rerank", progress=False)
    finally:
        soak.twin_cycle = original  # type: ignore[assignment]
    return clumps


def hanging(world: TwinWorld) -> npt.NDArray[np.intp]:
    """Parts hanging from the hand (above the bin's rim less ``HANG_BELOW_RIM``)."""
    return np.nonzero(world.part_positions()[:, 2] > world.layout.bin.rim_z - HANG_BELOW_RIM)[0]


def replay(clump: Clump, shakes: int, roll: float, joint: Literal["roll", "pitch"] = "roll"
           ) -> dict[str, object]:
    """One variant on one clump: what hangs, what left the bin, the verdict, the robot time.
    ``joint``: the wrist joint the shake turns, "roll" (J5, the cell's) or "pitch" (J4)."""
    world = TwinWorld(clump.kinds)
    world.restore((clump.state, np.zeros(len(world.data.warning), dtype=np.int64)))
    drv = SimDriver(world)
    drv.connect()
    ops = twin_cycle(world, drv, "graspability", "larm", verify=True).ops
    ops.cfg = dataclasses.replace(ops.cfg, recovery=dataclasses.replace(
        ops.cfg.recovery, clump_shakes=shakes, clump_roll=roll, clump_joint=joint))
    up = hanging(world)
    ours = world.parts_in_bin()  # the pile and the clump over it (not the trays' parts)
    ours[up] = True
    snap = world.snapshot()  # the tare: the hand with the hanging parts taken away
    for i in up:
        world.park_part(int(i))
    tare = drv.measure_wrench("larm", 0.25).force
    world.restore(snap)
    closed = GripperState("larm", "close", clump.width, True, 0.3)
    cycle = VerifiedCycle(ops)
    load = ops.weigh(tare, cycle.clock, clump.width)
    t0 = cycle.clock.s
    after = cycle._shake_clump(Grasped(closed, None, load, tare, ops.hand_axis()))
    assert after.load is not None
    lifted_after = hanging(world)
    # the pile's and the clump's parts now neither hanging nor in the bin: thrown out (on the
    # rim, the table, the floor)
    kept = world.parts_in_bin()
    kept[lifted_after] = True
    out = int((ours & ~kept).sum())
    drv.disconnect()
    return {"cycle": clump.cycle, "hanging_before": len(up), "hanging_after": len(lifted_after),
            "verdict_before": load.verdict, "verdict_after": after.load.verdict,
            "payload_g": round(after.load.payload * 1e3, 1), "left_bin": out,
            "robot_s": round(cycle.clock.s - t0, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=68000, help="soak seed (default 68000)")
    ap.add_argument("--cycles", type=int, default=60, help="soak cycles to collect from")
    ap.add_argument("--variants", nargs="+", default=["0:0.5", "1:0.5", "2:0.5", "1:1.0"],
                    help="SHAKES:ROLL[:JOINT] (ROLL [rad] each way; JOINT roll or pitch)")
    ap.add_argument("--out", type=Path, default=None, help="write every replay as JSON lines")
    args = ap.parse_args()
    cache = Path(f"/tmp/clumps_{args.seed}_{args.cycles}.npz")
    if cache.exists():  # the same soak gives the same clumps: collect once
        z = np.load(cache, allow_pickle=False)
        clumps = [Clump(z[f"state{i}"], [str(k) for k in z[f"kinds{i}"]], float(z[f"width{i}"]),
                        int(z[f"cycle{i}"])) for i in range(int(z["n"]))]
    else:
        clumps = collect(args.seed, args.cycles)
        np.savez(cache, n=len(clumps), **{f"{k}{i}": v for i, c in enumerate(clumps) for k, v in
                                          (("state", c.state), ("kinds", np.array(c.kinds)),
                                           ("width", c.width), ("cycle", c.cycle))})
    print(f"{len(clumps)} lifts weighed several in {args.cycles} cycles (seed {args.seed})")
    rows = []
    for spec in args.variants:
        shakes_s, roll_s, *joint = spec.split(":")
        for clump in clumps:
            r = replay(clump, int(shakes_s), float(roll_s), *joint)  # type: ignore[arg-type]
            rows.append({"variant": spec, **r})
    if args.out:
        args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    print("| shakes:roll [rad] | clumps | one part left, verdict one | verdict one, 2+ hang "
          "| hand empty | still several | parts out of the bin | median robot s |")
    print("|---|---|---|---|---|---|---|---|")
    for spec in args.variants:
        rs = [r for r in rows if r["variant"] == spec]
        if not rs:
            continue
        single = sum(1 for r in rs if r["hanging_after"] == 1 and r["verdict_after"] == "one")
        wrong = sum(1 for r in rs if r["hanging_after"] >= 2 and r["verdict_after"] == "one")
        empty = sum(1 for r in rs if r["hanging_after"] == 0)
        several = sum(1 for r in rs if r["verdict_after"] == "several")
        out = sum(int(r["left_bin"]) for r in rs)  # type: ignore[call-overload]
        t = float(np.median([float(r["robot_s"]) for r in rs]))  # type: ignore[arg-type]
        print(f"| {spec} | {len(rs)} | {single} | {wrong} | {empty} | {several} | {out} "
              f"| {t:.2f} |")


if __name__ == "__main__":
    main()
