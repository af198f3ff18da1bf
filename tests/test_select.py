"""Admittance selection (THEORY §8–§10): the velocity minimax, the friction baseline,
certification, the lower bound, and the run record recomputed from the record alone."""
import copy
import json

import numpy as np
import pytest

from admlib.configs import ConfigSet
from admlib.contact import analyse
from admlib.geometry import Task, make_task, rect_task
from admlib.metric import ideal_twist, velocity_metric
from admlib.motion import resolve_motion
from admlib.records import check_record, recompute
from admlib.reduction import margin
from admlib.run import optimize
from admlib.screws import admittance_from_params
from admlib.select import (GASettings, Problem, constraint_margins, evaluate, genetic_search,
                           lower_bound, mu_max_of)

QUICK = GASettings(generations=25, runs=1)


@pytest.fixture(scope="module")
def rect6():
    return optimize(rect_task(6.0, 0.3), "velocity", seed=1)


def _strip(rec):
    rec = copy.deepcopy(rec)
    rec.pop("provenance")
    return rec


# ---------------------------------------------------------------------------
# The headline case: rect AR 6, μ 0.3
# ---------------------------------------------------------------------------
def test_rect6_is_optimal_and_certified(rect6):
    r = rect6["result"]
    assert r["status"] == "optimal"
    assert rect6["certification"]["violations"] == 0
    assert rect6["certification"]["configurations"] >= 41 * 21
    assert r["min_margin"] >= rect6["task"]["margin_min"]
    A = np.array(r["admittance"])
    assert A[0, 0] == pytest.approx(1.0)
    assert np.linalg.eigvalsh(A)[0] > 0


def test_rect6_gap_to_lower_bound_within_one_percent(rect6):
    r = rect6["result"]
    assert r["vm_lower_bound"] > 0
    assert r["vm_worst"] >= r["vm_lower_bound"] - 1e-8
    assert r["vm_worst"] - r["vm_lower_bound"] <= 0.01 * r["vm_lower_bound"]


def test_rect6_record_recomputed_from_the_record_alone(rect6):
    """Rebuild every configuration from its state ID and q, with only the record's task
    geometry, and recompute its motions, margins and Vm with the core functions."""
    rec = json.loads(json.dumps(rect6))          # only what JSON carries
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"])[None]
    mu = task.mu
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext])
    worst = np.full(len(ext), np.inf)
    # friction corners μ' ∈ {0, μ} per contact, enumerated here independently
    for m1 in (0.0, mu):
        for m2 in (0.0, mu):
            mus = np.stack([np.full(len(ext), m1), np.where(cs.nc == 2, m2, m1)], -1)
            mot = resolve_motion(A, cs.wn, cs.wt, cs.nc, task.t0, mus)
            m = np.where(mot.valid[0], margin(task.peg, cs.q, mot.t)[0], -np.inf)
            worst = np.minimum(worst, m)
    stored = np.array([np.nan if e["margin"] is None else e["margin"] for e in ext])
    np.testing.assert_allclose(worst, stored, rtol=1e-9, atol=1e-11)
    cons = np.array([e["use"] != "velocity" for e in ext])
    assert worst[cons].min() == pytest.approx(rec["result"]["min_margin"], rel=1e-9, abs=1e-11)
    vel = ~cons
    mot = resolve_motion(A, cs.wn[vel], cs.wt[vel], cs.nc[vel], task.t0, mu)
    vm = velocity_metric(mot.t[0], ideal_twist(task, cs.q[vel]), task.peg)
    np.testing.assert_allclose(vm, [e["vm"] for e in np.array(ext)[vel]], rtol=1e-9)
    assert vm.max() == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)
    dom = rec["result"]["dominating"]
    k = int(np.argmax(vm))
    assert [e["state"] for e in np.array(ext)[vel]][k] == dom["state"]
    # and the library's own recomputation agrees
    again = recompute(rec)
    assert again["vm_worst"] == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)


def test_rect6_symmetric_admittance(rect6):
    """The rect task is mirror-symmetric, so a12 and a23 vanish (thesis fig 3.8) and the
    compliance centre lies on the peg axis, inside the peg (not an RCC)."""
    A = np.array(rect6["result"]["admittance"])
    assert abs(A[0, 1]) < 1e-3 and abs(A[1, 2]) < 1e-3
    xcc, ycc = rect6["result"]["compliance_center"]
    assert abs(xcc) < 1e-3
    assert -6.0 < ycc < 0.0
    assert A[0, 2] < 0 < A[2, 2]


