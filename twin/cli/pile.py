"""``twin pile`` (render a pile to files) and ``twin tangle`` (measure entanglement)."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import cv2
import mujoco
import numpy as np
from tqdm import tqdm

from twin.cli.common import (
    add_engine_args,
    add_pile_args,
    engine_config,
    positive_int,
    seed_range,
    usage,
    writable_folder,
)
from twin.scale.engine import run_jobs
from twin.scale.jobs import Job
from twin.sim.camera import CameraConfig, SimDepthCamera
from twin.sim.jitter import jitter_or_none
from twin.sim.noise import DepthNoiseConfig
from twin.sim.part_set import part_set_kind, pile_label
from twin.sim.pile import PILE_KINDS, PileConfig, new_pile
from twin.sim.tangle import PileTangle, TanglePile, combine, tangle_pile

log = logging.getLogger(__name__)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``pile`` and ``tangle``."""
    p = sub.add_parser("pile", help="make a pile, save its depth frame and a picture")
    add_pile_args(p)
    p.add_argument("--noise", action="store_true", help="apply the sensor noise model")
    p.add_argument("--width", type=int, default=1032, help="depth width [px] (default 1032)")
    p.add_argument("--height", type=int, default=772, help="depth height [px] (default 772)")
    p.add_argument("--out", type=Path, default=Path("logs/pile"), help="output folder")
    p.set_defaults(run=run_pile)

    t = sub.add_parser("tangle", help="measure how often lifting a top part drags others")
    t.add_argument("--parts", nargs="+", default=list(PILE_KINDS), metavar="KIND_OR_FILE",
                   help="pile kinds, each measured on its own: c, s, mixed, shipped parts "
                        "(u_hook, spring) or part files (.json) (default c s mixed)")
    t.add_argument("--seeds", type=seed_range, default=range(10),
                   help="N or A:B, at least one seed (default 10)")
    t.add_argument("--top", type=positive_int, default=3,
                   help="top parts lifted per pile, >= 1 (default 3)")
    t.add_argument("--count", type=int, default=10, help="parts per pile (default 10)")
    add_engine_args(t, "pile")
    t.set_defaults(run=run_tangle)


def save_depth_frame(frame, path_stem: Path) -> list[Path]:  # frame: DepthFrame
    """Write ``<stem>.npy`` (metres) and ``<stem>_mm.png`` (16-bit mm), each with its sidecar
    ``.json`` (intrinsics, bin ROI, world_T_cam), so ``twin plan`` reads either with its
    calibration."""
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    npy, meta, png = (path_stem.with_suffix(".npy"), path_stem.with_suffix(".json"),
                      path_stem.parent / f"{path_stem.name}_mm.png")
    np.save(npy, frame.depth)
    k = frame.intrinsics
    meta_text = json.dumps({
        "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height,
        "roi": list(frame.roi) if frame.roi else None,
        "world_T_cam": frame.world_T_cam.tolist() if frame.world_T_cam is not None else None,
        "units": "depth metres, 0 = invalid; intrinsics px; world_T_cam metres (OpenCV frame)",
    }, indent=1)
    meta.write_text(meta_text)
    png_meta = png.with_suffix(".json")
    png_meta.write_text(meta_text)
    cv2.imwrite(str(png), np.round(frame.depth * 1000).astype(np.uint16))
    return [npy, meta, png, png_meta]


def run_pile(args: argparse.Namespace) -> int:
    """Make one pile, save depth files and a picture of the cell."""
    with usage():
        kind = part_set_kind(args.parts)
        cfg = PileConfig(kind=kind, count=args.count, seed=args.seed,
                         jitter=jitter_or_none(args.physics_jitter))
    label = pile_label(kind)
    writable_folder(args.out, "--out")  # before the pour, not a traceback after it
    t0 = time.perf_counter()
    world, report = new_pile(cfg)
    log.info("pile %s x%d seed %d poured in %.2f s", label, args.count, args.seed,
             time.perf_counter() - t0)
    noise = DepthNoiseConfig() if args.noise else None
    with SimDepthCamera(world, CameraConfig(width=args.width, height=args.height, noise=noise,
                                            noise_seed=args.seed)) as cam:
        frame = cam.capture()
    stem = args.out / f"pile_{label}_{args.seed:04d}"
    written = save_depth_frame(frame, stem)
    with mujoco.Renderer(world.model, height=600, width=800) as r:
        r.update_scene(world.data, camera="overview")
        rgb = r.render()
    picture = args.out / f"{stem.name}_cell.jpg"  # not a depth file: twin plan skips it
    cv2.imwrite(str(picture), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    print(f"pile {label} x{args.count} seed {args.seed}: {report.in_bin} parts in the bin, "
          f"lost {len(report.lost)}, settled in {report.settle_wall_s:.2f} s wall")
    if report.physics is not None:
        print(f"  physics jitter: {report.physics.as_dict()}")
    for p in [*written, picture]:
        print(f"  wrote {p}")
    return 0


def run_tangle(args: argparse.Namespace) -> int:
    """Print the drag rate per pile kind (one job per pile, on the chosen engine)."""
    engine = engine_config(args)
    with usage():
        kinds = list(dict.fromkeys(part_set_kind([k]) for k in args.parts))
        specs = [TanglePile(kind=kind, seed=seed, top_k=args.top, count=args.count)
                 for kind in kinds for seed in args.seeds]
    jobs = [Job(name=f"tangle {pile_label(s.kind)} pile", seed=s.seed, fn=tangle_pile, arg=s)
            for s in specs]
    results: dict[int, PileTangle] = {}
    bar = tqdm(total=len(jobs), unit="pile", desc="tangle")

    def finished(d) -> None:  # d: JobDone
        if d.ok:
            results[d.index] = d.value
        else:
            log.error("%s (seed %d) failed: %s", d.job.name, d.job.seed, d.error)
        bar.update(1)

    try:
        stats = run_jobs(jobs, engine, finished)
    finally:
        bar.close()
    print(f"{'pile':6} {'lifts':>5} {'dragged':>7} {'rate':>6} {'extra parts':>11} {'lost':>4} "
          f"{'linked pairs/pile':>17}")
    for kind in kinds:
        s = combine(kind, [results[i] for i, spec in enumerate(specs)
                           if spec.kind == kind and i in results])
        per = s.linked_pairs / s.piles if s.piles else 0.0
        print(f"{pile_label(kind):6} {s.lifts:5d} {s.dragged:7d} {s.drag_rate:6.0%} "
              f"{s.extra_parts:11d} {s.lost:4d} {per:17.2f}")
    for line in stats.lines():
        print(line)
    return 1 if stats.failed else 0
