"""Learning on the job: verified cycles on a part shape the shipped model has never seen, the
ranker fine-tuned from their camera verdicts only, the first-try rate on held-out piles.

The shipped model refuses a pile of parts it was not trained on, so round 0 plans with plain
graspability (what the cell does with a new part before it has learned anything). Each round
then runs ``--cycles`` verified cycles (``twin pick``, camera check on, fresh pile seeds from
``--train-seed``) with the current method, fine-tunes the *shipped* model on every attempt
recorded so far (``twin.learn.from_runs``: camera verdict "one" -> 1, else 0), and measures
the new model's first-try single rate on the same held-out repour piles (``--eval-seed``,
never used for learning), paired with graspability. The same runs labelled by the twin's
oracle instead (the lift judge's count stored beside each verdict) give the upper bound, so
the gap says what camera-only labels cost.

    python benchmarks/learning_curve.py --parts u_hook --rounds 2 --cycles 60 --eval-picks 30

Writes ``curve.json``, ``curve.md`` and ``curve.png`` (OpenCV drawing) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from planner.grasp.ranker_model import SHIPPED_MODEL, read_model  # noqa: E402
from twin.bench.bench import Trial, is_single, run_trial, sign_test, wilson  # noqa: E402
from twin.cell.attempts import ATTEMPTS  # noqa: E402
from twin.cli.main import main as twin  # noqa: E402
from twin.learn.context import part_set  # noqa: E402
from twin.learn.from_runs import FINE_TUNE, learn_from_runs  # noqa: E402
from twin.learn.mlp import fit  # noqa: E402
from twin.learn.ranker import write_model  # noqa: E402


def oracle_model(runs: list[Path], out: Path, parts: str) -> None:
    """The upper bound: the same fine-tuning, labels from the twin's oracle (one lifted)."""
    weights, meta = read_model(SHIPPED_MODEL)
    xs, ys = [], []
    for run in runs:
        for line in (run / ATTEMPTS).read_text().splitlines():
            rec = json.loads(line)
            if rec.get("features") and rec.get("judge_n_lifted") is not None:
                xs.append(rec["features"])
                ys.append(float(rec["judge_n_lifted"] == 1))
    tuned = fit(np.asarray(xs, np.float32), np.asarray(ys), FINE_TUNE, start=weights)
    on = {**meta["trained_on"], "parts": {**meta["trained_on"]["parts"], **part_set(parts)}}
    write_model(out, tuned, {**{k: v for k, v in meta.items() if k not in ("format",
                                                                            "format_version")},
                             "trained_on": on, "generation": 1,
                             "fine_tune": {"labels": "oracle (study upper bound)",
                                           "attempts": len(ys)}})


def evaluate(parts: str, method: str, model: Path | None, seed: int, picks: int) -> list[bool]:
    """First-try single of ``picks`` repour picks (unverified: the oracle measures)."""
    trial = Trial(pile=parts, method=method, trial=0, seed=seed, picks=picks, verify=False,
                  protocol="repour", model=str(model) if model else None)
    return [is_single(r) for r in run_trial(trial)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", default="u_hook")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--cycles", type=int, default=60, help="verified cycles per round")
    p.add_argument("--cycles-per-run", type=int, default=10)
    p.add_argument("--eval-picks", type=int, default=30)
    p.add_argument("--train-seed", type=int, default=30000)
    p.add_argument("--eval-seed", type=int, default=95000)
    p.add_argument("--out", type=Path, default=Path("logs/learning_curve"))
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    runs: list[Path] = []
    base = evaluate(args.parts, "graspability", None, args.eval_seed, args.eval_picks)
    rows = [{"cycles": 0, "labels": "none (graspability)", "single": int(sum(base)),
             "picks": len(base), "vs_graspability": "", "p": None}]
    method, model = "graspability", None
    done = 0
    for r in range(1, args.rounds + 1):
        logs = args.out / f"round{r}"
        for k in range(0, args.cycles, args.cycles_per_run):
            argv = ["pick", "--parts", args.parts, "--count", "10", "--cycles",
                    str(min(args.cycles_per_run, args.cycles - k)), "--method", method,
                    "--seed", str(args.train_seed + done + k), "--logs", str(logs),
                    "--max-failures", str(args.cycles_per_run)]  # failures are data here
            if model is not None:
                argv += ["--model", str(model)]
            twin(argv)
        done += args.cycles
        runs = sorted(q.parent for q in args.out.glob(f"round*/*/{ATTEMPTS}"))
        camera = args.out / f"camera_r{r}.npz"
        oracle = args.out / f"oracle_r{r}.npz"
        learn_from_runs(runs, camera, force=True)
        oracle_model(runs, oracle, args.parts)
        for labels, path in (("camera verdict", camera), ("oracle (upper bound)", oracle)):
            got = evaluate(args.parts, "learned", path, args.eval_seed, args.eval_picks)
            win = sum(g and not b for g, b in zip(got, base, strict=True))
            loss = sum(b and not g for g, b in zip(got, base, strict=True))
            rows.append({"cycles": done, "labels": labels, "single": int(sum(got)),
                         "picks": len(got), "vs_graspability": f"+{win} / -{loss}",
                         "p": round(sign_test(win, loss), 4)})
        method, model = "learned", camera  # the next round collects with the camera model
        report(rows, args)  # after every round: a stopped run keeps its rounds


