"""Simulated motions really reduce the error (THEORY §6).

The peg is moved quasi-statically under the selected admittance: at each step the
contact-maintaining motion of THEORY §5 is resolved at the design friction, the peg is
moved by that twist (exact planar exponential), and put back on the contact it slides
along.  Every vertex must close on its assembled position at the certified rate, and
the peg must never penetrate the hole."""
import numpy as np
import pytest

from admlib.configs import ConfigSet, parse_state
from admlib.contact import analyse, certification_grid, is_feasible
from admlib.geometry import overlap_area, rect_task, rot2, stake_task, tri_task
from admlib.motion import MODE_FREE, resolve_motion
from admlib.run import optimize


def _step(q, t, dt):
    """Move the body by body twist t for time dt (exact SE(2) exponential)."""
    v, w = t[:2], t[2]
    if abs(w * dt) < 1e-12:
        d = v * dt
    else:
        s, c = np.sin(w * dt), np.cos(w * dt)
        d = np.array([s * v[0] - (1 - c) * v[1], (1 - c) * v[0] + s * v[1]]) / w
    p = q[:2] + rot2(q[2]) @ d
    return np.array([p[0], p[1], q[2] + w * dt])


def _onto_contact(task, contact, q):
    """Translate the peg so the contact's two features touch exactly again."""
    R = rot2(q[2])
    if contact.kind == "EV":
        a1 = task.fixed[contact.fixed]
        e = task.fixed[(contact.fixed + 1) % len(task.fixed)] - a1
        e /= np.linalg.norm(e)
        n = np.array([-e[1], e[0]])                       # into free space
        P = R @ task.peg[contact.peg] + q[:2]
        q = q.copy()
        q[:2] -= (n @ (P - a1)) * n
    else:
        a = task.fixed[contact.fixed]
        v1 = task.peg[contact.peg]
        v2 = task.peg[(contact.peg + 1) % len(task.peg)]
        u = R @ (v2 - v1)
        u /= np.linalg.norm(u)
        n = np.array([-u[1], u[0]])                       # into the peg
        P1 = R @ v1 + q[:2]
        q = q.copy()
        q[:2] += (n @ (a - P1)) * n
    return q


def _vertex_errors(task, q):
    r = (rot2(q[2]) @ task.peg.T).T + q[:2]
    return np.linalg.norm(r - task.peg, axis=1)


@pytest.fixture(scope="module", params=["rect", "tri", "stake"])
def designed(request):
    task = {"rect": rect_task(6.0, 0.3), "tri": tri_task(3.0, 0.3),
            "stake": stake_task(6.0, 0.3)}[request.param]
    rec = optimize(task, "velocity", seed=1)
    assert rec["result"]["status"] == "optimal"
    return task, np.array(rec["result"]["admittance"])


def test_sliding_contacts_reduce_every_vertex_error(designed):
    task, A = designed
    an = analyse(task)
    singles = [s for s in an.states if s.kind == "single"]
    grid = certification_grid(task, singles, n_delta=9, n_theta=5)
    rng = np.random.default_rng(5)
    starts = rng.choice(len(grid), size=min(24, len(grid)), replace=False)
    dt = 2e-3
    checked = 0
    for k in starts:
        sid = grid.states[grid.state[k]]
        (contact,) = parse_state(task, sid)
        q = grid.q[k].copy()
        for _ in range(150):
            cs = ConfigSet.from_ids(task, [sid], q[None])
            if not (0 < cs.delta[0, 0] and is_feasible(task, q[None])[0]):
                break                                   # left the state: stop here
            mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu)
            assert mot.valid[0, 0], (sid, q)
            if mot.mode[0, 0] == MODE_FREE:
                break
            t = mot.t[0, 0]
            before = _vertex_errors(task, q)
            q_new = _onto_contact(task, contact, _step(q, t, dt))
            after = _vertex_errors(task, q_new)
            live = before > 1e-6
            # every vertex closes on home, at no less than half the certified rate
            assert np.all(after[live] < before[live] - 0.5 * task.margin_min * dt), (sid, q)
            if not is_feasible(task, q_new[None])[0]:
                break                                   # another feature touches: a new state
            # the motion keeps contact without penetrating (shapely, an independent test)
            assert overlap_area(task, q_new[None])[0] < 1e-6
            q = q_new
            checked += 1
    assert checked > 200
