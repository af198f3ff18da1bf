"""One optimisation end to end (admlib/run.py): the record's fields hold what the
optimisation found, consistently with each other and with the task; an infeasible task is
recorded as such, not raised."""
import numpy as np
import pytest

from admlib.configs import ConfigSet
from admlib.contact import analyse
from admlib.geometry import Task, rect_task, tri_task
from admlib.records import check_record, recompute
from admlib.run import GASettings, optimize, options_of
from admlib.screws import compliance_center

QUICK = GASettings(generations=8, runs=1)


@pytest.fixture(scope="module")
def task():
    return tri_task(2.0, 0.3)


@pytest.fixture(scope="module")
def rec(task):
    return optimize(task, "velocity", seed=3, settings=QUICK)


def test_the_record_is_valid_and_names_its_task_and_options(task, rec):
    assert check_record(rec) is rec
    assert rec["schema"] == "admlib.run/1" and rec["objective"] == "velocity"
    assert rec["task"] == task.to_json()
    back = Task.from_json(rec["task"])
    np.testing.assert_array_equal(back.peg, task.peg)
    assert rec["options"] == options_of(True, 3, QUICK, 5)
    assert rec["options"]["ga"]["generations"] == 8
    assert rec["states"] == analyse(task).ids
    assert rec["constraint_states"] == rec["states"]


def test_a_feasible_quick_task_is_optimal_and_its_numbers_agree(task, rec):
    r = rec["result"]
    assert r["status"] == "optimal"
    A = np.array(r["admittance"])
    assert np.array_equal(A, A.T) and np.linalg.eigvalsh(A).min() > 0
    np.testing.assert_allclose(r["compliance_center"], compliance_center(A), rtol=0, atol=1e-12)
    vel = [e for e in rec["extremals"] if e["use"] == "velocity"]
    con = [e for e in rec["extremals"] if e["use"] != "velocity"]
    an = analyse(task)
    assert [(e["state"], e["q"]) for e in vel] == [(s, q.tolist()) for s, q in zip(an.velocity.ids,
                                                                                   an.velocity.q)]
    worst = max(vel, key=lambda e: e["vm"])
    assert r["vm_worst"] == worst["vm"] > 0
    assert r["dominating"] == {"state": worst["state"], "q": worst["q"]}
    assert r["vm_lower_bound"] == max(e["vm_lower_bound"] for e in vel)
    assert r["gap"] == pytest.approx(r["vm_worst"] - r["vm_lower_bound"], abs=0)
    assert 0 <= r["gap"] < 0.05
    for e in vel:
        assert e["vm"] >= e["vm_lower_bound"] - 1e-9, e
    # optimal means force-guided at every constraint configuration and certified
    assert r["min_margin"] == min(e["margin"] for e in con) >= task.margin_min
    assert r["invalid_motions"] == 0
    assert rec["certification"]["violations"] == 0
    assert r["mu_max"] >= task.mu
    assert rec["provenance"]["generations"] <= 8 and rec["provenance"]["evaluations"] > 0


def test_the_recorded_vm_is_the_motion_of_the_recorded_admittance(task, rec):
    """Vm at each velocity extremal, from the record's A through the mechanics."""
    from admlib.metric import ideal_twist, velocity_metric
    from admlib.motion import resolve_motion
    vel = [e for e in rec["extremals"] if e["use"] == "velocity"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in vel], [e["q"] for e in vel], "velocity")
    A = np.array(rec["result"]["admittance"])
    m = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu)
    vm = velocity_metric(m.t[0], ideal_twist(task, cs.q), task.peg)
    np.testing.assert_allclose(vm, [e["vm"] for e in vel], rtol=1e-9)


def test_same_seed_same_record_other_seed_recorded(task, rec):
    again = optimize(task, "velocity", seed=3, settings=QUICK)
    assert again["result"]["admittance"] == rec["result"]["admittance"]
    assert again["extremals"] == rec["extremals"]
    known = [{"source": "the first run", "admittance": rec["result"]["admittance"]}]
    seeded = optimize(task, "velocity", seed=4, settings=QUICK, seeds=known)
    assert seeded["options"]["seed"] == 4
    assert seeded["result"]["seeds"] == known
    assert seeded["result"]["vm_worst"] <= rec["result"]["vm_worst"] + 1e-9


def test_without_two_point_constraints():
    t = rect_task(3.0, 0.3)
    r = optimize(t, "velocity", two_point=False, seed=1, settings=GASettings(generations=3, runs=1))
    assert r["options"]["two_point"] is False
    assert any(" " in s for s in r["states"])                     # the task has them…
    assert not any(" " in s for s in r["constraint_states"])      # …but they are not imposed
    assert not any(" " in e["state"] for e in r["extremals"] if e["use"] == "constraint")


def test_an_infeasible_task_is_recorded_not_raised():
    t = tri_task(0.4, 0.7)
    rec = optimize(t, "velocity", two_point=False, seed=1, settings=GASettings(generations=3, runs=1))
    assert check_record(rec) is rec
    r = rec["result"]
    assert r["status"] == "infeasible"
    # and why, recomputed from the record alone (the recorded A on its recorded constraint
    # configurations, records.recompute), not restated from run.py's status rule: a
    # configuration below m_min, or one without a valid motion (recorded as None)
    m, again = r["min_margin"], recompute(rec)["min_margin"]
    assert again < t.margin_min
    assert again == -np.inf if m is None else again == pytest.approx(m, abs=1e-9)
    assert len(r["admittance"]) == 3 and r["vm_worst"] > 0     # the least-violating A, drawn


def test_a_bad_objective_is_named():
    with pytest.raises(ValueError, match="objective must be 'velocity' or 'friction', got 'speed'"):
        optimize(rect_task(3.0), "speed")
