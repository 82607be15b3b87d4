"""Training data for the learned ranker: oracle-labelled picks of graspability candidates.

Pile i has kind ``kinds[i % len(kinds)]`` (c, s, mixed in turn) and seed ``seed + i``. In each
pile state (one per pick) the planner's best ``top_n`` graspability candidates and the topology
method's best grasp are each tried from a snapshot of the state (``probe``: approach, descend,
close, lift, oracle verdict, then the twin restores the snapshot exactly). One of the
graspability candidates, drawn uniformly (seeded), is then picked for real (to the tray), and
the operator redrop puts the lifted parts back, so the pile keeps its size and re-tangles.
Each try is labelled 1 iff the oracle saw exactly one part lifted; unreachable, no-grasp and
faulted tries are skipped, not labelled. With ``verdict`` each labelled try is also run as the
verified cycle runs it, from the same snapshot: laid on the staging spot, counted by the bin
camera (``twin.cell.staging_check``), then the snapshot is restored; the camera's verdict
("one", "several", "none"; "" when not recorded or the lay-down was unreachable) is stored
beside the oracle's label, so camera-only labels can be studied on the very same tries. The
pile evolves exactly as without it. Every sample also stores E at its grasp (from the
same frame's entanglement map), so the methods can be compared on the very same states.

One ``pile_<seed>.npz`` shard per pile (one seeded job, on the local process pool or a Ray
cluster: ``twin.scale``), made byte-for-byte reproducibly by whichever worker ran the pile and
written by the driver as soon as it arrives; ``manifest.json`` is rebuilt from the shards. So
the data does not depend on the engine or the worker count, and a rerun skips the shards
already written (resume).
"""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import math
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from planner.config import PlannerConfig, SelectConfig
from planner.grasp.grasps import Grasp, PlanResult
from planner.grasp.patches import FEATURES, PatchSpec, grasp_patch
from twin.cell.cycle import PickCycle
from twin.cell.outcome import CycleResult
from twin.errors import TwinError
from twin.scale.engine import EngineConfig, RunStats, run_jobs
from twin.scale.jobs import Job, JobDone
from twin.sim.part_set import part_set_identity
from twin.sim.pile import PILE_KINDS, PileKind, pile_kind
from twin.versions import software_versions

log = logging.getLogger(__name__)

FORMAT = "tangle-twin-grasp-dataset"
SCHEMA_VERSION = 3  # 2: probes of every candidate per state, source/state/E per sample;
# 3: the camera verdict per sample ("" without --verdict)
READABLE_SCHEMAS = (2, 3)  # schema 2 folders read with an empty verdict
MANIFEST = "manifest.json"
SKIPPED = ("unreachable", "no_grasp", "fault")  # outcomes that give no label
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed member timestamps: identical bytes for a seed


class DatasetError(TwinError, ValueError):
    """A dataset folder is missing, damaged, or was made with other settings."""


@dataclass(frozen=True, kw_only=True, slots=True)
class DatasetConfig:
    """What ``twin dataset`` generates.

    Attributes:
        piles: number of piles; pile i has seed ``seed + i``.
        seed: first pile seed (>= 10000 stays clear of the benchmark's seeds 0-3000).
        picks: pile states (real picks) per pile; the manifest's ``skipped`` counts skipped
            tries, and a pile without grasps counts its remaining states as ``no_grasp``.
        count: parts per pile.
        top_n: graspability candidates per state; the one picked for real is uniform among
            them.
        probe: also try the other candidates and topology's best grasp from a snapshot.
        kinds: pile kinds, in turn.
        noise: sensor noise on the depth frames.
        arm: picking arm.
        patch: patch size and pitch.
        verdict: also lay every labelled try on the staging spot and record the camera's
            verdict (about twice the simulation per sample).
    """

    piles: int
    seed: int = 10000
    picks: int = 10
    count: int = 10
    top_n: int = 5
    probe: bool = True
    kinds: tuple[str, ...] = PILE_KINDS
    noise: bool = False
    arm: str = "larm"
    patch: PatchSpec = field(default_factory=PatchSpec)
    verdict: bool = False

    def __post_init__(self) -> None:
        if min(self.piles, self.picks, self.count, self.top_n) < 1 or self.seed < 0:
            raise ValueError("piles, picks, count and top_n must be >= 1 and seed >= 0")
        if not self.kinds:
            raise ValueError(f"kinds must be among {PILE_KINDS} or part sets, got none")
        for k in self.kinds:
            pile_kind(k)  # an unknown kind or a bad part file fails here (PileConfigError)

    def pile(self, i: int) -> tuple[int, PileKind]:
        """(seed, kind) of pile ``i``."""
        return self.seed + i, pile_kind(self.kinds[i % len(self.kinds)])

    def shard_meta(self, i: int) -> dict[str, object]:
        """Settings that fix the content of pile ``i``'s shard (checked on resume)."""
        seed, kind = self.pile(i)
        return {"format": FORMAT, "schema_version": SCHEMA_VERSION, "pile_seed": seed,
                "kind": kind, "picks": self.picks, "count": self.count, "top_n": self.top_n,
                "probe": self.probe, "noise": self.noise, "arm": self.arm,
                "patch": self.patch.as_dict(), "features": list(FEATURES),
                "verdict": self.verdict, "versions": software_versions(),
                # a user's part set: its files' hashes (built-in kinds: shards as before)
                **({} if kind in PILE_KINDS
                   else {"parts_sha256": part_set_identity(kind).sha256})}


