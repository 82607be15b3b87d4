"""Capture the twin's state at the top of a bin lift that weighs more than one part, where one
wrist shake over the bin then leaves one part in the hand: the fixture of
``tests/test_clump_shake.py`` (``tests/data/clump_at_lift_state.npz``).

It runs the product's verified soak (``benchmarks/soak.py``, the default cell with one shake
of a clump, ``RecoveryConfig.clump_shakes=1``, as ``twin pick --clump-shakes 1``) and keeps
MuJoCo's integration state at each "several" reading of a bin lift, with the closed gripper's
measured width; the first one that the shake turns into "one" is written, with the part kinds
and the model sizes:

    MUJOCO_GL=egl python benchmarks/capture_clump.py --out tests/data/clump_at_lift_state.npz
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import soak  # noqa: E402

from drivers.base import GripperState  # noqa: E402
from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402


class Capture(CycleObserverBase):
    """Keeps the state at each "several" bin-lift reading; writes the one a shake fixed."""

    def __init__(self, world: TwinWorld, out: Path) -> None:
        self.world, self.out, self.cycle = world, out, -1
        self.width = 0.0
        self.candidate: dict[str, object] | None = None
        self.done = False

    def on_cycle_start(self, cycle: int) -> None:
        self.cycle = cycle

    def on_gripper(self, arm: str, command: str, state: GripperState) -> None:
        if command == "close":
            self.width = state.width

    def on_event(self, text: str) -> None:
        if self.done or self.out.exists():
            return
        w = self.world
        tcp = w.data.site_xpos[w.tcp_site["larm"]]
        if (text.startswith("wrist load") and ": several" in text
                and w.layout.bin.interior.contains_point((float(tcp[0]), float(tcp[1])))):
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(w.model, spec))
            mujoco.mj_getState(w.model, w.data, state, spec)
            self.candidate = {"state": state, "kinds": np.array(w.cell.part_kinds),
                              "width": self.width, "nq": w.model.nq, "nv": w.model.nv,
                              "nu": w.model.nu, "cycle": self.cycle, "reading": text}
        elif text.startswith("load check after shake 1 over the bin: "):
            if text.endswith(": one") and self.candidate is not None:
                np.savez_compressed(self.out, **self.candidate)  # type: ignore[arg-type]
                print(f"saved {self.out}: cycle {self.cycle}, {self.candidate['reading']}")
                self.done = True
            self.candidate = None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=68000, help="soak seed (default 68000)")
    ap.add_argument("--cycles", type=int, default=60, help="cycles to look through (60)")
    args = ap.parse_args()
    args.out.unlink(missing_ok=True)
    original = soak.twin_cycle
    captures: list[Capture] = []

    def with_capture(world, driver, method, arm, observers=(), **kw):  # type: ignore[no-untyped-def]
        if not captures or captures[-1].world is not world:
            captures.append(Capture(world, args.out))
        cycle = original(world, driver, method, arm, observers=(*observers, captures[-1]), **kw)
        cfg = cycle.ops.cfg
        cycle.ops.cfg = dataclasses.replace(cfg, recovery=dataclasses.replace(
            cfg.recovery, clump_shakes=1))
        return cycle

    soak.twin_cycle = with_capture  # type: ignore[assignment]
    soak.run_soak(args.cycles, Path("/tmp/capture_clump"), seed=args.seed,
                  method="topology-rerank", progress=False)
    if not args.out.exists():
        sys.exit(f"no shaken clump in {args.cycles} cycles of seed {args.seed}")


if __name__ == "__main__":
    main()
