"""Physics jitter: within its bounds, the same per seed, off by default, and really applied."""

import dataclasses

import mujoco
import numpy as np
import pytest

from twin.bench.bench import Trial
from twin.bench.sweep import trial_key
from twin.cell.run_config import PickRunConfig
from twin.cli.main import build_parser
from twin.errors import PileConfigError
from twin.sim.jitter import PhysicsJitterConfig, apply_jitter, draw_jitter
from twin.sim.pile import PileConfig, make_pile, new_pile
from twin.sim.scene import build_cell
from twin.sim.world import TwinWorld

KINDS = ("c", "s")
QUICK = dict(kind="mixed", count=2, settle_time=0.2)  # two parts, short settle: fast piles


def model_bytes(model: mujoco.MjModel) -> bytes:
    """The whole compiled model, serialized (MuJoCo's binary MJB)."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def part_and_pad_ids(world: TwinWorld) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    parts = np.array([g for p in world.parts for g in p.geoms])
    pads = np.array([g for pair in world.finger_geoms.values() for g in pair])
    links = np.array([p.link for p in world.parts])
    return parts, pads, links


def test_draws_stay_within_the_bounds_and_cover_them():
    cfg = PhysicsJitterConfig()
    draws = [draw_jitter(seed, cfg) for seed in range(400)]
    for name, bound in (("part_friction", 0.3), ("part_mass", 0.2), ("pad_friction", 0.3)):
        v = np.array([getattr(d, name) for d in draws])
        assert v.min() >= 1 - bound and v.max() <= 1 + bound
        assert v.min() < 1 - 0.9 * bound and v.max() > 1 + 0.9 * bound  # uses the whole range
    # three independent factors, not one number copied thrice
    f = np.array([[d.part_friction, d.part_mass, d.pad_friction] for d in draws])
    assert abs(np.corrcoef(f.T)[0, 1]) < 0.2 and abs(np.corrcoef(f.T)[0, 2]) < 0.2


def test_the_same_seed_draws_the_same_and_another_seed_differs():
    cfg = PhysicsJitterConfig()
    assert draw_jitter(81000, cfg) == draw_jitter(81000, cfg)
    assert draw_jitter(81000, cfg) != draw_jitter(81001, cfg)
    zero = draw_jitter(81000, PhysicsJitterConfig(part_friction=0, part_mass=0, pad_friction=0))
    assert (zero.part_friction, zero.part_mass, zero.pad_friction) == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("bad", [dict(part_friction=-0.1), dict(part_mass=1.0),
                                 dict(pad_friction=1.5)])
def test_bounds_outside_zero_to_one_are_refused(bad):
    with pytest.raises(PileConfigError, match="physics jitter"):
        PhysicsJitterConfig(**bad)


@pytest.mark.slow
def test_off_by_default_the_model_is_bit_identical_to_the_compiled_one():
    assert PileConfig().jitter is None
    world, report = new_pile(PileConfig(seed=81002, **QUICK))
    assert report.physics is None
    fresh = build_cell(world.cell.part_kinds).model
    assert model_bytes(world.model) == model_bytes(fresh)


@pytest.mark.slow
def test_jitter_scales_part_and_pad_friction_and_part_mass_only():
    world, report = new_pile(PileConfig(seed=81003, jitter=PhysicsJitterConfig(), **QUICK))
    draw = report.physics
    assert draw is not None and draw == draw_jitter(81003, PhysicsJitterConfig())
    m, nominal = world.model, world.nominal
    parts, pads, links = part_and_pad_ids(world)
    np.testing.assert_allclose(m.geom_friction[parts],
                               nominal.geom_friction[parts] * draw.part_friction, rtol=1e-12)
    np.testing.assert_allclose(m.geom_friction[pads],
                               nominal.geom_friction[pads] * draw.pad_friction, rtol=1e-12)
    np.testing.assert_allclose(m.body_mass[links], nominal.body_mass[links] * draw.part_mass,
                               rtol=1e-12)
    np.testing.assert_allclose(m.body_inertia[links],
                               nominal.body_inertia[links] * draw.part_mass, rtol=1e-12)
    assert not np.allclose(m.geom_friction[parts], nominal.geom_friction[parts])
    assert not np.allclose(m.body_mass[links], nominal.body_mass[links])
    others = np.setdiff1d(np.arange(m.ngeom), np.r_[parts, pads])
    assert np.array_equal(m.geom_friction[others], nominal.geom_friction[others])
    rest = np.setdiff1d(np.arange(m.nbody), links)
    assert np.array_equal(m.body_mass[rest], nominal.body_mass[rest])
    # the derived constants follow: a part's subtree mass is its jittered mass
    for p in world.parts:
        assert m.body_subtreemass[p.body] == pytest.approx(m.body_mass[p.link], rel=1e-12)


@pytest.mark.slow
def test_the_same_seed_pours_the_same_jittered_pile_and_the_draw_changes_the_pour():
    jit = PhysicsJitterConfig()
    a, _ = new_pile(PileConfig(seed=81004, jitter=jit, **QUICK))
    b, _ = new_pile(PileConfig(seed=81004, jitter=jit, **QUICK))
    plain, _ = new_pile(PileConfig(seed=81004, **QUICK))
    assert model_bytes(a.model) == model_bytes(b.model)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert not np.array_equal(a.data.qpos, plain.data.qpos)  # other physics, other rest


@pytest.mark.slow
def test_a_repour_applies_its_own_draw_to_the_nominal_model_not_on_top():
    jit = PhysicsJitterConfig()
    world, _ = new_pile(PileConfig(seed=81005, jitter=jit, **QUICK))
    report = make_pile(world, PileConfig(seed=81006, jitter=jit, **QUICK))
    assert report.physics == draw_jitter(81006, jit)
    parts, _, links = part_and_pad_ids(world)
    np.testing.assert_allclose(world.model.geom_friction[parts],
                               world.nominal.geom_friction[parts] * report.physics.part_friction,
                               rtol=1e-12)
    np.testing.assert_allclose(world.model.body_mass[links],
                               world.nominal.body_mass[links] * report.physics.part_mass,
                               rtol=1e-12)


@pytest.mark.slow
def test_applying_keeps_the_simulation_state():
    world, _ = new_pile(PileConfig(seed=81007, **QUICK))
    world.step(20)
    qpos, qvel, t = world.data.qpos.copy(), world.data.qvel.copy(), world.data.time
    apply_jitter(world, draw_jitter(81007, PhysicsJitterConfig()))
    assert world.data.time == t
    assert np.array_equal(world.data.qpos, qpos) and np.array_equal(world.data.qvel, qvel)


def test_the_cli_exposes_it_in_pick_bench_and_pile():
    parser = build_parser()
    for argv in (["pick"], ["bench"], ["pile"]):
        assert parser.parse_args(argv).physics_jitter is False
        assert parser.parse_args([*argv, "--physics-jitter"]).physics_jitter is True


def test_a_real_cell_refuses_physics_jitter():
    with pytest.raises(ValueError, match="--driver sim only"):
        PickRunConfig(driver="nextage", physics_jitter=True)
    assert PickRunConfig(physics_jitter=True).physics_jitter


def test_bench_journal_keys_keep_their_old_form_without_jitter():
    trial = Trial(pile="mixed", method="topology", trial=0, seed=81008, picks=2, verify=False)
    assert "physics_jitter" not in trial_key(trial)
    jittered = trial_key(dataclasses.replace(trial, physics_jitter=True))
    assert jittered["physics_jitter"] is True
