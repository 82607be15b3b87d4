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
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402
from clump_shake_study import Clump, Collect, collect  # noqa: E402

from twin.sim.world import TwinWorld  # noqa: E402


class Capture(Collect):
    """``Collect``'s "several" bin-lift states; writes the first one a shake turned into one
    part (a shake that did not drops the states kept before it)."""

    def __init__(self, world: TwinWorld, clumps: list[Clump], out: Path) -> None:
        super().__init__(world, clumps)
        self.out, self.reading = out, ""

    def on_event(self, text: str) -> None:
        if self.out.exists():
            return
        kept = len(self.clumps)
        super().on_event(text)
        if len(self.clumps) > kept:
            self.reading = text
        elif text.startswith("load check after shake 1 over the bin: "):
            if text.endswith(": one") and self.clumps:
                c, m = self.clumps[-1], self.world.model
                np.savez_compressed(self.out, state=c.state, kinds=np.array(c.kinds),
                                    width=c.width, nq=m.nq, nv=m.nv, nu=m.nu, cycle=c.cycle,
                                    reading=self.reading)
                print(f"saved {self.out}: cycle {c.cycle}, {self.reading}")
            self.clumps.clear()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=68000, help="soak seed (default 68000)")
    ap.add_argument("--cycles", type=int, default=60, help="cycles to look through (60)")
    args = ap.parse_args()
    args.out.unlink(missing_ok=True)
    collect(args.seed, args.cycles, shakes=1,
            observer=lambda world, clumps: Capture(world, clumps, args.out))
    if not args.out.exists():
        sys.exit(f"no shaken clump in {args.cycles} cycles of seed {args.seed}")


if __name__ == "__main__":
    main()
