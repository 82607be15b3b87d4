"""``twin plan`` on bad input (issue 14, "Bad input"): one clear error line each, a non-zero
exit, bad files skipped and reported while plan.json is written for the rest."""

import argparse
import json

import numpy as np
import pytest

from planner import io
from planner.grasp import synthetic as syn
from planner.types import DepthFrame
from twin.cli import plan as plan_cli

PX_PER_MM = 1.134


def parse(argv):
    parser = argparse.ArgumentParser(prog="twin")
    plan_cli.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def pile_depth(n: int = 5, seed: int = 0) -> np.ndarray:
    pile = syn.random_pile(n, np.random.default_rng(seed), (250.0, 250.0), spread=0.3)
    return (1.0 - syn.render_heights(pile, (290, 290), PX_PER_MM)).astype(np.float32)


def good_file(path) -> None:
    intr = syn.twin_intrinsics(290, 290)
    io.save_depth_npy(path, DepthFrame(depth=pile_depth(), intrinsics=intr))


def run(argv, caplog):
    args = parse(["plan", *map(str, argv)])
    with caplog.at_level("WARNING"):
        return plan_cli.run(args)


@pytest.mark.parametrize(("content", "message"), [
    (b"", "not a .npy array file (an empty file)"),
    (b"hello, not an array\n", "not a .npy array file (no NumPy header)")])
def test_broken_npy_in_a_folder_is_skipped_and_reported(tmp_path, caplog, content, message):
    src = tmp_path / "in"
    src.mkdir()
    good_file(src / "a.npy")
    (src / "b.npy").write_bytes(content)
    out = tmp_path / "out"
    assert run([src, "--out", out], caplog) == 1
    errors = [r for r in caplog.records if r.levelname == "ERROR"]
    assert len(errors) == 1 and message in errors[0].getMessage()
    assert "\n" not in errors[0].getMessage() and "Traceback" not in caplog.text
    entries = json.loads((out / "plan.json").read_text())
    assert entries[0]["grasps"] and entries[1]["reason"] == "invalid_input"
    assert message in entries[1]["error"]


def test_pickled_npy_is_refused_in_one_line(tmp_path, caplog):
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    assert run([tmp_path / "obj.npy", "--out", tmp_path / "o"], caplog) == 1
    assert "holds Python objects, not a depth array" in caplog.text
    assert "allow_pickle" not in caplog.text


@pytest.mark.parametrize("scale", ["1e-9", "1e9", "0.001", "1000"])
def test_extreme_px_per_mm_is_refused_not_a_memory_error(tmp_path, caplog, scale):
    np.save(tmp_path / "p.npy", pile_depth())
    assert run([tmp_path / "p.npy", "--px-per-mm", scale, "--out", tmp_path / "o"], caplog) == 1
    assert "px/mm at the floor is out of range" in caplog.text
    entries = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert entries[0]["reason"] == "invalid_input"


def test_px_per_mm_ignored_with_a_sidecar_is_announced(tmp_path, caplog):
    good_file(tmp_path / "a.npy")
    assert run([tmp_path / "a.npy", "--px-per-mm", "2", "--out", tmp_path / "o"], caplog) == 0
    assert "--px-per-mm 2 ignored: the sidecar gives intrinsics" in caplog.text


def test_same_names_from_different_folders_keep_their_panels(tmp_path, caplog):
    for d in ("left", "right"):
        (tmp_path / d).mkdir()
        good_file(tmp_path / d / "pile.npy")
    out = tmp_path / "o"
    assert run([tmp_path / "left", tmp_path / "right", "--out", out], caplog) == 0
    panels = [e["panel"] for e in json.loads((out / "plan.json").read_text())]
    assert panels == ["pile_plan.png", "right_pile_plan.png"]
    assert all((out / p).is_file() for p in panels)


def test_out_under_a_file_is_one_error_and_exit_2(tmp_path, caplog):
    good_file(tmp_path / "a.npy")
    (tmp_path / "f").write_text("x")
    assert run([tmp_path / "a.npy", "--out", tmp_path / "f" / "sub"], caplog) == 2
    assert "cannot use --out" in caplog.text and "Not a directory" in caplog.text


def test_bin_empty_without_a_roi_is_not_trusted(tmp_path, caplog):
    """A pile whose floor estimate falls outside the bin (full frame, no sidecar): the planner
    may say bin_empty; without a ROI that is an error, not a result."""
    depth = np.full((200, 200), 0.9, np.float32)  # what the planner reads as an empty bin
    np.save(tmp_path / "noroi.npy", depth)
    assert run([tmp_path / "noroi.npy", "--out", tmp_path / "o"], caplog) == 1
    assert "'bin empty' on a frame without a bin ROI" in caplog.text
    entry = json.loads((tmp_path / "o" / "plan.json").read_text())[0]
    assert entry["reason"] == "bin_empty_unverified" and "error" in entry
    io.write_sidecar(tmp_path / "noroi.npy", DepthFrame(depth=depth, roi=(10, 10, 190, 190)))
    caplog.clear()
    assert run([tmp_path / "noroi.npy", "--out", tmp_path / "o2"], caplog) == 0  # a known ROI


@pytest.mark.parametrize("fill", [np.nan, 0.0, np.inf])
def test_all_invalid_frame_exits_non_zero(tmp_path, caplog, fill):
    np.save(tmp_path / "bad.npy", np.full((120, 120), fill, np.float32))
    assert run([tmp_path / "bad.npy", "--out", tmp_path / "o"], caplog) == 1
    assert "no valid depth pixel" in caplog.text
    entry = json.loads((tmp_path / "o" / "plan.json").read_text())[0]
    assert entry["reason"] == "invalid_frame" and "error" in entry
    assert not (tmp_path / "o" / "plan.json.tmp").exists()
