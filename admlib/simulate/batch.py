"""The per-path bookkeeping and the main loop of :func:`admlib.simulate.simulate`.

:class:`Batch` holds the state of N paths (held set, branch, clocks, statistics) and
advances them: rows without an event take a full step; rows whose step crossed an
event wait, their clocks their own, until enough have gathered that one vectorised
root-finding serves many of them (:meth:`Batch.run`).
"""
from __future__ import annotations

import numpy as np

from ..geometry import Task, tip_world
from ..metric import ideal_twist, rms_misalignment, velocity_metric
from .branches import resolve
from .pairs import state_id
from .stepper import BRANCHES, NS, Stepper

__all__ = ["Batch", "RUN", "NO_PROGRESS"]

RUN = -1
NO_PROGRESS = 20     # zero-length events in a row that stop a path (a defect if it happens)


class Batch:
    """N paths of one (task, A, μ', settings); see the module doc.  ``g`` (N,): each
    path's admittance group when ``sim`` holds several (:class:`Stepper`)."""

    def __init__(self, task: Task, sim: Stepper, q, st, outcomes, causes, g=None):
        self.task, self.sim, self.st = task, sim, st
        self.g = None if g is None else np.asarray(g, int)
        self.O, self.C = outcomes, causes          # outcome indices, JAM_CAUSES
        N, P = len(q), sim.P
        self.q = q.copy()
        self.held = np.full((N, 2), -1)
        self.nc = np.zeros(N, int)
        self.stick = np.zeros(N, bool)
        self.sref = np.zeros((N, 2))
        self.outcome = np.full(N, RUN)
        self.reason = [""] * N
        self.time = np.zeros(N)
        self.first = np.full(N, np.nan)
        self.q_first = np.full((N, 3), np.nan)
        self.tcon = np.zeros(N)
        self.plen = np.zeros(N)
        self.phip = np.zeros((N, P))
        self.vmw = np.full(N, np.nan)
        self.thmax = np.abs(q[:, 2])
        self.xtmax = np.abs(tip_world(task, q)[:, 0])
        self.left = self.out_of_cert(q)
        self.steps = np.zeros(N, int)
        self.nev = np.zeros(N, int)
        self.namb = np.zeros(N, int)
        self.zeros = np.zeros(N, int)
        self.win_t, self.win_e = np.zeros(N), rms_misalignment(task, q)
        self.states = [[] for _ in range(N)]
        self.paths = ([dict(time=[0.0], q=[q[k].copy()], q_raw=[q[k].copy()], state=[])
                       for k in range(N)] if st.record else None)

    # -- bookkeeping ------------------------------------------------------------
    def out_of_cert(self, qq):
        """Outside the certified misalignment bounds (docs/theory.md §3)."""
        b, T = self.task.bounds, tip_world(self.task, qq)
        dy = T[:, 1] - self.task.tip[1]
        return ((T[:, 0] < b.x_tip[0]) | (T[:, 0] > b.x_tip[1]) | (dy > b.y_tip[1])
                | (qq[:, 2] < b.theta[0]) | (qq[:, 2] > b.theta[1]))

    def branch(self, k) -> str:
        """The branch row k is on: free, slide, pivot or rest (:data:`BRANCHES`)."""
        if self.nc[k] == 0:
            return BRANCHES[0]
        return BRANCHES[1] if not self.stick[k] else BRANCHES[2 + (self.nc[k] == 2)]

    def stop(self, k, outcome, reason):
        if self.outcome[k] == RUN:
            self.outcome[k], self.reason[k] = outcome, reason

    def set_held(self, rows, res):
        """Take the resolved held sets and branches of ``rows``; stop rows with none
        (no consistent mode) or at rest."""
        self.namb[rows] += res["ambiguous"]
        for j, k in enumerate(rows):
            if not res["found"][j]:
                self.stop(k, self.O["jammed"], self.C["no_mode"])
                continue
            self.held[k], self.stick[k] = res["held"][j], res["stick"][j]
            self.sref[k] = res["sref"][j]
            self.nc[k] = int((res["held"][j] >= 0).sum())
            if self.nc[k] and np.isnan(self.first[k]):
                self.first[k], self.q_first[k] = self.time[k], self.q[k]
            sid = state_id(self.sim.pr, res["held"][j])
            if not self.states[k] or self.states[k][-1] != sid:
                self.states[k].append(sid)
            if self.stick[k] and self.nc[k] == 2:
                self.stop(k, self.O["jammed"], self.C["rest"])

    def grp(self, rows):
        """The groups of ``rows`` (None: one admittance)."""
        return None if self.g is None else self.g[rows]

    def probe(self, rows, q=None):
        q = self.q[rows] if q is None else q
        return self.sim.probe(q, self.held[rows], self.nc[rows], self.stick[rows], self.sref[rows],
                              self.grp(rows))

    def stats(self, rows, qq, p, raw=None, dur=None, F=None):
        """Clocks, path length and the running maxima after rows moved to qq."""
        if dur is not None:
            self.time[rows] += dur
            self.tcon[rows] += np.where(self.nc[rows] > 0, dur, 0.0)
            self.plen[rows] += dur * self.sim.tip_speed(F)
        self.thmax[rows] = np.maximum(self.thmax[rows], np.abs(qq[:, 2]))
        self.xtmax[rows] = np.maximum(self.xtmax[rows], np.abs(tip_world(self.task, qq)[:, 0]))
        self.left[rows] |= self.out_of_cert(qq)
        for k in (0, 1):
            hk = self.held[rows, k]
            on = hk >= 0
            if on.any():
                rr = rows[on]
                self.phip[rr, hk[on]] = np.maximum(self.phip[rr, hk[on]],
                                                   np.where(p["ok"][on], p["phi"][on, k], 0))
        c = self.nc[rows] > 0
        if c.any():
            rc = rows[c]
            vm = velocity_metric(p["t"][c], ideal_twist(self.task, qq[c]), self.task.peg)
            self.vmw[rc] = np.fmax(self.vmw[rc], vm)
        if self.st.record:
            for j, k in enumerate(rows):
                pth = self.paths[k]
                pth["time"].append(self.time[k])
                pth["q"].append(qq[j].copy())
                pth["q_raw"].append((qq if raw is None else raw)[j].copy())
                pth["state"].append(self.states[k][-1])

    def take(self, rows, p):
        """The motion and event columns at the rows' current poses."""
        self.tw[rows], self.ev0[rows], self.lam0[rows] = p["t"], p["ev"], p["lam"]

    # -- the loop -------------------------------------------------------------------
    def start(self):
        N = len(self.q)
        self.set_held(np.arange(N), resolve(self.sim, self.q, self.held, self.g))
        p = self.probe(np.arange(N))
        self.tw, self.ev0, self.lam0 = p["t"].copy(), p["ev"].copy(), p["lam"].copy()
        if self.st.record:
            for k in range(N):
                self.paths[k]["state"].append(self.states[k][-1] if self.states[k] else "")
        self.pend = np.zeros(N, bool)
        self.ph, self.ptrig = np.zeros(N), np.zeros((N, self.sim.E), bool)
        self.pev = np.zeros((N, self.sim.E))

    def step(self, rows):
        """A full step for rows; rows whose step crossed an event are set pending."""
        sim, st = self.sim, self.st
        h = np.where(self.nc[rows] > 0, st.dt, st.free_step)
        raw, q1, F = sim.advance(self.q[rows], self.held[rows], self.nc[rows], self.stick[rows],
                                 self.sref[rows], h, self.tw[rows], self.grp(rows))
        p1 = self.probe(rows, q1)
        e0 = self.ev0[rows]
        trig = (p1["ev"] - np.minimum(e0, 0) < -sim.trig) & (e0 >= -sim.trig)
        # a pair's gap counts only if its line is crossed within the edge (so that a
        # vertex passing a corner within one step is caught even if it is out again)
        pc = slice(sim.NC, sim.B)
        g0, g1 = e0[:, pc], p1["ev"][:, pc]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.clip(g0 / (g0 - g1), 0.0, 1.0)
        lam_x = self.lam0[rows] + (p1["lam"] - self.lam0[rows]) * w
        trig[:, pc] &= (lam_x > 1e-9) & (lam_x < sim.pr.length - 1e-9)   # at an end: clearances
        ev_rows = trig.any(1)
        a = ~ev_rows
        if a.any():
            ra = rows[a]
            self.q[ra] = q1[a]
            self.steps[ra] += 1
            self.stats(ra, q1[a], {k: v[a] for k, v in p1.items()}, raw[a], h[a], F[a])
            self.take(ra, {k: v[a] for k, v in p1.items()})
            self.zeros[ra] = 0
        re = rows[ev_rows]
        self.pend[re] = True
        self.ph[re], self.ptrig[re], self.pev[re] = h[ev_rows], trig[ev_rows], p1["ev"][ev_rows]

    def events(self):
        """Locate the pending rows' events, stop or re-resolve them."""
        sim = self.sim
        re = np.nonzero(self.pend)[0]
        self.pend[re] = False
        s, rw, qs, Fs, pe, col = sim.locate(self.q[re], self.held[re], self.nc[re],
                                            self.stick[re], self.sref[re], self.tw[re],
                                            self.ev0[re], self.ph[re], self.ptrig[re], self.pev[re],
                                            self.grp(re))
        self.q[re] = qs
        self.steps[re] += 1
        self.nev[re] += 1
        self.stats(re, qs, pe, rw, s, Fs)
        self.zeros[re] = np.where(s <= 1e-12, self.zeros[re] + 1, 0)
        base = sim.B + 2 * NS
        for k in re[col == base]:
            self.stop(k, self.O["assembled"], "")
        for k in re[(col == base + 1) | (col == base + 2)]:
            self.stop(k, self.O["out_of_bounds"], "")
        rr = re[self.outcome[re] == RUN]
        if not len(rr):
            return
        self.set_held(rr, resolve(sim, self.q[rr], self.held[rr], self.grp(rr)))
        p2 = self.probe(rr)
        self.take(rr, p2)
        still = np.linalg.norm(p2["t"], axis=1) < 1e-9
        for j, k in enumerate(rr):
            if self.zeros[k] > NO_PROGRESS:
                self.stop(k, self.O["jammed"], self.C["no_progress"])
            elif still[j] and self.stick[k]:
                self.stop(k, self.O["jammed"], self.C["pivot"])

    def limits(self, rows):
        """Stall (a pivot that no longer reduces √e is a jam) and step limits."""
        st = self.st
        live = rows[self.outcome[rows] == RUN]
        due = live[self.time[live] - self.win_t[live] >= st.stall_window]
        if len(due):
            e = rms_misalignment(self.task, self.q[due])
            for k in due[e > self.win_e[due] - st.stall_drop]:
                if self.stick[k] and self.nc[k] == 1:
                    self.stop(k, self.O["jammed"], self.C["pivot"])
                else:
                    self.stop(k, self.O["stalled"], "")
            self.win_t[due], self.win_e[due] = self.time[due], e
        for k in live[self.steps[live] >= st.max_steps]:
            self.stop(k, self.O["step_limit"], "")

    def run(self):
        self.start()
        active = self.outcome == RUN
        it = 0
        while active.any():
            it += 1
            rows = np.nonzero(active & ~self.pend)[0]
            if len(rows):
                self.step(rows)
            n_act, n_pend = int(active.sum()), int(self.pend.sum())
            if n_pend and (n_pend >= max(1, n_act // 8) or n_pend == n_act or it % 8 == 0):
                self.events()
            self.limits(np.nonzero(active & ~self.pend)[0])
            active = self.outcome == RUN
        return self
