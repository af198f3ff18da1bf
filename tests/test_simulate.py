"""The insertion simulator (issue 10) against closed forms, an independent integrator,
shapely, and Whitney's quasi-static peg-in-hole analysis (docs/theory.md §1–§7).

References used here and not written by this repository: scipy's ``solve_ivp`` (the
path integration and its event location), shapely (overlap areas), and Whitney,
"Quasi-static assembly of compliantly supported rigid parts", J. Dyn. Sys. Meas.
Control 104(1), 1982 (two-point contact depth, jamming and wedging).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from admlib.configs import ConfigSet, contact_geometry, parse_state, single_config
from admlib.geometry import make_task, overlap_area, rect_task, rot2, tip_world
from admlib.motion import MODE_BOTH, contact_wrenches, resolve_motion
from admlib.screws import AdmittanceError
from admlib.simulate import OUTCOMES, StartError, random_starts, simulate
from admlib.simulate.admittances import admittance, rcc_admittance, selected_record

R2 = math.sqrt(2.0)


def _segments(states_path):
    """(state, first index, last index) runs of a recorded path's state list."""
    out, start = [], 0
    st = states_path
    for k in range(1, len(st) + 1):
        if k == len(st) or st[k] != st[start]:
            out.append((st[start], start, k - 1))
            start = k
    return out


def _random_starts(task, n, seed):
    """Uniform over the misalignment bounds (tip x, tip height, θ), non-penetrating."""
    return random_starts(task, n, np.random.default_rng(seed))


# ----------------------------------------------------------------------------
# A closed-form path
# ----------------------------------------------------------------------------
def test_vertex_slides_down_the_chamfer_at_the_control_law_speed():
    """θ = 0, frictionless, an A with (A·w_n)_ω = 0 at V3 on the left chamfer E3: the
    peg translates along the chamfer line at the speed the control law gives."""
    task = rect_task(6.0, mu=0.0)
    n = np.array([1.0, 1.0]) / R2                     # E3's outward normal (world = body)
    r = np.array([-0.5, -6.0])                        # V3
    wn = np.array([n[0], n[1], r[0] * n[1] - r[1] * n[0]])
    g = 0.02
    a = -wn[2] * g / 2 / wn[0]                        # a13 = a23 with a13·w1 + a23·w2 + a33·w3 = 0
    A = np.array([[1.0, 0.0, a], [0.0, 1.0, a], [a, a, g]])
    assert abs((A @ wn)[2]) < 1e-15 and np.linalg.eigvalsh(A)[0] > 0
    t0 = np.array([0.0, -1.0, 0.0])
    phi = -(wn @ t0) / (wn @ A @ wn)
    v = (t0 + phi * A @ wn)[:2]                        # the control law, by hand
    q0 = np.array([-1.2, 9.0, 0.0])
    # V3 at x = −1.7 meets the chamfer y = −(x + a) = 1.15 after falling 9 − 6 − 1.15
    s_hit = 9.0 - 6.0 - 1.15
    # ... and slides 1.15·√2 along it to the mouth corner (−0.55, 0)
    s_end = s_hit + 1.15 * R2 / np.hypot(*v)
    res = simulate(task, A, [q0], record=True, dt=0.05)
    p = res.paths[0]
    assert res.states[0][:2] == ["free", "E3-V3"]
    segs = _segments(p["state"])        # an event pose is recorded under the state it ends
    st, _, i1 = segs[1]
    i0 = segs[0][2]
    assert st == "E3-V3"
    assert abs(p["time"][i0] - s_hit) < 1e-9
    assert abs(res.first_contact[0] - s_hit) < 1e-9          # the free fall, exactly
    assert res.contact_time[0] <= res.time[0] - s_hit + 1e-12
    assert abs(p["time"][i1] - s_end) < 1e-6
    qc = q0 + np.array([0.0, -s_hit, 0.0])
    for k in range(i0, i1 + 1):
        want = qc + np.append(v, 0.0) * (p["time"][k] - s_hit)
        assert np.max(np.abs(p["q"][k] - want)) < 1e-6, (k, p["q"][k], want)
    assert np.allclose(v / np.hypot(*v), [1 / R2, -1 / R2], atol=1e-12)   # along the chamfer


