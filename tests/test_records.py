"""The run record: schema, atomic I/O, corrupt files, recomputation, the CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from admlib.geometry import Task, rect_task
from admlib.records import (RecordError, check_record, dumps, read_record, recompute,
                            task_key, write_record)
from admlib.run import optimize
from admlib.select import GASettings

QUICK = GASettings(generations=20, runs=1)


@pytest.fixture(scope="module")
def rec():
    return optimize(rect_task(3.0, 0.5), "velocity", seed=2, settings=QUICK)


def test_record_has_the_public_fields(rec):
    for k in ("schema", "task", "objective", "options", "result", "extremals",
              "certification", "provenance"):
        assert k in rec
    assert rec["schema"] == "admlib.run/1"
    for k in ("status", "admittance", "vm_worst", "dominating", "mu_max", "vm_lower_bound",
              "compliance_center", "min_margin"):
        assert k in rec["result"]
    uses = {e["use"] for e in rec["extremals"]}
    assert {"velocity", "constraint"} <= uses
    for e in rec["extremals"]:
        assert (e["vm"] is None) == (e["use"] != "velocity")
    assert rec["provenance"]["admlib"] == "0.1.0"


def test_task_round_trips_through_json(rec):
    t = Task.from_json(json.loads(json.dumps(rec["task"])))
    t0 = rect_task(3.0, 0.5)
    np.testing.assert_array_equal(t.peg, t0.peg)
    np.testing.assert_array_equal(t.fixed, t0.fixed)
    assert t.bounds == t0.bounds and t.mu == t0.mu and t.tip == t0.tip


def test_write_is_atomic_and_read_back(tmp_path, rec):
    p = write_record(rec, tmp_path / "a" / "r.json")
    assert [x.name for x in p.parent.iterdir()] == ["r.json"]          # no temp file left
    back = read_record(p)
    assert back["result"]["admittance"] == rec["result"]["admittance"]
    assert dumps(back) == p.read_text()                                  # stable text


def test_corrupt_file_is_reported_with_its_name(tmp_path, rec):
    p = tmp_path / "bad.json"
    p.write_text(dumps(rec)[:-200])
    with pytest.raises(RecordError, match="bad.json: unreadable run record"):
        read_record(p)


@pytest.mark.parametrize("path,value,msg", [
    (("schema",), "admlib.run/2", "schema"),
    (("result", "status"), "great", "status"),
    (("result", "admittance"), [[1, 0, 0], [0, -1, 0], [0, 0, 1]], "positive definite"),
    (("result", "vm_worst"), "0.5", "finite number"),
    (("objective",), "speed", "objective"),
])
def test_schema_violations_are_named(rec, path, value, msg):
    bad = json.loads(json.dumps(rec))
    d = bad
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    with pytest.raises(RecordError, match=msg):
        check_record(bad)


def test_recompute_matches_the_record(rec):
    r = recompute(rec)
    assert r["vm_worst"] == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)
    if rec["result"]["min_margin"] is not None:
        assert r["min_margin"] == pytest.approx(rec["result"]["min_margin"], rel=1e-9, abs=1e-12)


def test_cross_evaluation_at_lower_friction_keeps_guidance(rec):
    """Constraints hold for every μ' ∈ [0, μ], so evaluating at μ_e ≤ μ_d stays guided."""
    if rec["result"]["status"] != "optimal":
        pytest.skip("quick run not optimal")
    for mu in (0.0, 0.2, 0.4):
        assert recompute(rec, mu)["min_margin"] >= rec["task"]["margin_min"]
    with pytest.raises(ValueError, match="mu must be ≥ 0"):
        recompute(rec, -0.1)


def test_task_key_is_stable_and_discriminating():
    a = rect_task(3.0, 0.5).to_json()
    k1 = task_key(a, "velocity", {"seed": 1})
    assert k1 == task_key(json.loads(json.dumps(a)), "velocity", {"seed": 1})
    assert k1 != task_key(a, "velocity", {"seed": 2})
    assert k1 != task_key(rect_task(3.2, 0.5).to_json(), "velocity", {"seed": 1})
    assert len(k1) == 16


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "admlib", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_optimize_to_stdout_and_evaluate(tmp_path):
    out = _cli("optimize", "--shape", "tri", "--ar", "2", "--mu", "0.3", "--seed", "3",
               "--generations", "8")
    assert out.returncode == 0, out.stderr
    rec = check_record(json.loads(out.stdout))
    assert rec["task"]["shape"] == "tri"
    p = tmp_path / "r.json"
    p.write_text(out.stdout)
    ev = _cli("evaluate", str(p), "--mu", "0.1", "--json")
    assert ev.returncode == 0, ev.stderr
    got = json.loads(ev.stdout)
    assert got["mu"] == 0.1 and got["vm_worst"] > 0


@pytest.mark.parametrize("args,msg", [
    (["optimize", "--shape", "rect", "--ar", "6", "--mu", "-0.1"], "mu must be ≥ 0, got -0.1"),
    (["optimize", "--shape", "rect", "--ar", "0", "--mu", "0.3"], "aspect_ratio must be > 0"),
])
def test_cli_bad_input_is_a_clear_error(args, msg):
    out = _cli(*args)
    assert out.returncode == 2
    assert msg in out.stderr


def test_cli_corrupt_record_is_a_clear_error(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    out = _cli("evaluate", str(p))
    assert out.returncode == 2 and "x.json: unreadable run record" in out.stderr
