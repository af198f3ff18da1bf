"""The stepping machinery of the insertion simulator (docs/theory.md §1, §4, §5, §5.1).

:class:`Stepper` holds one task, one admittance, one friction μ' and the settings, and
works on batches of poses: the nominal twist in the chosen frame, the held motion
under Coulomb friction (a sliding or a sticking branch, fixed over a step), the event
columns, the Lie-group step, the event location and the choice of the next held set.

**Branches.**  A held set of one contact moves by *sliding* (friction −μ'φ·sref on the
tangent, the slip sref·(w_t·t) > 0) or by *sticking* (a pivot about the contact point,
|ψ| < μ'φ).  A held set of two contacts slides on both, or is *at rest* (both stick,
t = 0, ``motion.MODE_JAM``).  At an event every branch of every candidate set is tried
at the pose and again after a trial motion of :data:`EPS` along its own twist (the
hysteresis that keeps a branch at its boundary, such as a slip of 6e-17 that is about
to reverse, from being taken again at s = 0).  Where a sliding (or free) branch and a
resting or pivoting one are both consistent the pessimistic one is taken, rest before
pivot, and the event counts as ambiguous (docs/theory.md §5.1).  Which modes the full
Coulomb problem admits is decided by :func:`admlib.motion.resolve_coulomb`.

>>> from admlib.geometry import rect_task
>>> st = Stepper(rect_task(6), np.eye(3), 0.3, "world")
>>> st.nominal(np.array([[0.0, 5.0, np.pi / 2]])).round(12).tolist()   # world down, body frame
[[-1.0, -0.0, 0.0]]
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import Task, tip_world
from ..mechanics import contact_products, cramer, held_solution, own_rows, twist_forces
from ..motion import contact_wrenches
from ..screws import NOMINAL_FRAMES, nominal_twist
from ..tolerances import TOUCH      # a pair touches when |g| ≤ TOUCH with its foot on the edge
from .pairs import Pairs, expo, task_pairs

__all__ = ["Stepper", "FRAMES", "TOUCH", "TRIG", "EPS", "NS", "SLIDE", "STICK",
           "BRANCHES"]

FRAMES = NOMINAL_FRAMES
TRIG = 1e-11        # an event function has crossed when it falls this far below its level
EPS = 1e-6          # trial motion at an event (penetration and branch hysteresis)
NS = 4              # event columns per held slot: δ, L − δ, φ, friction margin
SLIDE, STICK = 0, 1  # the branch of a held set (STICK with two contacts: at rest)
BRANCHES = ("free", "slide", "pivot", "rest")


@dataclass(eq=False)
class Stepper:
    """Mechanics and events of one (task, A, μ', nominal frame).

    Several admittances and frames in one batch: ``A`` a stack (G, 3, 3) and ``frame`` a
    tuple of G frames; every method then takes ``g`` (K,), the group of each row (None:
    group 0).  Each row's numbers are those of a Stepper of its own group alone."""

    task: Task
    A: np.ndarray
    mu: float
    frame: str = "tool"
    oob_theta: float = np.pi / 4
    oob_x: float | None = None
    do_project: bool = True
    pr: Pairs = field(init=False)

    def __post_init__(self):
        self.A = np.asarray(self.A, float)
        self.As = self.A[None] if self.A.ndim == 2 else self.A          # (G, 3, 3)
        self.frames = (self.frame,) if isinstance(self.frame, str) else tuple(self.frame)
        if len(self.frames) != len(self.As):
            raise ValueError(f"{len(self.As)} admittances need as many frames, got {self.frames}")
        for f in self.frames:
            if f not in FRAMES:
                raise ValueError(f"nominal_frame must be one of {', '.join(FRAMES)}, got {f!r}")
        self.pr = task_pairs(self.task)
        self.t0 = self.task.t0
        self.P = len(self.pr.ids)
        self.NC = self.pr.n_clear
        self.B = self.NC + self.P             # first held-slot column
        self.E = self.B + 2 * NS + 4
        self.trig = np.full(self.E, TRIG)
        self.trig[:self.B] = TOUCH            # penetrations below TOUCH still touch
        self.oob_x = self.task.chamfer_half_width if self.oob_x is None else self.oob_x
        self.tip = np.array(self.task.tip)

    # -- the mechanics --------------------------------------------------------
    def nominal(self, q, g=None):
        """t0 in the body frame per pose (K, 3): ``tool``, the task's t0 as it is (a move
        along the peg's axis); ``world``, its linear part taken in world axes,
        t0_B = (R(θ)ᵀ·v0, ω0), so that (0, −1, 0) is a Cartesian move straight down."""
        if g is None or len(set(self.frames)) == 1:
            return nominal_twist(q[:, 2], self.frames[0], self.t0)        # admlib.screws
        fr = np.array(self.frames)[g]
        t = np.empty((len(q), 3))
        for f in set(self.frames):
            on = fr == f
            t[on] = nominal_twist(q[on, 2], f, self.t0)
        return t

    def wrenches(self, q, held):
        """Normal and tangent wrenches (K, 2, 3) of the held slots (slot −1: pair 0)."""
        h = np.maximum(held, 0)
        pts, nrm = zip(*(self.pr.contact_frames(q, h[:, k]) for k in (0, 1)))
        return contact_wrenches(np.stack(pts, 1), np.stack(nrm, 1))

    def held_solution(self, wn, wt, nc, sref, t0=None, g=None):
        """The every-contact-held sliding solution continued through its sign changes,
        with the friction signs −sref fixed: φ (K, 2) (unbounded → ±large) and the
        sliding speeds sref·(w_t·t) (K, 2), continuous event functions for unloading
        and sticking.  ``t0``: (K, 3) nominal twists (default the task's).  The formula:
        :func:`admlib.mechanics.held_solution`."""
        return held_solution(self.As, self.t0 if t0 is None else t0, self.mu, wn, wt, nc, sref, g)

    def stick_solution(self, wn, wt, t0, g=None):
        """One sticking contact (slot 0): normal force φ and friction ψ (K,) with
        w_n·t = w_t·t = 0, continued through sign changes (singular → φ = −large)."""
        P = contact_products(self.As, wn[:, :1], wt[:, :1])       # admlib.mechanics
        own = own_rows(g, len(wn))
        n0, d0 = (wn[:, 0] * t0).sum(1), (wt[:, 0] * t0).sum(1)
        det, u1, u2 = cramer(own(P.G[0][0]), own(P.H[0][0]), own(P.Tn[0][0]), own(P.Tt[0][0]), n0, d0)
        ok = np.abs(det) > 1e-300
        ds = np.where(ok, det, 1.0)
        phi = np.clip(np.where(ok, u1 / ds, -1e150), -1e150, 1e150)
        psi = np.clip(np.where(ok, u2 / ds, 0.0), -1e150, 1e150)
        z = np.zeros((len(phi), 1))
        t = twist_forces(t0, own(P.An[0]), own(P.At[0]), 0.0, 0.0, phi[:, None], psi[:, None], z, z)
        return phi, psi, t

    def motion(self, q, held, nc, stick, sref, g=None):
        """The held motion on its branch: twist (K, 3), φ (K, 2), friction margins
        (K, 2) (slide: the slip; stick: μ'φ − |ψ|), ok (every held contact loaded and
        its friction consistent)."""
        K = len(q)
        t = self.nominal(q, g)
        phi, fr = np.zeros((K, 2)), np.ones((K, 2))
        ok = np.ones(K, bool)
        c = np.nonzero(nc > 0)[0]
        if not len(c):
            return t, phi, fr, ok
        wn, wt = self.wrenches(q[c], held[c])
        n, sk, t0c = nc[c], stick[c], t[c]
        gc = None if g is None else g[c]
        sl = ~sk
        if sl.any():
            i = np.nonzero(sl)[0]
            sr = np.where((np.arange(2) < n[i, None]), sref[c[i]], 0.0)
            ph, slip, t[c[i]] = self.held_solution(wn[i], wt[i], n[i], sr, t0c[i],
                                                   None if gc is None else gc[i])
            held2 = n[i] == 2
            phi[c[i]] = ph
            fr[c[i]] = np.where((self.mu > 0) & (sr != 0), slip, 1.0)
            fr[c[i[~held2]], 1] = 1.0
            phi[c[i[~held2]], 1] = 0.0
            loaded = (ph[:, 0] > 0) & ((ph[:, 1] > 0) | ~held2)
            ok[c[i]] = loaded & (fr[c[i]] > 0).all(1)
        one = sk & (n == 1)
        if one.any():
            i = np.nonzero(one)[0]
            ph, ps, t[c[i]] = self.stick_solution(wn[i], wt[i], t0c[i],
                                                  None if gc is None else gc[i])
            phi[c[i], 0] = ph
            fr[c[i], 0] = self.mu * ph - np.abs(ps)
            ok[c[i]] = (ph > 0) & (fr[c[i], 0] > 0)
        rest = sk & (n == 2)
        t[c[rest]] = 0.0
        return t, phi, fr, ok

    def probe(self, q, held, nc, stick, sref, g=None):
        """Motion and the event columns at q under the held set and branch."""
        t, phi, fr, ok = self.motion(q, held, nc, stick, sref, g)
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
        for k in (0, 1):
            hk = held[:, k]
            on = hk >= 0
            b = P + NS * k
            dl = lam[r, np.maximum(hk, 0)]
            ev[:, b] = np.where(on, dl, 1.0)
            ev[:, b + 1] = np.where(on, L[np.maximum(hk, 0)] - dl, 1.0)
            ev[:, b + 2] = np.where(on, phi[:, k] / (1 + phi[:, k] ** 2), 1.0)
            ev[:, b + 3] = np.where(on, fr[:, k] / (1 + np.abs(phi[:, k])), 1.0)
        T = tip_world(self.task, q)
        ev[:, P + 2 * NS] = q[:, 1] - self.task.y_assembled
        ev[:, P + 2 * NS + 1] = self.oob_theta - np.abs(q[:, 2])
        ev[:, P + 2 * NS + 2] = self.oob_x - np.abs(T[:, 0])
        ev[:, P + 2 * NS + 3] = np.where(ok, 1.0, -1.0)
        return dict(t=t, phi=phi, ok=ok, ev=ev, lam=lam)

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
            q[c2, 0] += np.where(okd, (-g1 * n2[:, 1] + g2 * n1[:, 1]) / ds, 0.0)
            q[c2, 1] += np.where(okd, (-n1[:, 0] * g2 + n2[:, 0] * g1) / ds, 0.0)
        return q

    def advance(self, q0, held, nc, stick, sref, s, F1, g=None):
        """Poses after time s (K,) from q0 with stage twists (K, 4, 3): exact for free
        rows (the nominal twist is constant there: ω0 = 0 keeps θ), CF4 (Celledoni,
        Marthinsen & Owren 2003) for contact rows."""
        with np.errstate(over="ignore", invalid="ignore"):   # unbounded φ past a branch's end
            return self._advance(q0, held, nc, stick, sref, s, F1, g)

    def _advance(self, q0, held, nc, stick, sref, s, F1, g):
        S = s[:, None]
        F = np.repeat(F1[:, None], 4, 1)
        q1 = expo(q0, S * F1)
        c = np.nonzero(nc > 0)[0]
        if len(c):
            qc, Sc, f1 = q0[c], S[c], F1[c]
            gc = None if g is None else g[c]
            m = lambda qq: self.motion(qq, held[c], nc[c], stick[c], sref[c], gc)[0]
            Q2 = expo(qc, 0.5 * Sc * f1)
            f2 = m(Q2)
            f3 = m(expo(qc, 0.5 * Sc * f2))
            f4 = m(expo(Q2, Sc * (f3 - 0.5 * f1)))
            half = expo(qc, Sc * (3 * f1 + 2 * f2 + 2 * f3 - f4) / 12)
            q1[c] = expo(half, Sc * (-f1 + 2 * f2 + 2 * f3 + 3 * f4) / 12)
            F[c] = np.stack([f1, f2, f3, f4], 1)
        raw = q1.copy()
        if self.do_project and len(c):
            q1 = self.project(q1, held, nc)
        return raw, q1, F

    def tip_speed(self, F):
        v = F[..., :2] + F[..., 2:3] * np.array([-self.tip[1], self.tip[0]])
        sp = np.hypot(v[..., 0], v[..., 1])
        return (sp[:, 0] + 2 * sp[:, 1] + 2 * sp[:, 2] + sp[:, 3]) / 6.0

    # -- events -----------------------------------------------------------------
    def locate(self, q0, held, nc, stick, sref, F1, ev0, h, trig, ev_h, g=None):
        """Root of G(s) = min over the triggered columns of ev(s) − level on (0, h]
        (Illinois regula falsi with bisection every eighth step).  Returns the last
        point before the crossing: s, raw pose, pose, stage twists, probe there, and the
        crossing column."""
        lvl = np.minimum(ev0, 0.0)
        trig = trig.copy()
        trig[trig[:, :-1].any(1), -1] = False    # the validity flag only where nothing else crossed
        big = np.where(trig, 0.0, np.inf)

        def G(ev, idx=slice(None)):
            return np.min(ev - lvl[idx] + big[idx], 1)

        K = len(q0)
        lo, hi = np.zeros(K), h.copy()
        Flo, Fhi = G(ev0), G(ev_h)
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
            gi = None if g is None else g[i]
            raw, q, F = self.advance(q0[i], held[i], nc[i], stick[i], sref[i], s, F1[i], gi)
            ev = self.probe(q, held[i], nc[i], stick[i], sref[i], gi)["ev"]
            f = G(ev, i)
            up = f >= 0
            a, b = i[up], i[~up]
            lo[a], Flo[a] = s[up], f[up]
            hi[b], Fhi[b] = s[~up], f[~up]
            col[b] = np.argmin(ev[~up] - lvl[b] + big[b], 1)
            Fhi[a[side[a] == 1]] *= 0.5           # Illinois: the stale end's value halves
            Flo[b[side[b] == -1]] *= 0.5
            side[a], side[b] = 1, -1
            best["s"][a], best["raw"][a], best["q"][a], best["F"][a] = s[up], raw[up], q[up], F[up]
        pb = self.probe(best["q"], held, nc, stick, sref, g)
        return best["s"], best["raw"], best["q"], best["F"], pb, col
