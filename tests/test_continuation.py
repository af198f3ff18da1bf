"""Continuation across a sweep (docs/theory.md §11): the refine pass leaves no run that a
neighbour's or the other objective's admittance beats on its own task, checked here by
an evaluation of every neighbour's admittance written independently of the library's
check; and the friction runs start from every velocity admittance of their task."""
import numpy as np
import pytest

from admlib.configs import ConfigSet
from admlib.geometry import Task
from admlib.metric import ideal_twist, velocity_metric
from admlib.motion import resolve_motion
from admlib.reduction import margin
from admlib.records import read_record
from admlib.selection import mu_max_of
from admlib.sweep import check_neighbours, grid_specs, record_path, refine_pass, run_sweep

GEN = 8


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("cont")
    specs = grid_specs(["rect"], [5.6, 5.8, 6.0], [0.3], ["velocity", "friction"], seed=1,
                       generations=GEN)
    run_sweep(specs, d, workers=2, progress=False, log=lambda m: None)
    report = refine_pass(specs, d, workers=2, log=lambda m: None, progress=False)
    return specs, d, report


def _guided_and_vm(rec, A):
    """Independent evaluation on the record's own extremals: every friction corner
    enumerated here, the margin and Vm from the core functions."""
    task = Task.from_json(rec["task"])
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext])
    vel = np.array([e["use"] == "velocity" for e in ext])
    ok = True
    for m1 in (0.0, task.mu):
        for m2 in (0.0, task.mu):
            mus = np.stack([np.full(len(ext), m1), np.where(cs.nc == 2, m2, m1)], -1)
            mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, mus)
            m = margin(task.peg, cs.q, mot.t)[0]
            ok &= bool(np.all(mot.valid[0][~vel]) and np.all(m[~vel] >= task.margin_min))
    mot = resolve_motion(A[None], cs.wn[vel], cs.wt[vel], cs.nc[vel], task.t0, task.mu)
    vm = velocity_metric(mot.t[0], ideal_twist(task, cs.q[vel]), task.peg).max()
    return ok, float(vm)


def test_no_run_is_beaten_by_a_neighbour_after_refine(small_sweep):
    specs, d, report = small_sweep
    assert report["passes"] >= 1
    assert check_neighbours(specs, d, workers=1, progress=False) == []
    recs = {s: read_record(record_path(s, d)) for s in specs}
    vel = [s for s in specs if s.objective == "velocity"]
    for s in vel:
        own = recs[s]["result"]["vm_worst"]
        for o in specs:
            if o is s or (o.objective == "velocity" and abs(o.ar - s.ar) > 0.41):
                continue
            ok, vm = _guided_and_vm(recs[s], np.array(recs[o]["result"]["admittance"]))
            assert not (ok and vm < own * (1 - 0.005)), (s.label(), o.label(), vm, own)


def test_friction_runs_start_from_the_velocity_admittances(small_sweep):
    specs, d, _ = small_sweep
    for s in specs:
        if s.objective != "friction":
            continue
        rec = read_record(record_path(s, d))
        srcs = [x["source"] for x in rec["result"]["seeds"]]
        assert any(x.startswith(f"velocity:rect:{s.ar:g}:") for x in srcs), srcs
        task = Task.from_json(rec["task"])
        ext = [e for e in rec["extremals"] if e["use"] != "velocity"]
        cons = ConfigSet.from_ids(task, [e["state"] for e in ext], [e["q"] for e in ext])
        for x in rec["result"]["seeds"]:
            assert rec["result"]["mu_max"] >= mu_max_of(np.array(x["admittance"]), task, cons) - 1e-3


# ---------------------------------------------------------------------------
# The scan at ten times the certification's resolution (admlib.continuation.scan_record)
# ---------------------------------------------------------------------------
# An admittance the 41 × 21 × 81 grid certifies but that jams on the two-point state
# V7-E4 E4-V3 of rect AR 6 μ 0.7 for θ between about −1.011° and −0.987° (and on the
# mirror state V4-E2 E6-V4 at +1°): the band of issue 9 (tests/test_select.py).
A_BAND = np.array([
    [1.0, -0.019874389840967763, -2.6290800654817876],
    [-0.019874389840967763, 0.02066459218836879, -0.7341964377981318],
    [-2.6290800654817876, -0.7341964377981318, 37.42687867141011]])


