"""Engines (issue 15): the same rows on the local pool and on a 2-node Ray cluster, a killed
worker's job rerun, a raising job reported, a killed bench resumed, the missing-extra error.

The Ray cluster is real: a head and one more node, 1 CPU each, started here
(``ray.cluster_utils.Cluster``, separate raylet processes) on the loopback address only, and
``twin bench`` runs against it in a subprocess, as a user's shell would.
"""

import csv
import dataclasses
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from twin.bench.bench import Trial, run_trial
from twin.cli.main import main
from twin.scale.engine import EngineConfig, run_jobs
from twin.scale.jobs import Job
from twin.sim.tangle import TanglePile, tangle_pile

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
# Ray on this machine only: every node and driver on 127.0.0.1 (read when ray is imported)
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # no usage report to Ray's servers from the head
MARK = f"twin-test-{uuid.uuid4().hex[:8]}"  # in the environment of the processes we start
os.environ["TWIN_TEST_CLUSTER"] = MARK
BENCH = ["bench", "--piles", "c", "mixed", "--methods", "graspability", "topology",
         "--trials", "1", "--picks", "2", "--count", "6", "--seed", "300"]  # 4 jobs, 8 rows
TIMING = ("plan_ms", "motion_ms", "cycle_wall_s")


def _rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.open()))


def _without_timings(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    assert all(c.endswith(("_ms", "_wall_s")) for c in TIMING)
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _twin(*argv: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "twin.cli.main", *argv], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c
    logs = Path(c.head_node.get_session_dir_path()) / "logs"
    c.shutdown()
    said = " ".join(p.read_text() for p in logs.glob("dashboard*.log"))
    assert "Usage reporting is enabled" not in said and "usage-stats.ray.io" not in said


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    """The reference: the sweep on the local pool, 2 processes."""
    out = tmp_path_factory.mktemp("local")
    assert main([*BENCH, "--engine", "local", "--workers", "2", "--out", str(out)]) == 0
    return _rows(out / "picks.csv")


def test_ray_rows_equal_local_rows_except_timings(cluster, local_rows, tmp_path):
    p = _twin(*BENCH, "--engine", "ray", "--address", cluster.address, "--out", str(tmp_path))
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-3000:]
    ray_rows = _rows(tmp_path / "picks.csv")
    assert len(ray_rows) == 8 and list(ray_rows[0]) == list(local_rows[0])
    assert _without_timings(ray_rows) == _without_timings(local_rows)
    nodes = next(line for line in out.splitlines() if line.startswith("jobs per node (ray):"))
    assert nodes.count("(node ") == 2, nodes  # both nodes took jobs
    assert "time per job: median" in out


