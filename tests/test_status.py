"""Statuses that say what was shown (docs/run-record.md, ``result.status``): an incomplete
certificate is not ``optimal``, the friction method's μ_max is certified at μ_max, and the
report names both worst Vm and the μ its certificate covers."""
import ast
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from admlib.configs import ConfigSet
from admlib.contact import analyse
from admlib.geometry import Task, rect_task
from admlib.motion import resolve_motion
from admlib.metric import ideal_twist, velocity_metric
from admlib.records import check_record, validator
from admlib.run import certified_mu, certified_note, optimize, recertify, summary
from admlib.selection import GASettings, certify
from admlib.selection.common import status_of
from admlib.selection.friction import certified_mu_max
from admlib.tolerances import TOUCH

ROOT = Path(__file__).resolve().parents[1]
QUICK = GASettings(generations=20, runs=1)


@pytest.fixture(scope="module")
def friction_rec():
    return optimize(rect_task(3.0, 0.3), "friction", seed=1, settings=QUICK)


@pytest.fixture(scope="module")
def velocity_rec():
    return optimize(rect_task(3.0, 0.3), "velocity", seed=1, settings=QUICK)


def test_status_rules():
    assert status_of(True, 0) == "optimal"
    assert status_of(True, 0, ["E3-V3"]) == "uncertified"
    assert status_of(True, 3) == "infeasible"
    assert status_of(False, 0) == "infeasible"


def test_a_certificate_at_its_point_budget_is_incomplete(velocity_rec):
    task = rect_task(3.0, 0.3)
    A = np.array(velocity_rec["result"]["admittance"])
    states = analyse(task).states
    c = certify(task, A, states, max_points=40)
    assert not c.complete and c.stats["incomplete"]
    assert certify(task, A, states).complete


def test_a_run_whose_certificate_stops_at_max_points_is_uncertified(monkeypatch):
    """Before: the status was 'optimal' whatever the certificate left unfinished."""
    monkeypatch.setitem(certify.__kwdefaults__, "max_points", 40)    # every caller's budget
    rec = optimize(rect_task(3.0, 0.3), "velocity", seed=1, settings=QUICK)
    assert rec["certification"]["incomplete_states"]
    assert rec["certification"]["violations"] == 0
    assert rec["result"]["status"] == "uncertified"
    assert check_record(rec) is rec
    assert "did not finish" in summary(rec)


def test_the_friction_record_is_certified_at_its_mu_max(friction_rec):
    rec = friction_rec
    task = Task.from_json(rec["task"])
    mu_max = rec["result"]["mu_max"]
    assert rec["result"]["status"] == "optimal" and mu_max > task.mu
    assert rec["certification"]["mu_range"] == [0.0, mu_max]
    assert rec["certification"]["rounds"][-1]["mu"] == mu_max
    # an independent re-certification of the stored A at the reported μ_max
    A = np.array(rec["result"]["admittance"])
    states = [s for s in analyse(task).states if s.id in rec["constraint_states"]]
    c = certify(task.with_mu(mu_max), A, states)
    assert c.violations == 0 and c.complete and c.mu == mu_max
    assert certified_mu(rec) == mu_max
    assert summary(rec).splitlines()[0].endswith(f"certified for μ ≤ {mu_max:.4g}")


def test_mu_max_is_lowered_to_what_the_certificate_covers(velocity_rec):
    """A velocity-selected A at μ 0.3, certified there, fails the certificate at μ 1.5:
    the bisection returns a μ whose certificate is clean, within tol of one that is not."""
    rec = velocity_rec
    task = Task.from_json(rec["task"])
    p = np.array(rec["result"]["params"])
    A = np.array(rec["result"]["admittance"])
    states = analyse(task).states
    assert certify(task, A, states, mu=1.5).violations > 0
    tol = 0.02
    mu, cert = certified_mu_max(task, p, states, 1.5, tol, {})
    assert task.mu <= mu < 1.5
    assert cert.violations == 0 and cert.mu == mu
    assert certify(task, A, states, mu=min(mu + tol, 1.5)).violations > 0


def test_recertify_keeps_a_certified_friction_record(friction_rec):
    new = recertify(friction_rec, "test")
    assert new["result"]["status"] == friction_rec["result"]["status"] == "optimal"
    assert new["result"]["mu_max"] == friction_rec["result"]["mu_max"]
    assert new["certification"]["mu_range"] == [0.0, new["result"]["mu_max"]]
    assert new["certification"]["recomputed"]["reason"] == "test"
    again = recertify(new, "test")                     # one recomputation round, not two
    assert len(again["certification"]["rounds"]) == len(new["certification"]["rounds"])


def test_recertify_lowers_a_mu_max_its_certificate_does_not_cover(friction_rec):
    """A friction record claiming μ_max 1.5 for this A: the certificate at 1.5 finds
    violations, so μ_max becomes the largest μ certified, and the claim is kept as
    ``uncertified_mu_max``."""
    rec = json.loads(json.dumps(friction_rec))
    rec["result"]["mu_max"] = 1.5
    new = recertify(rec, "test")
    r, c = new["result"], new["certification"]
    assert r["mu_max_method"]["uncertified_mu_max"] == 1.5
    assert 0.3 <= r["mu_max"] < 1.5 and c["mu_range"] == [0.0, r["mu_max"]]
    assert c["violations"] == 0 and r["status"] == "optimal"
    assert certified_mu(new) == r["mu_max"]


