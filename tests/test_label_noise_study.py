"""benchmarks/label_noise_study.py and transfer_slip_study.py: the tables from their rows."""

import json
import math

from benchmark_module import load_benchmark


def _cand(state, rank, outcomes, p_learned, e=0.0, g=0.5):
    return {"pile_seed": 1, "kind": "mixed", "state": state, "rank": rank, "graspability": g,
            "entanglement": e, "learned_p": p_learned, "outcomes": outcomes}


def test_a_ranker_that_knows_p_is_scored_on_the_planned_try_only():
    """State 0: rank 1 lifts one part on its planned try but is lucky (its perturbed tries
    fail); rank 2 fails its planned try though it usually works. Knowing p picks rank 2 and
    is scored by its planned try (a miss): its luck is not counted twice. State 1: a clean
    win for rank 0. Unlabelled (unreachable) tries do not count."""
    mod = load_benchmark("label_noise_study")
    fail, one = "multi_pick", "success"
    rows = [_cand(0, 0, [fail] * 4, 0.9),
            _cand(0, 1, [one, fail, fail, fail], 0.1),
            _cand(0, 2, [fail, one, one, "unreachable"], 0.2),
            _cand(1, 0, [one] * 4, 0.8), _cand(1, 1, [fail] * 4, 0.3, e=math.nan)]
    states = mod._states(rows)
    assert len(states) == 2
    assert [c["p"] for c in states[0]] == [0.0, 0.0, 1.0]
    text = mod.report(rows, "t")
    assert "| best candidate by its planned try (the old headroom) | 100.0 %" in text
    assert "| knows p | 50.0 %" in text
    assert "| learned | 50.0 %" in text  # 0.9 in state 0 (a miss), 0.8 in state 1
    assert "| graspability | 50.0 %" in text
    assert "2 candidates (40 %) gave both outcomes" in text


def test_the_slip_table_counts_parts_left_out_of_the_tray_per_speed(tmp_path):
    mod = load_benchmark("transfer_slip_study")

    def row(kinds, out_at_full, shifts):
        return {"cycle": 0, "held": [0], "kinds": kinds, "payload_g": 60.0, "gap_mm": 30.0,
                "speeds": {s: {"delivered": True, "all_in_tray": not (s == "1.0" and out_at_full),
                               "robot_s": 3.0, "shift_mm": sh}
                           for s, sh in zip(("1.0", "0.6"), shifts, strict=True)}}

    f = tmp_path / "rows.jsonl"
    f.write_text("".join(json.dumps(r) + "\n" for r in
                         [row(["s"], True, (30.0, 35.0)), row(["c"], False, (2.0, 3.0))]))
    text = mod.report(f)
    assert "| 1.0 | all (2) | 2 | 1 |" in text and "| 0.6 | all (2) | 2 | 0 |" in text
    assert "0.6 against 1.0: saved 1, lost 0" in text
    assert "grip shift at 0.6 larger / smaller than at 1.0: 2 / 0" in text
