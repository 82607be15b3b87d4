"""``twin plan``: panels and plan.json on a temporary folder of depth files."""

import argparse
import json

import cv2
import numpy as np

from planner import io
from planner.grasp import synthetic as syn
from planner.types import DepthFrame
from twin.cli import panels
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
        assert img is not None and img.shape[0] == panels.PANEL_PX and img.shape[2] == 3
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


def _pile_files(folder, shape=(290, 310)):
    pile = syn.random_pile(6, np.random.default_rng(4), (250.0, 240.0), spread=0.3, ring_wire=7.0)
    heights = syn.render_heights(pile, shape, PX_PER_MM)
    depth = (1.0 - heights).astype(np.float32)
    folder.mkdir()
    io.save_depth_npy(folder / "pile.npy", DepthFrame(depth=depth,
                                                      intrinsics=syn.twin_intrinsics(*shape[::-1])))
    io.save_depth_png8(folder / "grey.png", depth, height_range_mm=60.0)
    return depth


def test_maps_have_the_input_shape_and_are_finite(tmp_path):
    depth = _pile_files(tmp_path / "in")
    for name in ("metric", "paper"):
        out = tmp_path / name
        args = parse(["plan", str(tmp_path / "in"), "--out", str(out), "--maps", "--preset", name,
                      "--height-range-mm", "60"])
        assert args.run(args) == 0
        entries = json.loads((out / "plan.json").read_text())
        for stem in ("grey", "pile"):
            e, g = np.load(out / f"{stem}_E.npy"), np.load(out / f"{stem}_G.npy")
            for m in (e, g):
                assert m.dtype == np.float32 and m.shape == depth.shape
                assert np.isfinite(m).all() and m.min() >= 0.0 and m.max() <= 1.0
            assert e.max() > 0.5 and g.max() > 0.5  # a tangled pile, graspable parts
        entry = next(x for x in entries if x["image"].endswith("pile.npy"))
        assert entry["maps"] == {"E": "pile_E.npy", "G": "pile_G.npy"}
        # the best grasp lies where G is high on the input grid
        best = entry["grasps"][0]
        g = np.load(out / "pile_G.npy")
        assert g[round(best["v"]), round(best["u"])] > 0.3


def test_maps_of_a_graspability_plan_have_g_only(tmp_path):
    _pile_files(tmp_path / "in")
    out = tmp_path / "o"
    args = parse(["plan", str(tmp_path / "in" / "pile.npy"), "--out", str(out), "--maps",
                  "--method", "graspability"])
    assert args.run(args) == 0
    assert (out / "pile_G.npy").is_file() and not (out / "pile_E.npy").exists()


def test_rgba_grey_plans_like_its_one_channel_copy(tmp_path):
    src = tmp_path / "in"
    _pile_files(src)
    grey = cv2.imread(str(src / "grey.png"), cv2.IMREAD_UNCHANGED)
    assert grey.ndim == 2
    alpha = np.full_like(grey, 200)
    alpha[:10] = 0  # alpha carries nothing for depth
    cv2.imwrite(str(src / "rgba.png"), np.dstack([grey, grey, grey, alpha]))
    cv2.imwrite(str(src / "rgb.png"), np.dstack([grey, grey, grey]))
    assert cv2.imread(str(src / "rgba.png"), cv2.IMREAD_UNCHANGED).shape[2] == 4
    out = tmp_path / "o"
    args = parse(["plan", str(src / "grey.png"), str(src / "rgba.png"), str(src / "rgb.png"),
                  "--out", str(out), "--maps", "--height-range-mm", "60", "--preset", "paper"])
    assert args.run(args) == 0
    entries = json.loads((out / "plan.json").read_text())
    ref = entries[0]
    assert ref["grasps"]
    for e in entries[1:]:
        assert e["grasps"] == ref["grasps"] and e["n_segments"] == ref["n_segments"]
        assert e["writhe"] == ref["writhe"]
    for stem in ("rgba", "rgb"):
        assert np.array_equal(np.load(out / f"{stem}_E.npy"), np.load(out / "grey_E.npy"))


def test_true_colour_image_is_refused_with_the_existing_message(tmp_path, caplog):
    src = tmp_path / "in"
    _pile_files(src)
    grey = cv2.imread(str(src / "grey.png"), cv2.IMREAD_UNCHANGED)
    colour = np.dstack([grey, grey, grey, np.full_like(grey, 255)])
    colour[100:110, 100:110, 2] = 17  # a red patch: a real colour image
    cv2.imwrite(str(src / "colour.png"), colour)
    out = tmp_path / "o"
    args = parse(["plan", str(src / "colour.png"), str(src / "pile.npy"), "--out", str(out)])
    with caplog.at_level("ERROR"):
        assert args.run(args) == 1
    entries = json.loads((out / "plan.json").read_text())
    assert entries[0]["reason"] == "invalid_input"
    assert "is a colour image, not a grey depth image" in entries[0]["error"]
    assert "is a colour image, not a grey depth image" in caplog.text
    assert entries[1]["grasps"]  # the other file still planned


def test_panel_notes_the_segment_cap_and_has_colour_bars(tmp_path):
    import dataclasses

    from planner.grasp.plan import plan
    from planner.presets import preset

    _pile_files(tmp_path / "in")
    frame = io.load_depth(tmp_path / "in" / "pile.npy").frame
    base = preset("metric")
    capped = dataclasses.replace(base, segments=dataclasses.replace(base.segments,
                                                                    max_segments=10))
    results = {"free": (plan(frame, "topology", base), base),
               "capped": (plan(frame, "topology", capped), capped)}
    assert results["capped"][0].segment_flood and results["capped"][0].n_segments == 10
    assert results["capped"][0].n_segments_found == results["free"][0].n_segments
    red = {}
    for key, (result, cfg) in results.items():
        img = panels.panel(result, cfg)
        assert img.shape[0] == panels.PANEL_PX
        strip = img[panels.IMAGE_PX - 30:panels.IMAGE_PX, :200]  # bottom of the depth panel
        red[key] = int(np.count_nonzero((strip[..., 2] > 200) & (strip[..., 0] < 100)))
        footer = img[panels.IMAGE_PX:]
        assert footer.std() > 10  # colour bars and labels, not an empty strip
    assert red["capped"] > 50 and red["free"] < red["capped"] / 5