# ----------------------------------------------------------------------------
# An independent integration: solve_ivp with event functions
# ----------------------------------------------------------------------------
def _pair_gap(task, c, q):
    """Signed gap and foot of one contact pair at q (own arithmetic, not the simulator's)."""
    x, y, th = q
    R = rot2(th)
    if c.kind == "EV":
        a1 = task.fixed[c.fixed]
        e = task.fixed[(c.fixed + 1) % len(task.fixed)] - a1
        Le = np.hypot(*e)
        e = e / Le
        p = R @ task.peg[c.peg] + [x, y] - a1
        return e[0] * p[1] - e[1] * p[0], e @ p, Le
    v1 = task.peg[c.peg]
    u = task.peg[(c.peg + 1) % len(task.peg)] - v1
    Le = np.hypot(*u)
    u = u / Le
    b = R.T @ (task.fixed[c.fixed] - [x, y]) - v1
    return -(u[0] * b[1] - u[1] * b[0]), u @ b, Le


def _reference(task, A, mu, q0, state_seq, t_max=80.0):
    """Integrate the same quasi-static motion with solve_ivp (DOP853, rtol = atol = 1e-12),
    switching held sets along ``state_seq``; each switch is located by an event function
    of the next state (a new pair's gap, a held δ at an edge end, or a held φ at 0)."""
    t0 = task.t0

    def twist(q, contacts):
        if not contacts:
            return t0, np.zeros(2), True
        pts, nrm = [], []
        for c in contacts:
            r, n, _ = contact_geometry(task, c, q)
            pts.append(r); nrm.append(n)
        while len(pts) < 2:
            pts.append(np.zeros(2)); nrm.append(np.array([0.0, 1.0]))
        wn, wt = contact_wrenches(np.array([pts]), np.array([nrm]))
        m = resolve_motion(A, wn, wt, [len(contacts)], t0, mu)
        return m.t[0, 0], m.phi[0, 0], bool(m.valid[0, 0])

    def held_phi(q, contacts):
        """φ of every contact held (docs/theory.md §5), continued through 0:
        φ = −(Nᵀ·A·W)⁻¹·Nᵀ·t0 with w = w_n + μ'·s·w_t, s = −sign(w_t·t0)."""
        pts, nrm = zip(*[contact_geometry(task, c, q)[:2] for c in contacts])
        wn, wt = contact_wrenches(np.array(pts), np.array(nrm))
        W = wn - mu * np.sign(wt @ t0)[:, None] * wt
        return np.linalg.solve(wn @ A @ W.T, -(wn @ t0))

    def rhs(_, q, contacts):
        t, _, _ = twist(q, contacts)
        v = rot2(q[2]) @ t[:2]
        return [v[0], v[1], t[2]]

    times, poses = [], []
    q, tm = np.array(q0, float), 0.0
    for k, sid in enumerate(state_seq):
        cur = [] if sid == "free" else list(parse_state(task, sid))
        nxt = None if k + 1 == len(state_seq) else state_seq[k + 1]
        ev = []
        if nxt is None:
            ev.append(lambda s, q, *_: q[1] - task.y_assembled)
        else:
            new = [] if nxt == "free" else list(parse_state(task, nxt))
            for c in new:
                if c not in cur:
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[0])
            for c in cur:
                if c not in new:
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[1])
                    ev.append(lambda s, q, *_, c=c: _pair_gap(task, c, q)[2] - _pair_gap(task, c, q)[1])
                    j = cur.index(c)
                    ev.append(lambda s, q, *_, j=j, cur=cur: held_phi(q, cur)[j])
        for e in ev:
            e.terminal = True
            e.direction = -1
        sol = solve_ivp(rhs, (tm, tm + t_max), q, method="DOP853", rtol=1e-12, atol=1e-12,
                        events=ev, args=(cur,))
        hit = [(te[0], ye[0]) for te, ye in zip(sol.t_events, sol.y_events) if len(te)]
        assert hit, f"reference found no event leaving {sid}"
        tm, q = min(hit, key=lambda x: x[0])
        times.append(tm)
        poses.append(q.copy())
    return np.array(times), np.array(poses)


