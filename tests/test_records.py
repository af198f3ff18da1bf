"""The run record: schema, atomic I/O, corrupt files, recomputation, the CLI."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from admlib.geometry import Bounds, Task, custom_task, make_task, rect_task
from admlib.records import (RecordError, check_record, check_task, dumps, read_record,
                            recompute, task_key, validator, write_record)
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


def _with(rec, path, value=None, delete=False):
    """A deep copy of rec with the value at ``path`` replaced (or deleted)."""
    bad = json.loads(json.dumps(rec))
    d = bad
    for k in path[:-1]:
        d = d[k]
    if delete:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return bad


@pytest.mark.parametrize("path,value,msg", [
    (("schema",), "admlib.run/2", "record schema must be 'admlib.run/1', got 'admlib.run/2'"),
    (("result", "status"), "great",
     "record result.status must be one of 'optimal', 'uncertified', 'infeasible', got 'great'"),
    (("result", "vm_worst"), "0.5", "record result.vm_worst must be of type number, got string '0.5'"),
    (("result", "mu_max"), True, "record result.mu_max must be of type number or null, got boolean"),
    (("objective",), "speed", "record objective must be one of 'velocity', 'friction', got 'speed'"),
    (("extremals", 0, "q"), [0.0, 1.0], "record extremals[0].q must have at least 3 items, got 2"),
    (("extremals", 1, "state"), "V4E2", "record extremals[1].state 'V4E2' is not a valid state ID"),
    (("extremals", 2, "use"), "both", "record extremals[2].use must be one of"),
    (("task", "peg", 1), [0.5], "record task.peg[1] must have at least 2 items, got 1"),
    (("task", "clearence"), 0.1, "record task.clearence is not a field of the schema"),
    (("certification", "violations"), -1, "record certification.violations must be ≥ 0, got -1"),
    (("provenance", "timings_s", "ga"), "fast", "record provenance.timings_s.ga must be of type number"),
    (("result", "admittance", 0), [1.0, 0.0], "record result.admittance[0] must have at least 3 items"),
    (("result", "admittance", 2, 1), float("nan"), "record result.admittance[2][1] must be finite"),
])
def test_schema_violations_name_the_path(rec, path, value, msg):
    with pytest.raises(RecordError) as e:
        check_record(_with(rec, path, value))
    assert str(e.value).startswith(msg)


@pytest.mark.parametrize("path,where", [
    (("task",), "task"),
    (("result", "vm_worst"), "result.vm_worst"),
    (("extremals", 0, "margin"), "extremals[0].margin"),
    (("certification", "rounds"), "certification.rounds"),
    (("provenance", "git"), "provenance.git"),
    (("options", "seed"), "options.seed"),
    (("task", "bounds", "theta"), "task.bounds.theta"),
])
def test_a_missing_key_is_named(rec, path, where):
    with pytest.raises(RecordError) as e:
        check_record(_with(rec, path, delete=True))
    assert str(e.value) == f"record {where} is missing"


def test_a_non_symmetric_admittance_names_the_entry(rec):
    A = [[1.0, 0.1, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 1.0]]
    with pytest.raises(RecordError, match=r"^record result\.admittance is not symmetric: "
                                          r"a12 = 0\.1 but a21 = 0\.2$"):
        check_record(_with(rec, ("result", "admittance"), A))


def test_an_indefinite_admittance_is_rejected(rec):
    A = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    with pytest.raises(RecordError, match=r"^record result\.admittance is not positive definite: "
                                          r"smallest eigenvalue -1$"):
        check_record(_with(rec, ("result", "admittance"), A))


def test_vm_is_given_for_velocity_use_only(rec):
    k_vel = next(k for k, e in enumerate(rec["extremals"]) if e["use"] == "velocity")
    k_con = next(k for k, e in enumerate(rec["extremals"]) if e["use"] == "constraint")
    with pytest.raises(RecordError, match=rf"^record extremals\[{k_vel}\]\.vm must be of type number"):
        check_record(_with(rec, ("extremals", k_vel, "vm"), None))
    with pytest.raises(RecordError, match=rf"^record extremals\[{k_con}\]\.vm must be of type null"):
        check_record(_with(rec, ("extremals", k_con, "vm"), 0.3))


def test_extra_fields_are_allowed_where_the_record_grows(rec):
    """Optional fields may be added to result, options, certification and provenance (and
    at the top level) without a new schema version."""
    ok = _with(rec, ("result", "chosen_by"), "symmetric")
    ok["result"]["mu_max_method"] = {"source": "local"}
    ok["result"]["a_field_of_tomorrow"] = [1, "two"]
    ok["options"]["anything"] = {"nested": [1, 2]}
    ok["certification"]["method"] = "adaptive-sign-refinement/1"
    ok["certification"]["another"] = None
    ok["provenance"]["stop_reason"] = "lower_bound"
    ok["provenance"]["host"] = "node-3"
    ok["rollout"] = {"steps": 3}
    assert check_record(ok) is ok


@pytest.mark.parametrize("path,value,msg", [
    (("result", "chosen_by"), 1, "record result.chosen_by must be of type string"),
    (("result", "seeds"), [{"source": "x"}], "record result.seeds[0].admittance is missing"),
    (("certification", "incomplete_states"), ["E3"], "record certification.incomplete_states[0] 'E3'"),
    (("provenance", "stop_reason"), None, "record provenance.stop_reason must be of type string, got null"),
])
def test_optional_fields_are_typed_when_present(rec, path, value, msg):
    with pytest.raises(RecordError) as e:
        check_record(_with(rec, path, value))
    assert str(e.value).startswith(msg)


def test_a_failed_record_is_valid_and_a_broken_one_is_not(rec):
    failed = {"schema": "admlib.run/1", "task": {"shape": "rect", "aspect_ratio": 0.0, "mu": 0.3},
              "objective": "velocity", "options": {},
              "result": {"status": "failed", "error": "TaskError: aspect_ratio must be > 0",
                         "traceback": "Traceback ..."},
              "provenance": {"admlib": "0.1.0", "elapsed_s": 0.01}}
    assert check_record(failed) is failed
    with pytest.raises(RecordError, match=r"^record result\.error is missing$"):
        check_record(_with(failed, ("result", "error"), delete=True))
    with pytest.raises(RecordError, match=r"^record result\.error must be of type string"):
        check_record(_with(failed, ("result", "error"), 3))


def test_the_schemas_are_valid_draft_2020_12_and_ship_with_the_package():
    import tomllib
    from fnmatch import fnmatch
    from importlib import resources

    from jsonschema import Draft202012Validator
    names = sorted(p.name for p in resources.files("admlib").joinpath("schema").iterdir()
                   if p.name.endswith(".json"))
    assert names == ["insertion-record.schema.json", "run-record.schema.json", "task.schema.json"]
    for n in names:
        s = json.loads(resources.files("admlib").joinpath("schema", n).read_text())
        assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        Draft202012Validator.check_schema(s)
    cfg = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    patterns = cfg["tool"]["setuptools"]["package-data"]["admlib"]
    for n in names:
        assert any(fnmatch(f"schema/{n}", p) for p in patterns), n


def test_every_task_builder_writes_a_valid_task_file():
    tasks = [make_task(s, ar, mu) for s in ("rect", "tri", "stake") for ar, mu in ((0.2, 0.0), (6, 0.7))]
    tasks.append(custom_task([[1, 0], [-1, 0], [-1, -3], [1, -3]],
                             [[-4, -4], [-4, 2], [-3, 2], [-1.05, 0], [-1.05, -3], [1.05, -3],
                              [1.05, 0], [3, 2], [4, 2], [4, -4]],
                             bounds=Bounds(x_tip=(-1.0, 1.5), y_tip=(0.0, 10.0), theta=0.05)))
    for t in tasks:
        d = json.loads(json.dumps(t.to_json()))
        assert check_task(d) is d
        back = Task.from_json(d)
        np.testing.assert_array_equal(back.peg, t.peg)
        assert back.bounds == t.bounds


@pytest.mark.parametrize("change,msg", [
    (lambda d: d.pop("mu"), "task mu is missing"),
    (lambda d: d.__setitem__("mu", "0.3"), "task mu must be of type number, got string '0.3'"),
    (lambda d: d.__setitem__("mu", -0.1), "task mu must be ≥ 0, got -0.1"),
    (lambda d: d["bounds"].__setitem__("theta", [0.1]), "task bounds.theta"),
    (lambda d: d["fixed"][4].__setitem__(1, "deep"), "task fixed[4][1] must be of type number"),
    (lambda d: d.__setitem__("nominal_twist", [0, -1]), "task nominal_twist must have at least 3 items"),
    (lambda d: d.__setitem__("colour", "red"), "task colour is not a field of the schema"),
])
def test_a_bad_task_file_names_the_field(change, msg):
    d = rect_task(6.0).to_json()
    change(d)
    with pytest.raises(RecordError) as e:
        check_task(d)
    assert str(e.value).startswith(msg)


def _data_records():
    """The committed run records (the insertion designs are another schema, below)."""
    return sorted(p for p in (Path(__file__).parent.parent / "data" / "runs").glob("*/*/*.json")
                  if p.parent.name != "insertion")


def test_every_insertion_record_in_data_validates_against_its_schema():
    from admlib.insertion_run import check_insertion_record
    files = sorted((Path(__file__).parent.parent / "data" / "runs").glob("*/insertion/*.json"))
    for f in files:
        rec = check_insertion_record(json.loads(f.read_text()))
        assert f.name.startswith(f"{rec['task']['shape']}-ar{rec['task']['aspect_ratio']:05.2f}")


def test_every_record_in_data_validates_against_the_schema():
    """The committed data set, with the compiled schema (jsonschema) and the code checks."""
    files = _data_records()
    assert files, "no run records under data/runs"
    assert validator("run-record") is validator("run-record")       # compiled once
    bad = []
    for f in files:
        try:
            check_record(json.loads(f.read_text()))      # one pass of the schema, then A
        except RecordError as e:
            bad.append(f"{f.relative_to(f.parents[3])}: {e}")
    assert not bad, f"{len(bad)} of {len(files)} records are invalid, e.g. {bad[:3]}"


def test_recompute_matches_the_record(rec):
    """From the record alone, the values the optimiser recorded: per extremal and worst."""
    assert rec["result"]["vm_worst"] > 0 and rec["result"]["min_margin"] is not None
    r = recompute(rec)
    assert r["vm_worst"] == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)
    assert r["min_margin"] == pytest.approx(rec["result"]["min_margin"], rel=1e-9, abs=1e-12)
    assert len(r["vm"]) == len(r["margin"]) == len(rec["extremals"])
    for e, vm, m in zip(rec["extremals"], r["vm"], r["margin"]):
        if e["use"] == "velocity":
            assert vm == pytest.approx(e["vm"], rel=1e-9), e
        else:
            assert vm is None
        assert (m is None) == (e["margin"] is None), e
        if m is not None:
            assert m == pytest.approx(e["margin"], rel=1e-9, abs=1e-12), e


def test_cross_evaluation_at_lower_friction_keeps_guidance(rec):
    """Constraints hold for every μ' ∈ [0, μ], so evaluating at μ_e ≤ μ_d stays guided."""
    assert rec["result"]["status"] == "optimal"       # a fixed seed: deterministic
    for mu in (0.0, 0.2, 0.4):
        assert recompute(rec, mu)["min_margin"] >= rec["task"]["margin_min"]
    with pytest.raises(ValueError, match="mu must be ≥ 0"):
        recompute(rec, -0.1)


