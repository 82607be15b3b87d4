"""The cell layout file: the shipped default, its validation and its one-line errors."""

from __future__ import annotations

import copy
import dataclasses
import re
import tomllib
from pathlib import Path

import pytest

from planner.layout import (
    CellLayout,
    CellLayoutError,
    cell_layout_from_dict,
    default_cell_file,
    default_cell_layout,
    load_cell_layout,
)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "config" / "cell.toml"


def _data() -> dict:
    return tomllib.loads(DEFAULT.read_text())


def _toml(data: dict) -> str:
    """A minimal TOML writer for the layout's shape (tables of numbers, number lists and
    lists of inline tables)."""
    lines: list[str] = []

    def value(v) -> str:
        if isinstance(v, list) and v and isinstance(v[0], dict):
            return "[" + ", ".join("{" + ", ".join(f"{k} = {value(x)}" for k, x in d.items())
                                   + "}" for d in v) + "]"
        return repr(v)

    def emit(prefix: str, table: dict) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if scalars:
            lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in table.items():
            if isinstance(v, dict):
                emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", data)
    return "\n".join(lines) + "\n"


def test_default_is_the_twin_cell():
    """The numbers of the twin's cell (cell.xml): the lab's bin and camera, this project's table
    (1.10 m wide), trays and staging spots."""
    cell = default_cell_layout()
    assert default_cell_file() == DEFAULT  # a checkout reads its config/ (no packaged copy)
    assert cell.table.top_z == 0.911
    assert cell.bin.center_xy == (0.53, 0.06)
    assert cell.bin.inner_half == (0.1975, 0.239)
    assert cell.bin.outer_half == (0.2175, 0.259)
    assert cell.bin.floor_z == 0.919 and cell.bin.rim_z == 1.039  # bit for bit, not approx
    assert cell.trays["larm"].center_xy == (0.31, 0.42)
    assert cell.trays["rarm"].center_xy == (0.31, -0.36)
    assert cell.trays["larm"].inner_half == (0.065, 0.08)
    assert cell.trays["larm"].floor_z == 0.919
    assert cell.staging["larm"].place_xy == (0.47, 0.385)
    assert cell.staging["rarm"].watched_center_xy == (0.51, -0.325)
    assert cell.staging["larm"].watched_half == (0.11, 0.055)
    assert cell.observe_tcp == {"larm": (0.30, 0.42, 1.12), "rarm": (0.30, -0.30, 1.12)}
    assert cell.camera_position == (0.53, 0.06, 1.919)
    assert cell.buffer is None


def test_to_dict_round_trips_through_a_file(tmp_path):
    cell = default_cell_layout()
    assert cell.to_dict() == _data()
    path = tmp_path / "cell.toml"
    path.write_text(_toml(cell.to_dict()))
    assert load_cell_layout(path) == cell


def test_the_commented_buffer_example_is_a_valid_layout(tmp_path):
    """Uncommenting the file's [buffer] example gives a valid cell with a buffer bin."""
    text = DEFAULT.read_text()
    example = text[text.index("# [buffer]"):]
    uncommented = re.sub(r"^# ", "", example, flags=re.MULTILINE)
    path = tmp_path / "cell.toml"
    path.write_text(text + "\n" + uncommented)
    cell = load_cell_layout(path)
    assert cell.buffer is not None and cell.buffer.center_xy == (0.77, -0.33)
    assert cell.buffer.floor_z == cell.table.top_z + 0.008
    assert cell.to_dict()["buffer"]["inner_size_xy_m"] == [0.12, 0.10]


def test_the_commented_also_watched_example_is_a_valid_layout(tmp_path):
    """Uncommenting the file's also_watched example gives the left spot a second watched
    rectangle, and the layout writes it back."""
    text = DEFAULT.read_text()
    line = "# also_watched = "
    assert line in text
    path = tmp_path / "cell.toml"
    path.write_text(text.replace(line, line[2:]))
    cell = load_cell_layout(path)
    spot = cell.staging["larm"]
    assert [(r.center, r.half) for r in spot.also_watched] == [((0.45, 0.47), (0.05, 0.03))]
    assert spot.watched_rects[0] == default_cell_layout().staging["larm"].watched
    assert cell.to_dict()["staging"]["larm"]["also_watched"] == [
        {"center_xy_m": [0.45, 0.47], "size_xy_m": [0.1, 0.06]}]
    path.write_text(_toml(cell.to_dict()))
    assert load_cell_layout(path) == cell
    assert not default_cell_layout().staging["larm"].also_watched  # shipped off


