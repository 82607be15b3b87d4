"""The lock: installed versions against requirements.lock, and versions in every record."""

from __future__ import annotations

import json
import logging
import tomllib
from pathlib import Path

import pytest

from twin import versions
from twin.bench import sweep
from twin.bench.bench import Trial
from twin.cli.main import main
from twin.scale.jobs import Fingerprint, code_fingerprint, execute, node_fingerprint
from twin.scale.journal import Journal

ROOT = Path(__file__).resolve().parents[1]


def test_installed_physics_vision_and_recording_match_the_lock():
    drift = versions.lock_drift()
    assert not drift, ("installed versions differ from requirements.lock: "
                       + versions.describe_drift(drift)
                       + " (install with: pip install -r requirements.lock)")


def test_the_lock_pins_every_declared_dependency_with_hashes():
    locked = versions.parse_lock((ROOT / "requirements.lock").read_text())
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in ("test", "scale", "real"):
        declared += project["optional-dependencies"][extra]
    names = {versions._canonical(d.split(";")[0].split("[")[0].split("=")[0].split(">")[0]
                                 .split("<")[0].strip()) for d in declared}
    assert names - set(locked) == set()
    assert set(versions.TRACKED) <= set(locked)
    # every pinned package continues onto hash lines (pip's hash-checking mode needs them all)
    text = (ROOT / "requirements.lock").read_text()
    pins = [line for line in text.splitlines() if line and not line.startswith((" ", "#"))]
    assert pins and all(line.endswith("\\") for line in pins), "a package without hashes"
    assert text.count("--hash=sha256:") >= len(pins)


def test_every_range_in_pyproject_has_an_upper_bound():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        declared += extra
    for d in declared:
        assert "<" in d or "==" in d, f"{d} has no upper bound"


def test_drift_names_each_differing_package():
    drift = versions.lock_drift({"mujoco": "4.1.0", "numpy": "2.4.6", "rerun-sdk": "0.46.1"},
                                {"mujoco": "4.2.0", "numpy": "2.4.6", "rerun-sdk": "0.45.0"})
    assert drift == {"mujoco": ("4.1.0", "4.2.0"), "rerun-sdk": ("0.46.1", "0.45.0")}
    assert versions.describe_drift(drift) == "mujoco 4.1.0 (locked 4.2.0), rerun-sdk 0.46.1 " \
        "(locked 0.45.0)"
    assert versions.lock_drift({}, {}) == {}


def test_parse_lock_reads_pins_and_skips_comments_and_hashes():
    text = ("# header\nMuJoCo==4.2.0 \\\n    --hash=sha256:ab\n    # via x\n"
            "dm_control==1.0.54 ; python_version >= '3.11'\n")
    assert versions.parse_lock(text) == {"mujoco": "4.2.0", "dm-control": "1.0.54"}


def test_twin_version_prints_every_tracked_package(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in out]
    assert names == [versions.PACKAGE, *versions.TRACKED]
    assert out[1].split()[1] == versions.installed_version("mujoco")


def test_a_run_outside_the_lock_warns_in_one_line(monkeypatch, tmp_path, caplog):
    monkeypatch.setattr(versions, "locked_versions", lambda: {"mujoco": "0.0.1"})
    caplog.set_level(logging.WARNING, logger="twin")
    monkeypatch.chdir(tmp_path)
    main(["plan", str(tmp_path / "missing.npy")])
    warned = [r.getMessage() for r in caplog.records if "requirements.lock" in r.getMessage()]
    assert len(warned) == 1 and "mujoco" in warned[0] and "\n" not in warned[0]


def test_no_warning_on_the_locked_set(monkeypatch, tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="twin")
    monkeypatch.chdir(tmp_path)
    main(["plan", str(tmp_path / "missing.npy")])
    assert not [r for r in caplog.records if "requirements.lock" in r.getMessage()]


def _double(x: int) -> int:
    return 2 * x


def test_a_node_with_another_mujoco_is_refused_with_a_one_line_reason():
    mine = node_fingerprint()
    assert execute(_double, 4, mine).value == 8
    other = Fingerprint(code=mine.code, versions={**mine.versions, "mujoco": "4.0.1"})
    ran = execute(_double, 4, other)
    assert ran.value is None and ran.error is not None
    assert "mujoco" in ran.error and "4.0.1" in ran.error and "\n" not in ran.error
    other_code = Fingerprint(code="0" * 16, versions=mine.versions)
    assert "other code" in (execute(_double, 4, other_code).error or "")


def test_bench_journal_keys_carry_versions_and_other_versions_rerun(tmp_path, caplog):
    trial = Trial(pile="c", method="graspability", trial=0, seed=1, picks=1, verify=False,
                  count=3)
    key = sweep.trial_key(trial)
    assert key["versions"] == versions.software_versions()
    journal = tmp_path / sweep.JOURNAL
    old = {**key, "versions": {**key["versions"], "mujoco": "4.0.1"}}
    Journal(journal).append(old, [])
    found = Journal(journal).load()
    assert sweep._other_versions(found) == {
        "mujoco": (versions.installed_version("mujoco"), "4.0.1")}
    Journal(journal).append(key, [])
    assert sweep._other_versions({json.dumps(key, sort_keys=True): []}) == {}


def test_bench_journal_keys_carry_the_code_and_trials_of_other_code_rerun():
    """A trial journalled by other code (another commit, an edited file) is not resumed: its
    key differs, the drift names the code, and it does not count as other settings."""
    trial = Trial(pile="c", method="graspability", trial=0, seed=1, picks=1, verify=False,
                  count=3)
    key = sweep.trial_key(trial)
    assert key["code"] == code_fingerprint() and len(key["code"]) == 16
    old = json.dumps({**key, "code": "0" * 16}, sort_keys=True)
    assert sweep._other_versions({old: []}) == {"code": (code_fingerprint(), "0" * 16)}
    before = {k: v for k, v in key.items() if k != "code"}  # journals of earlier releases
    assert sweep._other_versions({json.dumps(before, sort_keys=True): []})["code"][1] == (
        "not recorded")
    assert sweep._without_versions(old) == sweep._without_versions(
        json.dumps(key, sort_keys=True))
