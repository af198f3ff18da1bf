"""The quasi-static insertion simulator (issue 10; docs/theory.md §1, §3–§7).

A batch of starts advances together under the control law t = t0 + A·W·φ:

- **Free flight** (no held contact): the peg moves by the exact planar exponential of
  t0.  First contact is located by root-finding on the gaps of every vertex-edge and
  edge-vertex pair along that exact path, so no step ends in penetration.
- **In contact**: the contact-maintaining motion of :func:`admlib.motion.resolve_motion`
  (one contact, or the four LCP modes of two) at the friction μ' of the run.  The pose
  is advanced by a fourth-order commutator-free Lie-group method (products of exact
  planar exponentials of the stage twists), then put back on the held contacts by a
  translation along their normals (the drift removed is O(dt⁵) per step).
- **Events**, each located by root-finding on a scalar along the step: a new pair
  touching (a new contact or a two-point state), a held contact's φ reaching 0 or
  becoming unbounded, its sliding stopping (sticking) or its nominal sliding direction
  reversing, its contact point reaching an end of its edge, the peg entering the
  assembled region, and leaving the region it can come back from.
- At an event the next held set is chosen among the pairs then touching: the smallest
  set whose motion is valid, loads every held contact, keeps each on its edge and
  makes no other touching pair penetrate over a trial motion of 1e-6.  No such set:
  ``jammed``.

Outcomes: ``assembled`` (y ≤ y_s, docs/theory.md §3), ``jammed`` (no valid motion, a zero
motion, or events without progress), ``stalled`` (√e fell by less than
``stall_drop`` over ``stall_window`` time units), ``out_of_bounds`` (|θ| beyond
``oob_theta`` = 45°: tilted past the chamfer's own angle, the peg meets the chamfer
face-on and t0, along its axis, no longer aims into the hole; or the tip beyond the
chamfer's outer edge, ``oob_x`` = b: there the tip lands on the flat top, which does
not steer it back; paths that merely leave the certified bounds carry on, and are
counted by ``left_bounds``), ``step_limit``.

A vertex can pass a corner of the other part within one step and be out again at its
end; the gap of every pair, whose line it must then have crossed inside the edge, is
therefore an event function too (with the clearance, continuous, of every vertex from
the other part).  Penetrations below 1e-9 count as touching (docs/theory.md §4).

>>> import numpy as np
>>> from admlib.geometry import tri_task
>>> from admlib.simulate.admittances import rcc_admittance
>>> task = tri_task(3, 0.3)
>>> r = simulate(task, rcc_admittance(task), [[1.2, 12.0, 0.02]])
>>> r.outcomes, r.states[0]
(['assembled'], ['free', 'E6-V3', 'E5-V3', 'V4-E2 E5-V3'])
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Task, bound_violation, penetration_depth, tip_world
from ..metric import ideal_twist, rms_misalignment, velocity_metric
from ..motion import MODE_BOTH, MODE_ONE, contact_wrenches, resolve_motion
from ..screws import AdmittanceError, check_admittance
from ..tolerances import TIE
from .pairs import Pairs, expo, state_id, task_pairs

__all__ = ["OUTCOMES", "Settings", "Rollouts", "simulate", "check_starts", "StartError"]

OUTCOMES = ("assembled", "jammed", "stalled", "out_of_bounds", "step_limit")
ASSEMBLED, JAMMED, STALLED, OUT_OF_BOUNDS, STEP_LIMIT = range(5)
_RUN = -1
TOUCH = 1e-9        # a pair touches when |g| ≤ TOUCH with its foot on the edge
_TRIG = 1e-11       # an event function has crossed when it falls this far below its level
_EPS = 1e-6         # trial motion at an event
_NS = 5             # event columns per held slot: δ, L − δ, φ, slide, nominal slide


class StartError(ValueError):
    """A start outside the misalignment bounds, assembled, or penetrating the fixed part."""


@dataclass(frozen=True)
class Settings:
    """Integration and stopping settings (time in nominal-speed units)."""

    dt: float = 0.05
    free_step: float = 1.0
    max_steps: int = 20000
    stall_window: float = 2.0
    stall_drop: float = 1e-4
    oob_theta: float = math.pi / 4      # past the 45° chamfer the drive no longer aims in
    oob_x: float | None = None          # None: the task's chamfer half-width b
    project: bool = True
    record: bool = False


@dataclass
class Rollouts:
    """Per-path results of :func:`simulate` (arrays over the N starts).

    ``outcome`` (N,) indices into :data:`OUTCOMES`; ``states``: the states visited, in
    order ('free' between contacts); ``time``: simulated time at the stop;
    ``insertion_time``: that time for assembled paths, else NaN; ``path_length``: arc
    length of the tip T; ``phi_max`` (N,) and ``phi_pairs`` (N, P): the largest φ met
    (per pair, ``pair_ids``); ``vm_worst``: the largest Vm(t, t_i) in contact (NaN if
    never in contact); ``theta_max``, ``xtip_max``: largest |θ| and |x_T|;
    ``left_bounds``: the path left the certified misalignment bounds; ``first_contact``:
    the time of the first contact (NaN if none; 0 for a start on a contact);
    ``contact_time``: the time spent holding a contact; ``final_rms``: √e at the stop; ``q_final``; ``steps``; ``events``; ``ambiguous``: events where more than
    one smallest held set was consistent; ``paths``: per path a dict of arrays ``time``,
    ``q`` (after projection), ``q_raw`` (before it) and ``state`` when recorded.
    """

    starts: np.ndarray
    outcome: np.ndarray
    states: list
    time: np.ndarray
    path_length: np.ndarray
    phi_max: np.ndarray
    phi_pairs: np.ndarray
    pair_ids: tuple
    vm_worst: np.ndarray
    theta_max: np.ndarray
    xtip_max: np.ndarray
    left_bounds: np.ndarray
    first_contact: np.ndarray
    contact_time: np.ndarray
    final_rms: np.ndarray
    q_final: np.ndarray
    steps: np.ndarray
    events: np.ndarray
    ambiguous: np.ndarray
    reason: list
    paths: list | None = None
    wall_s: float = 0.0

    @property
    def outcomes(self) -> list[str]:
        return [OUTCOMES[k] for k in self.outcome]

    @property
    def insertion_time(self) -> np.ndarray:
        return np.where(self.outcome == ASSEMBLED, self.time, np.nan)

    @property
    def time_from_contact(self) -> np.ndarray:
        """Insertion time less the free fall to the first contact (NaN unless assembled
        after touching: a path that falls in without contact has no contact phase)."""
        return self.insertion_time - self.first_contact

    def __len__(self):
        return len(self.outcome)

    def counts(self) -> dict:
        return {name: int(np.sum(self.outcome == k)) for k, name in enumerate(OUTCOMES)}

    def phi_by_contact(self, k: int) -> dict:
        """{pair ID: largest φ} of path k over the pairs it held."""
        row = self.phi_pairs[k]
        return {self.pair_ids[j]: float(row[j]) for j in np.nonzero(row > 0)[0]}


def check_starts(task: Task, starts) -> np.ndarray:
    """Starts as an (N, 3) array, or :class:`StartError` naming the first bad one: each
    must be finite, inside the misalignment bounds, not assembled (docs/theory.md §3) and
    not penetrating the fixed part (depth ≤ 1e-9, docs/theory.md §4).

    >>> from admlib.geometry import rect_task
    >>> check_starts(rect_task(6), [[0.0, 8.0, 0.0], [0.3, 1.0, 0.0]])
    Traceback (most recent call last):
    ...
    admlib.simulate.core.StartError: start 1 q = [0.3, 1.0, 0.0] penetrates the fixed part (depth 0.25)
    """
    q = np.array(starts, dtype=float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != 3 or len(q) == 0:
        raise StartError(f"starts must be an (N, 3) array of (x, y, θ), got shape {q.shape}")
    bad = ~np.isfinite(q).all(1)
    if bad.any():
        k = int(np.argmax(bad))
        raise StartError(f"start {k} q = {q[k].tolist()} is not finite")
    bv = bound_violation(task, q)
    if np.any(bv > 0):
        k = int(np.argmax(bv > 0))
        what = ("is assembled (y ≤ y_s)" if q[k, 1] <= task.y_assembled
                else f"is outside the misalignment bounds (by {bv[k]:.3g})")
        raise StartError(f"start {k} q = {q[k].tolist()} {what}")
    dep = penetration_depth(task, q)
    if np.any(dep > 1e-9):
        k = int(np.argmax(dep > 1e-9))
        raise StartError(f"start {k} q = {q[k].tolist()} penetrates the fixed part "
                         f"(depth {dep[k]:.3g})")
    return q


@dataclass(eq=False)
class _Sim:
    task: Task
    A: np.ndarray
    mu: float
    st: Settings
    pr: Pairs = field(init=False)

    def __post_init__(self):
        self.pr = task_pairs(self.task)
        self.t0 = self.task.t0
        self.P = len(self.pr.ids)
        self.NC = self.pr.n_clear
        self.B = self.NC + self.P             # first held-slot column
        self.E = self.B + 2 * _NS + 4
        # crossing thresholds: penetrations below TOUCH still count as touching
        self.trig = np.full(self.E, _TRIG)
        self.trig[:self.B] = TOUCH
        self.oob_x = self.task.chamfer_half_width if self.st.oob_x is None else self.st.oob_x
        self.tip = np.array(self.task.tip)

    # -- the mechanics --------------------------------------------------------
    def motion(self, q, held, nc, full=False):
        """Twist (K, 3), φ (K, 2) and ok (valid, every held contact loaded) by
        :func:`admlib.motion.resolve_motion`; with ``full`` also the contact wrenches
        (K, 2, 3) of the held slots."""
        K = len(q)
        t = np.broadcast_to(self.t0, (K, 3)).copy()
        phi = np.zeros((K, 2))
        ok = np.ones(K, bool)
        wn = np.zeros((K, 2, 3))
        wt = np.zeros((K, 2, 3))
        c = np.nonzero(nc > 0)[0]
        if len(c):
            h = np.maximum(held[c], 0)
            pts, nrm = [], []
            for k in (0, 1):
                p, n = self.pr.contact_frames(q[c], h[:, k])
                pts.append(p); nrm.append(n)
            wn[c], wt[c] = contact_wrenches(np.stack(pts, 1), np.stack(nrm, 1))
            n = nc[c]
            for sel, want in ((n == 1, MODE_ONE), (n == 2, MODE_BOTH)):
                if not sel.any():
                    continue
                cs = c[sel]
                # single contacts through the one-contact path of resolve_motion
                m = resolve_motion(self.A[None], wn[cs] if want == MODE_BOTH else wn[cs, 0],
                                   wt[cs] if want == MODE_BOTH else wt[cs, 0], n[sel],
                                   self.t0, self.mu)
                t[cs] = m.t[0]
                phi[cs] = m.phi[0]
                ok[cs] = m.valid[0] & (m.mode[0] == want)
        if full:
            return t, phi, ok, wn, wt
        return t, phi, ok

    def held_solution(self, wn, wt, nc, sref):
        """The every-contact-held solution continued through its sign changes, with the
        friction signs −sref fixed: φ (K, 2) (unbounded → ±large) and the sliding
        speeds sref·(w_t·t) (K, 2), continuous event functions for unloading and
        sticking."""
        W = wn - (self.mu * sref)[..., None] * wt
        AW = W @ self.A.T                                     # (K, 2, 3)
        M = np.einsum("kia,kja->kij", wn, AW)                 # w_n,i·A·W_j
        n0 = wn @ self.t0
        one = nc == 1
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            p1 = np.where(one, -n0[:, 0] / M[:, 0, 0], 0.0)
            det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
            q1 = (-n0[:, 0] * M[:, 1, 1] + n0[:, 1] * M[:, 0, 1]) / det
            q2 = (-n0[:, 1] * M[:, 0, 0] + n0[:, 0] * M[:, 1, 0]) / det
        phi = np.stack([np.where(one, p1, q1), np.where(one, 0.0, q2)], -1)
        phi = np.nan_to_num(phi, nan=-1e300, posinf=1e300, neginf=-1e300)
        phi = np.clip(phi, -1e150, 1e150)
        t = self.t0 + np.einsum("kj,kja->ka", phi, AW)
        return phi, sref * np.einsum("kja,ka->kj", wt, t)

    def probe(self, q, held, nc, sref=None):
        """Motion and the event columns at q under the held set (see module doc)."""
        t, phi, ok, wn, wt = self.motion(q, held, nc, full=True)
        K, NC, P = len(q), self.NC, self.B
        ev = np.ones((K, self.E))
        g, lam = self.pr.gaps(q)
        L = self.pr.length
        gf = self.pr.clearances(q)
        r = np.arange(K)
        for k in (0, 1):
            hk = held[:, k]
            on = hk >= 0
            gf[r[on], self.pr.clear_column(hk[on])] = 1.0
            g[r[on], hk[on]] = 1.0
        ev[:, :NC] = gf
        ev[:, NC:P] = g
        d0 = wt @ self.t0
        if sref is None:
            sref = np.where(np.abs(d0) > TIE, np.sign(d0), 0.0)
        phc, slide = self.held_solution(wn, wt, nc, sref)
        for k in (0, 1):
            hk = held[:, k]
            on = hk >= 0
            b = P + _NS * k
            dl = lam[r, np.maximum(hk, 0)]
            ev[:, b] = np.where(on, dl, 1.0)
            ev[:, b + 1] = np.where(on, L[np.maximum(hk, 0)] - dl, 1.0)
            ev[:, b + 2] = np.where(on, phc[:, k] / (1 + phc[:, k] ** 2), 1.0)
            fr = on & (self.mu > 0) & (sref[:, k] != 0)
            ev[:, b + 3] = np.where(fr, slide[:, k], 1.0)
            ev[:, b + 4] = np.where(fr, sref[:, k] * d0[:, k], 1.0)
        T = tip_world(self.task, q)
        ev[:, P + 2 * _NS] = q[:, 1] - self.task.y_assembled
        ev[:, P + 2 * _NS + 1] = self.st.oob_theta - np.abs(q[:, 2])
        ev[:, P + 2 * _NS + 2] = self.oob_x - np.abs(T[:, 0])
        ev[:, P + 2 * _NS + 3] = np.where(ok, 1.0, -1.0)
        return dict(t=t, phi=phi, ok=ok, ev=ev, sref=sref, lam=lam)

    def project(self, q, held, nc):
        """Translate poses so their held pairs' gaps are zero again."""
        c1 = np.nonzero(nc == 1)[0]
        if len(c1):
            g, _ = self.pr.gap_rows(q[c1], held[c1, 0])
            q[c1, :2] -= g[:, None] * self.pr.gap_gradient(q[c1], held[c1, 0])
        c2 = np.nonzero(nc == 2)[0]
        if len(c2):
            qq = q[c2]
            g1, _ = self.pr.gap_rows(qq, held[c2, 0])
            g2, _ = self.pr.gap_rows(qq, held[c2, 1])
            n1 = self.pr.gap_gradient(qq, held[c2, 0])
            n2 = self.pr.gap_gradient(qq, held[c2, 1])
            det = n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0]
            okd = np.abs(det) > 1e-9
            ds = np.where(okd, det, 1.0)
            dx = (-g1 * n2[:, 1] + g2 * n1[:, 1]) / ds
            dy = (-n1[:, 0] * g2 + n2[:, 0] * g1) / ds
            q[c2, 0] += np.where(okd, dx, 0.0)
            q[c2, 1] += np.where(okd, dy, 0.0)
        return q

    def advance(self, q0, held, nc, s, F1):
        """Poses after time s (K,) from q0 with stage twists (K, 4, 3): exact for free
        rows, CF4 (Celledoni, Marthinsen & Owren 2003) for contact rows."""
        S = s[:, None]
        F = np.repeat(F1[:, None], 4, 1)
        q1 = expo(q0, S * F1)
        c = np.nonzero(nc > 0)[0]
        if len(c):
            qc, hc, nn, Sc = q0[c], held[c], nc[c], S[c]
            f1 = F1[c]
            Q2 = expo(qc, 0.5 * Sc * f1)
            f2 = self.motion(Q2, hc, nn)[0]
            f3 = self.motion(expo(qc, 0.5 * Sc * f2), hc, nn)[0]
            f4 = self.motion(expo(Q2, Sc * (f3 - 0.5 * f1)), hc, nn)[0]
            half = expo(qc, Sc * (3 * f1 + 2 * f2 + 2 * f3 - f4) / 12)
            q1[c] = expo(half, Sc * (-f1 + 2 * f2 + 2 * f3 + 3 * f4) / 12)
            F[c] = np.stack([f1, f2, f3, f4], 1)
        raw = q1.copy()
        if self.st.project and len(c):
            q1 = self.project(q1, held, nc)
        return raw, q1, F

    def tip_speed(self, F):
        v = F[..., :2] + F[..., 2:3] * np.array([-self.tip[1], self.tip[0]])
        sp = np.hypot(v[..., 0], v[..., 1])
        return (sp[:, 0] + 2 * sp[:, 1] + 2 * sp[:, 2] + sp[:, 3]) / 6.0

    # -- events -----------------------------------------------------------------
    def locate(self, q0, held, nc, F1, sref, ev0, h, trig, ev_h):
        """Root of G(s) = min over the triggered columns of ev(s) − level on (0, h]
        (Illinois regula falsi with bisection every fourth step).  Returns the last
        point before the crossing: s, raw pose, pose, stage twists, probe there, and the
        crossing column."""
        lvl = np.minimum(ev0, 0.0)
        trig = trig.copy()
        other = trig[:, :-1].any(1)
        trig[other, -1] = False          # the validity flag only where nothing else crossed
        big = np.where(trig, 0.0, np.inf)

        def G(ev, idx=slice(None)):
            return np.min(ev - lvl[idx] + big[idx], 1)

        K = len(q0)
        lo, hi = np.zeros(K), h.copy()
        Flo = G(ev0)
        Fhi = G(ev_h)
        col = np.argmin(ev_h - lvl + big, 1)
        side = np.zeros(K, int)
        best = dict(s=lo.copy(), raw=q0.copy(), q=q0.copy(), F=np.repeat(F1[:, None], 4, 1))
        live = np.ones(K, bool)
        for it in range(100):
            # a column starting at its level may rise and dip again later in the step:
            # from G(0) = 0 bisect instead of stopping at s = 0
            live &= ~((hi - lo <= 1e-13 * (1 + h)) | ((Flo <= 1e-12) & (lo > 0)))
            if not live.any():
                break
            i = np.nonzero(live)[0]
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (lo[i] * Fhi[i] - hi[i] * Flo[i]) / (Fhi[i] - Flo[i])
            bis = (it % 8 == 7) | (Flo[i] <= 1e-12) | ~np.isfinite(s) | (s <= lo[i]) | (s >= hi[i])
            s = np.where(bis, 0.5 * (lo[i] + hi[i]), s)
            raw, q, F = self.advance(q0[i], held[i], nc[i], s, F1[i])
            p = self.probe(q, held[i], nc[i], sref[i])
            f = G(p["ev"], i)
            up = f >= 0
            a, b = i[up], i[~up]
            lo[a], Flo[a] = s[up], f[up]
            hi[b], Fhi[b] = s[~up], f[~up]
            col[b] = np.argmin(p["ev"][~up] - lvl[b] + big[b], 1)
            Fhi[a[side[a] == 1]] *= 0.5           # Illinois: the stale end's value halves
            Flo[b[side[b] == -1]] *= 0.5
            side[a], side[b] = 1, -1
            best["s"][a], best["raw"][a], best["q"][a], best["F"][a] = s[up], raw[up], q[up], F[up]
        pb = self.probe(best["q"], held, nc, sref)
        return best["s"], best["raw"], best["q"], best["F"], pb, col

    def resolve(self, q, held):
        """The next held set at poses q (see module doc): (held (K, 2), ok, ambiguous)."""
        K = len(q)
        g, lam = self.pr.gaps(q)
        L = self.pr.length
        touch = (np.abs(g) <= TOUCH) & (lam >= -TOUCH) & (lam <= L + TOUCH)
        r = np.arange(K)
        for k in (0, 1):
            on = held[:, k] >= 0
            touch[r[on], held[on, k]] = True
        rows, cand = [], []
        Ts = []
        for k in range(K):
            T = np.nonzero(touch[k])[0]
            T = T[np.argsort(np.abs(g[k, T]), kind="stable")][:6]
            Ts.append(T)
            cs = [(-1, -1)] + [(a, -1) for a in T] + [
                (min(a, b), max(a, b)) for x, a in enumerate(T) for b in T[x + 1:]]
            rows += [k] * len(cs)
            cand += cs
        rows = np.array(rows)
        cand = np.array(cand, int).reshape(-1, 2)
        ncd = (cand >= 0).sum(1)
        qc = q[rows]
        t, _, ok = self.motion(qc, cand, ncd)
        qe = expo(qc, _EPS * t)
        _, le = self.pr.gaps(qe)
        isheld = np.zeros((len(rows), self.P), bool)
        cr = np.arange(len(rows))
        for k in (0, 1):
            on = cand[:, k] >= 0
            isheld[cr[on], cand[on, k]] = True
        pen = penetration_depth(self.task, qe) > 1e-4 * _EPS
        # and no touching feature entering at a first-order rate (Richardson: the
        # second-order drift of sliding contacts cancels)
        e = 10 * _EPS
        c0 = self.pr.clearances(qc)
        c1 = self.pr.clearances(expo(qc, e * t))
        c2 = self.pr.clearances(expo(qc, 2 * e * t))
        for k in (0, 1):
            on = cand[:, k] >= 0
            col = self.pr.clear_column(cand[on, k])
            c0[cr[on], col] = c1[cr[on], col] = c2[cr[on], col] = 1.0
        rate = (4 * c1 - c2 - 3 * c0) / (2 * e)
        # a growing penetration (c2 ≈ 2·c1 < 0 at first order, ≈ 4·c1 at second, as where
        # edges come flush), not the rounding of a point that stays on an edge (c2 ≈ c1)
        grow = (np.abs(c0) <= TOUCH) & (c1 < -1e-14) & (c2 < 1.5 * c1)
        pen |= (grow & ((rate < -1e-9) | (c2 < 3 * c1))).any(1)
        off = (isheld & ((le < -1e-4 * _EPS) | (le > L + 1e-4 * _EPS))).any(1)
        good = ok & ~pen & ~off
        new = np.full((K, 2), -1)
        found = np.zeros(K, bool)
        amb = np.zeros(K, bool)
        for k in range(K):
            j = np.nonzero((rows == k) & good)[0]
            if len(j):
                m = ncd[j] == ncd[j[0]]
                new[k] = cand[j[0]]
                found[k] = True
                amb[k] = m.sum() > 1
        return new, found, amb


