"""Sweeps, the cache and the executors (issue: sweeps and the distributed engine)."""
import copy
import json
import os
import signal
import subprocess
import sys
import time

import distributed              # pinned (environment.txt): the Dask executor is tested, never skipped
import pytest

from admlib.records import read_record
from admlib.sweep import grid_specs, parse_range, record_path, run_sweep, thesis_specs

GEN = 6          # GA generations: enough to exercise everything, quick to run


def _specs():
    return grid_specs(["rect", "tri"], [1.0, 2.0, 3.0], [0.3, 0.7], ["velocity"], seed=1,
                      generations=GEN)


def _strip(rec):
    rec = copy.deepcopy(rec)
    rec.pop("provenance", None)
    return rec


def _records(specs, d):
    return [_strip(read_record(record_path(s, d))) for s in specs]


def test_thesis_set_is_the_listed_1800_runs():
    specs = thesis_specs()
    assert len(specs) == len(set(specs)) == 1800
    assert {s.shape for s in specs} == {"rect", "tri", "stake"}
    assert len({s.ar for s in specs}) == 100
    no2p = {(s.shape, s.mu) for s in specs if not s.two_point}
    assert no2p == {("rect", 0.3), ("rect", 0.7), ("tri", 0.3), ("tri", 0.7),
                    ("stake", 0.3), ("stake", 0.5)}
    assert sum(s.objective == "friction" for s in specs) == 300


def test_parse_range_errors():
    with pytest.raises(ValueError, match="start:stop:step"):
        parse_range("1:2")
    assert parse_range("0.2:20:0.2")[-1] == 20.0 and len(parse_range("0.2:20:0.2")) == 100


def test_dask_cluster_gives_the_same_records_as_local_processes(tmp_path):
    specs = _specs()
    assert len(specs) == 12
    local = tmp_path / "local"
    c1 = run_sweep(specs, local, workers=2, progress=False)
    assert c1 == {"done": 12, "cached": 0, "failed": 0, "total": 12}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        c2 = run_sweep(specs, tmp_path / "dask", executor=client.get_executor(), progress=False)
    assert c2["done"] == 12
    assert _records(specs, local) == _records(specs, tmp_path / "dask")
    # the summary lists every run
    rows = (local / "summary.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 12


def test_interrupted_sweep_resumes_without_partial_or_duplicate_records(tmp_path):
    d = tmp_path / "data"
    args = [sys.executable, "-m", "admlib", "sweep", "--shape", "rect,tri",
            "--ar", "1:3:1", "--mu", "0.3,0.7", "--objective", "velocity",
            "--generations", str(GEN), "--workers", "1", "--data-dir", str(d)]
    proc = subprocess.Popen(args, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline:
        n = len(list(d.glob("runs/**/*.json"))) if d.exists() else 0
        if n >= 3:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    written = list(d.glob("runs/**/*.json"))
    assert 0 < len(written) < 12, "the sweep should have been killed part-way"
    for p in written:                      # every file that exists is a whole record
        read_record(p)
    again = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    files = sorted(d.glob("runs/**/*.json"))
    assert len(files) == 12                  # one record per run: none missing, none twice
    assert not list(d.glob("runs/**/.tmp-*"))
    assert "12 runs:" in again.stderr and "cached" in again.stderr
    for p in files:
        assert read_record(p)["result"]["status"] in ("optimal", "infeasible")


def test_corrupt_record_is_detected_and_recomputed(tmp_path):
    specs = _specs()[:3]
    run_sweep(specs, tmp_path, workers=1, progress=False)
    p = record_path(specs[1], tmp_path)
    good_p = read_record(p)
    truncated = p.read_text()[:100]
    p.write_text(truncated)                                 # truncated: corrupt JSON
    q = record_path(specs[2], tmp_path)
    good_q = read_record(q)
    bad = json.loads(q.read_text())
    bad["result"]["admittance"] = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]   # not positive definite
    q.write_text(json.dumps(bad))
    logs = []
    c = run_sweep(specs, tmp_path, workers=1, progress=False, log=logs.append)
    assert c["cached"] == 1 and c["done"] == 2
    corrupt = [m for m in logs if "corrupt cache file" in m]
    assert len(corrupt) == 2
    assert sum(p.name in m and "unreadable run record" in m for m in corrupt) == 1
    assert sum(q.name in m and "not positive definite" in m for m in corrupt) == 1
    for path, good, kept in ((p, good_p, truncated), (q, good_q, json.dumps(bad))):
        assert _strip(read_record(path)) == _strip(good), path.name     # recomputed, the same
        assert path.with_suffix(".corrupt").read_text() == kept         # the bad file is kept


def test_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor
    import admlib.run
    specs = _specs()[:2]
    real = admlib.run.optimize

    def flaky(task, *a, **k):
        if task.aspect_ratio == 1.0 and task.mu == 0.3:
            raise RuntimeError("boom")
        return real(task, *a, **k)

    monkeypatch.setattr(admlib.run, "optimize", flaky)
    with ThreadPoolExecutor(1) as ex:
        c = run_sweep(specs, tmp_path, executor=ex, progress=False, log=lambda m: None)
    assert c["failed"] == 1 and c["done"] == 1
    rec = read_record(record_path(specs[0], tmp_path))
    assert rec["result"]["status"] == "failed" and "boom" in rec["result"]["error"]
