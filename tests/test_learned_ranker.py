"""CNN ranker: re-ranking by predicted probability, and clear errors for bad models or no torch."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from planner.config import PlannerConfig, SelectConfig
from planner.grasp import synthetic as syn
from planner.grasp.learned import (
    CnnConfig,
    CnnRanker,
    LearnedRankerError,
    ModelFileError,
    ModelNotFoundError,
    build_model,
    save_model,
)
from planner.grasp.patches import PatchSpec
from planner.grasp.plan import plan
from planner.types import DepthFrame, Intrinsics

ROOT = Path(__file__).resolve().parents[1]


def _frame():
    rng = np.random.default_rng(0)
    heights = syn.render_heights(syn.random_pile(6, rng, (200.0, 200.0)), (300, 300), 1.134)
    f = 1134.0
    intr = Intrinsics(fx=f, fy=f, cx=149.5, cy=149.5, width=300, height=300)
    return DepthFrame(depth=(1.0 - heights).astype(np.float32), intrinsics=intr)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "model.pt"
    save_model(path, build_model(CnnConfig()), CnnConfig(), PatchSpec(), {"note": "untrained"})
    return path


def test_rank_reorders_by_predicted_probability(model_file):
    frame = _frame()
    result = plan(frame, "graspability", PlannerConfig(select=SelectConfig(n_grasps=8)))
    assert len(result.grasps) >= 3
    ranker = CnnRanker.load(model_file)
    prob = ranker.predict(result)
    assert prob.shape == (len(result.grasps),)
    assert np.all((prob >= 0) & (prob <= 1))
    ranked = ranker.rank(frame, result)
    scores = [g.score for g in ranked.grasps]
    assert scores == sorted(scores, reverse=True)
    order = np.argsort(-prob, kind="stable")
    assert [(g.u, g.v, g.angle) for g in ranked.grasps] == [
        (result.grasps[i].u, result.grasps[i].v, result.grasps[i].angle) for i in order]
    assert np.allclose(scores, prob[order])
    assert [g.graspability for g in ranked.grasps] == [result.grasps[i].graspability for i in order]
    assert "cnn" in ranked.timings_ms and ranked.method == "graspability"


def test_prediction_ignores_which_of_the_two_equal_jaw_angles_was_chosen(model_file):
    ranker = CnnRanker.load(model_file)
    rng = np.random.default_rng(1)
    patches = rng.normal(0, 0.01, (4, 64, 64)).astype(np.float32)
    feats = rng.random((4, 2)).astype(np.float32)
    assert np.allclose(ranker.predict_patches(patches, feats),
                       ranker.predict_patches(patches[:, ::-1, ::-1], feats), atol=1e-6)


def test_empty_plan_passes_through(model_file):
    empty = plan(DepthFrame(depth=np.ones((64, 64), np.float32),
                            intrinsics=Intrinsics(fx=1134.0, fy=1134.0, cx=31.5, cy=31.5,
                                                  width=64, height=64)), "graspability")
    assert not empty.grasps
    # no frame (None, ill-typed on purpose): an empty plan must return before looking at it
    assert CnnRanker.load(model_file).rank(None, empty) is empty  # type: ignore[arg-type]


def test_missing_model_file_is_a_clear_typed_error(tmp_path):
    pytest.importorskip("torch")
    with pytest.raises(ModelNotFoundError, match="twin train") as info:
        CnnRanker.load(tmp_path / "nope.pt")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, LearnedRankerError)


def test_garbage_and_foreign_files_are_rejected(tmp_path):
    torch = pytest.importorskip("torch")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ModelFileError, match="not a readable"):
        CnnRanker.load(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, str(foreign))
    with pytest.raises(ModelFileError, match="not a tangle-twin-cnn-ranker"):
        CnnRanker.load(foreign)


def test_incompatible_model_version_or_network_is_rejected(model_file, tmp_path):
    torch = pytest.importorskip("torch")
    ckpt = torch.load(str(model_file), weights_only=True)
    old = tmp_path / "old.pt"
    torch.save({**ckpt, "format_version": 99}, str(old))
    with pytest.raises(ModelFileError, match="version 99"):
        CnnRanker.load(old)
    other = tmp_path / "other.pt"
    torch.save({**ckpt, "cnn": {**ckpt["cnn"], "hidden": 7}}, str(other))
    with pytest.raises(ModelFileError, match="does not match"):
        CnnRanker.load(other)
    patch = tmp_path / "patch.pt"
    torch.save({**ckpt, "patch": {**ckpt["patch"], "schema": 0}}, str(patch))
    with pytest.raises(ModelFileError, match="schema"):
        CnnRanker.load(patch)


def test_without_torch_the_module_imports_and_says_how_to_install(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        sys.modules["torch"] = None  # makes `import torch` fail, as on a machine without it
        import planner.grasp.learned as learned
        from planner.grasp.plan import plan  # the rest of the planner is untouched
        try:
            learned.CnnRanker.load({str(tmp_path / "model.pt")!r})
        except ImportError as e:
            assert isinstance(e, learned.TorchMissingError), type(e)
            print(e)
        else:
            raise SystemExit("no error")
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                   "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "pip install -e '.[learn]'" in out.stdout and "torch==2.13.0" in out.stdout
