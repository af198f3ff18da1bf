"""Admittance selection (docs/theory.md §8–§10): the velocity minimax, the friction baseline,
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
from admlib.selection import (GASettings, Problem, constraint_margins, evaluate, genetic_search,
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
        ga = genetic_search(pr, 7, GASettings(generations=10, runs=2))
        out.append((ga.params.tolist(), ga.generations, ga.run_bests.tolist(), ga.stop))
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
    # the margin recomputed from the record alone (records.recompute), not restated from
    # run.py's status rule: below m_min, and what the record says (None: an invalid motion)
    m, again = r["min_margin"], recompute(rec)["min_margin"]
    assert again < rec["task"]["margin_min"]
    assert again == -np.inf if m is None else again == pytest.approx(m, abs=1e-9)


def test_feasibility_first_ordering():
    """A feasible candidate always outranks an infeasible one, whatever their Vm: on a
    population that holds both (built so: random draws plus the selected optimum)."""
    task = rect_task(6.0, 0.3)
    an = analyse(task)
    pr = Problem(task, an.constraint, an.velocity, task.mu)
    rng = np.random.default_rng(3)
    P = rng.uniform([-3, -3, -6, -4, -5], [3, 2, 6, 4, 1], (200, 5))
    best = optimize(task, "velocity", seed=1, settings=QUICK)["result"]["params"]
    P = np.vstack([P, best])
    ev = evaluate(P, pr)
    from admlib.selection import keys
    k = keys(ev)
    assert ev.feasible.sum() >= 1 and (~ev.feasible).sum() >= 1
    assert k[ev.feasible].max() < k[~ev.feasible].min()
    assert np.all(ev.violation[ev.feasible] == 0)
    assert np.all(ev.violation[~ev.feasible] > 0)


# ---------------------------------------------------------------------------
# Stopping at the bound, the canonical admittance
# ---------------------------------------------------------------------------
def test_rect6_stops_at_the_lower_bound(rect6):
    r, pv = rect6["result"], rect6["provenance"]
    assert pv["stop_reason"] == "lower_bound"
    # the search reached LB to 1e-9; the canonical choice may then trade up to TIE_RTOL
    from admlib.selection.velocity import TIE_RTOL
    assert r["vm_worst"] - r["vm_lower_bound"] <= TIE_RTOL * r["vm_lower_bound"]
    assert any(st["stage"].startswith("ga") and st["key"] <= r["vm_lower_bound"] * (1 + 1e-9)
               for st in pv["stages"])
    # the search stopped before the thesis's 4 GA runs × 300 generations
    assert pv["generations"] < 4 * 300


def test_rect6_is_the_symmetric_max_margin_admittance(rect6):
    """rect is mirror-symmetric: the symmetric subspace reaches the optimum, so the
    reported A has a12 = a23 = 0 to 1e-6 and the rule that chose it is recorded; no
    admittance in the tie set around it has a clearly larger minimum margin."""
    r = rect6["result"]
    A = np.array(r["admittance"])
    assert abs(A[0, 1]) <= 1e-6 and abs(A[1, 2]) <= 1e-6
    assert r["chosen_by"].startswith("symmetric")
    from admlib.selection import mirror_symmetric
    from admlib.geometry import Bounds
    assert mirror_symmetric(rect_task(6.0))
    assert not mirror_symmetric(rect_task(6.0).replace(bounds=Bounds(x_tip=(-1.0, 1.87))))


# ---------------------------------------------------------------------------
# Certification without gaps
# ---------------------------------------------------------------------------
# The admittance of the rect AR 6 μ 0.7 velocity record as committed before the gapless
# certification (an input of this test, not an expected output): a 41 × 21 / 81 grid
# certified it, yet on V7-E4 E4-V3 the two-contact motion at μ' = 0.7 has no valid mode
# for θ between about −1.011° and −0.987°.
A_GRID_CERTIFIED = np.array([
    [1.0, -0.019874389840967763, -2.6290800654817876],
    [-0.019874389840967763, 0.02066459218836879, -0.7341964377981318],
    [-2.6290800654817876, -0.7341964377981318, 37.42687867141011]])


def test_certification_finds_the_band_between_grid_samples():
    from admlib.contact import certification_grid
    from admlib.selection import certify
    from admlib.configs import two_point_config
    task = rect_task(6.0, 0.7)
    an = analyse(task)
    grid = certification_grid(task, an.states)
    cm, valid = constraint_margins(A_GRID_CERTIFIED[None], task, grid, task.mu)
    assert np.all(valid) and np.all(cm.min(0) >= task.margin_min)    # the grid saw nothing
    cert = certify(task, A_GRID_CERTIFIED, an.states)
    bad = cert.points.subset(cert.bad)
    sid = "V7-E4 E4-V3"
    th = np.degrees(bad.q[np.array(bad.ids) == sid, 2])
    assert len(th) and np.all((th > -1.02) & (th < -0.98)), th
    mirror = np.degrees(bad.q[np.array(bad.ids) == "V4-E2 E6-V4", 2])
    assert len(mirror) and np.all((mirror > 0.98) & (mirror < 1.02)), mirror
    # independently: at the band's centre the motion at μ' = μ has no valid mode
    q, _ = two_point_config(task, sid, np.radians([th.mean()]))
    cs = ConfigSet.from_ids(task, [sid], q)
    mot = resolve_motion(A_GRID_CERTIFIED[None], cs.wn, cs.wt, cs.nc, task.t0, 0.7)
    assert not mot.valid[0, 0]
    assert cert.stats["method"].startswith("adaptive")


def test_cell_at_risk_sees_a_dip_between_samples():
    """A function positive at a cell's ends and midpoint but negative in between is at
    risk; a well-separated one is not."""
    from admlib.selection.certify import cell_at_risk
    dip = lambda x: (x - 0.3) ** 2 - 0.001                 # negative on (0.268, 0.332)
    f = np.array([[dip(0.0)]]), np.array([[dip(0.5)]]), np.array([[dip(1.0)]])
    assert cell_at_risk(*f)[0]
    g = np.array([[2.0]]), np.array([[2.1]]), np.array([[2.2]])
    assert not cell_at_risk(*g)[0]


def test_exchange_restores_removed_extremals():
    """Drop the two-point constraint extremals on purpose where they bind (rect AR 3,
    μ 0.7): the certificate finds the violations they prevented, adds them as
    'certification' rows, and the final admittance has none left."""
    from admlib.selection import select_velocity
    task = rect_task(3.0, 0.7)
    an = analyse(task)
    cons = an.constraint.subset(np.nonzero(an.constraint.nc == 1)[0])
    sel = select_velocity(task, cons, an.velocity, an.states, seed=1, settings=QUICK,
                          max_restarts=0)
    assert sel.rounds[0]["violations"] > 0
    assert sel.rounds[-1]["violations"] == 0
    assert sel.status == "optimal"
    assert np.sum(sel.constraint.use == 2) > 0


# ---------------------------------------------------------------------------
# The friction baseline at its own optimum
# ---------------------------------------------------------------------------
def test_friction_mu_max_beats_every_known_admittance():
    """μ_max of the friction selection is at least that of every other admittance known
    for the task (here the velocity selection's, given as a seed and also not), on the
    same constraint set, and the guided set of μ is an interval from 0."""
    task = rect_task(2.0, 0.3)
    an = analyse(task)
    v = optimize(task, "velocity", seed=1)
    Av = np.array(v["result"]["admittance"])
    mv = mu_max_of(Av, task, an.constraint)
    f = optimize(rect_task(2.0, 0.3), "friction", seed=1,
                 seeds=[{"source": "velocity", "admittance": Av.tolist()}])
    Af = np.array(f["result"]["admittance"])
    mf = mu_max_of(Af, task, an.constraint)
    assert f["result"]["mu_max"] >= mv - 1e-3
    assert mf >= mv - 1e-3
    assert f["result"]["mu_max_method"]["known_admittances"] == 1
    for mu in np.linspace(0, mf, 12):
        m, valid = constraint_margins(Af[None], task, an.constraint, mu)
        assert np.all(valid) and np.all(m >= task.margin_min), mu
    m, valid = constraint_margins(Af[None], task, an.constraint, mf + 2e-3)
    assert not (np.all(valid) and np.all(m >= task.margin_min))


def test_friction_keeps_a_certified_seed_the_search_cannot_beat():
    """rect AR 2 μ 0.3 with the two-point constraint extremals removed and no exchange
    round: the μ_max search ends on an admittance its certificate rejects.  Given the
    velocity selection's admittance (certified on the task), the friction selection keeps
    it (chosen_by "seed") rather than end below its own seed."""
    from admlib.selection import certify, select_friction
    task = rect_task(2.0, 0.3)
    an = analyse(task)
    cons = an.constraint.subset(np.nonzero(an.constraint.nc == 1)[0])
    alone = select_friction(task, cons, an.velocity, an.states, seed=1, refine_rounds=0)
    assert alone.status == "infeasible" and alone.rounds[-1]["violations"] > 0
    Av = np.array(optimize(task, "velocity", seed=1)["result"]["admittance"])
    assert certify(task, Av, an.states).violations == 0
    sel = select_friction(task, cons, an.velocity, an.states, seed=1, refine_rounds=0,
                          extra_seeds=Av[None])
    assert sel.status == "optimal" and sel.chosen_by == "seed"
    assert sel.mu_max_method["source"] == "seed"
    assert np.allclose(sel.admittance, Av, atol=1e-9)
    assert sel.mu_max == mu_max_of(sel.admittance, task, sel.constraint) >= task.mu
    assert sel.rounds[-1]["violations"] == 0


# ---------------------------------------------------------------------------
# Against a generic global optimiser where the constraints bind
# ---------------------------------------------------------------------------
def _record_problem(rec):
    """The record's own extremal set (its velocity extremals, its constraint extremals and
    the configurations its certification added) as a Problem at the task's μ."""
    task = Task.from_json(rec["task"])
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext],
                            [e["use"] for e in ext])
    vel = np.array([e["use"] == "velocity" for e in ext])
    return Problem(task, cs.subset(np.nonzero(~vel)[0]), cs.subset(np.nonzero(vel)[0]),
                   task.mu)