def report(rows: list[dict], args: argparse.Namespace) -> None:
    """Write curve.json, curve.md and curve.png."""
    (args.out / "curve.json").write_text(json.dumps(rows, indent=1))
    lines = [f"Learning on the job, parts {args.parts}: first try single on {args.eval_picks} "
             f"held-out repour piles (seeds from {args.eval_seed}), paired with graspability", "",
             "| verified cycles | labels | first try single (Wilson 95 %) | vs graspability | p |",
             "|---|---|---|---|---|"]
    for row in rows:
        lo, hi = wilson(row["single"], row["picks"])
        lines.append(f"| {row['cycles']} | {row['labels']} | {row['single']}/{row['picks']} "
                     f"({row['single'] / row['picks']:.0%}, {lo:.0%}-{hi:.0%}) | "
                     f"{row['vs_graspability']} | {row['p'] if row['p'] is not None else ''} |")
    (args.out / "curve.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(rows, args.out / "curve.png", args.parts)


def plot(rows: list[dict], path: Path, parts: str) -> None:
    """First-try rate over verified cycles, camera labels and oracle labels (OpenCV)."""
    import cv2

    w, h, left, bottom, top = 640, 400, 60, 50, 40
    img = np.full((h, w, 3), 255, np.uint8)
    xmax = max(r["cycles"] for r in rows) or 1
    def x(c: float) -> int:
        return int(left + c / xmax * (w - left - 30))

    def y(r: float) -> int:
        return int(h - bottom - r * (h - bottom - top))

    for r in np.linspace(0, 1, 6):
        cv2.line(img, (left, y(r)), (w - 30, y(r)), (225, 225, 225), 1)
        cv2.putText(img, f"{r:.0%}", (10, y(r) + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    for n, (labels, colour) in enumerate((("camera verdict", (200, 120, 40)),
                                          ("oracle (upper bound)", (60, 60, 200)))):
        pts = [rows[0]] + [q for q in rows if q["labels"] == labels]
        xy = [(x(q["cycles"]), y(q["single"] / q["picks"])) for q in pts]
        for a, b in zip(xy, xy[1:], strict=False):
            cv2.line(img, a, b, colour, 2)
        for q, pt in zip(pts, xy, strict=True):
            lo, hi = wilson(q["single"], q["picks"])
            cv2.line(img, (pt[0] + 3 * n, y(lo)), (pt[0] + 3 * n, y(hi)), colour, 1)
            cv2.circle(img, pt, 4, colour, -1)
        cv2.putText(img, labels, (left + 10 + 230 * n, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    colour, 1)
    for q in rows:
        cv2.putText(img, str(q["cycles"]), (x(q["cycles"]) - 8, h - bottom + 20),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, f"{parts}: first try single vs verified cycles learned from (95% CI)",
                (left, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (80, 80, 80), 1)
    cv2.imwrite(str(path), img)

if __name__ == "__main__":
    main()
