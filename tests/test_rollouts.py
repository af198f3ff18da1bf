"""The Monte Carlo rollout cache (issue 10): atomic writes, resuming, corrupt and stale
files, the summary table and its failed_in_bounds, on tiny rollout sets in a temporary
folder (admittances that need no run record: rcc and identity)."""
import csv
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from admlib.simulate import simulate, summary
from admlib.simulate import montecarlo as M
from admlib.simulate.admittances import MissingRecord, admittance

REQUIRED = ["shape", "aspect_ratio", "mu", "admittance", "starts", "assembled", "jammed",
            "stalled", "out_of_bounds", "step_limit", "time_median", "time_p95", "force_peak",
            "left_bounds", "failed_in_bounds", "theta_peak", "time_from_contact_median",
            "time_from_contact_p95"]


def _specs(starts=6, shapes=("rect",), kinds=("rcc", "identity")):
    return M.mc_specs(shapes, (6.0,), (0.3,), kinds, starts=starts)


def _run(specs, data_dir, logs=None):
    with ThreadPoolExecutor(max_workers=1) as ex:
        return M.run_rollouts(specs, data_dir, executor=ex, progress=False,
                              log=(logs.append if logs is not None else (lambda m: None)))


def _body(text):
    """A file's content without its provenance (the wall time differs run to run)."""
    d = json.loads(text)
    d.pop("provenance")
    return d


