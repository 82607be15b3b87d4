"""``benchmarks/both_arms.py --compare``: two written reports paired pile by pile."""

import pytest
from benchmark_module import load_benchmark

HEAD = ("| seed | mode | cycles | singles | robot s | s per single | stops | lost | alone | "
        "stopped |")


def _report(path, rows):
    lines = [HEAD, "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {seed} | both | 12 | {n} | {robot:.1f} | {robot / n:.1f} | 0 | 0 | 1 | x |"
              if n else f"| {seed} | both | 12 | 0 | {robot:.1f} | - | 0 | 0 | 1 | x |"
              for seed, n, robot in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_two_reports_pair_by_pile_and_skip_piles_without_a_single(tmp_path):
    mod = load_benchmark("both_arms")
    after = _report(tmp_path / "after.md", [(1, 10, 150.0), (2, 10, 160.0), (3, 0, 90.0),
                                            (4, 10, 100.0)])
    before = _report(tmp_path / "before.md", [(1, 10, 170.0), (2, 10, 150.0), (3, 9, 90.0),
                                              (5, 10, 100.0)])
    assert mod.per_single_by_pile(after)[(3, "both")] is None
    line = mod.compare(after, before)
    assert "faster on 1, slower on 1 of 2 piles" in line and "p = 1.000" in line
    assert mod.compare(after, _report(tmp_path / "other.md", [(9, 10, 1.0)])) == \
        "no pile in common"


def test_a_warm_up_needs_carried_masses_and_a_seed_of_its_own(monkeypatch, capsys):
    mod = load_benchmark("both_arms")
    for argv in (["--seeds", "1:3", "--warm-up", "0"],
                 ["--seeds", "1:3", "--carry-masses", "--warm-up", "2"]):
        monkeypatch.setattr("sys.argv", ["both_arms.py", *argv])
        with pytest.raises(SystemExit) as e:
            mod.main()
        assert e.value.code == 2
        assert "--warm-up needs --carry-masses and a seed outside --seeds" in \
            capsys.readouterr().err
