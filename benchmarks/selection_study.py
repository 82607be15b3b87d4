"""Which grasp-selection rule picks one part most often, on the very same pile states?

Reads a ``twin dataset`` folder (schema 2: in every pile state each of the best ``top_n``
graspability candidates and the topology method's best grasp was tried from a snapshot and
labelled by the oracle) and scores selection rules state by state, so the comparison has no
pile-to-pile noise:

    python benchmarks/selection_study.py /path/to/dataset [--model model.pt]

Rules: graspability's best labelled candidate, topology's best (its grasp only: states where
it was unreachable do not count for it), a uniform choice among the candidates,
the lowest E among candidates with G >= f * G_max, and (with ``--model``) the CNN's best.
"Oracle" is the best any candidate could do (an upper bound). Only states in which the rule's
choice was labelled count for that rule; the candidate rules, like the pick cycle, skip
unlabelled (unreachable) candidates.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from twin.learn.dataset import load_dataset  # noqa: E402

State = dict[str, np.ndarray]  # arrays of one state's labelled tries


def _states(a: dict[str, np.ndarray], kinds: dict[int, str]) -> list[tuple[str, State]]:
    key = a["pile_seed"] * 1000 + a["state"]
    out = []
    for k in np.unique(key):
        idx = np.flatnonzero(key == k)
        out.append((kinds[int(a["pile_seed"][idx[0]])], {n: v[idx] for n, v in a.items()}))
    return out


def rule_graspability(s: State) -> int | None:
    """Graspability's best labelled candidate (the cycle skips unreachable ones too)."""
    cand = np.flatnonzero(s["rank"] >= 0)
    return int(cand[np.argmin(s["rank"][cand])]) if cand.size else None


def rule_topology(s: State) -> int | None:
    hit = np.flatnonzero(s["topology_top"] == 1)
    return int(hit[0]) if hit.size else None


def rule_min_e(floor: float) -> Callable[[State], int | None]:
    def rule(s: State) -> int | None:
        cand = np.flatnonzero(s["rank"] >= 0)
        if cand.size == 0:
            return None
        g = s["graspability"][cand]
        ok = cand[g >= floor * g.max()]
        e_ok = np.nan_to_num(s["entanglement"][ok], nan=0.0)
        return int(ok[np.lexsort((s["rank"][ok], e_ok))[0]])

    return rule


def rule_product(power: float) -> Callable[[State], int | None]:
    def rule(s: State) -> int | None:
        cand = np.flatnonzero(s["rank"] >= 0)
        if cand.size == 0:
            return None
        e = np.nan_to_num(s["entanglement"][cand], nan=0.0)
        return int(cand[np.argmax(s["graspability"][cand] * (1.0 - e) ** power)])

    return rule


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--model", type=Path, help="a twin train model: add the CNN's rule")
    args = ap.parse_args()
    manifest, a = load_dataset(args.data)
    kinds = {int(p["seed"]): str(p["kind"]) for p in manifest["piles"]}
    rules: dict[str, Callable[[State], int | None]] = {
        "graspability best": rule_graspability,
        "topology best": rule_topology,
        **{f"min E, G >= {f:.1f} G_max": rule_min_e(f) for f in (0.0, 0.6, 0.8, 0.9)},
        **{f"max G (1 - E)^{p:g}": rule_product(p) for p in (1, 2, 4)},
    }
    if args.model:
        from planner.grasp.learned import CnnRanker
        from planner.grasp.patches import FEATURES

        ranker = CnnRanker.load(args.model)
        val_piles = ranker.meta.get("val_piles", [])
        val = set(val_piles) if isinstance(val_piles, list) else set()
        if val:  # score on the model's held-out piles only: training piles flatter it
            keep = np.isin(a["pile_seed"], sorted(val))
            a = {k: v[keep] for k, v in a.items()}
            print(f"(the model's {len(val)} validation piles only)")
        feats = np.stack([a[f] for f in FEATURES], axis=1).astype(np.float32)
        a["cnn"] = ranker.predict_patches(a["patch"], feats)

        def rule_cnn(s: State) -> int | None:
            cand = np.flatnonzero(s["rank"] >= 0)
            return int(cand[np.argmax(s["cnn"][cand])]) if cand.size else None

        rules["CNN best"] = rule_cnn
    states = _states(a, kinds)
    print(f"{len(states)} pile states, {a['label'].size} labelled tries "
          f"({a['label'].mean():.0%} single)\n")
    kinds_order = ["c", "s", "mixed", "all"]
    print("| rule | " + " | ".join(kinds_order) + " |")
    print("|---|" + "---|" * len(kinds_order))
    for name, rule in [*rules.items(), ("uniform among candidates", None),
                       ("oracle (best candidate)", None)]:
        cells = []
        for kind in kinds_order:
            wins = n = 0.0
            for k, s in states:
                if kind != "all" and k != kind:
                    continue
                if name.startswith("uniform"):
                    cand = s["rank"] >= 0
                    if cand.any():
                        wins, n = wins + s["label"][cand].mean(), n + 1
                    continue
                if name.startswith("oracle"):
                    wins, n = wins + s["label"].max(), n + 1
                    continue
                i = rule(s)
                if i is not None:
                    wins, n = wins + s["label"][i], n + 1
            cells.append(f"{wins / n:.1%} of {int(n)}" if n else "-")
        print(f"| {name} | " + " | ".join(cells) + " |")
    print("\npaired against graspability's best, states where both were labelled "
          "(rule single & baseline not / baseline single & rule not):")
    for name, rule in rules.items():
        better = worse = 0
        for _, s in states:
            i, j = rule(s), rule_graspability(s)
            if i is None or j is None:
                continue
            better += int(s["label"][i] > s["label"][j])
            worse += int(s["label"][i] < s["label"][j])
        print(f"  {name}: +{better} / -{worse}")
    # does E at the grasp predict failure? (AUC of -E for 'single')
    from twin.learn.train import roc_auc

    e = a["entanglement"]
    ok = ~np.isnan(e)
    auc = roc_auc(a["label"][ok], -e[ok])
    print(f"\nAUC of -E for a single pick over all tries: {auc:.3f}" if auc is not None
          else "")
    auc_g = roc_auc(a["label"], a["graspability"])
    print(f"AUC of G for a single pick over all tries: {auc_g:.3f}" if auc_g else "")
    rate = {o: float(np.mean(a["outcome"] == o)) for o in ("success", "multi_pick",
                                                           "empty_grasp")}
    print("outcomes: " + ", ".join(f"{o} {r:.0%}" for o, r in rate.items())
          + f"; NaN E in {math.fsum(~ok) / max(1, e.size):.0%} of tries")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