@dataclass(frozen=True, slots=True)
class Sample:
    """One labelled pick."""

    patch: npt.NDArray[np.float32]  # (S, S) heights relative to the fingertips [m]
    label: int  # 1 = exactly one part lifted
    outcome: str
    n_lifted: int
    rank: int  # among the graspability candidates (0 = best); -1 = topology's grasp only
    n_candidates: int  # grasps in the plan the sample came from
    # (score is the planner's: G for graspability candidates, G (1 - E) for topology's grasp)
    state: int  # pick index within the pile: samples of one state share it
    probe: bool  # tried from a snapshot (True) or picked for real (False)
    topology_top: bool  # the topology method's best grasp in this state
    entanglement: float  # E at the grasp centre in [0, 1]; NaN when the frame had no E map
    graspability: float
    score: float
    height: float  # fingertip height above the floor [m]
    width: float
    u: float
    v: float
    angle: float
    verdict: str = ""  # the camera check's verdict of the same try laid down ("": none)


def pick_sample(cycle: PickCycle, result: PlanResult, index: int, spec: PatchSpec,
                k: int = 0, *, probe: bool = False, rank: int | None = None,
                topology_top: bool = False, entanglement: float = math.nan
                ) -> tuple[Sample | None, CycleResult]:
    """Execute ``result.grasps[index]`` alone and label it; None when the pick was skipped.

    ``probe`` stops after the judged lift (the caller restores the twin's snapshot).
    """
    g = result.grasps[index]
    if result.working is None:
        raise ValueError("plan result without a working image")
    patch = grasp_patch(result.working, g.u, g.v, g.angle, g.height, spec)
    r = cycle.pick_from(dataclasses.replace(result, grasps=[g]), k, probe=probe)
    if r.outcome in SKIPPED:
        return None, r
    return Sample(patch=patch, label=int(r.outcome == "success"), outcome=r.outcome,
                  n_lifted=r.n_lifted or 0, rank=index if rank is None else rank,
                  n_candidates=len(result.grasps), state=k, probe=probe,
                  topology_top=topology_top, entanglement=entanglement,
                  graspability=g.graspability, score=g.score, height=g.height, width=g.width,
                  u=g.u, v=g.v, angle=g.angle), r


def camera_verdict(cycle: PickCycle, world: Any, frame: Any, result: PlanResult,
                   index: int) -> str:
    """Lay ``result.grasps[index]`` on the staging spot as a verified cycle does and return the
    camera's verdict ("one", "several", "none"; "" if the lay-down was not reachable); the
    twin is restored to its state before, whatever happened."""
    from drivers.errors import DriverError
    from planner.errors import PlannerError
    from twin.cell.verified import VerifiedCycle

    state = world.snapshot()
    try:
        vc = VerifiedCycle(cycle.ops)
        vc.latest = frame
        vc.check("start", cycle.ops.staging_reference, frame)
        chosen = vc.first_plan([result.grasps[index]], vc.staging_above(), vc.verify.lower, [])
        if chosen is None:
            return ""
        vc.lay_down(chosen[2])
        return str(vc.check("laid", frame, cycle.ops.capture()).verdict)
    except (DriverError, PlannerError):  # a fault or a bad frame: no verdict for this try
        return ""
    finally:
        world.restore(state)