def test_scan_finds_the_band_the_grid_misses():
    from admlib.contact import analyse
    from admlib.continuation import ScanGrid
    from admlib.geometry import rect_task
    task = rect_task(6.0, 0.7)
    states = analyse(task).states
    coarse = ScanGrid(task, states, factor=1)
    assert coarse.scan(task, A_BAND, coarse.states)["not_guided"] == 0
    fine = ScanGrid(task, states, factor=10)
    r = fine.scan(task, A_BAND, fine.states, keep=100)
    assert r["configurations"] > 90 * len(coarse.grid)
    assert 0 < r["not_guided"] <= 100
    by_state = {}
    for sid, q, mu, m in r["bad"]:
        by_state.setdefault(sid, []).append(np.degrees(q[2]))
        assert m is None or m < task.margin_min
        assert 0.0 <= min(mu) and max(mu) <= task.mu
    assert set(by_state) == {"V7-E4 E4-V3", "V4-E2 E6-V4"}, by_state
    assert np.all(np.abs(np.array(by_state["V7-E4 E4-V3"]) + 1.0) < 0.02)
    assert np.all(np.abs(np.array(by_state["V4-E2 E6-V4"]) - 1.0) < 0.02)


def test_scan_matches_an_independent_enumeration():
    """The scan's grid is contact.certification_grid at f times its resolution, and its
    count is that of a plain loop over μ' ∈ linspace(0, μ, 8) per contact (every pair on
    two contacts) with the core motion and margin functions."""
    from admlib.contact import analyse, certification_grid
    from admlib.continuation import ScanGrid
    from admlib.geometry import rect_task
    from admlib.screws import admittance_from_params
    from admlib.selection.problem import BOUND_HI, BOUND_LO
    task = rect_task(2.0, 0.7)
    states = analyse(task).states
    f = 2
    g = ScanGrid(task, states, factor=f)
    ref = certification_grid(task, states, 41 * f, 21 * f, 81 * f)
    assert len(g.grid) == len(ref)
    assert np.array_equal(np.unique(np.round(g.grid.q, 12), axis=0),
                          np.unique(np.round(ref.q, 12), axis=0))
    steps = np.linspace(0.0, task.mu, 8)
    rng = np.random.default_rng(0)
    for _ in range(3):
        A = admittance_from_params(BOUND_LO + (BOUND_HI - BOUND_LO) * rng.random(5))
        guided = np.ones(len(ref), bool)
        for m1 in steps:
            for m2 in steps:
                mus = np.stack([np.full(len(ref), m1), np.where(ref.nc == 2, m2, m1)], -1)
                mot = resolve_motion(A[None], ref.wn, ref.wt, ref.nc, task.t0, mus)
                m = margin(task.peg, ref.q, mot.t)[0]
                guided &= mot.valid[0] & (m >= task.margin_min)
        r = g.scan(task, A, g.states)
        assert r["configurations"] == len(ref)
        assert 0 < r["not_guided"] < len(ref)
        assert r["not_guided"] == int((~guided).sum())


def test_scan_shares_one_grid_per_geometry(small_sweep):
    """Records of the same shape and AR (here velocity and friction) share one grid, and
    get the result each would get alone; the sweep's certified records have no
    non-guided configuration at twice the certification's resolution."""
    from admlib.continuation import scan_record, scan_records
    specs, d, _ = small_sweep
    recs = [read_record(record_path(s, d)) for s in specs]
    grids = {}
    res = scan_records(recs, factor=2, grids=grids)
    assert len(grids) == len({s.ar for s in specs})
    for rec, r in zip(recs, res):
        assert r == scan_record(rec, factor=2)
        if rec["result"]["status"] == "optimal":
            assert r["not_guided"] == 0, (rec["task"]["aspect_ratio"], rec["objective"], r["worst"])


def test_friction_beaten_by_is_relative_to_mu_max(small_sweep):
    """A friction record whose μ_max is lowered by 1 % is beaten by its own admittance at
    the 0.5 % criterion; lowered by 0.3 % it is not at 0.5 %, but it is at the refine
    pass's 1e-6 (the gain is above the bisection's 1e-4)."""
    import copy
    from admlib.continuation import beaten_by
    specs, d, _ = small_sweep
    s = next(x for x in specs if x.objective == "friction")
    rec = read_record(record_path(s, d))
    assert rec["result"]["status"] == "optimal"
    own = [{"source": "self", "admittance": rec["result"]["admittance"]}]
    assert beaten_by(rec, own, rtol=0.005) == []
    true = rec["result"]["mu_max"]
    for factor, rtol, beaten in ((0.99, 0.005, True), (0.997, 0.005, False),
                                 (0.997, 1e-6, True)):
        low = copy.deepcopy(rec)
        low["result"]["mu_max"] = true * factor
        got = beaten_by(low, own, rtol=rtol)
        assert bool(got) == beaten, (factor, rtol, got)
        if got:
            assert got[0][1] == pytest.approx(true, abs=1e-12)