def _with(**edits) -> dict:
    """The default file's tables with dotted keys replaced (value None: key removed)."""
    data = copy.deepcopy(_data())
    for dotted, value in edits.items():
        *path, key = dotted.split("__")
        table = data
        for p in path:
            table = table.setdefault(p, {})
        if value is None:
            del table[key]
        else:
            table[key] = value
    return data


@pytest.mark.parametrize(("edits", "message"), [
    ({"bin__inner_size_xy_m": [-0.395, 0.478]}, "bin.inner_size_xy_m[0] must be > 0"),
    ({"bin__wall_height_m": 0.0}, "bin.wall_height_m must be > 0"),
    ({"bin__floor_thickness_m": 0.2}, "bin: floor_thickness_m (0.2) must be below wall_height_m"),
    ({"table__size_xy_m": [0.6, -0.9]}, "table.size_xy_m[1] must be > 0"),
    ({"table__top_z_m": 0.02}, "table.top_z_m (0.02) must be above its thickness"),
    ({"table__top_z_m": float("nan")}, "table.top_z_m must be finite, got nan"),
    ({"bin__center_xy_m": [0.53, float("inf")]}, "bin.center_xy_m[1] must be finite"),
    ({"tray__larm__center_xy_m": [0.45, 0.2]}, "tray.larm overlaps bin"),
    ({"tray__larm__center_xy_m": [0.31, -0.30]}, "tray.rarm overlaps tray.larm"),
    ({"tray__larm__center_xy_m": [0.31, 0.50]}, "tray.larm (outer"),
    ({"bin__center_xy_m": [1.0, 0.06]}, "bin (outer"),
    ({"staging__larm__watched_center_xy_m": [0.51, 0.52],
      "staging__larm__place_xy_m": [0.47, 0.52]}, "staging.larm: the watched area"),
    ({"staging__larm__watched_center_xy_m": [0.51, 0.33]}, "overlaps bin: the camera check"),
    ({"staging__larm__also_watched": [{"center_xy_m": [0.45, 0.56], "size_xy_m": [0.1, 0.06]}]},
     "staging.larm: the watched area (0.4, 0.53)..(0.5, 0.59) lies outside the table top"),
    ({"staging__larm__also_watched": [{"center_xy_m": [0.40, 0.33], "size_xy_m": [0.1, 0.06]}]},
     "overlaps bin: the camera check"),
    ({"staging__larm__also_watched": [{"center_xy_m": [0.45, 0.47], "size_xy_m": [0.1, 0.0]}]},
     "staging.larm.also_watched[0].size_xy_m[1] must be > 0"),
    ({"staging__rarm__place_xy_m": [0.30, -0.325]}, "staging.rarm: place_xy_m (0.3, -0.325) "
                                                    "lies outside its watched area"),
    ({"observe__larm__tcp_m": [0.3, 0.42, 1.0]}, "observe.larm.tcp_m z = 1.0 must be above"),
    ({"camera__position_m": [0.53, 0.06, 1.0]}, "camera.position_m z = 1.0 must be above"),
    ({"buffer__center_xy_m": [0.5, 0.06], "buffer__inner_size_xy_m": [0.1, 0.1],
      "buffer__wall_height_m": 0.05, "buffer__wall_thickness_m": 0.005,
      "buffer__floor_thickness_m": 0.008}, "buffer overlaps bin"),
])
def test_impossible_geometry_is_refused(edits, message):
    with pytest.raises(CellLayoutError) as err:
        cell_layout_from_dict(_with(**edits), source="my_cell.toml")
    assert str(err.value).startswith("my_cell.toml: ")
    assert message in str(err.value), str(err.value)


