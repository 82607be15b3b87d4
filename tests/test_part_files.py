"""Parts the user brings: part files checked and refused in one line, their identity, the CLI.

The fast tests load and check files only; the slow ones pour a pile, pick once and lift parts
of the shipped shapes in the twin.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from twin.cli.main import EXIT_USAGE, main
from twin.errors import PartFileError, PileConfigError
from twin.sim.part_check import MAX_POINTS, part_extent
from twin.sim.part_set import part_set_identity, part_set_kind, pile_label, pile_parts
from twin.sim.parts import load_shape
from twin.sim.paths import PARTS_DIR
from twin.sim.pile import PileConfig, part_kinds_for

SHIPPED = ("c", "s", "u_hook", "spring")


def part(tmp_path: Path, name: str = "mine", **changes: object) -> Path:
    """A copy of the S hook's file with ``changes`` (a value None drops the key)."""
    data = json.loads((PARTS_DIR / "s_shape.json").read_text())
    data["name"] = name
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def line(n: int, step: float = 10.0) -> list[list[float]]:
    return [[step * i, 0.0, 0.0] for i in range(n)]


@pytest.mark.parametrize("shape", SHIPPED)
def test_shipped_shapes_load_and_fit_the_bin_and_hand(shape):
    part_set_kind([shape])  # raises if a shipped file broke a rule
    s = load_shape(shape)
    assert s.mass > 0 and 0.02 < part_extent(s) < 0.2


def test_a_round_radius_is_the_same_wire_as_a_circle_diameter(tmp_path):
    s = load_shape("s")
    r = load_shape(str(part(tmp_path, section={"type": "round", "radius": 3.5})))
    assert r.section == "circle" and r.diameter == s.diameter
    assert np.array_equal(r.centreline, s.centreline) and r.mass == s.mass


BAD = [  # (changes to the S hook's file, what the one-line reason says)
    ({"centreline_mm": [[0, 0, 0], [40, 40, 0], [40, 0, 0], [0, 40, 0]]}, "self-intersecting"),
    ({"centreline_mm": [[0, 0, 0], [60, 0, 0], [60, 20, 0], [3, 4, 0]]}, "self-intersecting"),
    ({"centreline_mm": [[0, 0, 0], [30, 0, 0]]}, "too short: 2 point"),
    ({"centreline_mm": [[0, 0, 0], [5, 0, 0], [5, 5, 0]]}, "too short: 10.0 mm"),
    ({"centreline_mm": [[0, 0, 0], [30, 0, 0], [30, 0, 0], [30, 30, 0]]}, "coincide"),
    ({"centreline_mm": line(MAX_POINTS + 1, 0.5)}, "at most 200"),
    ({"centreline_mm": [[0, 0], [30, 0], [30, 30]]}, r"list of \[x, y, z\]"),
    ({"centreline_mm": "zigzag"}, r"list of \[x, y, z\]"),
    ({"section": {"type": "round", "radius": 0}}, "section.radius must be > 0, got 0"),
    ({"section": {"type": "circle", "diameter": -7}}, "section.diameter must be > 0"),
    ({"section": {"type": "rect", "width": 2, "height": 0}}, "section.height must be > 0"),
    ({"section": {"type": "rect", "width": 2}}, "missing height"),
    ({"section": {"type": "round", "radius": 3, "diameter": 6}}, "exactly one of"),
    ({"section": {"type": "hexagon", "width": 3}}, "circle, round or rect"),
    ({"section": {"type": "circle", "diameter": "7"}}, "must be a number"),
    ({"density_kg_m3": 0}, "density_kg_m3 must be > 0"),
    ({"rgba": [1, 0, 0]}, "rgba"),
    ({"section": None}, "missing key.s. section"),
    ({"centreline_mm": None, "section": None}, "missing key.s. centreline_mm, section"),
    ({"section": {"type": "circle", "diameter": 30}}, "too big for the hand: a 30 mm wide"),
    ({"centreline_mm": line(31)}, "too big for the bin: 307 mm across, at most 198 mm"),
]  # fmt: skip


@pytest.mark.parametrize("changes,reason", BAD)
def test_a_bad_part_file_is_refused_with_its_reason_in_one_line(tmp_path, changes, reason):
    path = part(tmp_path, **changes)
    with pytest.raises(PartFileError, match=reason) as e:
        part_set_kind([str(path)])
    assert "\n" not in str(e.value) and str(path) in str(e.value)


@pytest.mark.parametrize("text,reason", [
    ("{ not json", "not JSON"),
    ("[1, 2, 3]", "must hold a JSON object"),
    ("", "not JSON"),
])  # fmt: skip
def test_an_unreadable_file_is_refused(tmp_path, text, reason):
    path = tmp_path / "broken.json"
    path.write_text(text)
    with pytest.raises(PartFileError, match=reason):
        load_shape(str(path))