def test_records_do_not_import_the_optimiser():
    """Checking and recomputing a record needs the core only (geometry → motion →
    reduction → metric), not the selection."""
    code = ("import sys, admlib.records; "
            "print(sorted(m for m in sys.modules if m.startswith(('admlib.select', 'admlib.run'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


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
               "--generations", "8", "--json")
    assert out.returncode == 0, out.stderr
    rec = check_record(json.loads(out.stdout))
    assert rec["task"]["shape"] == "tri"
    assert rec["result"]["vm_worst"] > 0 and rec["result"]["min_margin"] is not None
    p = tmp_path / "r.json"
    p.write_text(out.stdout)
    # at the design μ, evaluate gives back what the optimiser recorded
    ev = _cli("evaluate", str(p), "--json")
    assert ev.returncode == 0, ev.stderr
    got = json.loads(ev.stdout)
    assert got["mu"] == 0.3
    assert got["vm_worst"] == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)
    assert got["min_margin"] == pytest.approx(rec["result"]["min_margin"], rel=1e-9, abs=1e-12)
    assert got["force_guided"] == (rec["result"]["min_margin"] >= rec["task"]["margin_min"])
    # at a lower μ, the recomputation at that μ
    ev = _cli("evaluate", str(p), "--mu", "0.1", "--json")
    assert ev.returncode == 0, ev.stderr
    got = json.loads(ev.stdout)
    want = recompute(rec, 0.1)
    assert got["mu"] == 0.1
    assert got["vm_worst"] == pytest.approx(want["vm_worst"], rel=1e-12)
    assert got["min_margin"] == pytest.approx(want["min_margin"], rel=1e-12)
    assert got["force_guided"] == (want["min_margin"] >= rec["task"]["margin_min"])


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
