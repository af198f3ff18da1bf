"""Intermediate configurations of a contact state and the motions there (admlib.surfaces):
the grid keeps the contact, its feasibility agrees with shapely, and the motion at a
record's extremal reproduces the Vm the optimiser recorded."""
import json
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from admlib import surfaces as S
from admlib.configs import parse_state
from admlib.contact import analyse, is_feasible
from admlib.geometry import Task, TaskError, peg_world, rect_task
from admlib.metric import velocity_metric

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def rec():
    """The committed rect AR 6 μ 0.3 velocity record."""
    p = next((REPO / "data" / "runs" / "rect" / "velocity").glob("rect-ar06.00-mu0.30-*.json"))
    return json.loads(p.read_text())


def _gap(task, sid, q):
    """Distance between the two features of a single contact at q (0: in contact)."""
    (c,) = parse_state(task, sid)
    P, F = peg_world(task, q), task.fixed
    if c.kind == "VE":
        p, a, b = F[c.fixed], P[c.peg], P[(c.peg + 1) % len(P)]
    else:
        p, a, b = P[c.peg], F[c.fixed], F[(c.fixed + 1) % len(F)]
    d = (b - a) / np.linalg.norm(b - a)
    return abs((p - a)[0] * d[1] - (p - a)[1] * d[0])


def _overlap(task, q):
    return Polygon(peg_world(task, q)).intersection(Polygon(task.fixed)).area


def test_the_grid_keeps_the_contact_and_spans_the_box(rec):
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"])
    sf = S.vm_surface(task, A, "E3-V3", n_delta=9, n_theta=7)
    s = analyse(task).state("E3-V3")
    assert sf.q.shape == (7, 9, 3) and sf.vm.shape == sf.feasible.shape == sf.valid.shape == (7, 9)
    assert sf.delta[0, [0, -1]].tolist() == list(s.delta[0])
    assert sf.theta[[0, -1], 0].tolist() == list(s.theta)
    np.testing.assert_array_equal(sf.q[..., 2], sf.theta)
    gaps = [_gap(task, "E3-V3", q) for q in sf.q.reshape(-1, 3)]
    assert max(gaps) < 1e-12


def test_grid_feasibility_agrees_with_shapely(rec):
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"])
    for sid in ("E3-V3", "V4-E2", "E6-V4"):
        sf = S.vm_surface(task, A, sid, n_delta=15, n_theta=11)
        area = np.array([_overlap(task, q) for q in sf.q.reshape(-1, 3)]).reshape(sf.vm.shape)
        assert sf.feasible.any() and (~sf.feasible).any(), sid
        assert area[sf.feasible].max() < 1e-9, sid              # feasible: no overlap
        assert not sf.feasible[area > 1e-6].any(), sid           # overlapping: infeasible
        assert sf.max_feasible() == np.nanmax(np.where(sf.feasible, sf.vm, np.nan))


def test_motion_at_a_records_extremal_gives_the_recorded_vm(rec):
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"])
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and " " not in e["state"]]
    assert len(vel) >= 4
    for e in vel:
        t, ti = S.motion_at(task, A, e["state"], e["q"])
        assert float(velocity_metric(t, ti, task.peg)) == pytest.approx(e["vm"], rel=1e-9), e
    dom = rec["result"]["dominating"]
    t, ti = S.motion_at(task, A, dom["state"], dom["q"])
    assert float(velocity_metric(t, ti, task.peg)) == pytest.approx(rec["result"]["vm_worst"],
                                                                   rel=1e-9)
    # at a lower friction the motion differs (μ is used), and it is the design μ by default
    t0, _ = S.motion_at(task, A, dom["state"], dom["q"], mu=0.0)
    t3, _ = S.motion_at(task, A, dom["state"], dom["q"], mu=task.mu)
    assert np.array_equal(t3, t) and not np.allclose(t0, t)


def test_box_corners_and_the_middle_configuration():
    task = rect_task(6)
    s = analyse(task).state("V4-E2")
    names, qs = S.box_corners(task, "V4-E2")
    assert names == ["δmin, θmin", "δmin, θmax", "δmax, θmin", "δmax, θmax"]
    assert qs[:, 2].tolist() == [s.theta[0], s.theta[1]] * 2
    assert max(_gap(task, "V4-E2", q) for q in qs) < 1e-12
    assert not is_feasible(task, qs).all()                         # the box is not the set
    q = S.middle_config(task, "V4-E2")
    assert is_feasible(task, q[None])[0] and _overlap(task, q) < 1e-9
    assert _gap(task, "V4-E2", q) < 1e-12


def test_bad_requests_are_clear_errors():
    task = rect_task(6)
    with pytest.raises(TaskError, match="'V4-E2 E6-V4' is a two-point state"):
        S.vm_surface(task, np.eye(3), "V4-E2 E6-V4")
    with pytest.raises(ValueError, match="grid sizes must be ≥ 2, got n_delta=1"):
        S.vm_surface(task, np.eye(3), "E3-V3", n_delta=1)