def test_the_velocity_record_is_certified_only_at_its_design_mu(velocity_rec):
    rec = velocity_rec
    assert rec["certification"]["mu_range"] == [0.0, 0.3]
    assert rec["result"]["mu_max"] > 0.3
    assert certified_note(rec, 0.3) == "certified for μ ≤ 0.3"
    assert certified_note(rec, 0.5).startswith("NOT certified at μ = 0.5")
    assert "certified only for μ ≤ 0.3" in summary(rec)


def test_a_record_without_mu_range_was_certified_at_its_task_mu():
    rec = {"task": {"mu": 0.5}, "certification": {}}
    assert certified_mu(rec) == 0.5


def _vm_monte_carlo(task, q, state, A, n=40_000, seed=0):
    """Vm at one configuration by sampling the peg's area (shapely for inside), from
    the twist difference alone: independent of metric.velocity_metric's fan formula."""
    cs = ConfigSet.from_ids(task, [state], np.array([q]), "certification")
    t = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu).t[0][0]
    ti = ideal_twist(task, np.array([q]))[0]
    d = t - ti                                             # (vx, vy, ω), body frame
    poly = Polygon(task.peg)
    lo, hi = task.peg.min(0), task.peg.max(0)
    rng = np.random.default_rng(seed)
    P = rng.uniform(lo, hi, (n, 2))
    P = P[shapely.contains_xy(poly, P[:, 0], P[:, 1])]
    v = d[:2] + d[2] * np.stack([-P[:, 1], P[:, 0]], -1)
    return float(np.linalg.norm(v, axis=1).mean())


def test_the_hexagon_example_shows_both_worst_vm():
    """Both worst Vm appear, named, and the certificate's is where it says it is (checked
    by Monte Carlo over the peg's area).  The certificate's 0.4595 of the earlier record
    came from points 6.6e-11 above y_s, which the velocity extremals' rule counts as
    assembled: by the same rule, the certificate's worst Vm is the objective's."""
    rec = json.loads((ROOT / "examples" / "hexagon.record.json").read_text())
    assert validator("run-record").is_valid(rec)
    r, c = rec["result"], rec["certification"]
    text = summary(rec)
    assert f"worst Vm {r['vm_worst']:.4f} over the velocity extremals (the objective" in text
    assert f"worst Vm {c['max_vm']:.4f} over the certificate's" in text
    task = Task.from_json(rec["task"])
    at = c["max_vm_at"]
    A = np.array(r["admittance"])
    assert at["q"][1] > task.y_assembled + TOUCH
    vm = _vm_monte_carlo(task, np.array(at["q"]), at["state"], A)
    assert vm == pytest.approx(c["max_vm"], rel=0.01)
    assert c["max_vm"] == pytest.approx(r["vm_worst"], rel=1e-9)
    # the certificate's points at the assembled boundary have the larger Vm
    cert = certify(task, A, analyse(task).states)
    edge = np.nonzero(cert.points.q[:, 1] <= task.y_assembled + TOUCH)[0]
    assert len(edge)
    pts = cert.points.subset(edge)
    mot = resolve_motion(A[None], pts.wn, pts.wt, pts.nc, task.t0, task.mu)
    k = int(np.argmax(velocity_metric(mot.t[0], ideal_twist(task, pts.q), task.peg)))
    vm_edge = _vm_monte_carlo(task, pts.q[k], pts.ids[k], A)
    assert vm_edge > c["max_vm"] + 0.03


def test_no_function_over_80_lines():
    for name in ("run.py", "selection/friction.py", "selection/common.py", "selection/local.py"):
        tree = ast.parse((ROOT / "admlib" / name).read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                assert n <= 80, f"{name}:{node.lineno} {node.name} is {n} lines"


def _committed():
    """The committed run records (not the insertion designs, another schema)."""
    for f in sorted((ROOT / "data" / "runs").glob("*/*/*.json")):
        if f.parent.name != "insertion":
            yield f, json.loads(f.read_text())


def test_every_committed_friction_record_is_certified_at_its_mu_max():
    """Re-certified from the stored A (benchmarks/audit_status.py --write): each friction
    record's certificate covers [0, μ_max]; records without mu_range (the velocity ones
    not recomputed) were certified at their task's μ."""
    n = 0
    for f, rec in _committed():
        c = rec["certification"]
        if rec["objective"] == "friction":
            n += 1
            assert c["mu_range"] == [0.0, rec["result"]["mu_max"]], f.name
            assert c["recomputed"] and c["rounds"][-1]["mu"] == rec["result"]["mu_max"]
            assert c["violations"] == 0 or rec["result"]["status"] == "infeasible", f.name
        elif "mu_range" in c:
            assert c["mu_range"] == [0.0, rec["task"]["mu"]], f.name
        if rec["result"]["status"] == "optimal":
            assert not c.get("incomplete_states") and c["violations"] == 0, f.name
    assert n == 300


def test_summary_csv_matches_the_records():
    import csv
    rows = {r["file"]: r for r in csv.DictReader((ROOT / "data" / "summary.csv").open())}
    assert len(rows) == 1800
    for f, rec in _committed():
        row = rows[str(f.relative_to(ROOT / "data"))]
        assert row["status"] == rec["result"]["status"], f.name
        assert float(row["mu_max"]) == pytest.approx(rec["result"]["mu_max"], rel=1e-9)
        assert int(row["certification_violations"]) == rec["certification"]["violations"]
