"""Replay chosen cycles of a soak with other cycle settings: does a change keep the parts that
a soak lost?

Run: python benchmarks/soak_replay.py --seed 83000 --method learned --cycles 545 736 825
                                      [--base tray_release_lowest=null]
                                      [--try tray_release_lowest=0.06] [--parts mixed]

The soak's own loop (``benchmarks/soak.py``: the same piles, cycles and repours, without the
recordings) runs with the ``--base`` settings (``CycleConfig`` fields, values in JSON). At each
``--cycles`` cycle the twin's state and the cell's learned state are saved, the cycle runs
with the ``--try`` settings, and the parts it lost (outside the bin, the trays and the staging
area) are printed; then the state is put back and the cycle runs again with the base
settings, as the soak ran it, and the loop goes on. So the base line of each target cycle
must show the soak's loss (else the replay did not reach the soak's state), and the try line
shows what the change does to that very cycle. One case per cycle, not a rate.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from soak import repour_needed, settings, with_settings  # noqa: E402

from twin.cell.cycle import PickCycle  # noqa: E402
from twin.cell.outcome import CycleResult  # noqa: E402
from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.cell.run import SINGLE_OUTCOMES, move_to  # noqa: E402
from twin.cell.twin_wiring import twin_cycle  # noqa: E402
from twin.sim.census import escaped_parts  # noqa: E402
from twin.sim.driver import SimDriver  # noqa: E402
from twin.sim.pile import PileConfig, make_pile, new_pile, pile_kind  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

ARM = "larm"
LEARNED_STATE = ("masses", "staging_reference", "last_empty", "tray_seen")
"""What a cycle leaves in ``CellOps`` for the next ones (saved and put back around a try,
with the twin's state and the wrist sensor's noise generator)."""


def replay(seed: int, method: str, targets: list[int], base: dict[str, object],
           trial: dict[str, object], parts: str = "mixed", count: int = 10) -> list[str]:
    """The soak's loop to the last target; a line per target and setting."""
    kind = pile_kind(parts)
    world, _ = new_pile(PileConfig(kind=kind, count=count, seed=seed))
    lines: list[str] = []
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = twin_cycle(world, driver, method, ARM, verify=True)
        base_cfg = with_settings(cycle.ops.cfg, base)
        try_cfg = with_settings(cycle.ops.cfg, trial)
        cycle.ops.cfg = base_cfg
        escaped: set[int] = set()
        failures = 0
        for i in range(max(targets) + 1):
            if i in targets:
                snap = world.snapshot()
                saved = {k: copy.deepcopy(getattr(cycle.ops, k)) for k in LEARNED_STATE}
                rng = driver.wrist_noise_state()  # the wrist's noise: the same draws again
                cycle.ops.cfg = try_cfg
                lines.append(_line("try ", i, trial, _run(cycle, world, i, escaped)))
                world.restore(snap)
                for k, v in saved.items():
                    setattr(cycle.ops, k, v)
                driver.set_wrist_noise_state(rng)
                cycle.ops.cfg = base_cfg
            r, new = _run(cycle, world, i, escaped)
            if i in targets:
                lines.append(_line("base", i, base, (r, new)))
                print("\n".join(lines[-2:]), flush=True)
            escaped |= new
            failures = 0 if r.outcome in SINGLE_OUTCOMES else failures + 1
            if repour_needed(r.outcome, failures, int(world.parts_in_bin().sum())):
                failures = 0
                world.reset(observe_pose_full())
                make_pile(world, PileConfig(kind=kind, count=count, seed=seed + i + 1))
                escaped = set()
                move_to(driver, observe_pose_full())
    return lines


def _run(cycle: PickCycle, world: TwinWorld, i: int,
         escaped: set[int]) -> tuple[CycleResult, set[int]]:
    r = cycle.run_once(i)
    return r, escaped_parts(world, (ARM,)) - escaped


def _line(name: str, i: int, s: dict[str, object],
          run: tuple[CycleResult, set[int]]) -> str:
    r, new = run
    return (f"cycle {i} {name} {json.dumps(s)}: {r.outcome}, robot {r.sim_s:.2f} s, "
            f"lost {sorted(new)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--method", default="learned")
    ap.add_argument("--cycles", type=int, nargs="+", required=True)
    ap.add_argument("--base", nargs="*", default=["tray_release_lowest=null"])
    ap.add_argument("--try", dest="trial", nargs="*", default=["tray_release_lowest=0.06"])
    ap.add_argument("--parts", default="mixed", choices=["c", "s", "mixed"])
    a = ap.parse_args()
    replay(a.seed, a.method, sorted(a.cycles), settings(a.base), settings(a.trial), a.parts)


if __name__ == "__main__":
    main()
