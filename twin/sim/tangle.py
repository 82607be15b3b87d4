"""Measure how tangled piles are: lift each top part alone and count who comes along.

This is the ground truth behind the pile settings: a naive pick of a top part should drag
others along about as often as plain graspability failed on the real cell (30-60 % for S and
mixed piles, less for C).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, TypedDict, Unpack

import numpy as np

from twin.sim.oracle import LINKED, pair_linking, top_parts, weld_lift
from twin.sim.pile import PileConfig, PileKind, new_pile


@dataclass(frozen=True, slots=True)
class TangleStats:
    """Tangle measurement over several piles of one kind.

    Attributes:
        kind: pile kind.
        lifts: number of single-part lifts.
        dragged: lifts that brought at least one other part along.
        extra_parts: total other parts brought along.
        lost: parts lost through the floor or out of the bin while settling.
        settle_wall_s: median wall time [s] to settle one pile.
        piles: number of piles.
        linked_pairs: pairs of parts in the bin linked by the oracle (``pair_linking`` >=
            ``LINKED``) after the pour, summed over the piles.
    """

    kind: str
    lifts: int
    dragged: int
    extra_parts: int
    lost: int
    settle_wall_s: float
    piles: int = 0
    linked_pairs: int = 0

    @property
    def drag_rate(self) -> float:
        """Share of lifts that dragged another part."""
        return self.dragged / self.lifts if self.lifts else 0.0


class PileOptions(TypedDict, total=False):
    """The other ``PileConfig`` fields, as keyword arguments of :func:`measure_tangle`."""

    pattern: Literal["cluster", "spread"]
    cluster_radius: float
    layer_gap: float
    drop_height: float
    settle_time: float
    max_attempts: int


@dataclass(frozen=True, slots=True)
class TanglePile:
    """One pile of a tangle measurement (a seeded job of ``twin tangle``)."""

    kind: PileKind
    seed: int
    top_k: int = 3
    count: int = 10


@dataclass(frozen=True, slots=True)
class PileTangle:
    """What lifting the top parts of one pile gave (fields as in :class:`TangleStats`)."""

    lifts: int
    dragged: int
    extra_parts: int
    lost: int
    settle_wall_s: float
    linked_pairs: int = 0


def tangle_pile(spec: TanglePile, **pile_kwargs: Unpack[PileOptions]) -> PileTangle:
    """Make ``spec``'s pile; lift each of its ``top_k`` highest parts alone from one state."""
    if isinstance(spec.top_k, bool) or not isinstance(spec.top_k, int) or spec.top_k < 1:
        raise ValueError(f"top_k must be an integer >= 1, got {spec.top_k!r}")
    world, report = new_pile(PileConfig(kind=spec.kind, count=spec.count, seed=spec.seed,
                                        **pile_kwargs))
    lifts = dragged = extra = 0
    inside = world.parts_in_bin()
    link = pair_linking(world)[np.ix_(inside, inside)]
    linked = int(np.triu(link >= LINKED, k=1).sum())
    state = world.snapshot()
    for i in top_parts(world, spec.top_k, candidates=world.parts_in_bin()):
        world.restore(state)
        r = weld_lift(world, i)
        others = [j for j in r.lifted if j != i]
        lifts += 1
        dragged += bool(others)
        extra += len(others)
    world.restore(state)
    return PileTangle(lifts=lifts, dragged=dragged, extra_parts=extra, lost=len(report.lost),
                      settle_wall_s=report.settle_wall_s, linked_pairs=linked)


def combine(kind: str, piles: Iterable[PileTangle]) -> TangleStats:
    """The statistics of one kind's piles (the settle time is their median)."""
    piles = list(piles)
    walls = [p.settle_wall_s for p in piles]
    return TangleStats(kind=kind, lifts=sum(p.lifts for p in piles),
                       dragged=sum(p.dragged for p in piles),
                       extra_parts=sum(p.extra_parts for p in piles),
                       lost=sum(p.lost for p in piles),
                       settle_wall_s=float(np.median(walls)) if walls else 0.0,
                       piles=len(piles), linked_pairs=sum(p.linked_pairs for p in piles))


def measure_tangle(kind: PileKind, seeds: Iterable[int], top_k: int = 3, count: int = 10,
                   **pile_kwargs: Unpack[PileOptions]) -> TangleStats:
    """Make one pile per seed; lift each of its ``top_k`` highest parts alone from one state.

    Raises:
        ValueError: ``top_k`` < 1 or no seed (a rate over nothing is not a 0 % measurement).
    """
    if isinstance(top_k, bool) or not isinstance(top_k, int) or top_k < 1:
        raise ValueError(f"top_k must be an integer >= 1, got {top_k!r}")
    seeds = list(seeds)
    if not seeds:
        raise ValueError("measure_tangle needs at least one seed")
    return combine(kind, (tangle_pile(TanglePile(kind=kind, seed=s, top_k=top_k, count=count),
                                      **pile_kwargs) for s in seeds))
