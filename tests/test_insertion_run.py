"""``optimize --objective insertion`` (admlib.insertion_run; docs/theory.md §17.9): the
record against its JSON Schema, what it says it showed against a rerun of its A, and bad
input refused before any work, in one line with exit status 2."""
import json
import subprocess
import sys

import numpy as np
import pytest

from admlib.geometry import make_task
from admlib.insertion_run import (MINIMISED, SCHEMA, check_insertion_record, design_insertion,
                                  summary)
from admlib.selection.closure import TIME_TIE
from admlib.records import RecordError, dumps

SMALL = {"size": 8, "maxiter": 5, "rounds": 0}


@pytest.fixture(scope="module")
def small_record():
    """rect AR 6 μ 0.3 with the realistic RCC as the one seed: 4 training starts, no
    closure round beyond the first, 6 validation starts and 2 in MuJoCo, per frame."""
    task = make_task("rect", 6, 0.3)
    return task, design_insertion(task, train_starts=4, rounds=0, validate_n=6, mujoco=2,
                                  select_kw=SMALL, seed_kinds=("rcc",))


def test_the_record_validates_and_round_trips(small_record):
    task, rec = small_record
    assert rec["schema"] == SCHEMA and rec["objective"] == "insertion"
    doc = json.loads(dumps(rec))
    check_insertion_record(doc)
    assert doc["frames"] == ["tool", "world"] and doc["force_max"] is None
    assert doc["status"] in ("closed", "open", "infeasible")
    assert doc["status"] == ("closed" if any(c["closed"] for c in doc["candidates"]) else
                             "open" if any(c["certified"] for c in doc["candidates"]) else
                             "infeasible")
    assert doc["minimised"] == MINIMISED["time"] and doc["settings"]["minimise"] == "time"
    assert doc["normalisation"].startswith("a11 = 1")
    # the time criterion: the chosen A is the closed candidate of least median training
    # time (ties within TIME_TIE broken by the worst Vm)
    closed = [c for c in doc["candidates"] if c["closed"]]
    if closed:
        best = min(closed, key=lambda c: (round(c["tfc_median"] / TIME_TIE), c["vm_worst"]))
        assert doc["result"]["chosen"] == best["source"]
        assert doc["result"]["tfc_median"] == best["tfc_median"]
    A = np.array(doc["result"]["admittance"])
    assert A[0, 0] == 1.0 and np.all(np.linalg.eigvalsh(A) > 0)
    assert [c["source"] for c in doc["candidates"]] == ["round 0", "rcc"]
    bad = dict(doc, status="done")
    with pytest.raises(RecordError, match="status"):
        check_insertion_record(bad)


def test_the_validation_is_what_a_rerun_of_its_admittance_gives(small_record):
    """The record's counts come from the chosen A: simulating its A on the same fresh
    starts (the validation stream) gives them again, start for start."""
    from admlib.selection.closure import validation_starts
    from admlib.simulate import simulate
    task, rec = small_record
    A = np.array(rec["result"]["admittance"])
    q = validation_starts(task, 6, rec["settings"]["seed"])
    for f in rec["frames"]:
        r = simulate(task, A, q, nominal_frame=f)
        v = rec["validation"]["by_frame"][f]
        assert v["assembled"] == int(np.sum(r.outcome == 0))
        assert v["phi_max"] == pytest.approx(float(np.max(r.phi_max)), rel=1e-12)
        ok = (r.outcome == 0) & np.isfinite(r.first_contact)
        assert v["time_from_contact_median"] == pytest.approx(
            float(np.median((r.time - r.first_contact)[ok])), rel=1e-12)
        assert 0 < v["failure_upper_95"] <= 1
    assert rec["validation"]["passed"] is False          # 6 starts cannot bound 0.1 %
    assert set(rec["mujoco"]) == {"tool", "world"} and rec["mujoco"]["tool"]["n"] == 2
    chosen = next(c for c in rec["candidates"] if c["source"] == rec["result"]["chosen"])
    assert chosen["admittance"] == rec["result"]["admittance"]
    assert "insertion design:" in summary(rec)


