"""``twin plan DEPTH_FILE... [--method METHOD] [--preset P] [--maps] [--model M] [--out DIR]``.

Plans grasps on depth files (``.npy`` metres, 16-bit PNG millimetres, 8-bit grey PNG heights;
see planner.io) or folders of them. Writes one PNG panel per image (depth with segments, writhe
matrix, entanglement map, ranked grasps) and one ``plan.json`` with an entry per image, and
prints a short table. ``--maps`` also writes ``<stem>_E.npy`` and ``<stem>_G.npy`` per image:
float32 maps on the input image's own pixel grid (``planner.grasp.maps``).
Wire it in with ``add_parser(subparsers)``; ``run(args)`` returns the exit
code: 0, 1 when some file could not be read or planned (an unreadable file, an all-invalid
frame, or "bin empty" on a frame without a bin ROI), 2 when nothing could be written. Bad files
are skipped and reported; ``plan.json`` still lists every file, with its error.

A frame without a sidecar has no bin ROI: the floor is then estimated over the whole image,
floor around the bin included, and a full bin can read as empty. Such a "bin empty" is reported
as an error (exit 1) rather than guessed at: give the frame a sidecar with ``roi``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import time
from pathlib import Path

import cv2
import numpy as np

from planner.config import PlannerConfig
from planner.errors import InvalidDepthError
from planner.grasp.grasps import PlanResult
from planner.grasp.maps import input_grid_maps
from planner.grasp.methods import METHOD_NAMES, grasp_method, load_ranker
from planner.io import RELATIVE_MM_PER_LEVEL, depth_files, load_depth
from planner.presets import DEFAULT_PRESET, preset
from twin.cli.common import add_preset_arg, usage
from twin.cli.panels import panel
from twin.learn.context import twin_context

logger = logging.getLogger(__name__)

DEFAULT_HEIGHT_RANGE_MM = 255 * RELATIVE_MM_PER_LEVEL  # 0.5 mm per grey level


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``plan`` subcommand."""
    p = subparsers.add_parser("plan", help="plan grasps on depth images",
                              description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("inputs", nargs="+", metavar="DEPTH_FILE", type=Path,
                   help="depth files (.npy, .png) or folders of them")
    p.add_argument("--method", choices=METHOD_NAMES, default="topology")
    p.add_argument("--model", type=Path, default=None,
                   help="trained model for --method cnn (from twin train), or another "
                   "one for --method learned (default: the shipped one)")
    add_preset_arg(p)
    p.add_argument("--maps", action="store_true",
                   help="also write <stem>_E.npy and <stem>_G.npy: float32 entanglement and "
                        "graspability maps in [0, 1] on the input image's own pixel grid")
    p.add_argument("--out", type=Path, default=Path("out/plan"), help="output folder")
    p.add_argument("--px-per-mm", type=_positive, default=None,
                   help="image scale at the bin floor for files without intrinsics "
                        f"(default {PlannerConfig().depth.nominal_px_per_mm}, the twin camera)")
    p.add_argument("--height-range-mm", type=_positive, default=None,
                   help=f"height of grey 255 in 8-bit images (default {DEFAULT_HEIGHT_RANGE_MM})")
    p.set_defaults(run=run)


def _config(loaded_has_intrinsics: bool, px_per_mm: float | None,
            name: str = DEFAULT_PRESET) -> PlannerConfig:
    cfg = preset(name)
    if loaded_has_intrinsics:
        return cfg
    if px_per_mm is None:
        logger.warning("no intrinsics and no --px-per-mm: using the default %.3f px/mm",
                       cfg.depth.nominal_px_per_mm)
        return cfg
    return dataclasses.replace(cfg, depth=dataclasses.replace(cfg.depth,
                                                              nominal_px_per_mm=px_per_mm))


def _entry(name: str, method: str, ms: float, result: PlanResult) -> dict[str, object]:
    grasps = []
    for g in result.grasps:
        fx = result.working.intrinsics.fx if result.working else float("nan")
        grasps.append({"u": round(g.u, 2), "v": round(g.v, 2), "angle_deg": round(g.angle_deg, 2),
                       "width_m": g.width, "width_px": round(g.width * fx / g.depth, 1),
                       "depth_m": round(g.depth, 5), "score": round(g.score, 4),
                       "graspability": round(g.graspability, 4),
                       "entanglement": None if g.entanglement is None
                       else round(g.entanglement, 4)})
    return {"image": name, "method": method, "plan_ms": round(ms, 2),
            "writhe": result.writhe, "density": result.density, "n_segments": result.n_segments,
            "fallback_used": result.fallback_used, "tangle_free": result.tangle_free,
            "grasps": grasps, "reason": result.reason}


def _panel_name(path: Path, names: dict[str, Path]) -> str:
    """A panel file name no other input of this run has: ``<stem>_plan.png``; for a same stem
    in the same folder (a.npy, a.png) ``<stem>_<suffix>_plan.png``; from another folder
    ``<folder>_<stem>_plan.png`` (more parent folders if needed); else a counter."""
    first = f"{path.stem}_plan.png"
    if first not in names:
        return first
    candidates = [f"{path.stem}_{path.suffix.lstrip('.')}_plan.png"] \
        if names[first].resolve().parent == path.resolve().parent else []
    parents = [p.name for p in path.resolve().parents if p.name][:3]
    for k in range(1, len(parents) + 1):
        candidates.append(f"{'_'.join(reversed(parents[:k]))}_{path.stem}_plan.png")
    for name in candidates:
        if name not in names:
            return name
    k = 2
    while f"{path.stem}_{k}_plan.png" in names:
        k += 1
    return f"{path.stem}_{k}_plan.png"


def _write_maps(out: Path, panel_name: str, result: PlanResult, shape: tuple[int, ...],
                cfg: PlannerConfig) -> dict[str, str]:
    """Write ``<stem>_E.npy`` / ``<stem>_G.npy`` (the panel's stem) on the input grid; returns the
    names written. An empty bin has E = G = 0; a graspability plan has no E."""
    stem = panel_name.removesuffix("_plan.png")
    hw = (int(shape[0]), int(shape[1]))
    e, g = input_grid_maps(result, hw, cfg.topology)
    if result.working is not None and result.reason == "bin_empty":
        e = g = np.zeros(hw, np.float32)
    written: dict[str, str] = {}
    for key, m in (("E", e), ("G", g)):
        if m is None:
            logger.warning("%s: no %s map (%s)", stem, key,
                           "no topology for this method" if result.working is not None
                           else result.reason)
            continue
        np.save(out / f"{stem}_{key}.npy", m.astype(np.float32))
        written[key] = f"{stem}_{key}.npy"
    return written


def _error_entry(path: Path, method: str, reason: str, error: str) -> dict[str, object]:
    return {"image": str(path), "method": method, "plan_ms": None, "writhe": None,
            "density": None, "n_segments": 0, "grasps": [], "reason": reason, "error": error}


def run(args: argparse.Namespace) -> int:
    """Plan every input file; write panels and plan.json to ``args.out``; print a table."""
    files = depth_files(args.inputs)
    if not files:
        logger.error("no depth files (.npy, .png) in %s", [str(p) for p in args.inputs])
        return 1
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file in the way, no permission, ...
        logger.error("cannot use --out %s: %s", out, exc.strerror or exc)
        return 2
    range_mm = args.height_range_mm or DEFAULT_HEIGHT_RANGE_MM
    with usage():  # model errors stop the run, before any file
        ranker = load_ranker(args.method, args.model, twin_context(args.preset, None, None))
    entries: list[dict[str, object]] = []
    status, names = 0, dict[str, Path]()
    for path in files:
        try:
            loaded = load_depth(path, height_range_mm=range_mm)
            if loaded.kind == "png8" and args.height_range_mm is None:
                logger.warning("%s: 8-bit image and no --height-range-mm: using the default "
                               "%.1f mm for grey 255", path, DEFAULT_HEIGHT_RANGE_MM)
            has_intrinsics = loaded.frame.intrinsics is not None
            if has_intrinsics and args.px_per_mm is not None:
                logger.warning("%s: --px-per-mm %g ignored: the sidecar gives intrinsics", path,
                               args.px_per_mm)
            cfg = _config(has_intrinsics, args.px_per_mm, args.preset)
            t0 = time.perf_counter()
            result = grasp_method(args.method).plan(loaded.frame, cfg)
            if ranker is not None:
                result = ranker.rank(loaded.frame, result)
            ms = (time.perf_counter() - t0) * 1e3
        except (OSError, InvalidDepthError) as exc:
            logger.error("%s: %s", path, exc)
            entries.append(_error_entry(path, args.method, "invalid_input", str(exc)))
            status = 1
            continue
        entries.append(_entry(str(path), args.method, ms, result))
        if result.reason == "invalid_frame":
            msg = "no valid depth pixel in the bin area (all zero, NaN or out of range)"
            logger.error("%s: %s", path, msg)
            entries[-1]["error"] = msg
            status = 1
        elif result.reason == "bin_empty" and loaded.frame.roi is None:
            msg = ("'bin empty' on a frame without a bin ROI (no sidecar): the floor estimate "
                   "may come from outside the bin; add a sidecar with roi")
            logger.error("%s: %s", path, msg)
            entries[-1]["reason"] = "bin_empty_unverified"
            entries[-1]["error"] = msg
            status = 1
        name = _panel_name(path, names)
        names[name] = path
        entries[-1]["panel"] = name
        cv2.imwrite(str(out / name), panel(result, cfg, args.method))
        if args.maps:
            entries[-1]["maps"] = _write_maps(out, name, result, loaded.frame.depth.shape, cfg)
    tmp = out / "plan.json.tmp"  # no half-written plan.json: write, then rename
    tmp.write_text(json.dumps(entries, indent=1))
    tmp.replace(out / "plan.json")
    print(f"{'image':30s} {'method':12s} {'ms':>7s} {'writhe':>7s} {'segs':>5s} {'grasps':>6s}  "
          "best score / reason")
    for e in entries:
        grasps = e["grasps"]
        assert isinstance(grasps, list)
        best = f"{grasps[0]['score']:.3f}" if grasps else str(e["reason"])
        w = "-" if e["writhe"] is None else f"{e['writhe']:.3f}"
        ms_text = "-" if e["plan_ms"] is None else f"{e['plan_ms']:.1f}"
        print(f"{Path(str(e['image'])).name[:30]:30s} {e['method']!s:12s} {ms_text:>7s} {w:>7s} "
              f"{e['n_segments']!s:>5s} {len(grasps):>6d}  {best}")
    bad = sum(1 for e in entries if "error" in e)
    print(f"wrote {len(entries)} entries to {out / 'plan.json'}"
          + (f" ({bad} with errors, see above)" if bad else ""))
    return status
