"""Benchmark: smoke run of the Table I protocol, Wilson intervals, redrop keeps the pile size."""

import csv
import math

import numpy as np
import pytest

from planner.config import PlannerConfig
from planner.grasp.methods import METHODS, grasp_method
from twin.bench.bench import (
    Trial,
    pour_seed,
    repour,
    row_from_dict,
    sign_test,
    trials_for,
    wilson,
)
from twin.bench.report import markdown_table
from twin.bench.sweep import run_trials, trial_key
from twin.cli.main import main
from twin.sim.pile import PileConfig, new_pile
from twin.sim.redrop import redrop_parts
from twin.sim.world import TRAY_CENTER

pytestmark = pytest.mark.slow


def test_wilson_interval_matches_known_values():
    lo, hi = wilson(39, 60)  # the paper's entanglement-map total
    assert lo == pytest.approx(0.5236, abs=1e-3) and hi == pytest.approx(0.7583, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == pytest.approx(1.0)
    assert wilson(0, 0) == (0.0, 1.0)


def _wilson_closed_form(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    # the hand-written interval the tables were made with before scipy.stats
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def test_wilson_equals_the_closed_form_the_tables_used():
    for n in (1, 2, 5, 20, 60, 180, 720):
        for k in range(n + 1):
            assert wilson(k, n) == pytest.approx(_wilson_closed_form(k, n), abs=1e-6)


def test_sign_test_matches_the_readme():
    assert sign_test(38, 15) == pytest.approx(0.0022, abs=1e-4)  # cnn vs graspability, repour
    assert round(sign_test(31, 21), 2) == 0.21  # topology-rerank vs graspability
    assert sign_test(0, 0) == 1.0


def test_redrop_puts_parts_from_the_tray_back_into_the_bin():
    world, _ = new_pile(PileConfig(kind="s", count=5, seed=1, settle_time=1.0))
    for i in (0, 1):
        world.set_part_pose(i, TRAY_CENTER["larm"] + [0.03 * i, 0, 0.01], [1, 0, 0, 0])
    world.step(300)
    assert world.parts_in_bin().sum() == 3
    dropped = redrop_parts(world, np.random.default_rng(0))
    assert sorted(dropped) == [0, 1]
    assert world.parts_in_bin().sum() == 5
    world.check_health()


def test_same_seeds_for_every_method():
    trials = trials_for(["c", "mixed"], ["graspability", "topology"], 2, 3, seed0=10)
    seeds = {(t.pile, t.trial): set() for t in trials}
    for t in trials:
        seeds[(t.pile, t.trial)].add(t.seed)
    assert all(len(s) == 1 for s in seeds.values())
    assert len({next(iter(s)) for s in seeds.values()}) == 4


def test_bench_smoke_writes_a_wellformed_table_and_csv(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "--piles", "mixed", "--trials", "1", "--picks", "2", "--count", "6",
                 "--methods", "graspability", "topology", "topology-rerank", "--out", str(out)])
    assert code == 0
    rows = list(csv.DictReader((out / "picks.csv").open()))
    assert len(rows) == 6
    assert {r["method"] for r in rows} == {"graspability", "topology", "topology-rerank"}
    assert set(rows[0]) >= {"seed", "pile", "method", "outcome", "n_lifted", "plan_ms",
                            "cycle_wall_s", "robot_s"}
    table = (out / "table.md").read_text()
    assert "| mixed |" in table and "**total**" in table and "median decision time" in table
    assert "topology-rerank (twin)" in table and "topology-rerank (paper)" not in table
    assert (out / "success.png").stat().st_size > 1000


def test_results_do_not_depend_on_the_number_of_workers():
    trials = trials_for(["c"], ["graspability"], 2, 1, seed0=40, count=5)
    serial = run_trials(trials, workers=1)
    parallel = run_trials(trials, workers=2)
    key = lambda r: (r.pile, r.method, r.trial, r.pick, r.outcome, r.n_lifted)  # noqa: E731
    assert [key(r) for r in serial] == [key(r) for r in parallel]


def test_table_marks_paper_columns():
    rows = run_trials(trials_for(["s"], ["topology"], 1, 1, seed0=60, count=5))
    table = markdown_table(rows, ["s"], ["topology"], "t")
    assert "topology (paper)" in table and "10/20 (50%)" in table


def test_method_names_map_to_planner_settings():
    base = PlannerConfig()
    assert grasp_method("graspability").algorithm == "graspability"
    cnn = grasp_method("cnn")  # the CNN re-orders graspability's grasps
    assert cnn.algorithm == "graspability" and cnn.needs_model
    topo = grasp_method("topology")
    assert topo.algorithm == "topology" and topo.config(base).select.search == "regions"
    assert topo.fallback == "graspability"  # unreachable low-E grasps: plain graspability
    rerank = grasp_method("topology-rerank")
    assert rerank.algorithm == "topology" and rerank.fallback is None
    assert rerank.config(base).select.search == "candidates"
    learned = grasp_method("learned")  # the shipped MLP re-orders graspability's grasps
    assert learned.algorithm == "graspability" and learned.default_model is not None
    assert [m for m in METHODS.values() if m.needs_model] == [cnn, learned]
    assert cnn.default_model is None
    with pytest.raises(ValueError, match="method must be one of"):
        grasp_method("tangle-magic")


def test_old_journal_and_csv_records_with_a_verify_suffix_read_as_the_verify_column():
    fields = dict(seed=1, pile="c", trial=0, pick=0, outcome="success", n_lifted=1,
                  plan_ms=1.0, motion_ms=1.0, cycle_wall_s=1.0, reason="")
    old = row_from_dict({**fields, "method": "topology+verify"})
    new = row_from_dict({**fields, "method": "topology", "verify": True})
    assert old == new and old.method == "topology" and old.verify
    assert not row_from_dict({**fields, "method": "topology"}).verify
    trial = Trial(pile="c", method="topology", trial=0, seed=5, picks=1, verify=True)
    assert trial_key(trial)["method"] == "topology+verify" and "verify" not in trial_key(trial)


def test_a_learned_trials_journal_key_follows_the_model_files_bytes_not_its_path(tmp_path):
    """A model retrained into the same path must not resume the old model's rows."""
    from planner.grasp.ranker_model import SHIPPED_MODEL
    plain = Trial(pile="c", method="topology", trial=0, seed=5, picks=1, verify=False)
    assert "model_sha256" not in trial_key(plain)  # keys of model-free methods are unchanged
    shipped = trial_key(Trial(pile="c", method="learned", trial=0, seed=5, picks=1, verify=False))
    model = tmp_path / "m.npz"
    model.write_bytes(SHIPPED_MODEL.read_bytes())
    trial = Trial(pile="c", method="learned", trial=0, seed=5, picks=1, verify=False,
                  model=str(model))
    first = trial_key(trial)
    assert first["model_sha256"] == shipped["model_sha256"]
    model.write_bytes(SHIPPED_MODEL.read_bytes() + b"retrained")
    assert trial_key(trial)["model_sha256"] != first["model_sha256"]


def test_repour_gives_every_method_the_same_pile_whatever_came_before():
    trial = Trial(pile="mixed", method="graspability", trial=0, seed=70, picks=2, count=5,
                  protocol="repour", verify=False)
    a, _ = new_pile(PileConfig(kind="mixed", count=5, seed=70))
    b, _ = new_pile(PileConfig(kind="mixed", count=5, seed=70))
    b.set_part_pose(0, TRAY_CENTER["larm"] + [0, 0, 0.01], [1, 0, 0, 0])  # another history
    b.step(300)
    before = a.part_positions()
    repour(a, trial, 1)
    repour(b, trial, 1)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert a.parts_in_bin().all() and not np.allclose(a.part_positions(), before, atol=0.01)
    assert pour_seed(70, 1) != pour_seed(70, 2) and pour_seed(70, 1) == pour_seed(70, 1)


def test_repour_smoke_pairs_the_picks(tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "--piles", "c", "--trials", "1", "--picks", "2", "--count", "5",
                 "--protocol", "repour", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "picks.csv").open()))
    assert len(rows) == 4 and {r["protocol"] for r in rows} == {"repour"}
    table = (out / "table.md").read_text()
    assert "--protocol repour" in table and "- topology: +" in table and " of 2" in table
    with pytest.raises(ValueError, match="protocol"):
        trials_for(["c"], ["topology"], 1, 1, seed0=0, protocol="shuffle")


def test_presets_reach_the_trials_and_the_planner(monkeypatch):
    from planner.presets import preset
    from twin.bench import bench

    trials = trials_for(["c"], ["topology"], 1, 1, seed0=0, preset="paper")
    assert [t.preset for t in trials] == ["paper"]
    with pytest.raises(ValueError, match="preset must be one of"):
        trials_for(["c"], ["topology"], 1, 1, seed0=0, preset="authors")
    seen = []

    def fake_cycle(world, driver, name, arm, *, planner=None, **kw):
        seen.append(planner)
        raise RuntimeError("stop after the cycle is built")

    monkeypatch.setattr(bench, "twin_cycle", fake_cycle)
    with pytest.raises(RuntimeError, match="stop after"):
        bench.run_trial(Trial(pile="c", method="topology", trial=0, seed=0, picks=1, count=3,
                              preset="paper", verify=False))
    assert seen == [preset("paper")]
