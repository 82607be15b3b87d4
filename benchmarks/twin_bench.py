"""Twin speed: pile settling, depth renders, real-time factor of the settled cell.

Run: python benchmarks/twin_bench.py [--repeats 5]. Reports medians (the machine is noisy).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from twin.cell.poses import observe_pose_full  # noqa: E402
from twin.sim.camera import FULL_RESOLUTION, CameraConfig, SimDepthCamera  # noqa: E402
from twin.sim.pile import PileConfig, new_pile  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    settle, worlds = [], []
    for kind in ("c", "s", "mixed"):
        for seed in range(args.repeats):
            world, report = new_pile(PileConfig(kind=kind, count=10, seed=seed))
            settle.append(report.settle_wall_s)
            worlds.append(world)
    print(f"settle a 10-part pile (2.0 s sim): median {np.median(settle):.2f} s wall "
          f"(min {min(settle):.2f}, max {max(settle):.2f}, n={len(settle)})")
    world = worlds[-1]
    for w, h in ((1032, 772), FULL_RESOLUTION):
        with SimDepthCamera(world, CameraConfig(width=w, height=h)) as cam:
            cam.capture()  # GL context and first frame
            times = []
            for _ in range(10):
                t0 = time.perf_counter()
                cam.capture()
                times.append(time.perf_counter() - t0)
        print(f"depth frame {w}x{h}: median {np.median(times) * 1e3:.1f} ms")
    world.set_robot_pose(observe_pose_full())
    mujoco.mj_forward(world.model, world.data)
    steps = 2500
    t0 = time.perf_counter()
    world.step(steps)
    wall = time.perf_counter() - t0
    sim = steps * world.model.opt.timestep
    print(f"settled cell, robot holding its observe pose: real-time factor {sim / wall:.1f}x "
          f"({sim:.1f} s sim in {wall:.2f} s wall)")


if __name__ == "__main__":
    main()
