"""Capture the twin's state with an S-hook hooked round a finger of the open hand over the tray:
the fixture of ``tests/test_hanging_part.py`` (``tests/data/hooked_s_hook_state.npz``).

A 1000-cycle verified soak (``benchmarks/soak.py --seed 68000``) of the cell before the
open-hand check (commit cf0a751) ran into it in cycle 9: a staging re-pick opened over the tray
and the hook stayed on the right finger, rode home on the hand and ended outside the tray.
This replays that soak to the same instant and saves MuJoCo's integration state with the part
kinds and the model sizes. The cell after cf0a751 weighs the open hand after each release into
the tray, which changes every later cycle's timing, so run it on cf0a751:

    git worktree add --detach /tmp/cf0 cf0a751
    cp benchmarks/capture_hooked_part.py /tmp/cf0/benchmarks/
    cd /tmp/cf0 && MUJOCO_GL=egl python benchmarks/capture_hooked_part.py --out FILE.npz
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import soak  # noqa: E402

from twin.cell.observer import CycleObserverBase  # noqa: E402
from twin.sim.world import TwinWorld  # noqa: E402

SEED, CYCLE = 68000, 9


class Capture(CycleObserverBase):
    """Saves the state at the first open over the left tray in cycle ``CYCLE``."""

    def __init__(self, world: TwinWorld, out: Path) -> None:
        self.world, self.out, self.cycle, self.done = world, out, -1, False

    def on_cycle_start(self, cycle: int) -> None:
        self.cycle = cycle

    def on_gripper(self, arm: str, command: str, state: object) -> None:
        w = self.world
        tcp = w.data.site_xpos[w.tcp_site["larm"]]
        tray = w.layout.trays["larm"]
        # low over the tray: the release (the observe pose is over the tray too, higher)
        over_tray = (np.all(np.abs(tcp[:2] - np.array(tray.center_xy)) < 0.03)
                     and tcp[2] < tray.rim_z + 0.1)
        if self.done or self.cycle != CYCLE or command != "open" or not over_tray:
            return
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state_vec = np.empty(mujoco.mj_stateSize(w.model, spec))
        mujoco.mj_getState(w.model, w.data, state_vec, spec)
        np.savez_compressed(self.out, state=state_vec, kinds=np.array(w.cell.part_kinds),
                            nq=w.model.nq, nv=w.model.nv, nu=w.model.nu)
        print(f"saved {self.out}: tcp {np.round(tcp, 3)}, part 0 at "
              f"{np.round(w.part_positions()[0], 3)}")
        self.done = True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    original = soak.twin_cycle

    def with_capture(world, driver, method, arm, observers=(), **kw):  # type: ignore[no-untyped-def]
        capture = Capture(world, args.out)
        return original(world, driver, method, arm, observers=(*observers, capture), **kw)

    soak.twin_cycle = with_capture  # type: ignore[assignment]
    soak.run_soak(CYCLE + 1, Path("/tmp/capture_hooked_part"), seed=SEED,
                  method="topology-rerank", progress=False)
    if not args.out.exists():
        sys.exit("the hooked state did not occur: run this on commit cf0a751 (see the docstring)")


if __name__ == "__main__":
    main()
