"""Piles of tangled parts: seeded, rejection-sampled spawn, poured into the bin, settled.

Pour patterns (docs/twin-physics.md §6, "Why clustered"): parts spread over the bin rarely
hook; parts poured from a small patch, one above the other, hook as often as on the real cell.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import numpy.typing as npt

from planner.layout import CellLayout
from twin.errors import PileConfigError
from twin.sim.jitter import PhysicsDraw, PhysicsJitterConfig, apply_jitter, draw_jitter
from twin.sim.part_set import BUILTIN_PILES, check_part_set, pile_parts
from twin.sim.parts import PART_KINDS, part_file
from twin.sim.world import TwinWorld

PileKind = str
"""A pile kind: one of :data:`PILE_KINDS`, or a part set of part kinds and part files joined
by "+" (``twin.sim.part_set.part_set_kind``)."""
PILE_KINDS: tuple[PileKind, ...] = tuple(BUILTIN_PILES)  # ("c", "s", "mixed")


def pile_kind(name: str) -> PileKind:
    """``name`` as a pile kind: "c", "s", "mixed", or a part set whose parts all load and fit
    the default cell's bin and hand.

    Raises:
        PileConfigError: an unknown kind (``PartFileError``: a part that cannot be used).
    """
    if name in PILE_KINDS:
        return name
    check_part_set(name)
    return name


MAX_PARTS = 30  # more than this does not lie in one layer-ish pile in a 0.395 x 0.478 m bin


@dataclass(frozen=True, slots=True, kw_only=True)
class PileConfig:
    """How a pile is made.

    Attributes:
        kind: "c", "s" or "mixed" (alternating kinds, order shuffled by the seed), or a part
            set (``twin.sim.part_set``; several parts alternate as in "mixed").
        count: number of parts (the paper uses 10).
        seed: non-negative seed; the same seed gives the same pile on the same build.
        pattern: "cluster" pours from a small patch; "spread" scatters over the bin.
        cluster_radius: radius [m] of the pour patch.
        layer_gap: height step [m] between successive parts of a pour.
        drop_height: height [m] of the first part above the bin floor.
        settle_time: simulated time [s] to let the pile come to rest.
        max_attempts: spawn poses tried per part before moving up one layer.
        jitter: perturb the parts' friction and mass and the pads' friction, drawn from
            ``seed`` (``twin.sim.jitter``); None (default) leaves the model as compiled.
    """

    kind: PileKind = "mixed"
    count: int = 10
    seed: int = 0
    pattern: Literal["cluster", "spread"] = "cluster"
    cluster_radius: float = 0.03
    layer_gap: float = 0.025
    drop_height: float = 0.04
    settle_time: float = 2.0
    max_attempts: int = 40
    jitter: PhysicsJitterConfig | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str):
            raise PileConfigError(f"pile kind must be a string, got {self.kind!r}")
        if self.kind not in PILE_KINDS:
            try:  # only that the files exist: build_cell loads and checks them
                for part in pile_parts(self.kind):
                    part_file(part)
            except PileConfigError as e:
                raise PileConfigError(
                    f"unknown pile kind {self.kind!r}; valid: {', '.join(PILE_KINDS)}, or part "
                    f"kinds and part files joined by '+' ({e})") from None
        if isinstance(self.count, bool) or not isinstance(self.count, int | np.integer):
            raise PileConfigError(f"count must be an integer, got {self.count!r}")
        if not 1 <= self.count <= MAX_PARTS:
            raise PileConfigError(
                f"count {self.count} does not fit in the bin; valid: 1..{MAX_PARTS} parts")
        if (isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer)
                or self.seed < 0):
            raise PileConfigError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.pattern not in ("cluster", "spread"):
            raise PileConfigError(f"unknown pattern {self.pattern!r}; valid: cluster, spread")
        if self.settle_time <= 0 or self.layer_gap <= 0 or self.cluster_radius < 0:
            raise PileConfigError("settle_time and layer_gap must be > 0, cluster_radius >= 0")


@dataclass(frozen=True, slots=True)
class PileReport:
    """What came out of making a pile.

    Attributes:
        in_bin: number of parts resting inside the bin.
        lost: indices of parts outside the bin or below its floor.
        settle_wall_s: wall time [s] spent settling.
        kinetic_energy: parts' kinetic energy [J] at the end (rest ~ 0).
        spawn_tries: total spawn poses sampled.
        physics: the physics jitter drawn for this pile (None: none).
    """

    in_bin: int
    lost: tuple[int, ...]
    settle_wall_s: float
    kinetic_energy: float
    spawn_tries: int
    physics: PhysicsDraw | None = None


def part_kinds_for(kind: PileKind, count: int, seed: int) -> tuple[str, ...]:
    """Kinds of the ``count`` part slots: all one kind, or the parts of "mixed" or of a part
    set in turn, the order shuffled by ``seed``."""
    if kind in PART_KINDS:
        return (kind,) * count
    parts = pile_parts(kind)
    if len(parts) == 1:
        return parts * count
    kinds = np.array(list(parts) * (count // len(parts) + 1))[:count]
    rng = np.random.default_rng([seed, 1])
    return tuple(str(k) for k in rng.permutation(kinds))


def random_quaternion(rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """Uniformly random rotation as a unit quaternion (w, x, y, z)."""
    u1, u2, u3 = rng.random(3)
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    return np.array([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                     b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)])  # fmt: skip


def penetrates(world: TwinWorld, i: int) -> bool:
    """True if part ``i`` overlaps anything (contact distance < 0) at the current qpos."""
    m, d = world.model, world.data
    mujoco.mj_fwdPosition(m, d)
    for c in d.contact[: d.ncon]:
        if c.dist < 0 and i in (world.part_of_geom[c.geom1], world.part_of_geom[c.geom2]):
            return True
    return False


def spawn_pile(world: TwinWorld, cfg: PileConfig, rng: np.random.Generator) -> int:
    """Place every part at a rejection-sampled, non-penetrating pose above the bin.

    Returns the number of poses sampled.
    """
    for p in world.parts:
        world.park_part(p.index)
    margin = np.array([max(s.bounding_radius for s in world.cell.part_shapes)] * 2)
    bin_xy, bin_half = np.array(world.layout.bin.center_xy), np.array(world.layout.bin.inner_half)
    half = np.maximum(bin_half - margin, 0.0)
    center = bin_xy + rng.uniform(-0.4, 0.4, 2) * half
    tries = 0
    z = world.layout.bin.floor_z + cfg.drop_height
    for p in world.parts:
        placed = False
        while not placed:
            for _ in range(cfg.max_attempts):
                tries += 1
                if cfg.pattern == "cluster":
                    r, phi = cfg.cluster_radius * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
                    xy = center + r * np.array([np.cos(phi), np.sin(phi)])
                else:
                    xy = bin_xy + rng.uniform(-1, 1, 2) * half
                world.set_part_pose(p.index, [*xy, z], random_quaternion(rng))
                if not penetrates(world, p.index):
                    placed = True
                    break
            else:
                z += 0.01  # no free pose at this height: try one layer up
        z += cfg.layer_gap
    return tries


def lost_parts(world: TwinWorld, indices: list[int] | None = None) -> tuple[int, ...]:
    """Parts (among ``indices``) outside the bin interior or with a geom below its floor."""
    inside = world.parts_in_bin()
    floor_z = world.layout.bin.floor_z
    lost = []
    for p in world.parts:
        if indices is not None and p.index not in indices:
            continue
        below = any(world.data.geom_xpos[g, 2] < floor_z - 0.001 for g in p.geoms)
        if not inside[p.index] or below:
            lost.append(p.index)
    return tuple(lost)


def settle(world: TwinWorld, duration: float) -> float:
    """Step ``duration`` simulated seconds; return the wall time [s] it took."""
    t0 = time.perf_counter()
    world.step(max(1, round(duration / world.model.opt.timestep)))
    mujoco.mj_forward(world.model, world.data)
    return time.perf_counter() - t0


def make_pile(world: TwinWorld, cfg: PileConfig) -> PileReport:
    """Spawn, pour and settle a pile in ``world`` (whose part slots match the config).

    With ``cfg.jitter`` the pile's physics draw is applied first, so the pile settles under
    the physics it is then picked with; without it the model is not touched.
    """
    draw = draw_jitter(cfg.seed, cfg.jitter) if cfg.jitter is not None else None
    if draw is not None:
        apply_jitter(world, draw)
    rng = np.random.default_rng(cfg.seed)
    tries = spawn_pile(world, cfg, rng)
    wall = settle(world, cfg.settle_time)
    world.check_health()
    lost = lost_parts(world)
    return PileReport(in_bin=len(world.parts) - len(lost), lost=lost, settle_wall_s=wall,
                      kinetic_energy=world.kinetic_energy_parts(), spawn_tries=tries,
                      physics=draw)


def new_pile(cfg: PileConfig, layout: CellLayout | None = None) -> tuple[TwinWorld, PileReport]:
    """Build a world for ``cfg`` in the cell ``layout`` (default config/cell.toml) and make its
    pile."""
    world = TwinWorld(part_kinds_for(cfg.kind, cfg.count, cfg.seed), layout=layout)
    return world, make_pile(world, cfg)