def test_a_missing_file_and_an_unknown_kind_name_what_is_valid(tmp_path):
    with pytest.raises(PartFileError, match="no such file"):
        part_set_kind([str(tmp_path / "nothere.json")])
    with pytest.raises(PartFileError, match="valid kinds: c, c_shape, s, s_shape, spring, u_hook"):
        part_set_kind(["hexnut"])
    with pytest.raises(PartFileError, match="mixed is a pile of c and s"):
        part_set_kind(["mixed", "c"])
    with pytest.raises(PileConfigError, match="valid: c, s, mixed"):
        PileConfig(kind="hexnut")


def test_bends_between_neighbouring_edges_are_not_self_intersections(tmp_path):
    # a 10 mm hairpin of 7 mm wire: its legs are 10 mm apart, its bend is tight but real
    hairpin = [[0, 0, 0], [40, 0, 0], [45, 5, 0], [40, 10, 0], [0, 10, 0]]
    assert load_shape(str(part(tmp_path, centreline_mm=hairpin))).length > 0.08


def test_the_part_set_identity_is_the_files_content_not_their_name_or_order(tmp_path):
    mixed = part_set_identity("mixed")
    assert part_set_identity(part_set_kind(["s", "c"])).sha256 == mixed.sha256
    assert {p.name for p in mixed.parts} == {"c_shape", "s_shape"}
    copy = tmp_path / "elsewhere.json"
    copy.write_bytes((PARTS_DIR / "u_hook.json").read_bytes())
    assert part_set_identity(part_set_kind([str(copy)])).sha256 == part_set_identity(
        "u_hook").sha256
    bent = part(tmp_path, "bent")
    before = part_set_identity(part_set_kind([str(bent)])).sha256
    bent.write_text(bent.read_text().replace("7.0", "6.0"))  # a thinner wire: another part
    assert part_set_identity(part_set_kind([str(bent)])).sha256 != before


def test_shipped_files_given_by_path_get_their_short_kind():
    assert part_set_kind([str(PARTS_DIR / "c_shape.json")]) == "c"
    assert part_set_kind([str(PARTS_DIR / "u_hook.json"), "spring"]) == "u_hook+spring"


def test_a_part_set_alternates_its_parts_as_mixed_does(tmp_path):
    hook = str(part(tmp_path, "hook"))
    kind = part_set_kind([hook, "u_hook"])
    assert pile_parts(kind) == (hook, "u_hook") and pile_label(kind) == "hook+u_hook"
    kinds = part_kinds_for(kind, 10, 4)
    assert kinds.count(hook) == 5 and kinds.count("u_hook") == 5
    assert part_kinds_for("c+s", 10, 4) == part_kinds_for("mixed", 10, 4)
    assert part_kinds_for(hook, 3, 4) == (hook,) * 3


@pytest.mark.parametrize("command", [
    ["pile", "--out", "{tmp}/out"],
    ["tangle", "--seeds", "1"],
    ["pick", "--cycles", "1", "--logs", "{tmp}/logs"],
    ["bench", "--trials", "1", "--picks", "1", "--out", "{tmp}/bench"],
    ["dataset", "--piles", "1", "--out", "{tmp}/data"],
])  # fmt: skip
def test_every_command_refuses_a_bad_part_file_with_exit_2(tmp_path, caplog, command):
    bad = part(tmp_path, "crossed",
               centreline_mm=[[0, 0, 0], [40, 40, 0], [40, 0, 0], [0, 40, 0]])
    argv = [a.format(tmp=tmp_path) for a in command] + ["--parts", str(bad)]
    with caplog.at_level(logging.ERROR, logger="twin"):
        assert main(argv) == EXIT_USAGE
    (msg,) = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert "self-intersecting" in msg and "\n" not in msg
    for out in ("out", "logs", "bench", "data"):  # refused before anything was written
        assert not (tmp_path / out).exists() or not any((tmp_path / out).iterdir())


@pytest.mark.slow
def test_a_pile_and_a_pick_of_a_user_part_file_end_to_end(tmp_path, capsys):
    mine = tmp_path / "my_hook.json"
    mine.write_bytes((PARTS_DIR / "u_hook.json").read_bytes())
    assert main(["pile", "--parts", str(mine), "--count", "4", "--seed", "2", "--width", "320",
                 "--height", "240", "--out", str(tmp_path / "pile")]) == 0
    assert "pile my_hook x4 seed 2: 4 parts in the bin" in capsys.readouterr().out
    assert (tmp_path / "pile" / "pile_my_hook_0002.npy").is_file()
    logs = tmp_path / "logs"
    assert main(["pick", "--parts", str(mine), "--cycles", "1", "--count", "3", "--no-verify",
                 "--method", "graspability", "--logs", str(logs)]) == 0
    (run,) = [p for p in logs.iterdir() if p.is_dir()]
    assert "_sim_my_hook_graspability_" in run.name
    summary = json.loads((run / "summary.json").read_text())
    assert summary["parts"]["kind"] == str(mine.resolve())
    assert summary["parts"]["sha256"] == part_set_identity("u_hook").sha256
    assert summary["parts"]["parts"][0]["name"] == "u_hook"
    assert len(summary["cycles"]) == 1