def entanglement_at(result: PlanResult, g: Grasp) -> float:
    """E of topology plan ``result`` at grasp ``g``'s centre; NaN without an E map."""
    if result.entanglement is None or result.working is None:
        return math.nan
    u, v = result.working.to_working(g.u, g.v)
    e = result.entanglement.E
    row = int(np.clip(np.rint(v), 0, e.shape[0] - 1))
    col = int(np.clip(np.rint(u), 0, e.shape[1] - 1))
    return float(e[row, col])


def _same_grasp(a: Grasp, b: Grasp) -> bool:
    return abs(a.u - b.u) < 0.5 and abs(a.v - b.v) < 0.5 and abs(a.angle - b.angle) < 1e-6


def run_pile(cfg: DatasetConfig, i: int) -> dict[str, np.ndarray]:
    """Generate pile ``i``'s samples in this process; returns the shard's arrays."""
    from planner.grasp.plan import plan
    from twin.cell.poses import observe_pose_full
    from twin.cell.run import move_to
    from twin.cell.twin_wiring import twin_cycle
    from twin.sim.camera import CameraConfig
    from twin.sim.driver import SimDriver
    from twin.sim.noise import DepthNoiseConfig
    from twin.sim.pile import PileConfig, new_pile
    from twin.sim.redrop import redrop_parts

    seed, kind = cfg.pile(i)
    planner = PlannerConfig(select=SelectConfig(n_grasps=cfg.top_n))
    world, _ = new_pile(PileConfig(kind=kind, count=cfg.count, seed=seed))
    noise = DepthNoiseConfig() if cfg.noise else None
    driver = SimDriver(world, CameraConfig(noise=noise, noise_seed=seed))
    choose, drop = np.random.default_rng([seed, 11]), np.random.default_rng([seed, 7])
    samples: list[Sample] = []
    skipped = dict.fromkeys(SKIPPED, 0)

    def keep(sample: Sample | None, r: CycleResult, verdict: str = "") -> None:
        if sample is None:
            skipped[r.outcome] += 1
        else:
            samples.append(dataclasses.replace(sample, verdict=verdict))

    with driver:
        move_to(driver, observe_pose_full())
        # unverified probes: the oracle labels each lift, nothing is laid down to be counted
        cycle = twin_cycle(world, driver, "graspability", cfg.arm, planner=planner,
                           verify=False)
        # the camera verdicts (cfg.verdict); without them nothing else is built
        checked = (twin_cycle(world, driver, "graspability", cfg.arm, planner=planner,
                              verify=True) if cfg.verdict else cycle)
        for k in range(cfg.picks):
            frame = driver.capture()
            result = plan(frame, "graspability", planner)
            if not result.grasps:  # nothing changes until something moves: end the pile
                skipped["no_grasp"] += cfg.picks - k
                break
            topo = plan(frame, "topology", planner)
            best = topo.grasps[0] if topo.grasps else None
            index = int(choose.integers(min(cfg.top_n, len(result.grasps))))
            e = [entanglement_at(topo, g) for g in result.grasps]
            is_top = [best is not None and _same_grasp(g, best) for g in result.grasps]
            if cfg.probe:
                tries = [(result, j, j, is_top[j], e[j]) for j in range(len(result.grasps))
                         if j != index]
                if best is not None and not any(is_top):
                    tries.append((topo, 0, -1, True, entanglement_at(topo, best)))
                for res, j, rank, top, ej in tries:
                    state = world.snapshot()
                    try:
                        probed = pick_sample(cycle, res, j, cfg.patch, k, probe=True, rank=rank,
                                             topology_top=top, entanglement=ej)
                    finally:  # whatever the probe did, the pile state is the one before it
                        world.restore(state)
                    keep(*probed, camera_verdict(checked, world, frame, res, j)
                         if cfg.verdict and probed[0] is not None else "")
            # the verdict of the real pick first, from the state it starts in
            real_verdict = (camera_verdict(checked, world, frame, result, index)
                            if cfg.verdict else "")
            sample, r = pick_sample(cycle, result, index, cfg.patch, k,
                                    topology_top=is_top[index], entanglement=e[index])
            keep(sample, r, real_verdict)
            if r.outcome == "fault":  # the operator clears the fault and resets the arm
                world.set_robot_pose(observe_pose_full())
                world.step(10)
            redrop_parts(world, drop)
    return _arrays(cfg, i, samples, skipped)


