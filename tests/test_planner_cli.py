"""``twin plan``: panels and plan.json on a temporary folder of depth files."""

import argparse
import json

import cv2
import numpy as np

from planner import io
from planner.grasp import synthetic as syn
from planner.types import DepthFrame
from twin.cli import plan as plan_cli

PX_PER_MM = 1.134


def parse(argv):
    parser = argparse.ArgumentParser(prog="twin")
    plan_cli.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_plan_cli_on_a_folder(tmp_path, capsys, caplog):
    src = tmp_path / "in"
    src.mkdir()
    pile = syn.random_pile(5, np.random.default_rng(0), (250.0, 250.0), spread=0.3)
    heights = syn.render_heights(pile, (290, 290), PX_PER_MM)
    depth = (1.0 - heights).astype(np.float32)
    intr = syn.twin_intrinsics(290, 290)
    io.save_depth_npy(src / "a_pile.npy", DepthFrame(depth=depth, intrinsics=intr))
    io.save_depth_png16(src / "b_pile16.png", depth)
    io.save_depth_png8(src / "c_pile8.png", depth, height_range_mm=60.0)
    # an empty bin is only trusted with a bin ROI (sidecar); without one see
    # test_plan_cli_bad_input.py
    io.save_depth_npy(src / "d_empty.npy", DepthFrame(depth=np.full((200, 200), 0.9, np.float32),
                                                      roi=(10, 10, 190, 190)))
    out = tmp_path / "out"
    args = parse(["plan", str(src), "--out", str(out)])
    with caplog.at_level("WARNING"):
        code = args.run(args)
    assert code == 0
    assert "--px-per-mm" in caplog.text or "px/mm" in caplog.text  # default scale is announced
    assert "height-range-mm" in caplog.text
    entries = json.loads((out / "plan.json").read_text())
    assert [e["image"].split("/")[-1] for e in entries] == [
        "a_pile.npy", "b_pile16.png", "c_pile8.png", "d_empty.npy"]
    for e in entries:
        keys = {"image", "method", "plan_ms", "writhe", "density", "n_segments", "grasps"}
        assert keys <= e.keys()
        assert e["method"] == "topology" and e["plan_ms"] > 0
    for e in entries[:3]:
        assert e["grasps"] and e["n_segments"] > 10
        g = e["grasps"][0]
        assert {"u", "v", "angle_deg", "score"} <= g.keys() and ("width_m" in g or "width_px" in g)
        scores = [x["score"] for x in e["grasps"]]
        assert scores == sorted(scores, reverse=True)
    assert entries[3]["grasps"] == [] and entries[3]["reason"] == "bin_empty"
    for stem in ("a_pile", "b_pile16", "c_pile8", "d_empty"):
        img = cv2.imread(str(out / f"{stem}_plan.png"))
        assert img is not None and img.shape[0] == plan_cli.PANEL_PX and img.shape[2] == 3
    table = capsys.readouterr().out
    assert "a_pile.npy" in table and "bin_empty" in table


def test_plan_cli_graspability_and_bad_file(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    heights = syn.render_heights([syn.c_ring(120, 120, 0.0)], (260, 260), PX_PER_MM)
    np.save(src / "ring.npy", (1.0 - heights).astype(np.float32))
    np.save(src / "mm.npy", (1000.0 - 1000 * heights).astype(np.float32))  # millimetres
    out = tmp_path / "o"
    args = parse(["plan", str(src / "ring.npy"), str(src / "mm.npy"), "--method", "graspability",
                  "--out", str(out), "--px-per-mm", "1.134"])
    assert plan_cli.run(args) == 1  # one file could not be used
    entries = json.loads((out / "plan.json").read_text())
    assert entries[0]["grasps"] and entries[0]["writhe"] is None
    assert entries[1]["grasps"] == [] and entries[1]["reason"] == "invalid_input"
    assert (out / "ring_plan.png").is_file()
