"""Same install, same result: two runs of one seed give the same cycles, verified or not.

Only wall-clock figures may differ between the runs. Physics, planning, the camera check and the
recovery are deterministic for a seed on one install (the lock fixes the install).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from twin.cli.main import main

pytestmark = [pytest.mark.slow, pytest.mark.render]

# what a cycle's record says, without its wall-clock timings
CYCLE_FIELDS = ("cycle", "outcome", "reason", "n_lifted", "grasp_rank", "tries", "verdict",
                "delivered", "sim_s")
PICK_FIELDS = ("seed", "pile", "method", "trial", "pick", "outcome", "n_lifted", "reason",
               "protocol", "tries", "verdict", "delivered", "robot_s", "preset")


def _pick_run(logs: Path, verify: bool) -> tuple[list[dict[str, object]], str, int]:
    rc = main(["pick", "--cycles", "4", "--seed", "3", "--logs", str(logs),
               "--verify" if verify else "--no-verify"])
    summary = json.loads(next(logs.rglob("summary.json")).read_text())
    cycles = [{k: c[k] for k in CYCLE_FIELDS} for c in summary["cycles"]]
    return cycles, summary["stop_reason"], rc


@pytest.mark.parametrize("verify", [True, False], ids=["verified", "unverified"])
def test_two_pick_runs_of_one_seed_give_identical_cycles(tmp_path, verify):
    first = _pick_run(tmp_path / "a", verify)
    second = _pick_run(tmp_path / "b", verify)
    assert first[0], "the run recorded no cycle"
    assert first == second


def _bench_rows(out: Path) -> list[dict[str, str]]:
    assert main(["bench", "--piles", "c", "mixed", "--trials", "1", "--picks", "2", "--count",
                 "6", "--protocol", "repour", "--methods", "graspability", "--verify",
                 "--seed", "3", "--out", str(out)]) == 0
    with (out / "picks.csv").open() as f:
        return [{k: r[k] for k in PICK_FIELDS} for r in csv.DictReader(f)]


def test_two_verified_bench_runs_give_identical_rows(tmp_path):
    first = _bench_rows(tmp_path / "a")
    second = _bench_rows(tmp_path / "b")
    assert len(first) == 8  # 2 piles x 2 picks x (check off, check on)
    assert first == second
