"""What a verified pick does next: the recovery rules as a pure policy.

``next_action(state, observation)`` maps what the cycle just saw (a camera check's verdict, a
plan without grasps, a pick that cannot be reached) to the next step and the state after it.
It touches no driver, no simulator and no file, so every rule is a table row in
``tests/test_recovery.py``:

- the tries limit: ``max_tries`` grasp attempts per cycle, then the cycle gives up
  (``returned_to_bin`` if more than one part was ever counted or a load went back into the
  bin at the lift, else ``empty_grasp``);
- the fresh-frame rule: after ``fresh_frame_after`` empty attempts on one bin frame, and after
  parts went back into the bin, the next plan uses the latest capture (failed neighbourhoods
  are forgotten);
- the staging-clear rule: a staging spot that is not empty (before the cycle, or after a pick
  counted more than one part) is picked back into the bin, at most ``max_clear_picks`` times;
  if it is still not empty, the cycle ends as a fault (the cell needs an operator). When the
  clearing of a multi-pick leaves exactly one part counted, it is re-picked into the tray;
- one part counted: it is re-picked into the output tray (``repick_attempts`` tries, counted
  over the whole cycle); a check that counts more than one after a re-pick clears the spot;
- the load check at the top of the lift ("weighed"): "several" drops the load back into the bin
  at once (no lay-down, nothing to clear; the pile changed, so the next plan uses a fresh
  frame), "none" is an empty grasp caught before the transfer; both count as a try. A load
  that is surely one part (weighed twice) may go straight to the tray ("delivered"): the
  cycle ends in success with no lay-down. One part held across its curls ("held_across",
  ``VerifyConfig.load_drop_back_gap``) is dropped back at the lift too, and tried again like
  "several", but it counts no part as several.

The executor is ``twin.cell.verified.VerifiedPicking``; it announces the ``announce`` steps to
the observers in order, then does what ``kind`` says.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

Verdict = Literal["none", "one", "several"]
VERDICTS: tuple[Verdict, ...] = ("none", "one", "several")
RecoveryAction = Literal["retry", "return_to_bin", "fresh_frame", "repick", "clear_staging",
                         "deliver"]
Stage = Literal["start", "picking", "clearing", "repicking"]
ActionKind = Literal["plan", "lay_down", "clear", "repick", "finish"]
ObservationKind = Literal["checked", "weighed", "held_across", "delivered", "no_grasp",
                          "unreachable", "chosen"]
CANNOT_CLEAR = "the staging spot cannot be cleared: the cell needs an operator"
# top-down first, then 15 and 30 deg either way about the closing direction
LEANS = (0.0, math.radians(15), -math.radians(15), math.radians(30), -math.radians(30))
DELIVERED_BY_LOAD = "one part weighed and delivered, no lay-down"
"""How the reason of a cycle delivered on the wrist load alone begins (reports count them)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RecoveryConfig:
    """What a verified cycle does when a check fails.

    Attributes:
        max_tries: grasp attempts per cycle before it gives up.
        fresh_frame_after: attempts planned on one bin frame before a fresh capture.
        exclusion_radius: a failed grasp's neighbourhood [m] skipped for the rest of the frame.
        max_clear_picks: picks to clear the staging spot back into the bin.
        return_clearance: height [m] above the emptiest bin area where parts are released.
        repick_attempts: picks tried to take a single part from the staging spot.
        spot_candidates: ranked staging-spot grasps tried for a checked plan per pick (more
            than the bin's: a part on the open table has few, and the tray's and the bin's
            walls next to the spot veto many).
        spot_leans: leans about the closing direction [rad] tried in order, each over all
            staging-spot candidates, until one plans and passes the motion check; the first
            is 0 (top-down), so a lean is taken only when no candidate plans top-down
            (``planner.motion.ik.leaned_grasp_pose``): the top-down hand reaches only so far
            from the shoulder, and beside a wall its body strikes the wall.
        bin_leans: the same for bin picks, over the bin's ranked candidates: a lean is
            taken only when none plans top-down. A part alone in the bin's far corner is out
            of the top-down hand's reach, and without a lean the cell repeated "unreachable"
            until it stopped for an operator.
        hang_shakes: wrist shakes over the tray for a part that still hangs on the open hand
            after the release (``twin.cell.hanging``; needs a wrist force sensor); 0 = end
            the cycle as a fault at once.
        hang_roll: the wrist roll of a shake, each way [rad].
        clump_shakes: wrist shakes at the top of a bin lift that weighs more than one part
            (a neighbour hooked on the grasped part), over the bin, before the load is let
            go back into it: what falls off falls back where it came from, and a hand that
            then weighs one part goes on as a single; 0 (default; measured, it did not pay
            in the twin) = open over the bin at once.
        clump_roll: the wrist turn of such a shake, each way [rad].
        clump_joint: the wrist joint such a shake turns: "roll" (J5, about the hand's
            axis) or "pitch" (J4, which swings the hand and what hangs from it).
    """

    max_tries: int = 3
    fresh_frame_after: int = 2
    exclusion_radius: float = 0.03
    max_clear_picks: int = 4
    return_clearance: float = 0.10
    repick_attempts: int = 3
    spot_candidates: int = 10
    spot_leans: tuple[float, ...] = LEANS
    bin_leans: tuple[float, ...] = LEANS
    hang_shakes: int = 2
    hang_roll: float = 0.5
    clump_shakes: int = 0  # off: in the twin it did not pay (docs/verify.md 3b)
    clump_roll: float = 0.5
    clump_joint: Literal["roll", "pitch"] = "roll"

    def __post_init__(self) -> None:
        if self.max_tries < 1 or self.fresh_frame_after < 1 or self.repick_attempts < 1:
            raise ValueError("max_tries, fresh_frame_after and repick_attempts must be >= 1")
        if self.exclusion_radius < 0 or self.max_clear_picks < 1 or self.return_clearance <= 0:
            raise ValueError("exclusion_radius >= 0, max_clear_picks >= 1, "
                             "return_clearance > 0 required")
        if self.spot_candidates < 1 or not self.spot_leans or not self.bin_leans or any(
                not abs(a) < math.pi / 2 for a in (*self.spot_leans, *self.bin_leans)):
            raise ValueError("spot_candidates >= 1 and at least one lean of each kind, each "
                             "within (-90, 90) deg, required")
        for name in ("hang", "clump"):
            shakes, roll = getattr(self, f"{name}_shakes"), getattr(self, f"{name}_roll")
            if shakes < 0 or not (math.isfinite(roll) and 0 < roll <= math.pi / 2):
                raise ValueError(f"{name}_shakes >= 0 and 0 < {name}_roll <= pi/2 rad "
                                 f"required, got {shakes} and {roll}")
        if self.clump_joint not in ("roll", "pitch"):
            raise ValueError(f"clump_joint must be roll or pitch, got {self.clump_joint!r}")


