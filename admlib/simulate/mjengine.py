"""MuJoCo as a second, independent insertion engine (docs/theory.md §16.4; issue 16 §4).

The same task, admittance and starts as :func:`admlib.simulate.core.simulate`, run in
MuJoCo's contact solver instead of admlib's §5 motion model.  Nothing of admlib's
contact states, pair geometry or LCP is used: MuJoCo finds the contacts and their
forces.

**The model** (:func:`build_mjcf`).  Lengths in peg widths W, time in units of nominal
travel (the nominal speed is 1), as in docs/theory.md §1.

- The peg is a planar free body: joints ``x`` and ``y`` (world slides) and ``theta``
  (a hinge about the body origin, the peg's top-centre), so ``qpos`` *is* admlib's
  q = (x, y, θ) in the world frame.  Its collision geometry is the peg polygon (strictly
  convex, docs/theory.md §2) extruded to a prism of half-thickness ``Settings.half_z``.
- The fixed part is cut into convex pieces (:func:`convex_pieces`: ear clipping, then
  Hertel–Mehlhorn merging), and each piece at a reflex vertex of the fixed part is
  extended along its edge's line past it (:func:`admlib.simulate.mjmodel.collision_pieces`,
  ``reach``), so that no seam of the partition meets the surface where a peg vertex
  slides round a corner; each piece is extruded the same way, and their union is the
  fixed part exactly (``tests/test_mjengine.py`` checks it with shapely).
- **The wrist** is a damper between the peg and a carrier moving at t0: the body
  wrench −A⁻¹(t − t0_B) at the body origin, with t = (v_x, v_y, ω) the body twist.  With
  A = U·diag(λ)·Uᵀ it is three actuators on a site at the body origin, actuator k with
  gear u_k (a body-frame wrench direction), gain and velocity bias 1/λ_k and control
  u_k·t0_B.  Their sum is exactly −A⁻¹(t − t0_B), in the body frame, at every pose.
- **Approach frames.**  ``tool``: t0_B = (0, −1, 0), constant controls, the fixed part
  at rest.  ``world`` (t0_W = (0, −1, 0), so t0_B = (R(θ)ᵀ·(0, −1), 0)): the simulation
  runs in the carrier's frame, which translates at t0_W without turning, so the carrier
  is at rest there, the controls are 0 and the fixed part rises at unit speed (a body on
  a world-y slide of mass ``hole_mass`` = 1e12, whose speed changes by < 1e-9 over a
  path; ``Rollouts.hole_dv`` records it).  Poses are reported in the fixed part's frame,
  the world frame of docs/theory.md §1.
- **Mass-shaped step.**  MuJoCo's ``discrete`` integrator solves contacts in the
  effective metric M̂ = M + h·D, where D = Jᵀ·A⁻¹·J is the damper's velocity derivative
  (J: joint rates → body twist).  The peg's own mass and inertia are ``mass`` = 1e-9,
  so M̂ = h·A⁻¹ to one part in 10⁶ (h = 0.01, λ_max ≈ 1), and one step gives
  t = t0_B + A·w with w the contact wrench MuJoCo's solver finds: the control law of
  docs/theory.md §5, memoryless, stable at any step for any SPD A (the friction-selected
  A on rect AR 2, eigenvalues 6e-6 … 1, included).  The alternatives were measured: an
  explicit damper on a small uniform mass needs h ≲ 2·m·λ_min (1e-6 there); the
  ``Euler``/``implicitfast`` integrators treat the damper implicitly only after the
  contact solve, so contact forces are computed against the bare 1e-9 mass.
- **Contacts**: Coulomb friction μ' on elliptic cones (``condim`` 3), the Newton solver
  at ``tolerance`` 1e-14, ``solref`` (``timeconst_steps``·h, ``dampratio``), ``solimp``
  (``dmin``, ``dmax``, width 1e-3), margin 0, ``multiccd`` (several points for flush
  faces), ``refsafe`` off.  Defaults h = 0.01, solref (2h, 2.5), d = 0.9, ``impratio``
  100 (at 10 a sticking contact under the wrist's steady push crept on).  MuJoCo's
  contact model is a convex relaxation of Coulomb friction: a sliding contact separates
  at the normal speed μ·|v_t| for one step.  With the hardest rows (d → 1, damping ratio
  1) the peg then leaves the surface every second to fourth step and meets it again, the
  friction acts only on the contact steps, and peak forces come out 4–13 times those
  of the default.  The overdamped row stops the approach within a step, and d = 0.9
  leaves a standing penetration larger than the lift, so the contact is held; rates
  then stay within their confidence intervals when h is halved (docs/theory.md §16.4
  has the table, ``benchmarks/bench_mjengine.py`` prints it).  ``noslip`` is not used:
  under ``discrete`` it builds the Delassus operator from the backbone mass alone,
  without the actuator metric, i.e. from the 1e-9 mass.

**Outcomes** (the vocabulary of :data:`admlib.simulate.core.OUTCOMES`), checked every
step in this order: ``assembled`` (y ≤ y_s, docs/theory.md §3); ``out_of_bounds`` (|θ|
beyond ``oob_theta`` = 45° or |x_T| beyond ``oob_x`` = the chamfer half-width b, as in
core); a stop, either the peg in contact with its body twist below ``rest_speed`` for
``rest_window`` time units, or √e falling by less than ``stall_drop`` over
``stall_window`` (core's stall rule).  A stop is ``jammed`` by its cause, read from the
contacts then carrying force: ``two contacts at rest`` (wedged or jammed),
``one contact sticking (pivot)`` (one contact slipping slower than ``pivot_slip``) or
``one contact at rest``; a stall without such contacts is ``stalled`` (``no progress``);
``step_limit`` (``max_time``).  Times are in nominal-travel units from
the start; ``first_contact`` is the first step carrying a contact force.  φ of a contact
is its normal force (the sum over the points of one geom pair, which a convex pair has
one connected patch of) averaged over ``phi_window`` = 0.1 (ten steps, which spans the
relaxation's separations), in the units of t = t0 + A·W·φ with admlib's A (a11 = 1), as
core reports it; ``phi_max`` is its peak over the path and the pieces.

>>> from admlib.geometry import rect_task
>>> r = simulate_mujoco(rect_task(2, 0.3), np.eye(3), [[0.2, 3.0, 0.03]])
>>> r.outcomes, r.states[0][0]
(['assembled'], 'free')
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..geometry import Task, penetration_depth, tip_world
from ..metric import rms_misalignment
from .core import (ASSEMBLED, JAMMED, OUT_OF_BOUNDS, STALLED, STEP_LIMIT, Rollouts, StartError,
                   check_starts)
from .mjmodel import (NOMINAL_FRAMES, SLOT_WIDTH, SLOTS, MjSettings, build_mjcf, convex_pieces,
                      nominal_twist_body)

__all__ = ["MjSettings", "NOMINAL_FRAMES", "convex_pieces", "build_mjcf", "nominal_twist_body",
           "simulate_mujoco", "free_twist", "mj_version"]


def _mujoco():
    import mujoco       # imported on use: the rest of admlib does not need it
    return mujoco


def mj_version() -> str:
    """The MuJoCo version (part of a MuJoCo rollout cache key)."""
    return _mujoco().__version__


# ----------------------------------------------------------------------------
# Rollouts
# ----------------------------------------------------------------------------
class _Engine:
    """One compiled model, stepped in C (``mujoco.rollout``) ``chunk`` steps at a time
    for every live start, with the stopping rules applied between chunks."""

    def __init__(self, task: Task, A: np.ndarray, mu: float, frame: str, st: MjSettings):
        mj = _mujoco()
        from mujoco import rollout
        self.mj, self.task, self.st, self.frame = mj, task, st, frame
        self.m = mj.MjModel.from_xml_string(build_mjcf(task, A, mu, st))
        self.d = mj.MjData(self.m)
        self.rollout = rollout.Rollout(nthread=0)
        _, U = np.linalg.eigh(A)
        # tool: the carrier moves at t0_B = (0, −1, 0) (constant controls u_k·t0_B); world:
        # the simulation runs in the carrier's frame, the fixed part rising at t0_W reversed
        self.ctrl = U.T @ np.array(nominal_twist_body(0.0, "tool")) if frame == "tool" else np.zeros(3)
        self.v_hole = 0.0 if frame == "tool" else 1.0
        self.P = self.m.nsensordata // (SLOTS * SLOT_WIDTH)
        self.spec = mj.mjtState.mjSTATE_FULLPHYSICS
        self.oob_x = task.chamfer_half_width if st.oob_x is None else st.oob_x

    def initial_states(self, q: np.ndarray) -> np.ndarray:
        mj, m, d = self.mj, self.m, self.d
        out = np.zeros((len(q), mj.mj_stateSize(m, self.spec)))
        for k, qk in enumerate(q):
            mj.mj_resetData(m, d)
            d.qpos[:] = [0.0, *qk]
            d.qvel[:] = [self.v_hole, 0.0, 0.0, 0.0]
            d.ctrl[:] = self.ctrl
            mj.mj_getState(m, d, out[k], self.spec)
        return out

    def step(self, states: np.ndarray, K: int):
        """K steps from every state: (states (B, K, nstate), sensors (B, K, P, slots, 8))."""
        S, Y = self.rollout.rollout(self.m, self.d, states, self.ctrl[None, None, :], nstep=K)
        return S, Y.reshape(len(states), K, self.P, SLOTS, SLOT_WIDTH)

    def kinematics(self, S, Y) -> dict:
        """Per step: q in the fixed part's frame (world), the body twist relative to the
        fixed part t_B, the load per piece, the largest slip and penetration."""
        hy, x, y, th = S[..., 1], S[..., 2], S[..., 3], S[..., 4]
        hv, vx, vy, w = S[..., 5], S[..., 6], S[..., 7], S[..., 8]
        # step k's velocity was solved at the previous pose, θ_k − h·ω_k (Euler position update)
        c, s = np.cos(th - self.st.dt * w), np.sin(th - self.st.dt * w)
        vyr = vy - hv
        tB = np.stack([c * vx + s * vyr, -s * vx + c * vyr, w], -1)
        found = Y[..., 0] > 0
        load = np.sum(np.where(found, np.abs(Y[..., 1]), 0.0), -1)             # (B, K, P)
        slip = np.where(found, np.hypot(Y[..., 6], Y[..., 7]), 0.0).max((-1, -2))
        pen = np.where(found, -Y[..., 4], -np.inf).max((-1, -2))
        return dict(q=np.stack([x, y - hy, th], -1), tB=tB, load=load, slip=slip, pen=pen,
                    hole_v=hv)


@dataclass(eq=False)
class _Paths:
    """Per-path accumulators over N starts (the fields of :class:`Rollouts`)."""

    task: Task
    q0: np.ndarray
    P: int
    window: int = 1

    def __post_init__(self):
        self.tail = np.zeros((len(self.q0), self.window - 1, self.P))
        N, T = len(self.q0), tip_world(self.task, self.q0)
        self.outcome = np.full(N, -1)
        self.reason = [""] * N
        self.steps = np.zeros(N, int)
        self.first = np.full(N, np.nan)
        self.phi = np.zeros((N, self.P))
        self.codes = [[0] for _ in range(N)]            # loaded-piece bitmasks visited
        self.theta_max = np.abs(self.q0[:, 2])
        self.xtip_max = np.abs(T[:, 0])
        self.tip = T.copy()
        self.plen = np.zeros(N)
        self.left = self._left(self.q0)
        self.ncontact = np.zeros(N, int)
        self.vm = np.full(N, np.nan)
        self.pen = np.full(N, -np.inf)
        self.q = self.q0.copy()
        self.rest = np.zeros(N, int)
        self.win_e = rms_misalignment(self.task, self.q0)
        self.hole_dv = np.zeros(N)

    def _left(self, q):
        T, b = tip_world(self.task, q), self.task.bounds
        dy = T[..., 1] - self.task.tip[1]
        return ((T[..., 0] < b.x_tip[0]) | (T[..., 0] > b.x_tip[1]) | (dy > b.y_tip[1])
                | (q[..., 2] < b.theta[0]) | (q[..., 2] > b.theta[1]))

    def stops(self, rows, kin, st: MjSettings, oob_x: float):
        """The first stopping step of each row in the chunk (K if none), its outcome and
        reason; same-step ties in the order assembled, out_of_bounds, jammed, stalled,
        step_limit."""
        task, K, B = self.task, kin["q"].shape[1], len(rows)
        q, tB, load = kin["q"], kin["tB"], kin["load"]
        n_stall = max(1, round(st.stall_window / st.dt))
        n_rest = max(1, round(st.rest_window / st.dt))
        k = np.arange(K)[None]
        n = self.steps[rows][:, None] + k + 1                                # global step
        Tx = tip_world(task, q)[..., 0]
        nload = (load > 0).sum(-1)
        atrest = (nload > 0) & (np.linalg.norm(tB, axis=-1) < st.rest_speed)
        lastoff = np.maximum.accumulate(np.where(atrest, -1, k), 1)
        run = np.where(lastoff >= 0, k - lastoff, k + 1 + self.rest[rows][:, None])
        stall = np.zeros((B, K), bool)
        win = self.win_e[rows].copy()
        for c in np.nonzero((n[0] % n_stall) == 0)[0]:          # n − k is the same for every row
            e = rms_misalignment(task, q[:, c])
            stall[:, c] = e > win - st.stall_drop
            win = e
        hits = [q[..., 1] <= task.y_assembled,
                (np.abs(q[..., 2]) > st.oob_theta) | (np.abs(Tx) > oob_x),
                run >= n_rest, stall, n >= round(st.max_time / st.dt)]
        first = np.stack([np.where(h.any(1), np.argmax(h, 1), K) for h in hits])   # (5, B)
        end = first.min(0)
        code = np.array([ASSEMBLED, OUT_OF_BOUNDS, JAMMED, STALLED, STEP_LIMIT])[np.argmin(first, 0)]
        out = np.where(end < K, code, -1)
        why = [""] * B
        for j in np.nonzero((out == JAMMED) | (out == STALLED))[0]:
            # a stop without progress is a jam when contacts hold the peg (MuJoCo's
            # regularised friction leaves a creep of ~1e-4 there, so rest is not exact)
            c, e = nload[j, end[j]], end[j]
            if c >= 2:
                out[j], why[j] = JAMMED, "two contacts at rest"
            elif c == 1 and kin["slip"][j, e] < st.pivot_slip:
                out[j], why[j] = JAMMED, "one contact sticking (pivot)"
            elif out[j] == JAMMED:
                why[j] = "one contact at rest"
            else:
                why[j] = "no progress"
        self.rest[rows] = run[:, -1]
        self.win_e[rows] = win
        return end, out, why

    def accumulate(self, rows, kin, end, dt: float):
        """Fold the chunk's steps up to each row's stop into the per-path statistics."""
        from ..metric import ideal_twist, velocity_metric
        K = kin["q"].shape[1]
        last = np.minimum(end, K - 1)
        used = np.arange(K)[None] <= last[:, None]                        # (B, K)
        q, load = kin["q"], kin["load"]
        loaded = (load > 0) & used[..., None]
        anyl = loaded.any(-1)
        # φ: the normal force averaged over phi_window steps (MuJoCo's sliding contacts
        # break and re-make every few steps, see module doc), its peak over the path
        w = self.tail.shape[1] + 1
        lw = np.concatenate([self.tail[rows], np.where(used[..., None], load, 0.0)], 1)
        c = np.cumsum(np.concatenate([np.zeros_like(lw[:, :1]), lw], 1), 1)
        self.phi[rows] = np.maximum(self.phi[rows], ((c[:, w:] - c[:, :-w]) / w).max(1))
        self.tail[rows] = lw[:, -(w - 1):] if w > 1 else lw[:, :0]
        k1 = np.where(anyl.any(1), np.argmax(anyl, 1), -1)
        new = (k1 >= 0) & np.isnan(self.first[rows])
        self.first[rows[new]] = (self.steps[rows[new]] + k1[new]) * dt
        T = tip_world(self.task, q)
        Tprev = np.concatenate([self.tip[rows][:, None], T[:, :-1]], 1)
        self.plen[rows] += np.where(used, np.hypot(*(T - Tprev).transpose(2, 0, 1)), 0.0).sum(1)
        self.theta_max[rows] = np.maximum(self.theta_max[rows],
                                          np.where(used, np.abs(q[..., 2]), 0.0).max(1))
        self.xtip_max[rows] = np.maximum(self.xtip_max[rows], np.where(used, np.abs(T[..., 0]), 0.0).max(1))
        self.left[rows] |= (self._left(q) & used).any(1)
        self.ncontact[rows] += anyl.sum(1)
        self.pen[rows] = np.maximum(self.pen[rows], np.where(used, kin["pen"], -np.inf).max(1))
        self.hole_dv[rows] = np.maximum(self.hole_dv[rows], np.where(
            used, np.abs(kin["hole_v"] - kin["hole_v"][:, :1]), 0.0).max(1))
        if anyl.any():
            b, k = np.nonzero(anyl)
            vm = velocity_metric(kin["tB"][b, k], ideal_twist(self.task, q[b, k]), self.task.peg)
            worst = np.full(len(rows), -np.inf)
            np.maximum.at(worst, b, vm)
            ok = np.isfinite(worst)
            self.vm[rows[ok]] = np.fmax(self.vm[rows[ok]], worst[ok])
        code = (loaded * (1 << np.arange(self.P))).sum(-1)
        for j, r in enumerate(rows):
            c = code[j, :last[j] + 1]
            for v in c[np.r_[True, c[1:] != c[:-1]]]:
                if v != self.codes[r][-1]:
                    self.codes[r].append(int(v))
        self.tip[rows] = T[np.arange(len(rows)), last]
        self.q[rows] = q[np.arange(len(rows)), last]
        self.steps[rows] += last + 1

    def state_ids(self, names) -> list[list[str]]:
        lab = lambda c: " ".join(names[p] for p in range(self.P) if c >> p & 1) or "free"  # noqa: E731
        return [[lab(c) for c in cs] for cs in self.codes]


def _run(eng: _Engine, q: np.ndarray) -> _Paths:
    st = eng.st
    acc = _Paths(eng.task, q, eng.P, max(1, round(st.phi_window / st.dt)))
    rows = np.arange(len(q))
    states = eng.initial_states(q)
    while len(rows):
        S, Y = eng.step(states, st.chunk)
        kin = eng.kinematics(S, Y)
        end, out, why = acc.stops(rows, kin, st, eng.oob_x)
        acc.accumulate(rows, kin, end, st.dt)
        done = out >= 0
        acc.outcome[rows[done]] = out[done]
        for j in np.nonzero(done)[0]:
            acc.reason[rows[j]] = why[j]
        states = S[~done, -1]
        rows = rows[~done]
    return acc


def _any_poses(task: Task, poses) -> np.ndarray:
    """Poses (N, 3) that are finite and do not penetrate the fixed part, or StartError."""
    q = np.array(poses, dtype=float).reshape(-1, 3)
    bad = ~np.isfinite(q).all(1) | (penetration_depth(task, q) > 1e-9)
    if bad.any():
        k = int(np.argmax(bad))
        raise StartError(f"pose {k} q = {q[k].tolist()} is not finite or penetrates the fixed part")
    return q


def _check(task: Task, A, mu, nominal_frame: str, st: MjSettings):
    if nominal_frame not in NOMINAL_FRAMES:
        raise ValueError(f"nominal_frame must be one of {', '.join(NOMINAL_FRAMES)}, "
                         f"got {nominal_frame!r}")
    from .core import check_law
    A, mu = check_law(task, A, mu)
    for name in ("dt", "mass", "hole_mass", "timeconst_steps", "max_time", "stall_window",
                 "rest_window", "rest_speed", "half_z"):
        v = getattr(st, name)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"MuJoCo setting {name} must be a finite number > 0, got {v!r}")
    if st.mujoco != mj_version():
        raise ValueError(f"MuJoCo settings are for mujoco {st.mujoco!r}, installed is "
                         f"{mj_version()!r}")
    if not (isinstance(st.chunk, int) and st.chunk >= 1):
        raise ValueError(f"MuJoCo setting chunk must be an integer ≥ 1, got {st.chunk!r}")
    return A, mu


def simulate_mujoco(task: Task, A, starts, *, mu: float | None = None,
                    nominal_frame: str = "tool", settings: MjSettings | None = None,
                    any_pose: bool = False, **kw) -> Rollouts:
    """Roll out every start in MuJoCo under admittance A (body frame, body origin) at
    friction μ' (default the task's), with the nominal motion in ``nominal_frame``
    (``tool`` or ``world``, :func:`nominal_twist_body`).  ``kw`` overrides
    :class:`MjSettings` fields.  ``any_pose``: the starts need only be finite and not
    penetrate the fixed part (a diagnosis from another engine's contact pose, which may
    lie outside the misalignment bounds).  Returns :class:`admlib.simulate.core.Rollouts` with
    ``ambiguous`` 0 (MuJoCo's convex contact problem has one solution), ``events`` the
    number of changes of the loaded pieces, and the extra arrays ``penetration`` (the
    largest depth MuJoCo reported, W) and ``hole_dv`` (the fixed part's largest speed
    change, a check on ``hole_mass``) as attributes.

    Raises :class:`admlib.simulate.core.StartError` for a bad start,
    :class:`admlib.screws.AdmittanceError` for an A that is not SPD 3×3, ValueError
    for a bad setting (each naming the value)."""
    wall = _time.perf_counter()
    st = settings or MjSettings()
    if kw:
        st = MjSettings(**{**st.__dict__, **kw})
    A, mu = _check(task, A, mu, nominal_frame, st)
    q = _any_poses(task, starts) if any_pose else check_starts(task, starts)
    eng = _Engine(task, A, mu, nominal_frame, st)
    acc = _run(eng, q)
    names = tuple(f"fixed{k}" for k in range(eng.P))
    r = Rollouts(starts=q.copy(), outcome=acc.outcome, states=acc.state_ids(names),
                 time=acc.steps * st.dt, path_length=acc.plen, phi_max=acc.phi.max(1),
                 phi_pairs=acc.phi, pair_ids=names, vm_worst=acc.vm, theta_max=acc.theta_max,
                 xtip_max=acc.xtip_max, left_bounds=acc.left, first_contact=acc.first,
                 contact_time=acc.ncontact * st.dt, final_rms=rms_misalignment(task, acc.q),
                 q_final=acc.q, steps=acc.steps, events=np.array([len(c) - 1 for c in acc.codes]),
                 ambiguous=np.zeros(len(q), int), reason=acc.reason,
                 wall_s=_time.perf_counter() - wall)
    r.penetration = np.maximum(acc.pen, 0.0)
    r.hole_dv = acc.hole_dv
    return r


def free_twist(task: Task, A, wrench_B, q, *, nominal_frame: str = "tool", steps: int = 5,
               settings: MjSettings | None = None) -> np.ndarray:
    """The MuJoCo model's body twist (body frame, body origin) in free space under an
    external body wrench w at the body origin, after ``steps`` steps from pose q: the
    self-test of the wrist, which must give t0_B + A·w (docs/theory.md §16.4).

    >>> from admlib.geometry import rect_task
    >>> t = free_twist(rect_task(2), np.diag([1.0, 0.5, 0.25]), [0.2, 0.4, -0.8], [0, 9, 0])
    >>> np.round(t, 6).tolist()
    [0.2, -0.8, -0.2]
    """
    st = settings or MjSettings()
    A, _ = _check(task, A, None, nominal_frame, st)
    eng = _Engine(task, A, task.mu, nominal_frame, st)
    mj, m, d = eng.mj, eng.m, eng.d
    w = np.asarray(wrench_B, float)
    mj.mj_resetData(m, d)
    d.qpos[:] = [0.0, *np.asarray(q, float)]
    d.qvel[0] = eng.v_hole
    d.ctrl[:] = eng.ctrl
    for _ in range(steps):
        th = d.qpos[3]
        c, s = math.cos(th), math.sin(th)
        d.qfrc_applied[1:] = [c * w[0] - s * w[1], s * w[0] + c * w[1], w[2]]   # body → world
        mj.mj_step(m, d)
    # the step's velocity is solved in the body frame at the step's start pose (c, s)
    vx, vyr, om = d.qvel[1], d.qvel[2] - d.qvel[0], d.qvel[3]
    return np.array([c * vx + s * vyr, -s * vx + c * vyr, om])