# ---------------------------------------------------------------------------
# Determinism
# ---------------------------------------------------------------------------
def test_same_seed_gives_identical_record():
    task = make_task("tri", 3.0, 0.5)
    a = optimize(task, "velocity", seed=4, settings=QUICK)
    b = optimize(make_task("tri", 3.0, 0.5), "velocity", seed=4, settings=QUICK)
    assert _strip(a) == _strip(b)


def test_seeds_agree_within_two_percent(rect6):
    vals = [rect6["result"]["vm_worst"]]
    for seed in (2, 3, 4, 5):
        vals.append(optimize(rect_task(6.0, 0.3), "velocity", seed=seed)["result"]["vm_worst"])
    vals = np.array(vals)
    assert (vals.max() - vals.min()) <= 0.02 * vals.min(), vals


def test_genetic_search_is_deterministic():
    task = rect_task(2.0, 0.3)
    an = analyse(task)
    out = []
    for _ in range(2):
        pr = Problem(task, an.constraint, an.velocity, task.mu)
        p, ev, gens, bests = genetic_search(pr, 7, GASettings(generations=10, runs=2))
        out.append((p.tolist(), gens, bests.tolist()))
    assert out[0] == out[1]


# ---------------------------------------------------------------------------
# The bound is a bound; the friction baseline; infeasibility
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar", [("rect", 6.0), ("tri", 3.0), ("stake", 6.0), ("rect", 20.0)])
def test_no_admittance_beats_the_lower_bound(shape, ar):
    """LB_k bounds Vm_k from below for every admittance with a valid motion there."""
    task = make_task(shape, ar, 0.3)
    an = analyse(task)
    lb, lbk = lower_bound(task, an.velocity)
    rng = np.random.default_rng(11)
    P = rng.uniform([-3, -3, -6, -4, -5], [3, 2, 6, 4, 1], (3000, 5))
    A = admittance_from_params(P)
    vs = an.velocity
    mot = resolve_motion(A, vs.wn, vs.wt, vs.nc, task.t0, task.mu)
    vm = velocity_metric(mot.t, ideal_twist(task, vs.q)[None], task.peg)
    ok = mot.valid
    assert ok.mean() > 0.3
    assert np.all(np.where(ok, vm, np.inf) >= lbk[None] - 1e-9)
    assert lb == pytest.approx(lbk.max())


def test_velocity_selection_beats_friction_selection():
    task = rect_task(6.0, 0.3)
    v = optimize(task, "velocity", seed=1)
    f = optimize(rect_task(6.0, 0.3), "friction", seed=1)
    assert f["result"]["status"] == "optimal"
    assert f["result"]["mu_max"] >= 0.3
    assert v["result"]["vm_worst"] <= f["result"]["vm_worst"] + 1e-9


def test_mu_max_is_the_edge_of_force_guidance():
    task = rect_task(6.0, 0.3)
    an = analyse(task)
    rec = optimize(task, "velocity", seed=1, settings=QUICK)
    A = np.array(rec["result"]["admittance"])
    mm = mu_max_of(A, task, an.constraint)
    assert 0 < mm < 2.0
    for mu, expect in ((mm - 2e-3, True), (mm + 2e-3, False)):
        m, valid = constraint_margins(A[None], task, an.constraint, mu)
        assert bool(np.all(valid) and np.all(m >= task.margin_min)) is expect


def test_infeasible_task_is_recorded_not_raised():
    rec = optimize(rect_task(6.0, 3.0), "velocity", seed=1, settings=QUICK)
    check_record(rec)
    r = rec["result"]
    assert r["status"] == "infeasible"
    A = np.array(r["admittance"])
    assert np.linalg.eigvalsh(A)[0] > 0
    assert r["min_margin"] is None or r["min_margin"] < rec["task"]["margin_min"]


def test_feasibility_first_ordering():
    """A feasible candidate always outranks an infeasible one, whatever their Vm."""
    task = rect_task(6.0, 0.3)
    an = analyse(task)
    pr = Problem(task, an.constraint, an.velocity, task.mu)
    rng = np.random.default_rng(3)
    P = rng.uniform([-3, -3, -6, -4, -5], [3, 2, 6, 4, 1], (200, 5))
    ev = evaluate(P, pr)
    from admlib.select import _keys
    k = _keys(ev)
    if ev.feasible.any() and (~ev.feasible).any():
        assert k[ev.feasible].max() < k[~ev.feasible].min()
    assert np.all(ev.violation[ev.feasible] == 0)