def _rows(data_dir):
    with open(data_dir / "rollouts" / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_cache_writes_resumes_and_recomputes_corrupt_and_stale_files(tmp_path):
    specs = _specs()
    paths = [M.rollout_path(s, tmp_path) for s in specs]
    c = _run(specs, tmp_path)
    assert (c["done"], c["cached"], c["failed"]) == (2, 0, 0)
    assert all(p.exists() for p in paths)
    assert not list((tmp_path / "rollouts").rglob(".tmp-*"))
    text = [p.read_text() for p in paths]

    # a rerun computes nothing and leaves the files as they were
    c = _run(specs, tmp_path)
    assert (c["done"], c["cached"]) == (0, 2)
    assert [p.read_text() for p in paths] == text

    # resume: a missing file (a run stopped before it) is the only one computed, and a
    # temporary file left by an interrupted write is removed
    paths[1].unlink()
    (paths[0].parent / ".tmp-abandoned.json").write_text("{")
    c = _run(specs, tmp_path)
    assert (c["done"], c["cached"]) == (1, 1)
    assert _body(paths[1].read_text()) == _body(text[1])     # the same seed, the same paths
    assert not list((tmp_path / "rollouts").rglob(".tmp-*"))

    # a truncated file and a valid-JSON file whose numbers were changed are both corrupt
    paths[0].write_text(text[0][: len(text[0]) // 2])
    doc = json.loads(text[1])
    doc["paths"]["time"][0] += 1.0
    paths[1].write_text(json.dumps(doc))
    logs = []
    c = _run(specs, tmp_path, logs)
    assert (c["done"], c["cached"]) == (2, 0)
    assert sum("corrupt" in m for m in logs) == 2
    assert any("checksum" in m for m in logs) and any("unreadable" in m for m in logs)
    assert [_body(p.read_text()) for p in paths] == [_body(t) for t in text]
    assert paths[0].with_suffix(".corrupt").exists()

    # stale: other starts (here more of them) recompute the file
    logs = []
    c = _run(_specs(starts=7), tmp_path, logs)
    assert c["done"] == 2 and any("stale" in m and "other starts" in m for m in logs)
    assert M.read_doc(paths[0])["starts"]["n"] == 7


def test_an_interrupted_write_leaves_the_previous_file(tmp_path, monkeypatch):
    spec = _specs()[0]
    A, src = M.resolve_admittance(spec, tmp_path)
    doc = M.run_rollout(spec, A, src)
    p = M.rollout_path(spec, tmp_path)
    M.write_doc(doc, p)
    before = p.read_text()
    doc2 = json.loads(before)
    doc2["provenance"]["elapsed_s"] = 99.0

    def boom(*a):
        raise KeyboardInterrupt

    monkeypatch.setattr(M.os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        M.write_doc(doc2, p)
    assert p.read_text() == before
    assert not list(p.parent.glob(".tmp-*"))


def test_summary_has_the_issue_columns_and_a_row_per_task_and_admittance(tmp_path):
    specs = _specs(shapes=("rect", "tri"))
    _run(specs, tmp_path)
    with open(tmp_path / "rollouts" / "summary.csv", newline="") as f:
        header = next(csv.reader(f))
    assert set(REQUIRED) <= set(header)
    rows = _rows(tmp_path)
    assert [(r["shape"], r["admittance"]) for r in rows] == [(s.shape, s.admittance) for s in specs]
    # each row against the simulator rerun on the row's starts: the outcome counts, and
    # the median insertion time from the first contact (NumPy's median; the rollout
    # files store times to ~6 digits)
    for spec, r in zip(specs, rows):
        task = spec.task()
        res = simulate(task, admittance(task, spec.admittance), M.spec_starts(spec))
        assert {k: int(r[k]) for k in M.OUTCOMES} == res.counts() and int(r["starts"]) == 6
        tfc = res.time_from_contact[np.isfinite(res.time_from_contact)]
        got = r["time_from_contact_median"]
        assert (float(got) == pytest.approx(float(np.median(tfc)), rel=1e-5) if len(tfc)
                else got == "")
    parsed = M.read_summary(tmp_path / "rollouts" / "summary.csv")
    assert parsed[0]["starts"] == 6 and isinstance(parsed[0]["mu"], float)


def test_a_run_of_some_kinds_keeps_the_other_rows_of_the_summary(tmp_path):
    """The committed summary once held only the last run's rows (the MuJoCo set's): the
    summary is of the cache, in one order, whatever ran last."""
    rcc, ident = _specs(starts=4)
    _run([ident], tmp_path)
    _run([rcc], tmp_path)
    one_by_one = (tmp_path / "rollouts" / "summary.csv").read_text()
    assert [r["admittance"] for r in _rows(tmp_path)] == ["rcc", "identity"]
    M.write_summary([], tmp_path)
    assert (tmp_path / "rollouts" / "summary.csv").read_text() == one_by_one


def test_summary_agrees_with_the_simulator_on_the_same_starts(tmp_path):
    spec = _specs(starts=10)[1]
    _run([spec], tmp_path)
    row = _rows(tmp_path)[0]
    task = spec.task()
    res = simulate(task, admittance(task, "identity"), M.spec_starts(spec))
    s = summary(res)
    for k in (*M.OUTCOMES, "left_bounds", "failed_in_bounds"):
        assert int(row[k]) == s[k], k
    assert float(row["time_median"]) == pytest.approx(s["time_median"], rel=1e-5)
    assert float(row["force_peak"]) == pytest.approx(s["force_peak"], rel=1e-5)
    assert float(row["theta_peak"]) == pytest.approx(s["theta_peak"], rel=1e-5)
    # contact phases lie between the first contact and the stop
    touched = np.isfinite(res.first_contact)
    assert np.all(res.contact_time[touched] <= res.time[touched] - res.first_contact[touched] + 1e-9)
    assert np.all(res.contact_time[~touched] == 0)
    asm = res.outcome == 0
    assert np.allclose(res.time_from_contact[asm & touched],
                       (res.time - res.first_contact)[asm & touched])


def test_failed_in_bounds_is_counted_from_the_per_path_records(tmp_path):
    spec = _specs(starts=6)[0]
    A, src = M.resolve_admittance(spec, tmp_path)
    doc = M.run_rollout(spec, A, src)
    P = doc["paths"]
    # assembled, jammed, jammed, stalled, out_of_bounds, assembled
    P["outcome"] = [0, 1, 1, 2, 3, 0]
    P["left_bounds"] = [False, False, True, False, True, True]
    P["time"] = [10.0, 4.0, 5.0, 6.0, 7.0, 20.0]
    P["first_contact"] = [4.0, 1.0, 1.0, 1.0, 1.0, None]
    doc["counts"] = {"assembled": 2, "jammed": 2, "stalled": 1, "out_of_bounds": 1,
                     "step_limit": 0}
    doc["checksum"] = M.digest(P)
    M.write_doc(doc, M.rollout_path(spec, tmp_path))
    M.write_summary([spec], tmp_path)
    row = _rows(tmp_path)[0]
    assert int(row["failed_in_bounds"]) == 2          # paths 1 and 3: failed, never left
    assert int(row["failed_after_leaving"]) == 2      # paths 2 and 4
    assert int(row["left_bounds"]) == 3
    assert float(row["time_median"]) == 15.0          # over the assembled paths only
    assert float(row["time_from_contact_median"]) == 6.0   # path 5 never touched
    assert int(row["assembled_without_contact"]) == 1
    # counts that disagree with the outcomes are a corrupt file
    doc["counts"]["jammed"] = 3
    with pytest.raises(M.RolloutError, match="counts"):
        M.check_doc(doc)


def test_malformed_documents_name_the_fault(tmp_path):
    spec = _specs(starts=4)[1]
    doc = M.run_rollout(spec, *M.resolve_admittance(spec, tmp_path))
    bad = json.loads(json.dumps(doc))
    bad["paths"]["theta_max"] = bad["paths"]["theta_max"][:3]
    with pytest.raises(M.RolloutError, match="theta_max must hold 4 values, got 3"):
        M.check_doc(bad)
    bad = json.loads(json.dumps(doc))
    bad["paths"]["outcome"][2] = 7
    bad["checksum"] = M.digest(bad["paths"])
    with pytest.raises(M.RolloutError, match="unknown outcome"):
        M.check_doc(bad)
    bad = json.loads(json.dumps(doc))
    bad["schema"] = "admlib.rollouts/0"
    with pytest.raises(M.RolloutError, match="schema"):
        M.check_doc(bad)


def test_starts_are_shared_by_the_admittances_of_a_task():
    a, b = _specs(starts=20)
    qa, qb = M.spec_starts(a), M.spec_starts(b)
    assert np.array_equal(qa, qb) and qa.shape == (20, 3)
    other = M.spec_starts(M.RolloutSpec("rect", 6.0, 0.7, "rcc", 20))
    assert not np.array_equal(qa, other)
    th = a.task().bounds.theta
    assert np.all((qa[:, 2] >= th[0]) & (qa[:, 2] <= th[1]))


def test_a_missing_run_record_is_named_before_anything_runs(tmp_path):
    with pytest.raises(MissingRecord, match="no velocity run record for rect AR 6"):
        M.run_rollouts(_specs(kinds=("identity", "velocity")), tmp_path, progress=False,
                       log=lambda m: None)
    assert not (tmp_path / "rollouts").exists() or not list((tmp_path / "rollouts").rglob("*.json"))


def test_rollouts_command(tmp_path, capsys):
    from admlib.cli import main
    args = ["rollouts", "--shape", "tri", "--ar", "6", "--mu", "0.3", "--admittance",
            "identity", "--starts", "5", "--workers", "1", "--data-dir", str(tmp_path)]
    assert main(args) == 0
    assert "2 done" in capsys.readouterr().err                  # both nominal frames
    for frame in ("tool", "world"):
        assert M.rollout_path(M.RolloutSpec("tri", 6.0, 0.3, "identity", 5, frame=frame),
                              tmp_path).exists()
    assert main(args) == 0
    assert "2 cached" in capsys.readouterr().err
    assert main(args[:-2] + ["--admittance", "stiff", "--data-dir", str(tmp_path)]) == 2


def test_a_dask_cluster_gives_the_same_files_as_a_local_executor(tmp_path):
    distributed = pytest.importorskip("distributed")
    specs = _specs(starts=5)
    _run(specs, tmp_path / "local")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        c = M.run_rollouts(specs, tmp_path / "dask", executor=client.get_executor(),
                           progress=False, log=lambda m: None)
    assert c["done"] == 2
    for s in specs:
        a, b = (M.rollout_path(s, tmp_path / d).read_text() for d in ("local", "dask"))
        assert _body(a) == _body(b)
    assert ((tmp_path / "local" / "rollouts" / "summary.csv").read_text()
            == (tmp_path / "dask" / "rollouts" / "summary.csv").read_text())


def test_a_file_of_another_simulator_version_is_recomputed(tmp_path, monkeypatch):
    specs = _specs(starts=4, kinds=("identity",))
    assert _run(specs, tmp_path)["done"] == 1
    p = M.rollout_path(specs[0], tmp_path)
    assert M.read_doc(p)["simulator"]["version"] == M.SIM_VERSION
    logs = []
    assert _run(specs, tmp_path, logs)["cached"] == 1 and not logs
    monkeypatch.setattr(M, "SIM_VERSION", M.SIM_VERSION + 1)     # the physics changed
    c = _run(specs, tmp_path, logs)
    assert c["done"] == 1 and any("stale" in m and "version" in m for m in logs), logs
    assert M.read_doc(p)["simulator"]["version"] == M.SIM_VERSION


def test_the_blas_thread_variables_are_restored(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    c = M.run_rollouts(_specs(starts=2, kinds=("identity",)), tmp_path, workers=1,
                       progress=False, log=lambda m: None)
    assert c["done"] == 1
    import os
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3" and "OMP_NUM_THREADS" not in os.environ


def test_summary_reports_frames_engine_jam_causes_and_ambiguity(tmp_path):
    specs = M.mc_specs(("rect",), (6.0,), (0.7,), ("identity",), starts=8, frames=M.FRAMES)
    _run(specs, tmp_path)
    rows = M.read_summary(tmp_path / "rollouts" / "summary.csv")
    assert [(r["nominal_frame"], r["engine"], r["protocol"]) for r in rows] == [
        ("tool", "quasistatic", "gap"), ("world", "quasistatic", "gap")]
    for r, s in zip(rows, specs):
        jam = [r[f"jammed_{k}"] for k in ("rest", "pivot", "no_mode", "no_progress")]
        assert sum(jam) == r["jammed"]
        res = simulate(s.task(), admittance(s.task(), "identity"), M.spec_starts(s),
                       nominal_frame=s.frame)
        assert list(res.jam_causes().values()) == jam
        assert r["ambiguous"] == int(np.sum(res.ambiguous > 0))
        doc = M.read_doc(M.rollout_path(s, tmp_path))
        cols = M.columns(doc)
        assert np.allclose(cols["theta_final"], res.q_final[:, 2], rtol=1e-5, atol=1e-9)
        assert list(cols["branch_text"]) == res.branch_final


def test_rcc_tuned_is_the_best_of_its_grid_on_starts_of_its_own(tmp_path, monkeypatch):
    from admlib.simulate import tuning
    from admlib.simulate.admittances import rcc_admittance
    monkeypatch.setattr(tuning, "TUNE_STARTS", 4)
    spec = M.mc_specs(("rect",), (2.0,), (0.7,), ("rcc-tuned",), starts=4)[0]
    qt, q = M.tuning_starts(spec), M.spec_starts(spec)
    assert len(qt) == 4 and not np.any(np.all(np.isclose(qt[:, None], q[None]), -1))
    task = spec.task()
    A, table = tuning.tune_rcc(task, qt, ratios=(1.0, 78.0), depths=(0.5, 1.0))
    # the choice, recomputed: success rate, then median insertion time
    scores = []
    for row in table:
        Ar = rcc_admittance(task, angular=1 / row["ratio"], depth=row["depth"] * task.length)
        r = simulate(task, Ar, qt)
        assert row["success_rate"] == np.mean(r.outcome == 0)
        scores.append((-row["success_rate"], np.nanmedian(r.insertion_time)
                       if np.isfinite(r.insertion_time).any() else np.inf))
    b = table[min(range(len(table)), key=lambda i: scores[i])]
    assert np.allclose(A, rcc_admittance(task, angular=1 / b["ratio"], depth=b["depth"] * task.length))


def test_mujoco_rcc_tuned_takes_the_quasistatic_files_tuning(tmp_path, monkeypatch):
    """The tuning is quasi-static in both engines: the MuJoCo rcc-tuned file takes the
    current quasi-static file's tuned A and grid instead of tuning again (here tuning is
    made to fail, so a second tuning would show), and without a current quasi-static
    file (another simulator version) it tunes."""
    pytest.importorskip("mujoco")
    from admlib.simulate import tuning
    monkeypatch.setattr(tuning, "TUNE_STARTS", 3)
    qs, mj = (M.mc_specs(("rect",), (6.0,), (0.3,), ("rcc-tuned",), starts=n, frames=("tool",),
                         engine=e)[0] for n, e in ((4, "quasistatic"), (2, "mujoco")))
    _run([qs], tmp_path)
    want = M.read_doc(M.rollout_path(qs, tmp_path))["admittance"]

    def boom(*a, **k):
        raise AssertionError("tuned again")
    monkeypatch.setattr(tuning, "tune_rcc", boom)
    _run([mj], tmp_path)
    got = M.read_doc(M.rollout_path(mj, tmp_path))["admittance"]
    assert got["matrix"] == want["matrix"] and got["tuning"] == want["tuning"]
    from dataclasses import asdict

    from admlib.simulate import Settings
    st = asdict(Settings())
    assert M.tuned_sibling(mj, st, tmp_path) is not None
    monkeypatch.setattr(M, "SIM_VERSION", M.SIM_VERSION + 1)    # the quasi-static file is stale
    assert M.tuned_sibling(mj, st, tmp_path) is None


def test_a_mujoco_file_of_other_contact_settings_is_recomputed(tmp_path, monkeypatch):
    """A MuJoCo file is keyed by its model and contact settings (MjSettings), not only by
    the simulator version: a change of default (here impratio) makes it stale."""
    pytest.importorskip("mujoco")
    from admlib.simulate import mjmodel
    spec = M.mc_specs(("rect",), (6.0,), (0.3,), ("identity",), starts=2, frames=("tool",),
                      engine="mujoco")
    assert _run(spec, tmp_path)["done"] == 1
    doc = M.read_doc(M.rollout_path(spec[0], tmp_path))
    pen = M.columns(doc)["penetration"]                  # MuJoCo's depth per path, W
    assert pen.shape == (2,) and np.all((pen > 0) & (pen < 0.05))
    logs = []
    assert _run(spec, tmp_path, logs)["cached"] == 1 and not logs
    old = mjmodel.MjSettings
    monkeypatch.setattr(mjmodel, "MjSettings", lambda: old(impratio=10.0))
    c = _run(spec, tmp_path, logs)
    assert c["done"] == 1 and any("stale" in m and "other settings" in m for m in logs), logs
    assert M.read_doc(M.rollout_path(spec[0], tmp_path))["settings"]["impratio"] == 10.0


def test_the_insertion_kind_reads_its_record_and_goes_stale_with_it(tmp_path):
    """``insertion`` rolls out the A of the task's insertion record (no force bound), names
    the record as its source, and is stale once the record's A changes; without a record
    it is an error naming the path."""
    from pathlib import Path
    from admlib.records import dumps
    repo = Path(__file__).resolve().parent.parent
    name = "rect-ar06.00-mu0.30-both.json"
    rec = json.loads((repo / "data" / "runs" / "rect" / "insertion" / name).read_text())
    spec = M.mc_specs(("rect",), (6.0,), (0.3,), ("insertion",), starts=3)[0]
    with pytest.raises(MissingRecord, match="no insertion record for rect AR 6 μ 0.3"):
        M.resolve_admittance(spec, tmp_path)
    p = tmp_path / "runs" / "rect" / "insertion" / name
    p.parent.mkdir(parents=True)
    p.write_text(dumps(rec))
    A, src = M.resolve_admittance(spec, tmp_path)
    assert src == f"runs/rect/insertion/{name}" and A == rec["result"]["admittance"]
    _run([spec], tmp_path)
    doc = M.read_doc(M.rollout_path(spec, tmp_path))
    assert doc["admittance"]["matrix"] == A and doc["admittance"]["kind"] == "insertion"
    rec["result"]["admittance"] = np.eye(3).tolist()
    p.write_text(dumps(rec))
    A2, _ = M.resolve_admittance(spec, tmp_path)
    logs = []
    _run([spec], tmp_path, logs)
    assert any("stale rollout file (the admittance changed)" in m for m in logs), logs
    assert M.read_doc(M.rollout_path(spec, tmp_path))["admittance"]["matrix"] == A2


def test_a_tasks_quasistatic_files_share_one_batch_and_match_one_file_at_a_time(tmp_path):
    """run_rollouts simulates the quasi-static files of one task in one batch
    (run_rollout_group); each file holds what run_rollout gives for its spec alone: the
    same outcomes, reasons and counts, the numbers to rounding, the same settings."""
    specs = M.mc_specs(("rect",), (6.0,), (0.3,), ("rcc", "identity"), starts=6,
                       frames=("tool", "world"))
    assert len(specs) == 4 and M._group_key(specs[0]) == M._group_key(specs[-1]) is not None
    c = _run(specs, tmp_path)
    assert c["done"] == 4
    for s in specs:
        got = json.loads(M.rollout_path(s, tmp_path).read_text())
        A, src = M.resolve_admittance(s, tmp_path)
        alone = M.run_rollout(s, A, src, c.get("settings"))
        assert got["counts"] == alone["counts"] and got["settings"] == alone["settings"]
        for k, v in alone["paths"].items():
            if isinstance(v[0], str) or k in ("outcome", "steps", "events", "ambiguous"):
                assert got["paths"][k] == v, k
            else:
                np.testing.assert_allclose(np.array(got["paths"][k], float), np.array(v, float),
                                           rtol=1e-9, atol=1e-12, err_msg=k)
