"""Learned ranker end to end in the twin: dataset -> training -> ranking, oracle labels, seeds."""

import argparse
import dataclasses
import json

import numpy as np
import pytest

from planner.grasp.learned import CnnRanker
from planner.grasp.plan import plan
from twin.cell.cycle import PickCycle
from twin.cell.cycle_config import CycleConfig
from twin.cell.poses import drop_pose, observe_pose, observe_pose_full
from twin.cell.run import move_to
from twin.cell.twin_wiring import OracleJudge
from twin.cli import dataset as dataset_cli
from twin.cli import train as train_cli
from twin.learn.dataset import DatasetConfig, generate, load_dataset, pick_sample
from twin.sim.collision import CellCollisionChecker
from twin.sim.driver import SimDriver
from twin.sim.fixtures import interlocked_c_pair
from twin.sim.pile import PileConfig, new_pile, settle
from twin.sim.world import BIN_FLOOR_Z, TwinWorld

pytestmark = pytest.mark.slow
TINY = ["--piles", "2", "--picks", "2", "--count", "4", "--seed", "10000",
        "--top-n", "2"]  # c pile, s pile; 2 states each, every candidate tried


def _cli(*argv):
    parser = argparse.ArgumentParser(prog="twin")
    sub = parser.add_subparsers(required=True)
    dataset_cli.add_parser(sub)
    train_cli.add_parser(sub)
    args = parser.parse_args([str(a) for a in argv])
    assert args.run(args) == 0


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "tiny"
    _cli("dataset", *TINY, "--out", out)
    return out


def test_dataset_writes_labelled_shards_and_a_manifest(tiny_data):
    manifest = json.loads((tiny_data / "manifest.json").read_text())
    assert manifest["schema_version"] == 3 and manifest["seeds"] == [10000, 10001]
    assert [p["kind"] for p in manifest["piles"]] == ["c", "s"]
    assert manifest["patch"]["size_px"] == 64 and manifest["pitch"] == 0.0015
    counts = manifest["counts"]
    assert counts["positive"] == counts["outcomes"]["success"]
    _, a = load_dataset(tiny_data)
    n = counts["samples"]
    assert a["patch"].shape == (n, 64, 64) and a["patch"].dtype == np.float16
    assert np.array_equal(a["label"] == 1, a["outcome"] == "success")
    assert np.array_equal(a["label"] == 1, a["n_lifted"] == 1)
    assert np.all((a["rank"] >= -1) & (a["rank"] < 2))
    assert np.all((a["graspability"] > 0) & (a["graspability"] <= 1))
    # heights are relative to the fingertips, which sit above the floor (negative values)
    assert np.all(a["patch"].min(axis=(1, 2)) < 0)
    # per state: at most one real pick, at most one topology-best grasp, distinct ranks
    for seed in manifest["seeds"]:
        for k in range(2):
            here = (a["pile_seed"] == seed) & (a["state"] == k)
            assert (a["probe"][here] == 0).sum() <= 1
            assert a["topology_top"][here].sum() <= 1
            assert len(set(a["rank"][here].tolist())) == here.sum()
    # 2 piles x 2 states x (2 candidates + topology's best unless it is one of them)
    tries = n + sum(counts["skipped"].values())
    assert 8 <= tries <= 12 and (a["probe"] == 0).sum() >= 2 and (a["probe"] == 1).sum() >= 4
    e = a["entanglement"]
    assert np.all(np.isnan(e) | ((e >= 0) & (e <= 1)))


def test_a_probe_is_undone_exactly_by_the_snapshot():
    world, _ = new_pile(PileConfig(kind="s", count=4, seed=10003))
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = PickCycle(driver, OracleJudge(world), CycleConfig(method="graspability"),
                          observe_pose("larm"), drop_pose("larm"))
        result = plan(driver.capture(), "graspability")
        state = world.snapshot()
        q0, t0 = world.data.qpos.copy(), world.data.time
        r = cycle.pick_from(result, probe=True)
        assert r.outcome in ("success", "multi_pick", "empty_grasp"), r
        assert world.data.time > t0 + 1.0  # the arm really went down and up
        world.restore(state)
        assert world.data.time == t0 and np.array_equal(world.data.qpos, q0)
        again = cycle.pick_from(result, probe=True)  # the same try, step for step
    assert (again.outcome, again.n_lifted, again.sim_s) == (r.outcome, r.n_lifted, r.sim_s)


def test_same_seed_same_bytes_with_any_workers_and_a_rerun_resumes(tiny_data, tmp_path):
    _cli("dataset", *TINY, "--out", tmp_path, "--workers", "2")  # the fixture ran serially
    for name in ("pile_010000.npz", "pile_010001.npz", "manifest.json"):
        assert (tmp_path / name).read_bytes() == (tiny_data / name).read_bytes(), name
    fresh = []
    cfg = DatasetConfig(piles=2, picks=2, count=4, seed=10000, top_n=2)
    generate(cfg, tmp_path, on_pile=lambda i, a, new: fresh.append(new))
    assert fresh == [False, False]  # nothing regenerated