@pytest.mark.parametrize(("edits", "message"), [
    ({"bin__wall_height_m": None}, "bin.wall_height_m missing"),
    ({"bin__depth_m": 0.1}, "unknown key bin.depth_m (known: center_xy_m"),
    ({"table__top_z_m": "0.911"}, "table.top_z_m must be a number, got '0.911' (str)"),
    ({"table__top_z_m": True}, "table.top_z_m must be a number, got True (bool)"),
    ({"bin__center_xy_m": [0.53]}, "bin.center_xy_m must be a list of 2 numbers, got [0.53]"),
    ({"camera__position_m": [0.5, 0.0, "x"]}, "camera.position_m must be a list of 3 numbers"),
    ({"tray__larm": None}, "tray.larm missing (needed: larm, rarm)"),
    ({"staging__left": {}}, "unknown key staging.left (known: larm, rarm)"),
    ({"staging__larm": 3}, "staging.larm must be a table ([staging.larm]), got int"),
    ({"staging__larm__also_watched": [0.45, 0.47]},
     "staging.larm.also_watched[0] must be a table, got 0.45"),
    ({"staging__larm__also_watched": {"center_xy_m": [0.45, 0.47]}},
     "staging.larm.also_watched must be a list of tables"),
    ({"staging__larm__also_watched": [{"center_xy_m": [0.45, 0.47]}]},
     "staging.larm.also_watched[0].size_xy_m missing"),
    ({"observe__larm__tcp_m": None, "observe__larm__tcp": [0.3, 0.4, 1.1]},
     "observe.larm.tcp_m missing"),
    ({"camera": None}, "[camera] missing"),
    ({"robot": {"x": 1}}, "unknown section [robot]"),
    ({"bin": 3}, "bin must be a table ([bin]), got int"),
])
def test_bad_keys_name_the_file_and_key(edits, message):
    with pytest.raises(CellLayoutError) as err:
        cell_layout_from_dict(_with(**edits), source="my_cell.toml")
    assert str(err.value).startswith("my_cell.toml: ")
    assert message in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_file_errors_are_one_line_naming_the_file(tmp_path):
    cases = {
        tmp_path / "missing.toml": "no such cell layout file",
        tmp_path: "is a directory, not a cell layout file",
    }
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes("# Zelle f\u00fcr die Kiste\n".encode("latin-1"))
    cases[latin1] = "not UTF-8 text (byte 0xfc at offset 9)"
    broken = tmp_path / "broken.toml"
    broken.write_text("[bin\ncenter_xy_m = 1\n")
    cases[broken] = "not valid TOML"
    extra = tmp_path / "extra.toml"
    extra.write_text(DEFAULT.read_text() + "\n[table.legs]\nn = 4\n")
    cases[extra] = "unknown key table.legs"
    for path, message in cases.items():
        with pytest.raises(CellLayoutError) as err:
            load_cell_layout(path)
        text = str(err.value)
        assert text.startswith(f"{path}: ") and message in text and "\n" not in text, text


def test_layout_is_frozen_and_direct_construction_is_validated():
    cell = default_cell_layout()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cell.table = cell.table  # type: ignore[misc]
    with pytest.raises(TypeError):
        cell.trays["larm"] = cell.bin  # type: ignore[index]
    lifted = dataclasses.replace(cell.bin, base_z=1.0)
    with pytest.raises(CellLayoutError, match="bin stands at z = 1.0, not on the table top"):
        dataclasses.replace(cell, bin=lifted)
    assert isinstance(cell, CellLayout)


def test_camera_check_defaults_come_from_the_layout():
    """VerifyConfig's defaults are the left staging spot of the default cell; the per-arm
    settings equal the cycle's (twin/cell/poses.py) for the default cell."""
    from planner.verify.config import VerifyConfig, verify_config_for
    from twin.cell.poses import staging_config

    cell = default_cell_layout()
    v = VerifyConfig()
    assert (v.surface_z, v.staging_xy, v.staging_half, v.place_xy) == (
        0.911, (0.51, 0.385), (0.11, 0.055), (0.47, 0.385))
    assert (v.bin_xy, v.bin_outer_half) == ((0.53, 0.06), (0.2175, 0.259))
    for arm in ("larm", "rarm"):
        assert verify_config_for(cell, arm) == staging_config(arm)
    moved = cell_layout_from_dict(_with(table__top_z_m=0.95), source="moved")
    assert verify_config_for(moved, "rarm").surface_z == 0.95


def test_the_handeye_example_matches_the_layout_camera():
    from drivers.handeye import load_handeye

    pose = load_handeye(ROOT / "config" / "handeye.example.toml")
    assert tuple(pose.world_T_cam[:3, 3]) == default_cell_layout().camera_position