def _arrays(cfg: DatasetConfig, i: int, samples: list[Sample],
            skipped: dict[str, int]) -> dict[str, np.ndarray]:
    s = cfg.patch.size_px
    col = {f.name: [getattr(x, f.name) for x in samples] for f in dataclasses.fields(Sample)}
    f32 = {k: np.array(col[k], np.float32) for k in
           ("graspability", "score", "height", "width", "u", "v", "angle", "entanglement")}
    return {"patch": np.array(col["patch"], np.float16).reshape(-1, s, s),
            "label": np.array(col["label"], np.uint8), "outcome": np.array(col["outcome"], "<U12"),
            "n_lifted": np.array(col["n_lifted"], np.int8),
            "rank": np.array(col["rank"], np.int16),
            "n_candidates": np.array(col["n_candidates"], np.int16),
            "state": np.array(col["state"], np.int16), "probe": np.array(col["probe"], np.uint8),
            "topology_top": np.array(col["topology_top"], np.uint8), **f32,
            "verdict": np.array(col["verdict"], "<U8"),
            "skipped": np.array([skipped[k] for k in SKIPPED], np.int32),
            "meta": np.array(json.dumps(cfg.shard_meta(i), sort_keys=True))}


def shard_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A ``.npz`` (readable by ``np.load``), fixed member timestamps: same arrays, same bytes."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, buf.getvalue())
    return out.getvalue()


def write_shard(path: Path, data: bytes) -> None:
    """Write shard bytes (``shard_bytes``) to ``path`` atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def read_shard(path: Path, expect: dict[str, object] | None = None) -> dict[str, np.ndarray]:
    """Load a shard; with ``expect``, check it was made with those settings."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays["meta"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as e:
        raise DatasetError(f"damaged shard {path}: {e}; delete it to regenerate") from e
    if expect is not None and meta != json.loads(json.dumps(expect)):
        diff = sorted(k for k in set(meta) | set(expect) if meta.get(k) != expect.get(k))
        raise DatasetError(f"{path} was made with other settings ({', '.join(diff)}); "
                           "use another --out folder or the same settings")
    return arrays


def shard_path(out: Path, cfg: DatasetConfig, i: int) -> Path:
    """Where pile ``i``'s shard goes."""
    return out / f"pile_{cfg.pile(i)[0]:06d}.npz"


def pile_job(item: tuple[DatasetConfig, int]) -> bytes:
    """The job of pile ``i``: its shard's bytes (the driver writes them)."""
    cfg, i = item
    return shard_bytes(run_pile(cfg, i))


def generate(cfg: DatasetConfig, out: Path, workers: int = 1,
             on_pile: Callable[[int, dict[str, np.ndarray], bool], None] | None = None,
             engine: EngineConfig | None = None,
             on_status: Callable[[RunStats], None] | None = None) -> dict[str, Any]:
    """Generate the missing shards, then write the manifest.

    The piles run on ``engine`` (default: ``workers`` local processes). ``on_pile(i, arrays,
    fresh)`` is called for every pile, existing ones (``fresh`` False) first; ``on_status``
    gets the engine's status once the jobs ran. Returns the manifest.

    Raises:
        DatasetError: piles failed (named with their seeds; the others' shards are written,
            and a rerun makes only the missing ones).
    """
    engine = engine or EngineConfig(workers=workers)
    out.mkdir(parents=True, exist_ok=True)
    todo = []
    for i in range(cfg.piles):
        path = shard_path(out, cfg, i)
        if path.exists():
            arrays = read_shard(path, cfg.shard_meta(i))
            if on_pile:
                on_pile(i, arrays, False)
        else:
            todo.append(i)
    if todo:
        log.info("%d of %d piles to generate in %s", len(todo), cfg.piles, out)
    jobs = [Job(name=f"dataset pile {i} ({cfg.pile(i)[1]})", seed=cfg.pile(i)[0], fn=pile_job,
                arg=(cfg, i)) for i in todo]

    def finished(d: JobDone[Any]) -> None:
        if not d.ok:
            log.error("%s (seed %d) failed: %s", d.job.name, d.job.seed, d.error)
            log.debug("%s", d.detail)
            return
        i = todo[d.index]
        data = d.value
        assert isinstance(data, bytes)
        write_shard(shard_path(out, cfg, i), data)
        if on_pile:
            on_pile(i, read_shard(shard_path(out, cfg, i)), True)

    stats = run_jobs(jobs, engine, finished)
    if on_status:
        on_status(stats)
    if stats.failed:
        raise DatasetError("; ".join(f"{d.job.name} (seed {d.job.seed}) failed: {d.error}"
                                     for d in stats.failed) + "; rerun to retry those piles")
    return write_manifest(cfg, out)