@pytest.mark.parametrize("args,words", [
    (["--force-max", "-1"], "--force-max must be a positive number, got -1.0"),
    (["--train-starts", "0"], "--train-starts must be an integer ≥ 1, got 0"),
    (["--validate", "-5"], "--validate must be an integer ≥ 0, got -5"),
    (["--rcc-ladder", "300,-1"], "--rcc-ladder must be 'none' or positive ratios separated by "
                                 "commas, got '300,-1'"),
])
def test_bad_insertion_options_are_one_line_and_write_nothing(tmp_path, args, words):
    out = tmp_path / "rec.json"
    p = subprocess.run([sys.executable, "-m", "admlib", "optimize", "--objective", "insertion",
                        "--shape", "rect", "--ar", "6", "--out", str(out), *args],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [f"error: {words}"]
    assert not out.exists() and not list(tmp_path.iterdir())


def test_insertion_runs_keeps_a_current_record_and_refuses_a_bad_shape(small_record, tmp_path):
    """A record with the command's task, settings and versions is current: nothing to
    run, the file untouched; a bad --shape is one line, exit status 2."""
    from admlib.insertion_run import record_path
    task, rec = small_record
    rec = json.loads(dumps(rec))
    rec["settings"].update(select={}, seed_kinds=["identity", "rcc", "velocity", "friction",
                                                   "rcc-tuned"])
    p = record_path(task, ("tool", "world"), tmp_path)
    # a force bound has its own file: a bounded run never replaces the unbounded record
    assert record_path(task, ("tool", "world"), tmp_path, 10.0) == p.with_name(
        p.stem + "-fmax10.json")
    p.parent.mkdir(parents=True)
    p.write_text(dumps(rec))
    args = [sys.executable, "-m", "admlib", "insertion-runs", "--shape", "rect", "--ar", "6",
            "--mu", "0.3", "--train-starts", "4", "--rounds", "0", "--mujoco", "2",
            "--data-dir", str(tmp_path), "--workers", "1"]
    r = subprocess.run([*args, "--validate", "6"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "0 to run, 1 current" in r.stderr, r.stderr
    r = subprocess.run([*args, "--validate", "6", "--shape", "hex"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip() == "error: --shape must be of rect, tri, stake, got 'hex'"
    assert p.read_text() == dumps(rec)


def test_the_rcc_ladder_option_and_its_default(small_record, tmp_path):
    """``--rcc-ladder`` parses to the ratios (``none``: no ladder), and the commands'
    default is the closure's :data:`RCC_LADDER`, which the record's settings carry."""
    from admlib.insertion_run import RCC_LADDER_DEFAULT, ladder_arg
    from admlib.selection.closure import RCC_LADDER
    assert RCC_LADDER_DEFAULT == RCC_LADDER
    assert small_record[1]["settings"]["rcc_ladder"] == list(RCC_LADDER)
    assert ladder_arg("300,1e3") == (300.0, 1000.0) and ladder_arg("none") == ()
    with pytest.raises(Exception, match="got 'x'"):
        ladder_arg("x")
    with pytest.raises(Exception, match="must increase"):
        ladder_arg("3000,300")
    # the ladder is part of the cache key: another ladder makes the record stale
    from admlib.insertion_run import _current
    task, rec = small_record
    p = tmp_path / "rec.json"
    p.write_text(dumps(rec))
    keyed = {"rcc_ladder": list(RCC_LADDER), "train_starts": rec["settings"]["train_starts"]}
    assert _current(p, task, keyed)
    assert not _current(p, task, {**keyed, "rcc_ladder": [300.0]})
    bad = json.loads(dumps(rec))
    bad["settings"]["rcc_ladder"] = [-1.0]
    with pytest.raises(RecordError):
        check_insertion_record(bad)