def _differential_evolution(pr, seed=0):
    """SciPy's differential evolution (population 40 per parameter, best1bin, at most 600
    generations) on worst Vm + 100 × summed margin violation over the A-parameter box:
    the worst Vm and feasibility of its optimum on the same set."""
    from scipy.optimize import differential_evolution
    from admlib.selection.problem import BOUND_HI, BOUND_LO

    def f(x):
        ev = evaluate(np.atleast_2d(x.T), pr)
        return ev.worst + 100.0 * ev.violation

    res = differential_evolution(f, list(zip(BOUND_LO, BOUND_HI)), popsize=40, seed=seed,
                                 vectorized=True, updating="deferred", maxiter=600,
                                 tol=1e-10, polish=False)
    ev = evaluate(res.x[None], pr)
    return float(ev.worst[0]), bool(ev.feasible[0])


@pytest.mark.parametrize("shape,ar,mu", [("rect", 2.0, 0.7)])
def test_selection_is_not_beaten_by_differential_evolution(shape, ar, mu):
    """The selection run here, against DE on the selection's own final constraint set:
    the certified worst Vm is never more than 0.5 % above DE's feasible optimum."""
    rec = optimize(make_task(shape, ar, mu), "velocity", seed=1)
    assert rec["result"]["status"] == "optimal"
    assert rec["result"]["vm_worst"] > rec["result"]["vm_lower_bound"] * 1.001   # binding
    w_de, ok = _differential_evolution(_record_problem(rec))
    assert ok                                  # DE finds the feasible set on this task
    assert rec["result"]["vm_worst"] <= 1.005 * w_de


