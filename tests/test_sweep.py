"""Sweeps, the cache and the executors (issue: sweeps and the distributed engine)."""
import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import distributed              # pinned (environment.txt): the Dask executor is tested, never skipped
import pytest

from admlib.records import read_record
from admlib.sweep import grid_specs, parse_range, record_path, run_sweep, thesis_specs

ROOT = Path(__file__).resolve().parents[1]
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
    specs = [s for k, s in enumerate(_specs()) if k in (0, 3, 4, 7, 8, 11)]   # half: quick
    assert len(specs) == 6 and {(s.shape, s.mu) for s in specs} == {
        (sh, mu) for sh in ("rect", "tri") for mu in (0.3, 0.7)}
    local = tmp_path / "local"
    c1 = run_sweep(specs, local, workers=2, progress=False)
    assert c1 == {"done": 6, "cached": 0, "failed": 0, "total": 6}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        c2 = run_sweep(specs, tmp_path / "dask", executor=client.get_executor(), progress=False)
    assert c2["done"] == 6
    assert _records(specs, local) == _records(specs, tmp_path / "dask")
    # the summary lists every run
    rows = (local / "summary.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 6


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


def test_a_sweep_merges_its_rows_into_the_summary(tmp_path):
    """A sweep of a few runs replaces their rows of summary.csv and keeps every other one
    (issue 18 item 3: a one-run sweep once truncated the 1,800-line summary)."""
    import csv
    from admlib.sweep import SUMMARY_FIELDS, write_summary
    specs = grid_specs(["rect"], [1.0, 2.0], [0.3], ["velocity"], seed=1, generations=2)
    run_sweep(specs, tmp_path, workers=1, progress=False)
    out = tmp_path / "summary.csv"
    before = list(csv.DictReader(out.open()))
    assert [r["aspect_ratio"] for r in before] == ["1", "2"]
    # a row of another run (not in this sweep) and a stale row of a run of this sweep
    other = {k: "" for k in SUMMARY_FIELDS}
    other.update(shape="tri", aspect_ratio="9", mu="0.3", file="runs/tri/velocity/x.json")
    stale = {**before[0], "vm_worst": "123"}
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, SUMMARY_FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows([stale, other, before[1]])
    c = run_sweep(specs[:1], tmp_path, workers=1, progress=False)      # a one-run sweep
    assert c["cached"] == 1
    rows = list(csv.DictReader(out.open()))
    assert [r["file"] for r in rows] == [before[0]["file"], other["file"], before[1]["file"]]
    assert rows[0] == before[0] and rows[1] == other and rows[2] == before[1]
    # rebuilding from the same records gives the same bytes
    text = out.read_text()
    write_summary(specs, tmp_path)
    assert out.read_text() == text


def test_the_pool_restores_the_blas_environment(monkeypatch):
    from admlib.sweep import BLAS_VARS, pool
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    with pool(None, 1) as ex:
        assert ex.submit(os.getenv, "OMP_NUM_THREADS").result() == "1"
        assert all(os.environ[v] == "1" for v in BLAS_VARS)
    assert os.environ["OMP_NUM_THREADS"] == "7" and "MKL_NUM_THREADS" not in os.environ


def _default_sigint():
    """In the child: Ctrl-C's default action (a shell without job control starts
    background commands, and so this test's runner, with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_ctrl_c_ends_a_sweep_with_one_line_and_no_partial_file(tmp_path):
    """SIGINT to the sweep (the parent only, so its worker keeps running unless the parent
    ends it): one line, exit status 130, no record and no temporary file."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "admlib", "sweep", "--shape", "rect", "--ar",
                          "4.6", "--mu", "0.7", "--objective", "velocity", "--workers", "1",
                          "--data-dir", str(tmp_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env, preexec_fn=_default_sigint)
    deadline = time.time() + 900
    while not _children(p.pid) and time.time() < deadline:     # the worker is running
        assert p.poll() is None, p.communicate()
        time.sleep(0.5)
    assert _children(p.pid)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=900)
    assert p.returncode == 130
    assert err == "interrupted\n" and out == ""
    assert [f for f in tmp_path.rglob("*") if f.is_file()] == []


@pytest.mark.parametrize("field,value,why", [
    (("provenance", "admlib"), "0.0.9", "computed by admlib 0.0.9, not"),
    (("certification", "method"), "grid/0", "certified by 'grid/0', not"),
])
def test_a_stale_cache_entry_is_recomputed(tmp_path, field, value, why):
    """Item 19: a record of another code version or certification method is not reused."""
    from admlib import __version__
    from admlib.records import write_record
    from admlib.selection.certify import METHOD
    specs = grid_specs(["rect"], [1.0], [0.3], ["velocity"], seed=1, generations=2)
    run_sweep(specs, tmp_path, workers=1, progress=False)
    p = record_path(specs[0], tmp_path)
    rec = read_record(p)
    assert rec["provenance"]["admlib"] == __version__ and rec["certification"]["method"] == METHOD
    rec[field[0]][field[1]] = value
    write_record(rec, p)
    logs = []
    c = run_sweep(specs, tmp_path, workers=1, progress=False, log=logs.append)
    assert c["done"] == 1 and c["cached"] == 0
    assert any("stale cache file" in m and why in m for m in logs)
    fresh = read_record(p)
    assert fresh["provenance"]["admlib"] == __version__
    assert fresh["certification"]["method"] == METHOD
    assert run_sweep(specs, tmp_path, workers=1, progress=False)["cached"] == 1
