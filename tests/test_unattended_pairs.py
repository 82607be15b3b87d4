"""benchmarks/unattended.py --pair A:B: which side each count belongs to (a reading the wrong
way round once reversed a release note's conclusion)."""

from benchmark_module import load_benchmark

from twin.bench.bench import PickRow


def _row(pick: int, outcome: str, delivered: int) -> PickRow:
    return PickRow(seed=7000, pile="mixed", method="topology-rerank", verify=True, trial=0,
                   pick=pick, outcome=outcome, n_lifted=delivered, plan_ms=1.0, motion_ms=1.0,
                   cycle_wall_s=1.0, reason="", protocol="repour", delivered=delivered,
                   robot_s=10.0)


def test_paired_counts_the_picks_where_the_first_condition_was_better_first():
    mod = load_benchmark("unattended")
    before = [_row(0, "success", 1), _row(1, "success", 1), _row(2, "fault", 0),
              _row(3, "success", 1)]
    after = [_row(0, "success", 1), _row(1, "fault", 0), _row(2, "fault", 0)]
    assert mod.paired(before, after) == (1, 0, 3)  # before better in pick 1; pick 3 unpaired
    assert mod.paired(after, before) == (0, 1, 3)


def test_the_pair_line_says_in_words_which_condition_was_better(tmp_path, capsys):
    import csv

    from twin.bench.bench import as_dict

    mod = load_benchmark("unattended")
    runs = {"before": [_row(0, "success", 1), _row(1, "success", 1)],
            "after": [_row(0, "success", 1), _row(1, "fault", 0)]}
    args = []
    for name, rows in runs.items():
        (tmp_path / name).mkdir()
        with (tmp_path / name / "picks.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(as_dict(rows[0])))
            w.writeheader()
            w.writerows(as_dict(r) for r in rows)
        args.append(f"{name}={tmp_path / name}")
    assert mod.main([*args, "--pair", "before:after"]) == 0
    out = capsys.readouterr().out
    assert "before better in 1, after better in 0 of 2 paired picks" in out
