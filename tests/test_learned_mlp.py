"""The learned ranker of ``--method learned``: model refusal, determinism, numpy-only use.

Models here are written by the real code (``model_bytes``, ``train_ranker``'s records) from
untrained or shipped weights; the shipped model itself is checked to load and rank.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from planner.grasp import synthetic as syn
from planner.grasp.candidate_features import N_FEATURES, candidate_features, turned
from planner.grasp.learned import LearnedRankerError, ModelFileError, ModelNotFoundError
from planner.grasp.methods import grasp_method, load_ranker
from planner.grasp.ranker_model import (
    MODEL_VERSION,
    SHIPPED_MODEL,
    MlpRanker,
    ModelContext,
    ModelMismatchError,
    model_bytes,
    read_model,
)
from planner.presets import preset
from twin.learn.context import twin_context
from twin.learn.mlp import FitConfig, fit, init_weights
from twin.learn.ranker import trained_on

ROOT = Path(__file__).resolve().parents[1]


def _frame():
    rng = np.random.default_rng(3)
    heights = syn.render_heights(syn.random_pile(10, rng, (300.0, 220.0)), (772, 1032), 3.0)
    return syn.to_frame(heights, syn.twin_intrinsics())


def _meta(**changes):
    on = trained_on(["c", "s", "mixed"], [False])
    on.update(changes)
    return {"trained_on": on, "generation": 0, "parent": None}


def _write(path, meta=None, seed=0):
    x = np.random.default_rng(seed).normal(size=(50, N_FEATURES))
    path.write_bytes(model_bytes(init_weights(x, FitConfig(seed=seed)), meta or _meta()))
    return path


def _ctx(kind="mixed"):
    return twin_context("metric", kind)


def test_shipped_model_loads_for_every_twin_pile():
    for kind in ("c", "s", "mixed"):
        r = load_ranker("learned", None, _ctx(kind))
        assert isinstance(r, MlpRanker) and r.path == str(SHIPPED_MODEL)
    assert grasp_method("learned").default_model == SHIPPED_MODEL


@pytest.mark.parametrize("change, match", [
    ({"preset": "paper"}, "preset 'paper'"),
    ({"feature_fingerprint": "0" * 16}, "feature fingerprint"),
    ({"camera": [640, 480]}, r"\[640, 480\] px frames"),
    ({"parts": {"c_shape": "x"}}, "does not know"),
])
def test_model_for_something_else_is_refused(tmp_path, change, match):
    path = _write(tmp_path / "m.npz", _meta(**change))
    with pytest.raises(ModelMismatchError, match=match) as e:
        MlpRanker.load(path, _ctx())
    assert "\n" not in str(e.value)


def test_unknown_part_is_refused(tmp_path):
    path = _write(tmp_path / "m.npz")
    ctx = ModelContext(preset="metric", cfg=preset("metric"), parts={"u_hook": "abc"})
    with pytest.raises(ModelMismatchError, match=r"does not know \['u_hook'\]"):
        MlpRanker.load(path, ctx)


def test_truncated_other_version_and_missing_files_are_refused(tmp_path):
    good = _write(tmp_path / "good.npz")
    data = good.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="not a readable ranker model") as e:
        read_model(cut)
    assert "\n" not in str(e.value)
    with pytest.raises(ModelNotFoundError):
        read_model(tmp_path / "none.npz")
    other = tmp_path / "v0.npz"
    w, meta = read_model(good)
    other.write_bytes(model_bytes(w, meta))
    with np.load(other) as z:  # the same file, another format version
        arrays = {k: z[k] for k in z.files}
    m = json.loads(str(arrays["meta"]))
    m["format_version"] = MODEL_VERSION + 1
    arrays["meta"] = np.array(json.dumps(m))
    np.savez(other, **arrays)
    with pytest.raises(ModelFileError, match=f"format version {MODEL_VERSION + 1}"):
        read_model(other)
    assert issubclass(ModelMismatchError, LearnedRankerError)


def test_frame_of_another_camera_is_refused(tmp_path):
    ranker = MlpRanker.load(_write(tmp_path / "m.npz"), twin_context("metric", "mixed", None))
    rng = np.random.default_rng(0)
    small = syn.to_frame(syn.render_heights(syn.random_pile(4, rng, (100.0, 100.0)), (300, 300),
                                            1.134))
    result = grasp_method("learned").plan(small, preset("metric"))
    with pytest.raises(ModelMismatchError, match=r"not \[300, 300\] px"):
        ranker.rank(small, result)


def test_planning_is_deterministic_and_reorders_the_top_candidates():
    frame = _frame()
    ranker = load_ranker("learned", None, _ctx())
    assert isinstance(ranker, MlpRanker)
    cfg = preset("metric")
    base = grasp_method("learned").plan(frame, cfg)
    assert len(base.grasps) >= 2
    a = ranker.rank(frame, base)
    b = ranker.rank(frame, grasp_method("learned").plan(frame, cfg))
    assert [(g.u, g.v, g.angle, g.score) for g in a.grasps] == \
        [(g.u, g.v, g.angle, g.score) for g in b.grasps]
    p = ranker.predict(base)
    assert np.all(np.diff([g.score for g in a.grasps[: len(p)]]) <= 0)
    assert sorted((g.u, g.v) for g in a.grasps) == sorted((g.u, g.v) for g in base.grasps)
    assert "learned" in a.timings_ms


def test_prediction_does_not_depend_on_the_jaw_direction():
    frame = _frame()
    result = grasp_method("learned").plan(frame, preset("metric"))
    assert result.working is not None
    x = candidate_features(result.working, result.grasps)
    w, _ = read_model(SHIPPED_MODEL)
    assert np.allclose(w.probability(x), w.probability(turned(x)))


def test_fit_is_deterministic_and_learns_a_separable_rule():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, N_FEATURES)).astype(np.float32)
    y = (x[:, -4] > 0).astype(np.float64)  # the graspability column decides
    cfg = FitConfig(epochs=30, seed=5)
    a, b = fit(x, y, cfg), fit(x, y, cfg)
    for (wa, ba), (wb, bb) in zip(a.layers, b.layers, strict=True):
        assert np.array_equal(wa, wb) and np.array_equal(ba, bb)
    assert np.mean((a.probability(x) > 0.5) == y) > 0.9


def test_learned_method_runs_without_torch():
    code = textwrap.dedent("""
        import sys
        sys.modules["torch"] = None  # import torch raises ImportError
        import numpy as np
        from planner.grasp import synthetic as syn
        from planner.grasp.methods import grasp_method, load_ranker
        from planner.presets import preset
        rng = np.random.default_rng(3)
        h = syn.render_heights(syn.random_pile(10, rng, (300.0, 220.0)), (772, 1032), 3.0)
        frame = syn.to_frame(h, syn.twin_intrinsics())
        r = load_ranker("learned", None)
        out = r.rank(frame, grasp_method("learned").plan(frame, preset("metric")))
        print(len(out.grasps))
    """)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    assert int(p.stdout.strip()) >= 1


def test_cli_refuses_a_bad_model_in_one_line_before_anything_runs(tmp_path):
    cut = tmp_path / "cut.npz"
    cut.write_bytes(_write(tmp_path / "m.npz").read_bytes()[:300])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "twin.cli.main", "pick", "--method", "learned",
                        "--model", str(cut), "--logs", str(tmp_path / "logs"), "--cycles", "1"],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert p.returncode == 2
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 1 and "not a readable ranker model" in errors[0]
    assert not list((tmp_path / "logs").glob("*/summary.json"))  # no run, no plan
