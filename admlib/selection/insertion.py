"""A first `insertion` selection (issue 17; docs/theory.md §17.7): the least worst-case Vm
subject to error reduction, Coulomb uniqueness and a contact-force bound, for the tool
and/or the world approach.

At every configuration of the constraint set, for every approach frame:

- at every friction corner (docs/theory.md §5), the full Coulomb model
  (:func:`admlib.motion.resolve_coulomb`) has exactly one consistent mode, a slide or
  free motion, and that motion closes every vertex on home at m ≥ m_min (§6);
- at μ' = μ (exact for [0, μ]², §17.2–§17.4), neither rest nor a pivot is possible:
  the uniqueness margin u ≥ ``u_min``;
- with ``phi_max``, every contact force φ ≤ φ_max at every corner (§17.5).

The objective is the largest, over the frames, of the worst Vm over the velocity
extremals at μ' = μ under the Coulomb motion.  The search is SciPy's differential
evolution over the five Cholesky parameters (a population evaluated in one vectorised
call, as in :mod:`admlib.selection.evolve`), seeded with the admittances known for the
task and the lower bound's seeds, then a pattern search; then the dense certification
grid (:func:`admlib.contact.certification_grid`) is checked in every frame and its worst
violators join the constraint set (exchange, §8), for a few rounds.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution

from ..configs import ConfigSet
from ..contact import analyse, certification_grid
from ..geometry import Task
from ..metric import ideal_twist, second_moments, velocity_metric
from ..motion import MODE_BOTH, MODE_FREE, MODE_ONE, MODE_TWO, resolve_coulomb
from ..reduction import corner_list, margin, margin_matrix
from ..screws import admittance_from_params, params_from_admittance
from ..uniqueness import FRAMES, nominal_twists, uniqueness_margins
from .bound import bound_seeds
from .problem import BOUND_HI, BOUND_LO, INVALID_MARGIN, PARAM_HI, PARAM_LO

__all__ = ["InsertionProblem", "InsertionEvaluation", "evaluate_insertion", "worst_rows", "unassembled",
           "select_insertion", "InsertionSelection", "U_MIN"]

U_MIN = 0.01          # default least uniqueness margin (sine of an angle, or radians)
_SLIDES = (MODE_FREE, MODE_ONE, MODE_TWO, MODE_BOTH)
_KINDS = ("reduction", "uniqueness", "force")


@dataclass
class InsertionProblem:
    """The constraint and velocity sets, the approach frames, and the bounds."""

    task: Task
    constraint: ConfigSet
    velocity: ConfigSet
    frames: tuple = FRAMES
    phi_max: float | None = None
    u_min: float = U_MIN
    evaluations: int = 0
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        for f in self.frames:
            if f not in FRAMES:
                raise ValueError(f"nominal frame must be one of {FRAMES}, got {f!r}")
        if self.phi_max is not None and not (np.isfinite(self.phi_max) and self.phi_max > 0):
            raise ValueError(f"force bound phi_max must be a finite number > 0, got {self.phi_max!r}")
        self._S = second_moments(self.task.peg)
        self._ti = ideal_twist(self.task, self.velocity.q) if len(self.velocity) else None

    def data(self, cs: ConfigSet, frame: str):
        """(t0_B (K, 3), margin matrix) of a set in a frame, cached by identity."""
        key = (id(cs), frame)
        if key not in self._cache:
            self._cache[key] = (cs, nominal_twists(cs.q, frame, self.task.t0),
                                margin_matrix(self.task.peg, cs.q))
        return self._cache[key][1:]


@dataclass
class InsertionEvaluation:
    """``worst`` (C,): the objective; ``violation`` (C,); per constraint kind
    (``reduction``, ``uniqueness``, ``force``) the least margin (C, F, K) over corners,
    −inf where the Coulomb motion is not unique or not a slide (``reduction``)."""

    worst: np.ndarray
    violation: np.ndarray
    margins: dict
    vm: np.ndarray

    @property
    def feasible(self):
        return self.violation <= 0

    def key(self):
        return np.where(self.violation > 0, 1e6 + self.violation, self.worst)


def _set_margins(A, prob: InsertionProblem, cs: ConfigSet, frame: str):
    """Margins (C, K) of each kind in one frame: reduction and force at the worst corner,
    uniqueness at μ."""
    task = prob.task
    t0, (E, home) = prob.data(cs, frame)
    C, K = len(A), len(cs)
    red = np.full((C, K), np.inf)
    frc = np.full((C, K), np.inf)
    for n in (1, 2):
        rows = np.nonzero(cs.nc == n)[0]
        if not len(rows):
            continue
        for c in corner_list(task.mu, cs.nc[rows]):
            m = resolve_coulomb(A, cs.wn[rows], cs.wt[rows], n, t0[rows], c)
            ok = (m.count == 1) & np.isin(m.mode, _SLIDES)
            r = margin(task.peg, None, m.t, matrix=(E[rows], home[rows]))
            # error reduction is imposed in contact; free motion (every contact
            # unloaded by t0, whatever A is) is exempt (docs/theory.md §6, §17.7)
            r = np.where(m.mode == MODE_FREE, np.inf, r)
            red[:, rows] = np.minimum(red[:, rows], np.where(ok, r, -np.inf))
            if prob.phi_max is not None:
                f = 1.0 - m.phi.max(-1) / prob.phi_max
                frc[:, rows] = np.minimum(frc[:, rows], np.where(ok, f, -np.inf))
    uni = uniqueness_margins(A, cs.wn, cs.wt, cs.nc, t0, task.mu)
    return {"reduction": red, "uniqueness": uni, "force": frc}


def _violation(margins: dict, prob: InsertionProblem):
    """Σ max(0, bound − margin), invalid motions at INVALID_MARGIN, margins capped at
    bound + 1 (as :func:`admlib.selection.problem.evaluate`)."""
    bounds = {"reduction": prob.task.margin_min, "uniqueness": prob.u_min, "force": 0.0}
    v = 0.0
    for kind, m in margins.items():
        b = bounds[kind]
        mc = np.clip(m, INVALID_MARGIN, b + 1.0)
        mc = np.where(m == -np.inf, 2.0 * INVALID_MARGIN, mc)   # invalid: worse than any
        v = v + np.maximum(0.0, b - mc).sum(axis=(1, 2))
    return v


def evaluate_insertion(params, prob: InsertionProblem, cs: ConfigSet | None = None):
    """Evaluate a population of parameter rows (C, 5) in one vectorised call per frame
    and friction corner (``cs``: another constraint set, e.g. the certification grid)."""
    P = np.atleast_2d(np.asarray(params, float))
    A = admittance_from_params(P)
    prob.evaluations += len(P)
    cs = prob.constraint if cs is None else cs
    per = [_set_margins(A, prob, cs, f) for f in prob.frames]
    margins = {k: np.stack([d[k] for d in per], 1) for k in _KINDS}
    vs = prob.velocity
    vm = np.zeros((len(P), len(prob.frames), len(vs)))
    for j, f in enumerate(prob.frames):
        if len(vs):
            t0, _ = prob.data(vs, f)
            mot = resolve_coulomb(A, vs.wn, vs.wt, vs.nc, t0, prob.task.mu)
            vm[:, j] = velocity_metric(mot.t, prob._ti[None], prob.task.peg, moments=prob._S)
    worst = vm.max(axis=(1, 2)) if len(vs) else np.zeros(len(P))
    return InsertionEvaluation(worst, _violation(margins, prob), margins, vm)


def _pattern(prob, p0, rng, *, step=0.2, min_step=1e-4, maxiter=150):
    """Derivative-free descent of the feasibility-first key: poll ±Δ along a random
    orthonormal basis (one vectorised call of 10), move to the best or halve Δ."""
    p = np.clip(np.asarray(p0, float), BOUND_LO, BOUND_HI)
    k = evaluate_insertion(p[None], prob).key()[0]
    delta = step
    for _ in range(maxiter):
        if delta < min_step:
            break
        Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
        cand = np.clip(p + delta * np.vstack([Q.T, -Q.T]), BOUND_LO, BOUND_HI)
        keys = evaluate_insertion(cand, prob).key()
        i = int(np.argmin(keys))
        if keys[i] < k - 1e-15 * max(1.0, abs(k)):
            p, k, delta = cand[i], keys[i], min(2.0 * delta, 1.0)
        else:
            delta *= 0.5
    return p


def _search(prob, init, seed, *, size, maxiter):
    """Differential evolution from ``init`` (filled to ``size`` with uniform draws), then
    the pattern search from its best."""
    rng = np.random.default_rng(seed)
    init = np.clip(np.atleast_2d(init), BOUND_LO, BOUND_HI)
    uniq = np.unique(np.round(init, 12), axis=0)[:size]
    pop = np.vstack([uniq, rng.uniform(PARAM_LO, PARAM_HI, (max(size - len(uniq), 5), 5))])
    res = differential_evolution(lambda x: evaluate_insertion(x.T, prob).key(),
                                 list(zip(BOUND_LO, BOUND_HI)), init=pop, seed=rng,
                                 vectorized=True, updating="deferred", maxiter=maxiter,
                                 tol=1e-10, atol=1e-12, polish=False, mutation=(0.5, 1.0),
                                 recombination=0.7)
    return _pattern(prob, res.x, rng)


@dataclass
class InsertionSelection:
    """What :func:`select_insertion` found.  ``binding``: the worst violated
    configurations of the last grid check (state, q, frame, kind, margin)."""

    status: str
    params: np.ndarray
    admittance: np.ndarray
    vm_worst: float
    vm_by_frame: dict
    margins: dict
    grid_violations: int
    binding: list
    rounds: list
    timings: dict
    evaluations: int
    frames: tuple
    phi_max: float | None


def _binding(ev: InsertionEvaluation, prob, cs: ConfigSet, n: int = 3):
    """The n worst violations of each kind of one candidate's evaluation on ``cs``
    (``excess`` = margin − bound; None for a motion that is not a unique slide)."""
    bounds = {"reduction": prob.task.margin_min, "uniqueness": prob.u_min, "force": 0.0}
    ids, out = cs.ids, []
    for kind, m in ev.margins.items():
        rows = []
        for j, f in enumerate(prob.frames):
            bad = np.nonzero(~(m[0, j] >= bounds[kind]))[0]
            rows += [(float(m[0, j, k] - bounds[kind]), k, f) for k in bad]
        rows.sort(key=lambda r: r[0] if np.isfinite(r[0]) else -1e9)
        out += [{"state": ids[k], "q": cs.q[k].tolist(), "frame": f, "kind": kind,
                 "excess": v if np.isfinite(v) else None} for v, k, f in rows[:n]]
    return out


def worst_rows(ev, prob, n):
    """Indices of the n worst violated configurations (any kind, any frame)."""
    bounds = {"reduction": prob.task.margin_min, "uniqueness": prob.u_min, "force": 0.0}
    score = None
    for kind, m in ev.margins.items():
        s = np.where(m[0] == -np.inf, -1e9, m[0] - bounds[kind]).min(0)
        score = s if score is None else np.minimum(score, s)
    bad = np.nonzero(score < 0)[0]
    return bad[np.argsort(score[bad], kind="stable")][:n]


def unassembled(task: Task, cs: ConfigSet) -> ConfigSet:
    """The configurations of ``cs`` that are not yet assembled, y_T > y_s (docs/theory.md
    §3): an insertion is over at y_s, so what the motion does below it is no constraint
    of the insertion design (the thesis's extremal sets reach y_T = 0)."""
    keep = np.nonzero(cs.q[:, 1] > task.y_assembled)[0]
    return cs if len(keep) == len(cs) else cs.subset(keep)


def select_insertion(task: Task, *, frames=FRAMES, phi_max: float | None = None,
                     u_min: float = U_MIN, seed: int = 1, extra_seeds=None,
                     size: int = 30, maxiter: int = 40, rounds: int = 3,
                     grid=None, extra: ConfigSet | None = None,
                     analysis=None) -> InsertionSelection:
    """Select A for the insertion (module docstring) on the thesis's extremal set, with
    the certification grid checked by exchange.  ``extra_seeds``: admittances (m, 3, 3)
    known for the task; ``grid``: the check set (default the dense certification grid);
    ``extra``: configurations added to the constraint set (the visited ones of
    :mod:`admlib.selection.closure`); ``analysis``: the task's :func:`analyse`, if known."""
    timings = {}
    t = time.perf_counter()
    an = analyse(task) if analysis is None else analysis
    grid = unassembled(task, certification_grid(task, an.states) if grid is None else grid)
    timings["states"] = time.perf_counter() - t
    cons = unassembled(task, an.constraint)
    cons = cons if extra is None or not len(extra) else ConfigSet.concat([cons, extra])
    prob = InsertionProblem(task, cons, an.velocity, tuple(frames), phi_max, u_min)
    t = time.perf_counter()
    init = [bound_seeds(task, an.velocity, task.mu, seed=seed)]
    if extra_seeds is not None and len(extra_seeds):
        init.append(np.array([params_from_admittance(a) for a in extra_seeds]))
    init = np.vstack([s for s in init if s is not None and len(s)])
    timings["seeds"] = time.perf_counter() - t
    p, log = None, []
    for rnd in range(rounds + 1):
        t = time.perf_counter()
        start = init if p is None else np.vstack([p, init])
        p = _search(prob, start, seed + 1000 * rnd, size=size,
                    maxiter=maxiter if rnd == 0 else max(10, maxiter // 3))
        timings["search"] = timings.get("search", 0.0) + time.perf_counter() - t
        t = time.perf_counter()
        ev_g = evaluate_insertion(p[None], prob, grid)
        timings["grid"] = timings.get("grid", 0.0) + time.perf_counter() - t
        ev_c = evaluate_insertion(p[None], prob)
        bad = worst_rows(ev_g, prob, 64)
        log.append({"round": rnd, "constraint": len(prob.constraint),
                    "feasible": bool(ev_c.feasible[0]), "vm_worst": float(ev_c.worst[0]),
                    "grid_violations": int(len(worst_rows(ev_g, prob, len(grid))))})
        if not len(bad) or rnd == rounds:
            break
        prob.constraint = ConfigSet.concat([prob.constraint,
                                            grid.subset(bad).with_use("certification")])
    ev = evaluate_insertion(p[None], prob)
    status = "optimal" if ev.feasible[0] and log[-1]["grid_violations"] == 0 else "infeasible"
    least = {k: float(np.min(v[0])) for k, v in ev_g.margins.items()}
    # the binding configurations: of the constraint set where it is violated, else the grid's
    binding = _binding(ev, prob, prob.constraint) if not ev.feasible[0] else _binding(ev_g, prob, grid)
    return InsertionSelection(status, p, admittance_from_params(p), float(ev.worst[0]),
                              {f: float(ev.vm[0, j].max()) for j, f in enumerate(prob.frames)},
                              least, log[-1]["grid_violations"], binding,
                              log, timings, prob.evaluations, tuple(frames), phi_max)