def test_training_is_deterministic_and_the_trained_model_ranks(tiny_data, tmp_path):
    torch = pytest.importorskip("torch")
    for name, seed in (("a.pt", 1), ("b.pt", 1), ("c.pt", 2)):
        _cli("train", "--data", tiny_data, "--out", tmp_path / name, "--epochs", "3",
             "--seed", seed)
    a, b, c = (torch.load(str(tmp_path / n), weights_only=True) for n in ("a.pt", "b.pt", "c.pt"))
    assert a["state_dict"].keys() == b["state_dict"].keys()
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
    assert not all(torch.equal(a["state_dict"][k], c["state_dict"][k]) for k in a["state_dict"])
    assert a["meta"]["val_piles"] == [10001] and a["meta"]["train_piles"] == [10000]

    ranker = CnnRanker.load(tmp_path / "a.pt")
    world, _ = new_pile(PileConfig(kind="mixed", count=6, seed=10002))
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        frame = driver.capture()
    result = plan(frame, "graspability")
    prob = ranker.predict(result)
    assert prob.shape == (len(result.grasps),) and len(result.grasps) >= 2
    assert np.all((prob >= 0) & (prob <= 1))
    ranked = ranker.rank(frame, result)
    order = np.argsort(-prob, kind="stable")
    assert [g.world_T_grasp.tolist() for g in ranked.grasps] == [
        result.grasps[i].world_T_grasp.tolist() for i in order]
    assert np.allclose([g.score for g in ranked.grasps], prob[order])


def test_an_interlocked_pair_is_labelled_not_single():
    world = TwinWorld(["c", "c"])
    interlocked_c_pair(world)
    settle(world, 1.5)
    with SimDriver(world) as driver:
        move_to(driver, observe_pose_full())
        cycle = PickCycle(driver, OracleJudge(world), CycleConfig(method="graspability"),
                          observe_pose("larm"), drop_pose("larm"),
                          motion_check=CellCollisionChecker(world).check)
        frame = driver.capture()
        result = plan(frame, "graspability")
        assert result.grasps
        # grasp ring 0's strip on the side away from ring 1 (as in test_cycle.py), radially
        a_centre = world.part_positions()[0] + world.cell.part_shapes[0].data_origin
        target = np.array([a_centre[0] - 0.040, a_centre[1], BIN_FLOOR_Z + 0.003])
        cam = np.linalg.inv(frame.world_T_cam) @ np.r_[target, 1.0]
        k = frame.intrinsics
        u, v = k.fx * cam[0] / cam[2] + k.cx, k.fy * cam[1] / cam[2] + k.cy
        from planner.motion.ik import top_down_grasp_pose

        pose = top_down_grasp_pose(target, 0.0)
        grasp = dataclasses.replace(result.grasps[0], u=float(u), v=float(v), angle=0.0,
                                    cam_T_grasp=np.linalg.inv(frame.world_T_cam) @ pose,
                                    world_T_grasp=pose, height=0.003)
        sample, r = pick_sample(cycle, dataclasses.replace(result, grasps=[grasp]), 0,
                                DatasetConfig(piles=1).patch)
    assert r.outcome == "multi_pick" and r.n_lifted == 2, r
    assert sample is not None and sample.label == 0 and sample.n_lifted == 2


def test_verdicts_sit_beside_the_same_oracle_labels(tiny_data, tmp_path):
    """--verdict lays each try on the staging spot from the same snapshot: the labels and the
    pile's course do not change, and every labelled try gets the camera's verdict."""
    out = tmp_path / "verdict"
    _cli("dataset", *TINY, "--verdict", "--out", out)
    _, plain = load_dataset(tiny_data)
    _, checked = load_dataset(out)
    for k in ("label", "rank", "state", "graspability"):
        assert np.array_equal(plain[k], checked[k]), k
    assert set(checked["verdict"].tolist()) <= {"one", "several", "none", ""}
    assert (checked["verdict"] != "").mean() > 0.5  # most lay-downs are reachable
    table = json.loads((out / "manifest.json").read_text())["verdict_vs_oracle"]
    assert sum(sum(r.values()) for r in table.values()) == (checked["verdict"] != "").sum()
    assert set(plain["verdict"].tolist()) == {""}


def test_the_learned_ranker_trains_deterministically(tiny_data, tmp_path):
    from planner.grasp.ranker_model import MlpRanker
    from twin.learn.context import twin_context
    from twin.learn.mlp import FitConfig
    from twin.learn.ranker import train_ranker

    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    meta = train_ranker([tiny_data], a, FitConfig(epochs=5, seed=3))
    train_ranker([tiny_data], b, FitConfig(epochs=5, seed=3))
    assert a.read_bytes() == b.read_bytes()
    assert meta["training"]["data"][0]["seeds"] == [10000, 10001]
    assert set(meta["trained_on"]["parts"]) == {"c_shape", "s_shape"}
    MlpRanker.load(a, twin_context("metric", "mixed"))