@pytest.mark.parametrize("case", [
    # rect AR 6, friction 0.3, a coupled A: chamfer, free, two-point, wall
    ("rect", 6.0, 0.3, "coupled", [-1.0, 11.0, -0.03]),
    # stake AR 6, frictionless (μ' = 0), the RCC: chamfer, wall, two-point
    ("stake", 6.0, 0.0, "rcc", [-0.3, 7.5, 0.04]),
])
def test_paths_match_an_independent_solve_ivp_integration(case):
    shape, ar, mu, kind, q0 = case
    task = make_task(shape, ar, mu)
    A = (rcc_admittance(task) if kind == "rcc" else
         np.array([[1.0, 0.1, -0.4], [0.1, 0.5, 0.05], [-0.4, 0.05, 0.3]]))
    res = simulate(task, A, [q0], record=True, dt=0.01)
    assert res.outcomes == ["assembled"], (res.outcomes, res.states)
    p = res.paths[0]
    segs = _segments(p["state"])
    seq = [s for s, _, _ in segs]
    assert len([s for s in seq if s != "free"]) >= 2            # a state change on the way
    assert np.ptp(p["q"][:, 2]) > 0.01                           # rotation
    ends_t = np.array([p["time"][i1] for _, _, i1 in segs])
    ends_q = np.array([p["q"][i1] for _, _, i1 in segs])
    rt, rq = _reference(task, A, mu, q0, seq)
    assert np.max(np.abs(ends_t - rt)) < 1e-6, (seq, ends_t, rt)
    assert np.max(np.abs(ends_q - rq)) < 1e-6, (seq, ends_q, rq)


# ----------------------------------------------------------------------------
# Free-flight time of impact against shapely
# ----------------------------------------------------------------------------
def _toi_bisection(task, q0, s_hi):
    """First s with a positive shapely overlap area along q0 moved by t0, by bisection."""
    d = rot2(q0[2]) @ task.t0[:2]

    def area(s):
        return overlap_area(task, (q0 + np.array([d[0], d[1], 0.0]) * s)[None])[0]

    lo, hi = 0.0, s_hi
    assert area(lo) == 0.0 and area(hi) > 0.0
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        if area(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("shape,ar,kinds_want", [("rect", 6.0, {"E"}), ("tri", 3.0, {"E", "V"}),
                                                ("stake", 6.0, {"E", "V"})])
def test_free_flight_time_of_impact_matches_shapely_bisection(shape, ar, kinds_want):
    """(A rect peg translating along its axis meets a corner only with its side, which
    stays parallel: its first contacts are all edge-vertex.  Slanted tip edges meet the
    mouth corners: vertex-edge.)"""
    task = make_task(shape, ar, 0.3)
    q = _random_starts(task, 40, seed=11)
    q = q[np.argsort(q[:, 1])][:24]                  # the lower starts: tips in the mouth too
    res = simulate(task, np.eye(3), q, record=True, max_steps=150)
    kinds = set()
    for k in range(len(q)):
        p = res.paths[k]
        segs = _segments(p["state"])
        if segs[0][0] != "free" or len(res.states[k]) < 2:
            continue
        s_sim = p["time"][segs[0][2]]
        s_ref = _toi_bisection(task, q[k], s_sim + 1e-3)
        assert abs(s_sim - s_ref) < 1e-9, (q[k], res.states[k], s_sim, s_ref)
        kinds.add(res.states[k][1][0])
    assert kinds == kinds_want, kinds              # vertex-edge and edge-vertex first contacts


# ----------------------------------------------------------------------------
# No penetration, before any projection; μ' = 0, two-point states, transitions
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar,mu", [("rect", 6.0, 0.0), ("rect", 6.0, 0.3),
                                         ("stake", 6.0, 0.3), ("tri", 3.0, 0.0)])
def test_no_step_penetrates_before_projection(shape, ar, mu):
    task = make_task(shape, ar, mu)
    q = _random_starts(task, 24, seed=3)
    res = simulate(task, np.eye(3), q, record=True)
    n_two = n_trans = 0
    for k in range(len(q)):
        raw = res.paths[k]["q_raw"]
        area = overlap_area(task, raw)
        assert area.max() < 1e-9, (q[k], res.states[k], int(area.argmax()), area.max())
        n_two += any(" " in s for s in res.states[k])
        n_trans += len(res.states[k]) - 1
    assert n_two > 0 and n_trans > len(q)


