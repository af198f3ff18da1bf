"""Invariant bounds (docs/theory.md §16): the face conditions, their extremals and their
certification, and the finding that no admittance keeps the θ faces of the thesis's
tasks invariant."""
import glob
import json
import math

import numpy as np
import pytest
from scipy.optimize import differential_evolution
from shapely.geometry import Polygon

from admlib.configs import ConfigSet
from admlib.contact import analyse
from admlib.geometry import Task, make_task, peg_world, tip_world
from admlib.invariance import (face_extremals, face_rates, face_rows, face_segments,
                               theta_face_certificate, turn_length)
from admlib.motion import resolve_motion
from admlib.reduction import constraint_margins, margin
from admlib.screws import admittance_from_params
from admlib.selection.problem import BOUND_HI, BOUND_LO

SHAPES = ("rect", "tri", "stake")


def _thesis_admittance(shape, ar, mu):
    f = glob.glob(f"data/runs/{shape}/velocity/{shape}-ar{ar:05.2f}-mu{mu:.2f}-*.json")
    assert f, f"no committed record for {shape} AR {ar} μ {mu}"
    return np.array(json.load(open(f[0]))["result"]["admittance"])


def test_face_rates_are_the_rates_of_the_tip_and_the_angle():
    """The face covectors against finite differences of the tip position and θ along
    the exact planar motion exp(h·t)."""
    task = make_task("rect", 6, 0.3)
    rng = np.random.default_rng(3)
    b = task.bounds
    L = turn_length(task)
    for _ in range(20):
        th = rng.choice([b.theta[0], b.theta[1]])
        q = np.array([rng.uniform(-1, 1), rng.uniform(1, 8), th])
        t = rng.normal(size=3)
        G, _ = face_rows(task, q[None])
        h = 1e-7
        from admlib.geometry import rot2
        R = rot2(q[2])                           # body origin moves by R·v·h, θ by ω·h
        q2 = np.array([*(q[:2] + R @ t[:2] * h), q[2] + t[2] * h])
        dT = (tip_world(task, q2) - tip_world(task, q)) / h
        dth = (q2[2] - q[2]) / h
        np.testing.assert_allclose(G[0, 1] @ t, dT[0], atol=1e-5)      # x_hi: ẋ_T
        np.testing.assert_allclose(G[0, 0] @ t, -dT[0], atol=1e-5)
        np.testing.assert_allclose(G[0, 2] @ t, dT[1], atol=1e-5)      # y_hi: ẏ_T
        np.testing.assert_allclose(G[0, 4] @ t, L * dth, atol=1e-5)    # θ_hi: L·ω