def write_manifest(cfg: DatasetConfig, out: Path) -> dict[str, Any]:
    """Rebuild ``manifest.json`` from the shards of ``cfg`` (deterministic: no timestamps)."""
    piles: list[dict[str, Any]] = []  # JSON objects of the manifest
    outcomes = {"success": 0, "multi_pick": 0, "empty_grasp": 0}
    verdicts: dict[str, dict[str, int]] = {}  # camera verdict -> oracle outcome -> tries
    skipped = dict.fromkeys(SKIPPED, 0)
    for i in range(cfg.piles):
        path = shard_path(out, cfg, i)
        a = read_shard(path, cfg.shard_meta(i))
        seed, kind = cfg.pile(i)
        for o in a["outcome"]:
            outcomes[str(o)] = outcomes.get(str(o), 0) + 1
        for o, v in zip(a["outcome"], a["verdict"], strict=True):
            if v:  # the camera's verdict against the oracle's outcome, on the same try
                row = verdicts.setdefault(str(v), {})
                row[str(o)] = row.get(str(o), 0) + 1
        for k, n in zip(SKIPPED, a["skipped"].tolist(), strict=True):
            skipped[k] += n
        piles.append({"seed": seed, "kind": kind, "shard": path.name,
                      "samples": int(a["label"].size), "positive": int(a["label"].sum()),
                      "skipped": dict(zip(SKIPPED, a["skipped"].tolist(), strict=True))})
    n = sum(p["samples"] for p in piles)
    pos = sum(p["positive"] for p in piles)
    manifest = {
        "format": FORMAT, "schema_version": SCHEMA_VERSION, "versions": software_versions(),
        "patch": cfg.patch.as_dict(), "pitch": cfg.patch.pitch, "features": list(FEATURES),
        "config": {"piles": cfg.piles, "seed": cfg.seed, "picks": cfg.picks, "count": cfg.count,
                   "top_n": cfg.top_n, "probe": cfg.probe, "kinds": list(cfg.kinds),
                   "noise": cfg.noise, "arm": cfg.arm, "verdict": cfg.verdict},
        "seeds": [p["seed"] for p in piles],
        "parts": {k: part_set_identity(k).as_dict() for k in dict.fromkeys(cfg.kinds)},
        "counts": {"samples": n, "positive": pos, "negative": n - pos, "outcomes": outcomes,
                   "skipped": skipped},
        "label_balance": round(pos / n, 6) if n else None,
        "verdict_vs_oracle": verdicts,
        "piles": piles,
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def load_dataset(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(manifest, arrays) of a dataset folder; arrays gain ``pile_seed`` per sample."""
    path = folder / MANIFEST
    if not path.is_file():
        raise DatasetError(f"no {MANIFEST} in {folder}; make one with `twin dataset`")
    manifest = json.loads(path.read_text())
    if manifest.get("format") != FORMAT or manifest.get("schema_version") not in READABLE_SCHEMAS:
        raise DatasetError(f"{path} is not a {FORMAT} of schema version "
                           f"{' or '.join(map(str, READABLE_SCHEMAS))}")
    parts = [read_shard(folder / p["shard"]) for p in manifest["piles"]]
    keys = ("patch", "label", "graspability", "height", "width", "rank", "outcome", "state",
            "probe", "topology_top", "entanglement", "n_lifted")
    arrays = {k: np.concatenate([a[k] for a in parts]) for k in keys}
    arrays["verdict"] = np.concatenate([a["verdict"] if "verdict" in a else
                                        np.full(a["label"].size, "", "<U8") for a in parts])
    arrays["pile_seed"] = np.concatenate([np.full(a["label"].size, p["seed"], np.int64)
                                          for a, p in zip(parts, manifest["piles"], strict=True)])
    return manifest, arrays