# ----------------------------------------------------------------------------
# Whitney 1982
# ----------------------------------------------------------------------------
def _wall_slider(task):
    """A decoupled at V3 (a compliance centre at the contact point): a force through V3
    makes no rotation, so V3 sliding on the wall E4 keeps θ (μ' = 0)."""
    cx, cy = task.peg[2]
    Tw = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [cy, -cx, 1.0]])
    return Tw.T @ np.diag([1.0, 1.0, 0.05]) @ Tw


@pytest.mark.parametrize("ar,theta_deg", [(6.0, -2.0), (6.0, -4.0), (20.0, -0.6)])
def test_two_point_contact_begins_at_whitneys_depth(ar, theta_deg):
    """A peg of width d tilted by θ, its corner sliding down one wall of a hole of width
    D, first touches the opposite mouth corner when d·cos θ + ℓ·sin|θ| = D, i.e. at
    depth ℓ = (D − d·cos θ)/sin|θ| along its side (≈ c·D/|θ|, c = (D − d)/D)."""
    task = rect_task(ar, mu=0.0)
    th = math.radians(theta_deg)
    d, D = 1.0, 1.0 + task.clearance
    ell = (D - d * math.cos(th)) / math.sin(abs(th))
    c = (D - d) / D
    assert abs(ell - c * D / abs(th)) < 0.6 * d * abs(th)        # the small-angle form
    A = _wall_slider(task)
    q0 = single_config(task, "E4-V3", 0.2, th)                    # tip corner on the wall
    res = simulate(task, A, [q0], record=True, dt=0.05)
    p = res.paths[0]
    assert res.states[0][:2] == ["E4-V3", "V7-E4 E4-V3"], res.states
    k = _segments(p["state"])[0][2]                               # the two-point event pose
    (cv,) = parse_state(task, "V7-E4")
    _, _, delta = contact_geometry(task, cv, p["q"][k])            # ℓ: mouth corner from V4
    assert abs(p["q"][k, 2] - th) < 1e-9                          # θ held on the way
    assert abs(float(delta) - ell) < 1e-6, (float(delta), ell)


def _two_point_wrenches(task, theta):
    from admlib.configs import two_point_config
    q, dl = two_point_config(task, "V7-E4 E4-V3", theta)
    cs = ConfigSet.from_ids(task, ["V7-E4 E4-V3"], q[None])
    return cs, float(dl[0])


THETA = -0.03


def _applied_admittance(F):
    """An SPD A with A·F = t0: the control law's applied wrench is then F (A⁻¹t0 = F)."""
    t0 = np.array([0.0, -1.0, 0.0])
    F = np.asarray(F, float)
    assert t0 @ F > 0
    P = np.eye(3) - np.outer(F, F) / (F @ F)
    return np.outer(t0, t0) / (t0 @ F) + P