@pytest.mark.parametrize("shape", SHAPES)
def test_face_extremals_lie_on_faces_and_touch_without_penetrating(shape):
    """Every face extremal lies on a face of the bounds, inside the other bounds, and
    touches the fixed part without overlapping it (shapely)."""
    task = make_task(shape, 6, 0.3)
    an = analyse(task)
    fe = face_extremals(task, an.states)
    assert len(fe) > 0
    _, off = face_rows(task, fe.q)
    assert (~off).any(1).all()
    solid = Polygon(task.fixed)
    for q in fe.q[:: max(1, len(fe) // 40)]:
        peg = Polygon(peg_world(task, q))
        assert peg.intersection(solid).area < 1e-9, q
        assert peg.distance(solid) < 1e-9, q


def test_face_segments_end_where_the_state_leaves_the_face():
    """Just beyond a segment's end on the face the configuration is not feasible; inside
    it is."""
    from admlib.contact import feasibility
    task = make_task("rect", 6, 0.3)
    an = analyse(task)
    seen = 0
    for st in an.states:
        for _face, qf, a, b in face_segments(task, st):
            if b - a < 1e-6:
                continue
            mid = qf(np.array([0.5 * (a + b)]))
            assert feasibility(task, mid)[0] <= 1e-9
            for end, out in ((a, a - 1e-5), (b, b + 1e-5)):
                if st.delta[0][0] < out < st.delta[0][1] or _face.startswith("x"):
                    v = feasibility(task, np.nan_to_num(qf(np.array([out])), nan=1e9))[0]
                    inside = feasibility(task, qf(np.array([end])))[0]
                    assert inside <= 1e-9
                    seen += v > 1e-9
    assert seen > 0


def test_invariant_margins_take_the_face_rates():
    """With invariant bounds a face configuration's margin is the smaller of its vertex
    margin and its inward face rates, at every friction corner."""
    base = make_task("rect", 6, 0.3)
    task = base.with_invariant_bounds()
    an = analyse(task)
    fe = face_extremals(task, an.states)
    A = _thesis_admittance("rect", 6.0, 0.3)
    cm_inv, _ = constraint_margins(A, task, fe, task.mu)
    cm_thesis, _ = constraint_margins(A, base, fe, base.mu)
    for ci, mu in enumerate((0.0, task.mu)):
        mot = resolve_motion(A[None], fe.wn, fe.wt, fe.nc, task.t0, mu)
        m_v = margin(task.peg, fe.q, mot.t[0])
        r = face_rates(task, fe.q, mot.t[0])
        want = np.minimum(m_v, np.nanmin(np.where(np.isnan(r), np.inf, r), -1))
        want = np.where(mot.valid[0], want, -np.inf)
        np.testing.assert_allclose(cm_inv[ci, 0], want, atol=1e-12)
        np.testing.assert_allclose(cm_thesis[ci, 0], np.where(mot.valid[0], m_v, -np.inf),
                                   atol=1e-12)


def test_thesis_admittance_turns_the_peg_out_of_the_bounds():
    """The committed rect AR 6 μ 0.3 velocity admittance, at configurations on the θ
    faces, turns the peg outward (the paths that leave the bounds in the rollouts)."""
    task = make_task("rect", 6, 0.3)
    A = _thesis_admittance("rect", 6.0, 0.3)
    an = analyse(task)
    fe = face_extremals(task, an.states)
    mot = resolve_motion(A[None], fe.wn, fe.wt, fe.nc, task.t0, task.mu)
    w = mot.t[0][:, 2]
    th = fe.q[:, 2]
    on_theta = ~face_rows(task, fe.q)[1][:, 3:5]
    outward = on_theta.any(1) & (np.sign(th) * w > 0)
    k = int(np.argmax(np.where(outward, np.sign(th) * w, -np.inf)))
    assert outward.any(), "the thesis admittance keeps every θ face"
    print(f"outward at {fe.ids[k]} q = {np.round(fe.q[k], 6).tolist()}: sign(θ)·ω = "
          f"{np.sign(th[k]) * w[k]:.4f}")


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("theta_deg", [5, 10, 20])
def test_no_admittance_keeps_the_theta_faces(shape, theta_deg):
    """docs/theory.md §16.3: the linear programme over the third row of A finds no
    strictly positive slack, for any θ bound."""
    from admlib.geometry import Bounds
    task = make_task(shape, 6, 0.3)
    task = task.replace(bounds=Bounds(theta=math.radians(theta_deg)))
    s, n, where = theta_face_certificate(task)
    assert n > 0
    assert s <= 1e-9, f"{shape} θ ±{theta_deg}°: slack {s} > 0 at {where}"


@pytest.mark.parametrize("shape", SHAPES)
def test_a_generic_global_optimiser_agrees_that_no_admittance_keeps_the_theta_faces(shape):
    """SciPy's differential evolution over the five Cholesky parameters, on the full
    resolved motion at μ' = 0 (no linearisation), finds no A whose smallest inward
    θ-face rate is positive."""
    task = make_task(shape, 6, 0.0)
    an = analyse(task)
    fe = face_extremals(task, an.states)
    G, off = face_rows(task, fe.q)
    off = off.copy()
    off[:, :3] = True                       # θ faces only

    def neg_worst(p):
        A = admittance_from_params(np.atleast_2d(p))
        mot = resolve_motion(A, fe.wn, fe.wt, fe.nc, task.t0, 0.0)
        r = -np.einsum("kfj,ckj->ckf", G, mot.t)
        r = np.where(off[None], np.inf, r)
        r = np.where(mot.valid[..., None], r, -10.0)
        return -float(r.min())

    res = differential_evolution(neg_worst, list(zip(BOUND_LO, BOUND_HI)), seed=1,
                                 maxiter=60, popsize=20, tol=1e-12, polish=False)
    assert -res.fun <= 1e-9, f"{shape}: DE found a θ-invariant admittance, rate {-res.fun}"


def test_an_invariant_run_is_recorded_infeasible_not_raised():
    """optimize with invariant bounds on rect AR 2: recorded, validated, infeasible, with
    the option in the record."""
    from admlib.run import GASettings, optimize
    task = make_task("rect", 2, 0.3).with_invariant_bounds()
    rec = optimize(task, "velocity", settings=GASettings(generations=3, runs=1),
                   refine_rounds=1)
    assert rec["options"]["invariant_bounds"] is True
    assert rec["task"]["invariant_bounds"] is True
    assert rec["result"]["status"] == "infeasible"
    assert Task.from_json(rec["task"]).invariant_bounds


def test_thesis_tasks_keep_their_record_form():
    """The flag appears only when set: thesis tasks and their cache keys are unchanged."""
    t = make_task("rect", 6, 0.3)
    assert "invariant_bounds" not in t.to_json()
    assert t.with_invariant_bounds().to_json()["invariant_bounds"] is True
    assert not Task.from_json(t.to_json()).invariant_bounds
    cs = ConfigSet.from_ids(t, [], np.zeros((0, 3)))
    assert len(face_extremals(t, [])) == 0 and len(cs) == 0


def test_sweep_with_invariant_bounds_caches_its_own_records(tmp_path):
    """``sweep --invariant-bounds`` writes under ``velocity-invariant/``, with the option
    in the record and its own cache key; a typo in ``--variant`` exits 2."""
    from admlib.cli import main
    from admlib.records import read_record
    from admlib.sweep import RunSpec, record_path
    args = ["sweep", "--shape", "rect", "--ar", "2", "--mu", "0.3", "--objective", "velocity",
            "--generations", "3", "--data-dir", str(tmp_path), "--invariant-bounds"]
    assert main(args) == 0
    spec = RunSpec("rect", 2.0, 0.3, "velocity", True, 1, 3, invariant=True)
    p = record_path(spec, tmp_path)
    assert p.parent.name == "velocity-invariant" and p.exists()
    rec = read_record(p)
    assert rec["options"]["invariant_bounds"] is True
    assert rec["result"]["status"] == "infeasible"
    assert spec.key() != RunSpec("rect", 2.0, 0.3, "velocity", True, 1, 3).key()
    with pytest.raises(SystemExit) as e:
        main(["sweep", "--variant", "no2p", "--data-dir", str(tmp_path)])
    assert e.value.code == 2
