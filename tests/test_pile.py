"""Piles: seeded, non-penetrating at spawn, nothing lost, clear errors on bad requests."""

import numpy as np
import pytest

from twin.errors import PileConfigError
from twin.sim.pile import PileConfig, new_pile, part_kinds_for, penetrates, spawn_pile
from twin.sim.world import BIN_FLOOR_Z, TwinWorld


@pytest.fixture(scope="module")
def mixed_pile():
    return new_pile(PileConfig(kind="mixed", count=10, seed=3))


def test_same_seed_gives_the_same_pile():
    a, _ = new_pile(PileConfig(kind="s", count=6, seed=7, settle_time=1.0))
    b, _ = new_pile(PileConfig(kind="s", count=6, seed=7, settle_time=1.0))
    c, _ = new_pile(PileConfig(kind="s", count=6, seed=8, settle_time=1.0))
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert not np.allclose(a.data.qpos, c.data.qpos)


def test_spawn_poses_do_not_interpenetrate():
    world = TwinWorld(part_kinds_for("mixed", 10, 0))
    spawn_pile(world, PileConfig(kind="mixed", count=10, seed=0), np.random.default_rng(0))
    for p in world.parts:
        assert not penetrates(world, p.index)


def test_settled_pile_keeps_every_part_in_the_bin(mixed_pile):
    world, report = mixed_pile
    assert report.in_bin == 10 and report.lost == ()
    for p in world.parts:
        assert min(world.data.geom_xpos[g, 2] for g in p.geoms) > BIN_FLOOR_Z - 0.001
    assert report.kinetic_energy < 1e-4  # at rest
    world.check_health()  # no NaN, no solver warning


def test_mixed_pile_has_both_kinds():
    kinds = part_kinds_for("mixed", 10, 0)
    assert kinds.count("c") == 5 and kinds.count("s") == 5


@pytest.mark.parametrize("kwargs,match", [
    ({"kind": "x"}, "valid: c, s, mixed"),
    ({"count": 0}, "valid: 1..30"),
    ({"count": 500}, "does not fit"),
    ({"seed": -1}, "non-negative"),
    ({"pattern": "rain"}, "valid: cluster, spread"),
])  # fmt: skip
def test_bad_pile_requests_raise_clear_errors(kwargs, match):
    with pytest.raises(PileConfigError, match=match):
        PileConfig(**kwargs)


def test_unknown_part_shape_names_the_valid_ones():
    from twin.sim.parts import load_shape

    with pytest.raises(PileConfigError, match="valid kinds: c, c_shape, s, s_shape"):
        load_shape("q")