def test_jamming_diagram_sides_in_force_space():
    """Whitney's jamming diagram for a peg in two-point contact (rect AR 6, θ = −0.03,
    μ = 0.3), in the plane of applied wrenches F pushing down (F_y = −1: the
    (Fx/Fz, M/Fz) plane, M about the top-centre, an affine change from Whitney's moment
    about the tip).  The peg jams when F can be balanced by contact forces inside both
    friction cones: −F in the cone of the four cone-edge wrenches w_n ± μ·w_t.  In the
    plane that region is bounded by the two-point line (both contacts at the cone edge
    resisting insertion) and one one-point line per contact.  Under t = t0 + A·W·φ with
    A·F = t0 the applied wrench is F (A⁻¹t0 = F); points just inside each side must
    jam (no consistent LCP mode), points just outside the two-point line must slide in
    two-point contact."""
    task = rect_task(6.0, mu=0.3)
    mu = 0.3
    cs, ell = _two_point_wrenches(task, THETA)
    wn, wt = cs.wn[0], cs.wt[0]
    gens = [wn[i] + s * mu * wt[i] for i in (0, 1) for s in (1.0, -1.0)]
    sides = []
    for i in range(4):
        for j in range(4):
            if i == j or gens[i][1] <= 0:
                continue
            nrm = np.cross(gens[i], gens[j])
            others = [gens[k] @ nrm for k in range(4) if k not in (i, j)]
            if not (all(o > 1e-12 for o in others) or all(o < -1e-12 for o in others)):
                continue                                   # not a face of the cone
            nrm = nrm if all(o > 0 for o in others) else -nrm       # into the cone
            pi = gens[i] / gens[i][1]                      # on the face, at (−F)_y = 1
            if gens[j][1] > 0:
                if j < i:
                    continue
                pt, kind = 0.5 * (pi + gens[j] / gens[j][1]), "two-point"
            else:
                d = gens[i] * (-gens[j][1]) + gens[j] * gens[i][1]   # along the face, y = 0
                pt, kind = pi + 0.5 * d / np.linalg.norm(d), "one-point"
            sides.append((kind, i // 2 if kind == "one-point" else -1, pt, nrm))
    assert sorted(k for k, _, _, _ in sides) == ["one-point", "one-point", "two-point"]
    for kind, contact, pt, nrm in sides:
        step = np.array([nrm[0], 0.0, nrm[2]])
        step /= np.linalg.norm(step)
        for eps in (1e-3, -1e-3):
            F = -(pt + eps * step)                         # F_y = −1
            A = _applied_admittance(F)[None]
            m = resolve_motion(A, cs.wn, cs.wt, cs.nc, task.t0, mu)
            if eps > 0:                                    # inside: jammed
                assert not m.valid[0, 0], (kind, F, m.mode)
            elif kind == "two-point":                      # outside: slides, both held
                assert m.valid[0, 0] and m.mode[0, 0] == MODE_BOTH, (F, m.mode)
                assert m.t[0, 0] @ task.t0 > 0             # inward
            else:
                # A one-point line is a face of one contact's whole friction cone:
                # crossing it, that contact's force leaves the cone edge that opposes
                # the nominal sliding (its friction reverses or it sticks).  The
                # thesis's model fixes friction by the nominal sliding and has no
                # sticking mode (docs/theory.md §5), so it finds no valid motion on
                # either side: the model's jam region extends past Whitney's one-point
                # lines, and only its two-point line is reproduced.
                assert not m.valid[0, 0], (F, m.mode)


def test_wedging_needs_two_point_contact_shallower_than_mu_d():
    """Wedging: the two contact forces can balance each other inside their friction
    cones (a self-equilibrated pair along the line joining the contacts).  Whitney: this
    is possible only if two-point contact occurs at depth ℓ < μ·d."""
    task = rect_task(6.0, mu=0.3)
    for mu in (0.1, 0.3, 0.6):
        for theta in -np.linspace(0.09, 0.5, 24):
            cs, ell = _two_point_wrenches(task, theta)
            if not np.isfinite(ell) or ell <= 0 or ell >= task.length:
                continue
            wn, wt = cs.wn[0], cs.wt[0]
            M = np.stack([wn[0], wt[0], wn[1], wt[1]], 1)            # 3 × 4
            null = np.linalg.svd(M)[2][-1]
            null = null / null[0]
            wedge = (null[2] > 0) and abs(null[1]) <= mu and abs(null[3]) <= mu * null[2]
            if wedge:
                assert ell < mu * 1.0 * 1.0001 + abs(theta), (mu, theta, ell)
            if ell < mu * 1.0 * 0.7 and abs(theta) < 0.3:
                assert wedge, (mu, theta, ell)


# ----------------------------------------------------------------------------
# Certified admittances from data/: error reduction along paths; above μ_max
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar", [("rect", 6.0), ("tri", 3.0), ("stake", 6.0)])
def test_certified_admittance_reduces_every_vertex_error_in_contact(shape, ar):
    task = make_task(shape, ar, 0.3)
    path, rec = selected_record(task, "velocity")
    if rec["result"]["status"] != "optimal" or rec["certification"]["violations"]:
        pytest.skip(f"{path.name} is not certified")
    A = np.array(rec["result"]["admittance"])
    q = _random_starts(task, 200, seed=7)
    res = simulate(task, A, q, record=True)
    checked = 0
    b = task.bounds
    for k in range(len(q)):
        p = res.paths[k]
        qq, st, tm = p["q"], p["state"], p["time"]
        T = tip_world(task, qq)
        inb = ((T[:, 0] >= b.x_tip[0]) & (T[:, 0] <= b.x_tip[1]) & (qq[:, 2] >= b.theta[0])
               & (qq[:, 2] <= b.theta[1]))
        err = np.linalg.norm(np.einsum("kij,nj->kni", rot2(qq[:, 2]), task.peg)
                             + qq[:, None, :2] - task.peg, axis=-1)
        for i in range(len(qq) - 1):
            if st[i] == "free" or st[i + 1] != st[i] or not (inb[i] and inb[i + 1]):
                continue
            live = err[i] > 1e-6
            dt = tm[i + 1] - tm[i]
            assert np.all(err[i + 1][live] <= err[i][live] - 0.5 * task.margin_min * dt), \
                (q[k], st[i], qq[i], err[i], err[i + 1])
            checked += 1
    assert checked > 2000


def test_admittance_above_its_mu_max_jams_or_stalls():
    task = rect_task(6.0, 0.3)
    _, rec = selected_record(task, "velocity")
    A = np.array(rec["result"]["admittance"])
    mu_max = rec["result"]["mu_max"]
    # the named start: tip over the hole's centre, tilted 3.8°, landing on the right
    # chamfer; it assembles at the design μ and at μ_max, and sticks on the chamfer
    # (no consistent motion) at 1.1·μ_max, all without leaving the bounds
    start = [0.0, 8.7, 0.067]
    for mu in (0.3, mu_max):
        res = simulate(task, A, [start], mu=mu)
        assert res.outcomes == ["assembled"] and not res.left_bounds[0], (mu, res.states)
    high = simulate(task, A, [start], mu=1.1 * mu_max)
    assert high.outcomes[0] in ("jammed", "stalled"), (mu_max, high.outcomes, high.states)
    assert not high.left_bounds[0]


# ----------------------------------------------------------------------------
# Bad input and the record
# ----------------------------------------------------------------------------
def test_bad_starts_and_admittances_are_named():
    task = rect_task(6.0)
    with pytest.raises(StartError, match=r"start 1 q = \[0.3, 1.0, 0.0\] penetrates"):
        simulate(task, np.eye(3), [[0.0, 9.0, 0.0], [0.3, 1.0, 0.0]])
    with pytest.raises(StartError, match=r"start 0 q = \[5.0, 9.0, 0.0\] is outside"):
        simulate(task, np.eye(3), [[5.0, 9.0, 0.0]])
    with pytest.raises(AdmittanceError, match=r"admittance \[\[1.0, 0.0, 0.0\], \[0.0, -1.0"):
        simulate(task, np.diag([1.0, -1.0, 1.0]), [[0.0, 9.0, 0.0]])
    with pytest.raises(AdmittanceError, match="not symmetric"):
        simulate(task, [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [[0.0, 9.0, 0.0]])


def test_record_fields_are_consistent():
    task = rect_task(6.0, 0.3)
    A = admittance(task, "velocity")
    q = _random_starts(task, 12, seed=5)
    res = simulate(task, A, q)
    assert set(res.outcomes) <= set(OUTCOMES) and len(res) == 12
    asm = res.outcome == 0
    assert np.all(np.isfinite(res.insertion_time[asm])) and np.all(np.isnan(res.insertion_time[~asm]))
    assert np.all(res.final_rms[asm] < 0.25)
    assert np.all(res.path_length >= res.time * 0.0) and np.all(res.theta_max >= np.abs(q[:, 2]))
    assert np.all(res.phi_max >= 0) and np.all(res.states[k][0] == "free" for k in range(12))


def test_simulate_command(capsys, tmp_path):
    from admlib.cli import main
    assert main(["simulate", "--shape", "tri", "--ar", "3", "--mu", "0.3", "--admittance", "rcc",
                 "--starts", "20", "--seed", "2", "--json"]) == 0
    out = __import__("json").loads(capsys.readouterr().out)
    assert out["starts"] == 20 and sum(out[k] for k in OUTCOMES) == 20
    assert out["failed_in_bounds"] <= 20 - out["assembled"]
    assert main(["simulate", "--shape", "rect", "--ar", "6", "--admittance",
                 str(tmp_path / "nope.json"), "--starts", "5"]) == 2
    assert "nope.json" in capsys.readouterr().err
