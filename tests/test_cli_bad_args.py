"""Bad arguments of twin tangle and --workers (issue 14, "Bad input")."""

import argparse
import logging
import os

import pytest

from twin.cli.common import cap_workers, positive_int, seed_range
from twin.cli.main import build_parser
from twin.sim.tangle import measure_tangle


@pytest.mark.parametrize("text", ["0", "5:5", "5:2", "-3:2", "-1", "x", "1:2:3"])
def test_empty_reversed_or_negative_seed_ranges_are_refused(text):
    with pytest.raises(argparse.ArgumentTypeError):
        seed_range(text)


def test_seed_ranges_that_select_seeds_are_kept():
    assert seed_range("3") == range(3) and seed_range("2:5") == range(2, 5)


@pytest.mark.parametrize("args", [["--top", "0"], ["--top", "-1"], ["--seeds", "5:2"],
                                  ["--seeds", "4:4"], ["--seeds", "0"]])
def test_tangle_refuses_bad_seeds_and_top(args, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["tangle", *args])
    assert e.value.code == 2
    assert "error: argument" in capsys.readouterr().err


def test_measure_tangle_refuses_nothing_to_measure():
    with pytest.raises(ValueError, match="top_k"):
        measure_tangle("c", [0], top_k=-1)  # was: lifts 9 of 10 parts ([: -1])
    with pytest.raises(ValueError, match="seed"):
        measure_tangle("c", range(5, 2))


def test_positive_int():
    assert positive_int("2") == 2
    for bad in ("0", "-1", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError):
            positive_int(bad)


def test_workers_are_capped_at_the_cpu_count_with_a_warning(caplog):
    cpus = len(os.sched_getaffinity(0))
    with caplog.at_level(logging.WARNING, logger="twin.cli.common"):
        assert cap_workers(64 + cpus) == cpus
    assert f"--workers {64 + cpus} is more than the {cpus} CPU(s)" in caplog.text
    caplog.clear()
    assert cap_workers(1) == 1 and not caplog.text


@pytest.mark.parametrize("command", [["dataset", "--piles", "1", "--out", "OUT"],
                                     ["bench", "--out", "OUT"]])
def test_dataset_and_bench_cap_workers_before_running(command, tmp_path, monkeypatch):
    import twin.cli.bench as bench
    import twin.cli.dataset as dataset

    seen = {}

    class Stop(Exception):
        pass

    def fake_generate(cfg, out, workers, progress, engine, on_status):
        seen["workers"] = engine.workers
        raise Stop

    def fake_run_sweep(trials, engine, journal, progress, force=False):
        seen["workers"] = engine.workers
        raise Stop

    monkeypatch.setattr(dataset, "generate", fake_generate)
    monkeypatch.setattr(bench, "run_sweep", fake_run_sweep)
    argv = [a.replace("OUT", str(tmp_path)) for a in command] + ["--workers", "999"]
    args = build_parser().parse_args(argv)
    with pytest.raises(Stop):
        args.run(args)
    assert seen["workers"] == len(os.sched_getaffinity(0))
