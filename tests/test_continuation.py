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