def _our_ray_workers() -> list[int]:
    """Pids of Ray workers running one of our jobs, in the cluster this test started."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            env = (d / "environ").read_bytes()
        except OSError:
            continue
        if cmd.startswith(b"ray::twin:bench") and f"TWIN_TEST_CLUSTER={MARK}".encode() in env:
            found.append(int(d.name))
    return found


def test_a_killed_worker_is_rerun_and_every_row_comes_once(cluster, local_rows, tmp_path):
    p = _twin(*BENCH, "--engine", "ray", "--address", cluster.address, "--out", str(tmp_path))
    deadline = time.monotonic() + 120
    while not (pids := _our_ray_workers()):
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()[1][-3000:]
        time.sleep(0.2)
    time.sleep(1.0)  # mid-job: the pile is poured, picks are running
    os.kill(pids[0], signal.SIGKILL)  # a worker in the middle of a job (its title says so)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-3000:]
    assert not Path(f"/proc/{pids[0]}").exists()
    rows = _rows(tmp_path / "picks.csv")
    keys = [(r["pile"], r["method"], r["trial"], r["pick"]) for r in rows]
    assert len(keys) == len(set(keys)) == 8
    assert _without_timings(rows) == _without_timings(local_rows)
    assert len((tmp_path / "jobs.jsonl").read_text().splitlines()) == 4  # no job twice


def test_a_raising_job_is_reported_by_name_and_seed_and_the_others_run(cluster):
    bad = Trial(pile="mixed", method="cnn", trial=0, seed=77, picks=1, count=4,  # no model
                verify=False)
    jobs = [Job(name="tangle s pile", seed=3, fn=tangle_pile,
                arg=TanglePile(kind="s", seed=3, top_k=1, count=4)),
            Job(name="bench mixed cnn trial 0", seed=77, fn=run_trial, arg=bad),
            Job(name="tangle c pile", seed=4, fn=tangle_pile,
                arg=TanglePile(kind="c", seed=4, top_k=1, count=4))]
    seen = []
    stats = run_jobs(jobs, EngineConfig(engine="ray", address=cluster.address), seen.append)
    assert sorted(d.index for d in seen) == [0, 1, 2]
    assert [d.job.seed for d in stats.failed] == [77]
    assert "needs a trained model" in (stats.failed[0].error or "")
    lines = stats.lines()
    assert any(line.startswith("FAILED bench mixed cnn trial 0 (seed 77): ValueError")
               for line in lines), lines
    ok = {d.index: d.value for d in seen if d.ok}
    here = tangle_pile(TanglePile(kind="s", seed=3, top_k=1, count=4))
    assert dataclasses.replace(ok[0], settle_wall_s=0) == dataclasses.replace(here,
                                                                             settle_wall_s=0)


def test_tangle_and_dataset_give_the_same_results_on_ray(cluster, tmp_path):
    tangle = ["tangle", "--parts", "s", "c", "--seeds", "2", "--top", "1", "--count", "4"]
    local = _twin(*tangle)
    ray = _twin(*tangle, "--engine", "ray", "--address", cluster.address)
    (lo, le), (ro, re) = local.communicate(timeout=300), ray.communicate(timeout=300)
    assert local.returncode == 0 and ray.returncode == 0, (le[-2000:], re[-2000:])
    table = lambda text: [ln for ln in text.splitlines() if ln[:4] in ("pile", "s   ", "c   ")]  # noqa: E731
    assert table(lo) == table(ro) and len(table(lo)) == 3
    data = ["dataset", "--piles", "2", "--picks", "1", "--count", "4", "--top-n", "2"]
    assert main([*data, "--out", str(tmp_path / "local")]) == 0
    ray = _twin(*data, "--engine", "ray", "--address", cluster.address,
                "--out", str(tmp_path / "ray"))
    _, err = ray.communicate(timeout=300)
    assert ray.returncode == 0, err[-2000:]
    for name in ("pile_010000.npz", "pile_010001.npz", "manifest.json"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()


def test_an_interrupted_bench_resumes_where_it_stopped(local_rows, tmp_path):
    p = _twin(*BENCH, "--engine", "local", "--workers", "1", "--out", str(tmp_path))
    journal = tmp_path / "jobs.jsonl"
    deadline = time.monotonic() + 200
    while not (journal.exists() and journal.read_text().count("\n") >= 1):
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()[1][-3000:]
        time.sleep(0.2)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    with journal.open("a") as f:
        f.write('{"key": {"job": "bench", "pile"')  # a line cut short by the kill
    again = _twin(*BENCH, "--engine", "local", "--workers", "1", "--out", str(tmp_path))
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err[-3000:]
    done_before = int(out.split(" trials from jobs.jsonl")[0].rsplit("(", 1)[1])
    assert 1 <= done_before < 4
    assert f"({4 - done_before} jobs," in out  # only the others ran
    assert _without_timings(_rows(tmp_path / "picks.csv")) == _without_timings(local_rows)


def test_engine_ray_without_ray_names_the_extra():
    code = ("import sys; sys.modules['ray'] = None\n"  # as if the scale extra were missing
            "from twin.cli.main import main\n"
            "sys.exit(main(['bench', '--engine', 'ray', '--trials', '1', '--picks', '1']))\n")
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 1 and "pip install -e '.[scale]'" in errors[0], r.stderr


def test_address_without_engine_ray_is_refused(capsys):
    assert main(["bench", "--address", "auto", "--trials", "1", "--picks", "1"]) == 2
    assert "--address needs --engine ray" in capsys.readouterr().err


def _pool_workers() -> list[int]:
    """Pids of this process's spawned pool workers."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and b"spawn_main" in cmd:
            found.append(int(d.name))
    return found


def test_a_killed_local_worker_breaks_the_pool_and_its_jobs_run_again(caplog):
    specs = [TanglePile(kind="s", seed=s, top_k=2, count=6) for s in range(6)]
    jobs = [Job(name=f"tangle s pile {s.seed}", seed=s.seed, fn=tangle_pile, arg=s)
            for s in specs]
    first_done = threading.Event()
    killed: list[int] = []

    def kill_one() -> None:  # after the first job finished: the others are running or queued
        first_done.wait(timeout=120)
        pids = _pool_workers()
        os.kill(pids[0], signal.SIGKILL)
        killed.append(pids[0])

    killer = threading.Thread(target=kill_one)
    killer.start()
    seen = []

    def on_done(d) -> None:
        seen.append(d)
        first_done.set()

    with caplog.at_level(logging.WARNING, logger="twin.scale.local"):
        stats = run_jobs(jobs, EngineConfig(workers=2), on_done)
    killer.join()
    assert killed and not stats.failed
    assert "a worker process died: running" in caplog.text
    assert sorted(d.index for d in seen) == list(range(6))  # each once
    serial = [tangle_pile(s) for s in specs]
    got = {d.index: dataclasses.replace(d.value, settle_wall_s=0) for d in seen}
    assert [got[i] for i in range(6)] == [dataclasses.replace(v, settle_wall_s=0)
                                          for v in serial]


@pytest.mark.parametrize(("address", "match", "code"), [
    ("127.0.0.1:{dead}", "cannot reach a Ray cluster at 127.0.0.1:{dead}: ", 1),  # a failure
    ("127.0.0.1:99999", "cannot reach a Ray cluster at 127.0.0.1:99999: expected HOST:PORT", 2),
    ("", "--address is empty", 2),  # usage errors
])
def test_an_unreachable_ray_address_fails_fast_in_one_line(address, match, code, tmp_path):
    """Issue 23.9 (before: 126-249 s of GCS retries, no error) and 23.15 ("" blamed "the
    local instance"): one line naming the address, well within 30 s."""
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        dead = s.getsockname()[1]
    address, match = address.format(dead=dead), match.format(dead=dead)
    t0 = time.monotonic()
    r = _twin(*BENCH, "--engine", "ray", "--address", address, "--out", str(tmp_path))
    _, err = r.communicate(timeout=120)
    assert r.returncode == code, err
    errors = [ln for ln in err.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 1 and match in errors[0], err
    assert "Traceback" not in err and time.monotonic() - t0 < 120  # generous: Python startup