@dataclass(frozen=True, slots=True)
class Recovery:
    """A recovery step the cycle takes (told to the observers).

    Attributes:
        action: "retry" (next candidate), "return_to_bin", "fresh_frame", "repick" (the single
            part from staging to the tray), "clear_staging" or "deliver" (a load weighed as
            surely one part, straight to the tray).
        reason: why.
    """

    action: RecoveryAction
    reason: str


@dataclass(frozen=True, slots=True)
class RecoveryState:
    """Where a verified cycle stands.

    Attributes:
        stage: "start" (the staging spot is checked first), "picking" (from the bin),
            "clearing" (staging spot back into the bin), "repicking" (one part to the tray).
        tries: grasp attempts from the bin so far (each laid on the staging spot).
        on_frame: attempts planned on the current bin frame.
        several: some check counted more than one part this cycle.
        returned: a load went back into the bin at the top of a lift this cycle (it weighed
            several, or one part was held across).
        clear_picks: picks of the current clearing so far.
        repicks: re-pick attempts so far.
        clearing_after: why the current clearing began: "start" (the spot was not empty
            before the cycle) or "several" (a pick laid down more than one part).
    """

    stage: Stage = "start"
    tries: int = 0
    on_frame: int = 0
    several: bool = False
    returned: bool = False
    clear_picks: int = 0
    repicks: int = 0
    clearing_after: Literal["start", "several"] = "start"


@dataclass(frozen=True, slots=True)
class Observation:
    """What the step the policy asked for came to.

    Attributes:
        kind: "checked" (a camera check of the staging spot: ``verdict``), "weighed" (the
            load check at the top of a bin lift said ``verdict`` "none" or "several" and the
            load went back into the bin; "one" goes on to the lay-down), "held_across" (the
            load weighed one part, but the fingers hold it across its curls, where it slips
            out in a transfer: it went back into the bin at the lift), "delivered" (the
            load weighed surely one part and went straight to the tray), "no_grasp" (the
            bin plan has no grasp: ``reason`` is the planner's), "unreachable" (no candidate
            has a checked plan) or "chosen" (a bin candidate has one).
        verdict: the check's verdict (kind "checked" only).
        reason: the planner's reason (kind "no_grasp"), or why the last candidate was skipped
            (kind "unreachable", if known).
    """

    kind: ObservationKind
    verdict: Verdict | None = None
    reason: str | None = None