# Binding tasks (certified worst Vm more than 0.5 % above the lower bound) of the three
# shapes: rect where two-point contacts appear and beyond, at μ 0.5 and 0.7; tri and
# stake at the small ARs where the constraints bind.
BINDING = [("rect", 2.0, 0.7), ("rect", 2.4, 0.5), ("rect", 3.4, 0.7), ("rect", 5.0, 0.7),
           ("rect", 6.0, 0.7), ("rect", 7.0, 0.7), ("tri", 0.8, 0.7), ("stake", 1.0, 0.7)]


@pytest.mark.parametrize("shape,ar,mu", BINDING)
def test_committed_selection_is_not_beaten_by_differential_evolution(shape, ar, mu):
    """The data set's record of the task (the selection's output, at the path the current
    code's RunSpec names), against DE (fixed seed) on the record's own constraint set: the
    record is certified, binding, its worst Vm is what its admittance gives on that set,
    DE finds the feasible set, and the record is never more than 0.5 % above DE."""
    from admlib.records import read_record
    from admlib.screws import params_from_admittance
    from admlib.sweep import RunSpec, record_path
    rec = read_record(record_path(RunSpec(shape, ar, mu)))
    r = rec["result"]
    assert r["status"] == "optimal" and rec["certification"]["violations"] == 0
    assert r["vm_worst"] > r["vm_lower_bound"] * 1.005                      # binding
    pr = _record_problem(rec)
    P = np.array(r["params"], float)
    assert np.allclose(admittance_from_params(P), r["admittance"], rtol=0, atol=1e-9)
    assert np.allclose(params_from_admittance(np.array(r["admittance"])), P, atol=1e-7)
    ev = evaluate(P[None], pr)
    assert ev.feasible[0]
    assert float(ev.worst[0]) == pytest.approx(r["vm_worst"], rel=1e-9)
    w_de, ok = _differential_evolution(pr)
    assert ok, (shape, ar, mu, w_de)
    assert r["vm_worst"] <= 1.005 * w_de, (r["vm_worst"], w_de)
