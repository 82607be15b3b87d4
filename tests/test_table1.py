"""benchmarks/table1.py: runs of both presets merge into one paired table."""

import csv
import dataclasses
import sys
from pathlib import Path

import pytest
from benchmark_module import load_benchmark

from twin.bench.bench import PickRow, as_dict


def row(method, pick, outcome, preset="metric"):
    return PickRow(seed=1, pile="c", method=method, verify=False, trial=0, pick=pick,
                   outcome=outcome, n_lifted=1, plan_ms=1.0, motion_ms=1.0, cycle_wall_s=1.0,
                   reason="", protocol="repour", preset=preset)


def write(folder: Path, rows):
    folder.mkdir()
    with (folder / "picks.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(as_dict(rows[0])))
        w.writeheader()
        w.writerows(as_dict(r) for r in rows)
    return folder


def test_presets_are_labelled_and_paired_against_one_graspability(tmp_path, capsys):
    t1 = load_benchmark("table1")
    metric = write(tmp_path / "m", [row("graspability", 0, "multi_pick"),
                                    row("graspability", 1, "success"),
                                    row("topology", 0, "success"), row("topology", 1, "success")])
    paper = write(tmp_path / "p", [row("topology", 0, "multi_pick", "paper"),
                                   row("topology", 1, "success", "paper")])
    rows = t1.merge([t1.read_rows(metric / "picks.csv"), t1.read_rows(paper / "picks.csv")])
    assert sorted({r.method for r in rows}) == ["graspability", "topology (metric)",
                                                "topology (paper)"]
    assert rows[0] == dataclasses.replace(row("graspability", 0, "multi_pick"))
    sys.argv = ["table1", f"clean={metric}", f"clean={paper}"]
    assert t1.main() == 0
    out = capsys.readouterr().out
    assert "- topology (metric): +1 / -0 of 2" in out and "- topology (paper): +0 / -0 of 2" in out


def test_disagreeing_graspability_picks_stop_the_merge():
    t1 = load_benchmark("table1")
    with pytest.raises(ValueError, match="disagree"):
        t1.merge([[row("graspability", 0, "success")], [row("graspability", 0, "multi_pick")]])