@dataclass(frozen=True, slots=True)
class Action:
    """The next step.

    Attributes:
        kind: "plan" (rank the bin frame's grasps, choose the first reachable one outside the
            failed neighbourhoods), "lay_down" (execute it onto the staging spot and check),
            "clear" (one pick from the staging spot back into the bin, then check), "repick"
            (one pick of the single part into the tray, then check) or "finish".
        state: the state after this step.
        announce: recovery steps to tell the observers first, in order.
        exclude_last: mark the last tried grasp's neighbourhood as failed on this frame.
        fresh_frame: plan again on the latest capture and forget the failed neighbourhoods
            (after ``announce``).
        outcome, reason: the cycle's outcome and its reason (kind "finish" only).
    """

    kind: ActionKind
    state: RecoveryState
    announce: tuple[Recovery, ...] = ()
    exclude_last: bool = False
    fresh_frame: bool = False
    outcome: str | None = None
    reason: str | None = None


def verdict_of(count: int) -> Verdict:
    """The verdict of ``count`` >= 0 parts counted on the staging spot."""
    return VERDICTS[min(count, 2)]


def _finish(state: RecoveryState, outcome: str, reason: str | None,
            **kw: object) -> Action:
    return Action(kind="finish", state=state, outcome=outcome, reason=reason, **kw)  # type: ignore[arg-type]


def _give_up(state: RecoveryState) -> str:
    return "returned_to_bin" if state.several or state.returned else "empty_grasp"


def _dropped_back(state: RecoveryState, cfg: RecoveryConfig, why: str, *,
                  several: bool) -> Action:
    """The load went back into the bin at the top of the lift (``why``): the pile changed,
    so the next try plans on a fresh frame, away from this grasp."""
    state = dataclasses.replace(state, several=state.several or several, returned=True,
                                on_frame=0)
    return _plan_or_give_up(state, cfg, exclude_last=True, fresh_frame=True, announce=(
        Recovery("return_to_bin", f"{why}: dropped back into the bin at the lift"),
        Recovery("fresh_frame", "the pile changed")))


def _clear_several(state: RecoveryState, cfg: RecoveryConfig, *,
                   exclude_last: bool = False) -> Action:
    """Clear a spot that holds more than one part into the bin, one more clearing pick (a
    fault once ``max_clear_picks`` are spent; from the bin none has been made yet)."""
    if state.clear_picks >= cfg.max_clear_picks:
        return _finish(state, "fault", CANNOT_CLEAR)
    return Action(kind="clear", state=dataclasses.replace(
        state, stage="clearing", several=True, clear_picks=state.clear_picks + 1,
        clearing_after="several"),
        announce=(Recovery("return_to_bin", "more than one part counted"),),
        exclude_last=exclude_last)


def _plan_or_give_up(state: RecoveryState, cfg: RecoveryConfig, **kw: object) -> Action:
    """The next attempt while tries remain, else the end of the cycle."""
    picking = dataclasses.replace(state, stage="picking")
    if state.tries < cfg.max_tries:
        return Action(kind="plan", state=picking, **kw)  # type: ignore[arg-type]
    return _finish(picking, _give_up(state), f"{state.tries} tries without a single part", **kw)


def next_action(state: RecoveryState, observation: Observation,
                cfg: RecoveryConfig | None = None) -> Action:
    """The step after ``observation`` in ``state`` (the rules of the module docstring).

    Raises:
        ValueError: an observation that cannot happen in ``state`` (a check verdict missing,
            a bin plan outcome while clearing, ...).
    """
    cfg = cfg or RecoveryConfig()
    kind, verdict = observation.kind, observation.verdict
    if kind in ("checked", "weighed") and verdict is None:
        raise ValueError(f"a {kind!r} observation needs its verdict")
    if kind == "weighed" and (state.stage != "picking" or verdict == "one"):
        raise ValueError("a load check ends a bin lift early only with 'none' or 'several'")
    if kind == "held_across" and state.stage != "picking":
        raise ValueError("only a bin lift is dropped back for a hold across the part")
    if state.stage == "start":
        if kind != "checked":
            raise ValueError(f"the cycle starts with a staging check, not {kind!r}")
        if verdict == "none":
            return Action(kind="plan", state=dataclasses.replace(state, stage="picking"))
        return Action(kind="clear", state=dataclasses.replace(
            state, stage="clearing", clear_picks=1, clearing_after="start"),
            announce=(Recovery("clear_staging", "the staging spot is not empty"),))
    if state.stage == "clearing":
        return _clearing(state, observation, cfg)
    if state.stage == "repicking":
        return _repicking(state, observation, cfg)
    return _picking(state, observation, cfg)


