"""The recovery policy of verified picks, rule by rule: pure, no driver, no simulator.

Each row is (state, observation) -> the expected step: its kind, the recovery steps announced,
whether the tried neighbourhood is marked, whether a fresh frame is planned, the outcome and
the state after it.
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from twin.cell.recovery import (
    CANNOT_CLEAR,
    Observation,
    RecoveryConfig,
    RecoveryState,
    next_action,
    verdict_of,
)

CFG = RecoveryConfig(max_tries=3, fresh_frame_after=2, max_clear_picks=3, repick_attempts=2)
START = RecoveryState()
PICKING = RecoveryState(stage="picking")
CHECKED = {v: Observation("checked", verdict=v) for v in ("none", "one", "several")}
NO_GRASP = Observation("no_grasp", reason="bin_empty")
UNREACHABLE = Observation("unreachable")
CHOSEN = Observation("chosen")
WEIGHED = {v: Observation("weighed", verdict=v) for v in ("none", "several")}
DELIVERED = Observation("delivered")
DROPPED = (("return_to_bin", "the wrist weighed more than one part: dropped back into the bin "
            "at the lift"), ("fresh_frame", "the pile changed"))
EMPTY_AT_LIFT = ("retry", "nothing in the hand at the top of the lift (empty grasp)")
HELD_ACROSS = Observation("held_across")
ACROSS = (("return_to_bin", "one part, held across its curls: dropped back into the bin at "
           "the lift"), ("fresh_frame", "the pile changed"))


def picking(**kw: object) -> RecoveryState:
    return replace(PICKING, **kw)  # type: ignore[arg-type]


def clearing(**kw: object) -> RecoveryState:
    return replace(PICKING, stage="clearing", **kw)  # type: ignore[arg-type]


def repicking(**kw: object) -> RecoveryState:
    return replace(PICKING, stage="repicking", **kw)  # type: ignore[arg-type]


# (id, state, observation, kind, announced (action, reason) pairs, exclude, fresh,
#  outcome, reason, state after or None when not checked)
ROWS = [
    # ---- the staging spot before the cycle (staging-clear rule) --------------------------
    ("start empty: plan", START, CHECKED["none"], "plan", (), False, False, None, None,
     PICKING),
    ("start occupied: clear it", START, CHECKED["one"], "clear",
     (("clear_staging", "the staging spot is not empty"),), False, False, None, None,
     clearing(clear_picks=1, clearing_after="start")),
    ("start cleared: plan on the cleared scene, no fresh-frame announcement",
     clearing(clear_picks=1, clearing_after="start"), CHECKED["none"], "plan", (), False, True,
     None, None, picking()),
    ("clearing: still parts, picks left: clear again",
     clearing(clear_picks=2, clearing_after="start"), CHECKED["several"], "clear", (), False,
     False, None, None, clearing(clear_picks=3, clearing_after="start")),
    ("clearing: still parts after max_clear_picks: fault",
     clearing(clear_picks=3, clearing_after="start"), CHECKED["several"], "finish", (), False,
     False, "fault", CANNOT_CLEAR, None),
    ("clearing: one part left: re-pick it into the tray, not back into the bin",
     clearing(clear_picks=2, clearing_after="several", several=True, tries=1), CHECKED["one"],
     "repick", (), False, False, None, None,
     repicking(clear_picks=2, clearing_after="several", several=True, tries=1, repicks=1)),
    ("clearing a leftover from an earlier cycle: one part is cleared, not re-picked",
     clearing(clear_picks=1, clearing_after="start"), CHECKED["one"], "clear", (), False,
     False, None, None, clearing(clear_picks=2, clearing_after="start")),
    ("clearing: one part left, its re-picks spent: clear it",
     clearing(clear_picks=1, clearing_after="several", repicks=2), CHECKED["one"], "clear", (),
     False, False, None, None, clearing(clear_picks=2, clearing_after="several", repicks=2)),
    ("clearing: one part left, re-picks and clearing picks spent: fault",
     clearing(clear_picks=3, clearing_after="start", repicks=2), CHECKED["one"], "finish", (),
     False, False, "fault", CANNOT_CLEAR, None),
    ("clearing: no reachable grasp on the spot: fault",
     clearing(clear_picks=1, clearing_after="several", tries=1, several=True), UNREACHABLE,
     "finish", (("clear_staging", "no reachable grasp on the staging spot"),), False, False,
     "fault", CANNOT_CLEAR, None),
    # ---- planning from the bin ------------------------------------------------------------
    ("no grasp on the first try: no_grasp with the planner's reason", PICKING, NO_GRASP,
     "finish", (), False, False, "no_grasp", "bin_empty", None),
    ("no grasp after an empty try: give up empty", picking(tries=1), NO_GRASP, "finish", (),
     False, False, "empty_grasp", "no grasp left", None),
    ("no grasp after several were counted: returned_to_bin", picking(tries=1, several=True),
     NO_GRASP, "finish", (), False, False, "returned_to_bin", "no grasp left", None),
    ("nothing reachable on the first try", PICKING, UNREACHABLE, "finish", (), False, False,
     "unreachable", "no reachable grasp outside the failed neighbourhoods", None),
    ("nothing reachable later", picking(tries=2), UNREACHABLE, "finish", (), False, False,
     "empty_grasp", "no reachable grasp left", None),
    ("a reachable candidate: lay it down (a try)", picking(tries=1, on_frame=1), CHOSEN,
     "lay_down", (), False, False, None, None, picking(tries=2, on_frame=2)),
    # ---- verdicts of a lay-down -----------------------------------------------------------
    ("one counted: re-pick it", picking(tries=1, on_frame=1), CHECKED["one"], "repick", (),
     False, False, None, None, repicking(tries=1, on_frame=1, repicks=1)),
    ("several counted: back to the bin", picking(tries=1, on_frame=1), CHECKED["several"],
     "clear", (("return_to_bin", "more than one part counted"),), True, False, None, None,
     clearing(tries=1, on_frame=1, several=True, clear_picks=1, clearing_after="several")),
    ("nothing counted, first on this frame: retry", picking(tries=1, on_frame=1),
     CHECKED["none"], "plan",
     (("retry", "nothing counted on the staging spot (empty grasp)"),), True, False, None,
     None, picking(tries=1, on_frame=1)),
    # ---- the fresh-frame rule -------------------------------------------------------------
    ("nothing counted, fresh_frame_after tries on one frame: fresh frame",
     picking(tries=2, on_frame=2), CHECKED["none"], "plan",
     (("retry", "nothing counted on the staging spot (empty grasp)"),
      ("fresh_frame", "2 tries on one frame")), True, True, None, None,
     picking(tries=2, on_frame=0)),
    ("cleared after several: fresh frame, the pile changed",
     clearing(tries=1, on_frame=1, several=True, clear_picks=2, clearing_after="several"),
     CHECKED["none"], "plan", (("fresh_frame", "the pile changed"),), False, True, None, None,
     picking(tries=1, on_frame=0, several=True, clearing_after="several")),
    # ---- the tries limit ------------------------------------------------------------------
    ("nothing counted on the last try: give up empty (announced, fresh frame planned)",
     picking(tries=3, on_frame=1), CHECKED["none"], "finish",
     (("retry", "nothing counted on the staging spot (empty grasp)"),), True, False,
     "empty_grasp", "3 tries without a single part", None),
    ("cleared after several on the last try: returned_to_bin",
     clearing(tries=3, on_frame=1, several=True, clear_picks=1, clearing_after="several"),
     CHECKED["none"], "finish", (("fresh_frame", "the pile changed"),), False, True,
     "returned_to_bin", "3 tries without a single part", None),
    # ---- the load check at the top of the lift --------------------------------------------
    ("weighed several: dropped back, fresh frame, next try (no clearing)",
     picking(tries=1, on_frame=1), WEIGHED["several"], "plan", DROPPED, True, True, None, None,
     picking(tries=1, on_frame=0, several=True, returned=True)),
    ("weighed several on the last try: returned_to_bin", picking(tries=3, on_frame=1),
     WEIGHED["several"], "finish", DROPPED, True, True, "returned_to_bin",
     "3 tries without a single part", None),
    ("one part held across: dropped back, fresh frame, next try; not several",
     picking(tries=1, on_frame=1), HELD_ACROSS, "plan", ACROSS, True, True, None, None,
     picking(tries=1, on_frame=0, returned=True)),
    ("held across on the last try: returned_to_bin (a part went back), not empty_grasp",
     picking(tries=3, on_frame=1), HELD_ACROSS, "finish", ACROSS, True, True,
     "returned_to_bin", "3 tries without a single part", None),
    ("weighed nothing: retry on the same frame", picking(tries=1, on_frame=1), WEIGHED["none"],
     "plan", (EMPTY_AT_LIFT,), True, False, None, None, picking(tries=1, on_frame=1)),
    ("weighed nothing, fresh_frame_after tries: fresh frame", picking(tries=2, on_frame=2),
     WEIGHED["none"], "plan", (EMPTY_AT_LIFT, ("fresh_frame", "2 tries on one frame")), True,
     True, None, None, picking(tries=2, on_frame=0)),
    ("weighed surely one and delivered on the first try: success",
     picking(tries=1, on_frame=1), DELIVERED, "finish", (), False, False, "success",
     "one part weighed and delivered, no lay-down (try 1)", None),
    ("weighed surely one and delivered later: success_after_retry",
     picking(tries=2, on_frame=1, several=True), DELIVERED, "finish", (), False, False,
     "success_after_retry", "one part weighed and delivered, no lay-down (try 2)", None),
    # ---- re-picking the single part -------------------------------------------------------
    ("re-picked on the first try: success", repicking(tries=1, repicks=1), CHECKED["none"],
     "finish", (), False, False, "success", "one part counted and delivered (try 1)", None),
    ("re-picked after earlier tries: success_after_retry", repicking(tries=2, repicks=1),
     CHECKED["none"], "finish", (), False, False, "success_after_retry",
     "one part counted and delivered (try 2)", None),
    ("part still there, attempts left: re-pick again", repicking(tries=1, repicks=1),
     CHECKED["one"], "repick", (), False, False, None, None, repicking(tries=1, repicks=2)),
    ("part still there after repick_attempts: unreachable", repicking(tries=1, repicks=2),
     CHECKED["one"], "finish", (), False, False, "unreachable",
     "one part counted but the staging re-pick failed", None),
    ("more than one counted after a re-pick: clear the spot", repicking(tries=1, repicks=1),
     CHECKED["several"], "clear", (("return_to_bin", "more than one part counted"),), False,
     False, None, None, clearing(tries=1, repicks=1, several=True, clear_picks=1,
                                 clearing_after="several")),
    ("more than one counted after a re-pick, clearing picks spent: fault",
     repicking(tries=1, repicks=1, clear_picks=3), CHECKED["several"], "finish", (), False,
     False, "fault", CANNOT_CLEAR, None),
    ("no reachable grasp on the part: unreachable", repicking(tries=1, repicks=1), UNREACHABLE,
     "finish", (), False, False, "unreachable",
     "one part counted but the staging re-pick failed", None),
]


@pytest.mark.parametrize(("state", "obs", "kind", "announced", "exclude", "fresh", "outcome",
                          "reason", "after"), [r[1:] for r in ROWS], ids=[r[0] for r in ROWS])
def test_policy_table(state, obs, kind, announced, exclude, fresh, outcome, reason, after):
    action = next_action(state, obs, CFG)
    assert action.kind == kind
    assert tuple((s.action, s.reason) for s in action.announce) == announced
    assert action.exclude_last is exclude and action.fresh_frame is fresh
    assert (action.outcome, action.reason) == (outcome, reason)
    if after is not None:
        assert action.state == after


def test_a_whole_cycle_of_empty_grasps_stops_at_the_tries_limit():
    """Walking the policy: plan, lay down, nothing counted ... max_tries attempts, then stop."""
    state, obs, tries, fresh = START, CHECKED["none"], 0, 0
    for _ in range(100):
        action = next_action(state, obs, CFG)
        state = action.state
        fresh += action.fresh_frame
        if action.kind == "finish":
            break
        obs = {"plan": CHOSEN, "lay_down": CHECKED["none"]}[action.kind]
        tries += action.kind == "lay_down"
    assert (action.outcome, tries, state.tries) == ("empty_grasp", CFG.max_tries, CFG.max_tries)
    assert fresh == 1  # after the 2nd empty try on the first frame


@pytest.mark.parametrize(("count", "verdict"), [(0, "none"), (1, "one"), (2, "several"),
                                                (7, "several")])
def test_verdict_of_a_count(count, verdict):
    assert verdict_of(count) == verdict


@pytest.mark.parametrize(("state", "obs"), [
    (START, NO_GRASP), (START, Observation("checked")),
    (clearing(clear_picks=1), NO_GRASP), (repicking(repicks=1), CHOSEN),
    (PICKING, Observation("weighed")), (PICKING, Observation("weighed", verdict="one")),
    (clearing(clear_picks=1), WEIGHED["several"]), (repicking(repicks=1), DELIVERED),
    (START, DELIVERED), (START, HELD_ACROSS), (repicking(repicks=1), HELD_ACROSS)])
def test_impossible_observations_are_refused(state, obs):
    with pytest.raises(ValueError):
        next_action(state, obs, CFG)


def test_the_policy_module_imports_only_the_standard_library():
    """No driver, simulator, viewer or I/O: the policy's imports are these standard modules,
    nothing else (lazy ones included)."""
    path = Path(__file__).resolve().parents[1] / "twin" / "cell" / "recovery.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            found.add(node.module)
    assert found == {"__future__", "dataclasses", "math", "typing"}


@pytest.mark.parametrize("bad", [dict(spot_candidates=0), dict(spot_leans=()),
                                 dict(spot_leans=(0.0, 1.6)), dict(bin_leans=()),
                                 dict(bin_leans=(0.0, -1.6))])
def test_a_recovery_config_without_a_usable_staging_grasp_setting_is_refused(bad):
    with pytest.raises(ValueError, match="spot_candidates"):
        RecoveryConfig(**bad)


def _leaning_cycle(reach: float, recovery: RecoveryConfig):
    """A verified cycle whose planner reaches a grasp only when leaned at least ``reach``
    [rad]; returns it and the (x, lean) of every plan it tried."""
    import types

    from planner.errors import UnreachableError
    from planner.grasp.grasps import Grasp
    from twin.cell.cycle_config import CycleConfig
    from twin.cell.verified import VerifiedCycle

    events: list[str] = []
    ops = types.SimpleNamespace(cfg=CycleConfig(recovery=recovery), event=events.append)
    cycle = VerifiedCycle(ops)  # type: ignore[arg-type]
    tried: list[tuple[float, float]] = []

    def plan(grasp, drop, lower, from_staging, rise_to, into_tray, lean):
        tried.append((float(grasp.world_T_grasp[0, 3]), lean))
        if abs(lean) < reach:
            raise UnreachableError("out of the top-down hand's reach")
        return f"plan {lean}"

    cycle._plan = plan  # type: ignore[method-assign]
    grasps = []
    for x in (0.66, 0.68):
        pose = np.eye(4)
        pose[0, 3] = x
        grasps.append(Grasp(u=0.0, v=0.0, angle=0.0, depth=1.0, width=0.05, score=1.0,
                            graspability=1.0, entanglement=None, height=0.0,
                            cam_T_grasp=np.eye(4), world_T_grasp=pose))
    return cycle, grasps, tried, events


def test_a_bin_grasp_leans_only_when_no_candidate_plans_top_down():
    """Every bin candidate is tried top-down before any is tried leaned; the first lean that
    plans is taken, and the event says so."""
    cycle, grasps, tried, events = _leaning_cycle(0.4, RecoveryConfig())
    chosen = cycle.first_plan(grasps, np.eye(4), None, [])
    assert chosen is not None and chosen[0] == 0 and chosen[2] == f"plan {math.radians(30)}"
    # both top-down, both at +-15 deg, then the first at +30 deg
    assert [round(math.degrees(lean)) for _, lean in tried] == [0, 0, 15, 15, -15, -15, 30]
    assert any("bin grasp #1 leaned +30 deg" in e for e in events)


def test_without_bin_leans_the_far_part_stays_unreachable():
    cycle, grasps, tried, _ = _leaning_cycle(0.2, RecoveryConfig(bin_leans=(0.0,)))
    assert cycle.first_plan(grasps, np.eye(4), None, []) is None
    assert {lean for _, lean in tried} == {0.0}
