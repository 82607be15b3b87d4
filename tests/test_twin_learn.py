"""``twin learn``: fine-tuning from camera verdicts of verified runs, never the oracle.

``tests/data/verified_run`` is the summary and the attempt records of a real verified twin run
(``twin pick --parts mixed --count 10 --cycles 3 --method learned --verify --seed 5``), as the
recording layer wrote them.
"""

import json
import shutil
from pathlib import Path

import pytest

from planner.grasp.ranker_model import SHIPPED_MODEL, MlpRanker, read_model
from twin.cli.main import main
from twin.learn.context import twin_context

FIXTURE = Path(__file__).resolve().parent / "data" / "verified_run"


def _records(folder):
    return [json.loads(ln) for ln in (folder / "attempts.jsonl").read_text().splitlines()]


def _copy(tmp_path, name="run", edit=None):
    run = tmp_path / name
    shutil.copytree(FIXTURE, run)
    if edit is not None:
        recs = [edit(r) for r in _records(run)]
        (run / "attempts.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return run


def test_learn_writes_a_new_versioned_model(tmp_path, capsys):
    out = tmp_path / "v1.npz"
    assert main(["learn", "--from", str(FIXTURE), "--out", str(out)]) == 0
    _, meta = read_model(out)
    recs = _records(FIXTURE)
    ft = meta["fine_tune"]
    assert ft["attempts"] == len(recs)
    assert ft["positive"] == sum(r["verdict"] == "one" for r in recs)
    assert meta["generation"] == 1 and meta["parent"]["file"] == SHIPPED_MODEL.name
    assert "camera verdict" in ft["labels"]
    MlpRanker.load(out, twin_context("metric", "mixed"))  # usable where the shipped one is
    assert f"wrote {out}" in capsys.readouterr().out
    # a second generation names the first as its parent
    out2 = tmp_path / "v2.npz"
    assert main(["learn", "--from", str(FIXTURE), "--base", str(out), "--out", str(out2)]) == 0
    assert read_model(out2)[1]["generation"] == 2


def test_labels_come_from_the_camera_verdict_only(tmp_path):
    def oracle_changed(r):
        return {**r, "judge_n_lifted": 7}

    def verdict_flipped(r):
        return {**r, "verdict": "one" if r["verdict"] != "one" else "several"}

    outs = []
    for name, edit in (("same", None), ("oracle", oracle_changed), ("flip", verdict_flipped)):
        run = _copy(tmp_path, name, edit)
        outs.append(tmp_path / f"{name}.npz")
        assert main(["learn", "--from", str(run), "--out", str(outs[-1])]) == 0
    w = [read_model(p)[0] for p in outs]
    same = all((a == b).all() for la, lb in zip(w[0].layers, w[1].layers, strict=True)
               for a, b in zip(la, lb, strict=True))
    assert same  # the oracle's count changed nothing
    assert not all((a == b).all() for la, lb in zip(w[0].layers, w[2].layers, strict=True)
                   for a, b in zip(la, lb, strict=True))


def test_never_overwrites_the_shipped_model(tmp_path, caplog):
    before = SHIPPED_MODEL.read_bytes()
    assert main(["learn", "--from", str(FIXTURE), "--out", str(SHIPPED_MODEL)]) == 2
    assert SHIPPED_MODEL.read_bytes() == before
    assert "shipped model" in caplog.text
    existing = tmp_path / "x.npz"
    existing.write_bytes(b"keep")
    assert main(["learn", "--from", str(FIXTURE), "--out", str(existing)]) == 2
    assert existing.read_bytes() == b"keep"


@pytest.mark.parametrize("setup", ["empty", "unverified", "no_attempts"])
def test_folder_without_verified_cycles_exits_2(tmp_path, caplog, setup):
    run = tmp_path / "logs" / "run"
    run.mkdir(parents=True)
    if setup != "empty":
        summary = json.loads((FIXTURE / "summary.json").read_text())
        summary["verify"] = setup != "unverified"
        (run / "summary.json").write_text(json.dumps(summary))
    if setup == "unverified":
        shutil.copy(FIXTURE / "attempts.jsonl", run)
    out = tmp_path / "m.npz"
    assert main(["learn", "--from", str(tmp_path / "logs"), "--out", str(out)]) == 2
    assert "no verified cycles" in caplog.text
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.render
def test_learn_from_a_fresh_verified_twin_run(tmp_path):
    logs = tmp_path / "logs"
    assert main(["pick", "--parts", "c", "--count", "6", "--cycles", "1", "--method", "learned",
                 "--verify", "--seed", "3", "--logs", str(logs)]) in (0, 1)
    (run,) = logs.iterdir()
    recs = _records(run)
    assert recs and all(r["verdict"] in ("one", "several", "none") for r in recs)
    out = tmp_path / "tuned.npz"
    assert main(["learn", "--from", str(logs), "--out", str(out)]) == 0
    assert read_model(out)[1]["fine_tune"]["attempts"] == len(recs)