def _picking(state: RecoveryState, obs: Observation, cfg: RecoveryConfig) -> Action:
    if obs.kind == "no_grasp":
        if state.tries == 0:
            return _finish(state, "no_grasp", obs.reason)
        return _finish(state, _give_up(state), "no grasp left")
    if obs.kind == "unreachable":
        if state.tries == 0:
            last = f" (last skip: {obs.reason})" if obs.reason else ""
            return _finish(state, "unreachable",
                           "no reachable grasp outside the failed neighbourhoods" + last)
        return _finish(state, _give_up(state), "no reachable grasp left")
    if obs.kind == "chosen":
        return Action(kind="lay_down", state=dataclasses.replace(
            state, tries=state.tries + 1, on_frame=state.on_frame + 1))
    if obs.kind == "delivered":
        outcome = "success" if state.tries == 1 else "success_after_retry"
        return _finish(state, outcome,
                       f"{DELIVERED_BY_LOAD} (try {state.tries})")
    if obs.kind == "held_across":
        return _dropped_back(state, cfg, "one part, held across its curls", several=False)
    if obs.kind == "weighed" and obs.verdict == "several":
        return _dropped_back(state, cfg, "the wrist weighed more than one part", several=True)
    if obs.verdict == "one":
        return Action(kind="repick", state=dataclasses.replace(state, stage="repicking",
                                                               repicks=1))
    if obs.verdict == "several":
        return _clear_several(state, cfg, exclude_last=True)
    announce = [Recovery("retry", "nothing counted on the staging spot (empty grasp)"
                         if obs.kind == "checked" else
                         "nothing in the hand at the top of the lift (empty grasp)")]
    fresh = state.on_frame >= cfg.fresh_frame_after
    if fresh:
        announce.append(Recovery("fresh_frame", f"{state.on_frame} tries on one frame"))
        state = dataclasses.replace(state, on_frame=0)
    return _plan_or_give_up(state, cfg, announce=tuple(announce), exclude_last=True,
                            fresh_frame=fresh)


def _clearing(state: RecoveryState, obs: Observation, cfg: RecoveryConfig) -> Action:
    if obs.kind == "unreachable":  # no grasp on the staging spot can be reached
        return _finish(state, "fault", CANNOT_CLEAR, announce=(
            Recovery("clear_staging", "no reachable grasp on the staging spot"),))
    if obs.kind != "checked":
        raise ValueError(f"clearing the staging spot cannot observe {obs.kind!r}")
    if (obs.verdict == "one" and state.clearing_after == "several"
            and state.repicks < cfg.repick_attempts):
        # one part of a multi-pick is left: it is counted, so deliver it instead of carrying
        # it back (a part left over from an earlier cycle's failed re-pick goes to the bin)
        return Action(kind="repick", state=dataclasses.replace(
            state, stage="repicking", repicks=state.repicks + 1))
    if obs.verdict != "none":
        if state.clear_picks >= cfg.max_clear_picks:
            return _finish(state, "fault", CANNOT_CLEAR)
        return Action(kind="clear",
                      state=dataclasses.replace(state, clear_picks=state.clear_picks + 1))
    cleared = dataclasses.replace(state, on_frame=0, clear_picks=0)
    if state.clearing_after == "start":  # before any try: plan on the cleared scene
        return Action(kind="plan", state=dataclasses.replace(cleared, stage="picking"),
                      fresh_frame=True)
    return _plan_or_give_up(cleared, cfg, fresh_frame=True,
                            announce=(Recovery("fresh_frame", "the pile changed"),))


def _repicking(state: RecoveryState, obs: Observation, cfg: RecoveryConfig) -> Action:
    failed = "one part counted but the staging re-pick failed"
    if obs.kind == "unreachable":
        return _finish(state, "unreachable", failed)
    if obs.kind != "checked":
        raise ValueError(f"a re-pick cannot observe {obs.kind!r}")
    if obs.verdict == "none":
        outcome = "success" if state.tries == 1 else "success_after_retry"
        return _finish(state, outcome, f"one part counted and delivered (try {state.tries})")
    if obs.verdict == "several":  # the re-pick disturbed more parts onto the spot: clear it
        return _clear_several(state, cfg)
    if state.repicks >= cfg.repick_attempts:
        return _finish(state, "unreachable", failed)
    return Action(kind="repick", state=dataclasses.replace(state, repicks=state.repicks + 1))