def simulate(task: Task, A, starts, *, mu: float | None = None,
             settings: Settings | None = None, **kw) -> Rollouts:
    """Simulate insertions from every start under admittance A at friction μ'
    (default: the task's design friction).  ``kw`` overrides :class:`Settings` fields.

    Raises :class:`StartError` for a bad start and
    :class:`admlib.screws.AdmittanceError` for an A that is not symmetric positive
    definite (both naming the value)."""
    import time as _time
    wall = _time.perf_counter()
    st = settings or Settings()
    if kw:
        st = Settings(**{**st.__dict__, **kw})
    try:
        A = check_admittance(np.array(A, float))
    except AdmittanceError as e:
        raise AdmittanceError(f"admittance {np.array(A).tolist()!r}: {e}") from None
    if A.shape != (3, 3):
        raise AdmittanceError(f"admittance must be one 3×3 matrix, got shape {A.shape}")
    mu = task.mu if mu is None else float(mu)
    if not (math.isfinite(mu) and mu >= 0):
        raise ValueError(f"friction mu must be a finite number ≥ 0, got {mu!r}")
    q = check_starts(task, starts)
    sim = _Sim(task, A, mu, st)
    N, P = len(q), sim.P
    held = np.full((N, 2), -1)
    nc = np.zeros(N, int)
    outcome = np.full(N, _RUN)
    reason = [""] * N
    time = np.zeros(N)
    first = np.full(N, np.nan)
    tcon = np.zeros(N)
    plen = np.zeros(N)
    phip = np.zeros((N, P))
    vmw = np.full(N, np.nan)
    thmax = np.abs(q[:, 2])
    T = tip_world(task, q)
    xtmax = np.abs(T[:, 0])
    b = task.bounds
    ytip0 = task.tip[1]

    def out_of_cert(qq):
        TT = tip_world(task, qq)
        dy = TT[:, 1] - ytip0
        return ((TT[:, 0] < b.x_tip[0]) | (TT[:, 0] > b.x_tip[1]) | (dy > b.y_tip[1])
                | (qq[:, 2] < b.theta[0]) | (qq[:, 2] > b.theta[1]))

    left = out_of_cert(q)
    steps = np.zeros(N, int)
    nev = np.zeros(N, int)
    namb = np.zeros(N, int)
    zeros = np.zeros(N, int)
    rms = rms_misalignment(task, q)
    win_t, win_e = np.zeros(N), rms.copy()
    states = [[] for _ in range(N)]
    paths = [dict(time=[0.0], q=[q[k].copy()], q_raw=[q[k].copy()], state=[]) for k in range(N)] \
        if st.record else None

    def set_held(rows, new, found):
        for j, k in enumerate(rows):
            if not found[j]:
                outcome[k] = JAMMED
                reason[k] = "no consistent motion"
                continue
            held[k] = new[j]
            nc[k] = int((new[j] >= 0).sum())
            if nc[k] and np.isnan(first[k]):
                first[k] = time[k]
            sid = state_id(sim.pr, new[j])
            if not states[k] or states[k][-1] != sid:
                states[k].append(sid)

    # starts: the held set from the pairs touching there
    new, found, amb = sim.resolve(q, held)
    set_held(np.arange(N), new, found)
    namb += amb
    pb = sim.probe(q, held, nc)
    tw, ev0, sref = pb["t"], pb["ev"], pb["sref"]
    lam0 = pb["lam"].copy()
    if st.record:
        for k in range(N):
            paths[k]["state"].append(states[k][-1] if states[k] else "")

    def stats(rows, qq, p, raw=None, dur=None, F=None):
        if dur is not None:
            time[rows] += dur
            tcon[rows] += np.where(nc[rows] > 0, dur, 0.0)
            plen[rows] += dur * sim.tip_speed(F)
        thmax[rows] = np.maximum(thmax[rows], np.abs(qq[:, 2]))
        xtmax[rows] = np.maximum(xtmax[rows], np.abs(tip_world(task, qq)[:, 0]))
        left[rows] |= out_of_cert(qq)
        for k in (0, 1):
            hk = held[rows, k]
            on = hk >= 0
            if on.any():
                rr = rows[on]
                phip[rr, hk[on]] = np.maximum(phip[rr, hk[on]], np.where(p["ok"][on], p["phi"][on, k], 0))
        c = nc[rows] > 0
        if c.any():
            rc = rows[c]
            vm = velocity_metric(p["t"][c], ideal_twist(task, qq[c]), task.peg)
            vmw[rc] = np.fmax(vmw[rc], vm)
        if st.record:
            for j, k in enumerate(rows):
                paths[k]["time"].append(time[k])
                paths[k]["q"].append(qq[j].copy())
                paths[k]["q_raw"].append((qq if raw is None else raw)[j].copy())
                paths[k]["state"].append(states[k][-1])

    # Rows whose step crossed an event wait (their clocks are their own) until enough
    # have gathered, so that one vectorised root-finding serves many of them.
    pend = np.zeros(N, bool)
    ph, ptrig, pev = np.zeros(N), np.zeros((N, sim.E), bool), np.zeros((N, sim.E))
    active = outcome == _RUN
    it = 0
    while active.any():
        it += 1
        rows = np.nonzero(active & ~pend)[0]
        if len(rows):
            h = np.where(nc[rows] > 0, st.dt, st.free_step)
            raw, q1, F = sim.advance(q[rows], held[rows], nc[rows], h, tw[rows])
            p1 = sim.probe(q1, held[rows], nc[rows], sref[rows])
            e0 = ev0[rows]
            trig = (p1["ev"] - np.minimum(e0, 0) < -sim.trig) & (e0 >= -sim.trig)
            # a pair's gap counts only if its line is crossed within the edge (so that a
            # vertex passing a corner within one step is caught even if it is out again)
            pc = slice(sim.NC, sim.B)
            g0, g1 = e0[:, pc], p1["ev"][:, pc]
            with np.errstate(divide="ignore", invalid="ignore"):
                w = np.clip(g0 / (g0 - g1), 0.0, 1.0)
            lam_x = lam0[rows] + (p1["lam"] - lam0[rows]) * w
            # strictly inside: at an edge end the clearance columns decide
            trig[:, pc] &= (lam_x > 1e-9) & (lam_x < sim.pr.length - 1e-9)
            ev_rows = trig.any(1)
            a = ~ev_rows                                  # steps without events
            if a.any():
                ra = rows[a]
                q[ra] = q1[a]
                steps[ra] += 1
                stats(ra, q1[a], {k: v[a] for k, v in p1.items()}, raw[a], h[a], F[a])
                tw[ra], ev0[ra], sref[ra] = p1["t"][a], p1["ev"][a], p1["sref"][a]
                lam0[ra] = p1["lam"][a]
                zeros[ra] = 0
            re = rows[ev_rows]
            pend[re] = True
            ph[re], ptrig[re], pev[re] = h[ev_rows], trig[ev_rows], p1["ev"][ev_rows]
        n_act = int(active.sum())
        if pend.any() and (pend.sum() >= max(1, n_act // 8) or pend.sum() == n_act or it % 8 == 0):
            re = np.nonzero(pend)[0]
            pend[re] = False
            s, rw, qs, Fs, pe, col = sim.locate(q[re], held[re], nc[re], tw[re], sref[re],
                                                ev0[re], ph[re], ptrig[re], pev[re])
            q[re] = qs
            steps[re] += 1
            nev[re] += 1
            stats(re, qs, pe, rw, s, Fs)
            zeros[re] = np.where(s <= 1e-12, zeros[re] + 1, 0)
            asm = col == sim.B + 2 * _NS
            oob = (col == sim.B + 2 * _NS + 1) | (col == sim.B + 2 * _NS + 2)
            outcome[re[asm]] = ASSEMBLED
            outcome[re[oob]] = OUT_OF_BOUNDS
            rest = ~(asm | oob)
            if rest.any():
                rr = re[rest]
                new, found, amb = sim.resolve(q[rr], held[rr])
                namb[rr] += amb
                set_held(rr, new, found)
                p2 = sim.probe(q[rr], held[rr], nc[rr])
                tw[rr], ev0[rr], sref[rr] = p2["t"], p2["ev"], p2["sref"]
                lam0[rr] = p2["lam"]
                stuck = (np.linalg.norm(p2["t"], axis=1) < 1e-9) | (zeros[rr] > 20)
                for k in rr[stuck & (outcome[rr] == _RUN)]:
                    outcome[k] = JAMMED
                    reason[k] = "zero motion" if zeros[k] <= 20 else "events without progress"
        rows = np.nonzero(active & ~pend)[0]
        # stall and step limits
        live = rows[outcome[rows] == _RUN]
        due = live[time[live] - win_t[live] >= st.stall_window]
        if len(due):
            e = rms_misalignment(task, q[due])
            bad = e > win_e[due] - st.stall_drop
            outcome[due[bad]] = STALLED
            win_t[due], win_e[due] = time[due], e
        outcome[live[(steps[live] >= st.max_steps) & (outcome[live] == _RUN)]] = STEP_LIMIT
        active = outcome == _RUN

    if st.record:
        paths = [{k: np.array(v) if k != "state" else list(v) for k, v in pth.items()}
                 for pth in paths]
    phimax = phip.max(1)
    return Rollouts(starts=check_starts(task, starts), outcome=outcome, states=states, time=time,
                    path_length=plen, phi_max=phimax, phi_pairs=phip, pair_ids=sim.pr.ids,
                    vm_worst=vmw, theta_max=thmax, xtip_max=xtmax, left_bounds=left,
                    first_contact=first, contact_time=tcon,
                    final_rms=rms_misalignment(task, q), q_final=q.copy(), steps=steps,
                    events=nev, ambiguous=namb, reason=reason, paths=paths,
                    wall_s=_time.perf_counter() - wall)
