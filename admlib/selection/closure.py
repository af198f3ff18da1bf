"""The insertion selection closed over its own paths (issue 17 item 3; docs/theory.md §17.8).

The certified region is where a path *starts*; the paths themselves leave it.  The
loop:

1. select A (:func:`admlib.selection.insertion.select_insertion`);
2. simulate training starts under A in every approach frame (``admlib.simulate``, full
   Coulomb friction, the pessimistic branch where it is indeterminate), recording every
   step's pose and held set;
3. evaluate the selection's margins (error reduction, Coulomb uniqueness, the force
   bound) at every visited contact configuration, in every frame; the worst violators
   (at most ``add`` a round) join the constraint set, except wedged ones
   (:func:`admlib.uniqueness.wedged`: at rest under every A, so no selection can meet
   them; the configurations on the path there can be);
4. select again, from the last A, until an A is *closed*: certified on the unassembled
   extremals (:func:`admlib.selection.insertion.unassembled`) and the grid, no training
   path fails, and no configuration its own paths visit violates a margin; or
   ``rounds`` rounds.  The configurations added from earlier rounds' paths steer the
   search, but an A is judged on its own paths, not on poses only an earlier A reached;
5. judge the known admittances (``extra_seeds``) on their own paths the same way, and
   take the closed candidate that ``minimise`` names: ``time`` (the default), the least
   median time from the first contact over its assembled training paths (the larger of
   the frames'; a difference below :data:`TIME_TIE` is a tie, broken by the worst Vm),
   or ``vm``, the least worst Vm.  With none closed: the candidate with the fewest
   training failures, then the least worst Vm.  The rounds' searches minimise the worst
   Vm; the time criterion picks among the candidates, it is not searched over A
   (docs/theory.md §17.9 measures why Vm alone does not track the time).
6. if no candidate is closed and every one fails some training path, climb the RCC
   ladder (:data:`RCC_LADDER`): remote centre compliances from the top of
   ``rcc-tuned``'s grid (ρ 300, there judged on 40 tuning starts in one frame) up,
   ρ = K_θ/(K_x·W²) at each rung and the compliance
   centre at each of :data:`admlib.simulate.admittances.TUNE_DEPTHS`, every rung's
   admittances simulated from the same training starts in every frame (one batch) and
   judged as the rounds are; the climb stops at the first rung where one fails no
   training path.  This is a search that simulates, for tasks whose paths reach
   configurations the loop's searches cannot meet (rect AR 6 and 12 μ 0.7,
   docs/theory.md §17.9).
   The ladder itself certifies nothing: its candidates are judged as every other, and
   one is ``closed`` only when it passes the same test (certified, no training failure,
   no visited configuration violating a margin).

Then :func:`validate` simulates fresh starts (another seed stream) and reports the
success count with the exact (Clopper–Pearson) 95 % upper bound on the failure rate:
with no failure in n starts it is 1 − 0.05^(1/n), below 0.1 % from n = 2,995.

Training, validation and the rollout sets of chapter 8 draw from separate seed streams
(``np.random.SeedSequence([seed, STREAM])``), so no start is shared.

>>> round(failure_upper_bound(0, 3000), 6), round(failure_upper_bound(3, 1000), 4)
(0.000998, 0.0077)
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import beta

from ..configs import ConfigSet
from ..contact import analyse, certification_grid
from ..geometry import Task
from ..screws import params_from_admittance
from ..uniqueness import FRAMES, wedged
from .insertion import (InsertionProblem, InsertionSelection, U_MIN, evaluate_insertion,
                        select_insertion, unassembled, worst_rows)

__all__ = ["MINIMISE", "TIME_TIE", "RCC_LADDER", "pick", "Closure", "Validation", "close_over_paths", "visited_configs", "validate",
           "validation_starts",
           "failure_upper_bound", "TRAIN_STREAM", "VALIDATION_STREAM"]

MINIMISE = ("time", "vm")   # what picks among the closed candidates (close_over_paths)
TIME_TIE = 0.01             # W of travel: median training times this close are a tie
TRAIN_STREAM, VALIDATION_STREAM = 17_001, 17_002     # seed streams apart from chapter 8's
# ρ = K_θ/(K_x·W²) of the RCC ladder's rungs (step 6 of the module doc): from the top of
# rcc-tuned's grid (admlib.simulate.admittances.TUNE_RATIOS) up, by about √10 a rung
RCC_LADDER = (300.0, 1000.0, 3000.0)


def failure_upper_bound(failures: int, n: int, level: float = 0.95) -> float:
    """Exact one-sided upper confidence bound on a failure rate (Clopper–Pearson)."""
    if n <= 0:
        return 1.0
    return 1.0 if failures >= n else float(beta.ppf(level, failures + 1, n - failures))


def _starts(task: Task, n: int, seed: int, stream: int) -> np.ndarray:
    from ..simulate.starts import draw_starts
    return draw_starts(task, n, np.random.default_rng(np.random.SeedSequence([seed, stream])))


def validation_starts(task: Task, n: int, seed: int = 1) -> np.ndarray:
    """The n fresh starts :func:`validate` draws (their own seed stream)."""
    return _starts(task, n, seed, VALIDATION_STREAM)


def visited_configs(task: Task, res) -> ConfigSet:
    """Every recorded contact configuration (held set ≠ free) of recorded rollouts, and
    each path's last (the held set an event chose at the stopping pose, such as a rest
    on two contacts, is in no step's record), once each (poses rounded to 1e-12), as a
    constraint set."""
    ids, qs = [], []
    for k, pth in enumerate(res.paths):
        for s, q in [*zip(pth["state"], pth["q"]), (res.states[k][-1], res.q_final[k])]:
            if s and s != "free":
                ids.append(s)
                qs.append(q)
    if not ids:
        return None
    q = np.array(qs, float)
    key = [f"{s}|{r}" for s, r in zip(ids, map(tuple, np.round(q, 12)))]
    _, first = np.unique(np.array(key), return_index=True)
    first = np.sort(first)
    return ConfigSet.from_ids(task, [ids[i] for i in first], q[first])


@dataclass
class Closure:
    """What :func:`close_over_paths` found: the last selection, its status (``closed``:
    certified on the unassembled extremals and the grid, no training path failed and no
    configuration its own paths visit violates a margin; ``open``: certified, but the
    rounds ran out or failures remain that no visited configuration explains;
    ``infeasible``: the last A is not certified on the extremals), the round log and the
    configurations added (state, q, use).  ``candidates``: every round's A, every
    known admittance and every RCC of the ladder's rungs judged on its own training paths; ``admittance``: the closed one
    ``minimise`` picks (``chosen`` names it), else the one with the fewest training
    failures.  The search of a round may be infeasible on
    the configurations added from earlier rounds' paths while its own A is closed: the
    closure is judged on the A's own paths."""

    status: str
    selection: InsertionSelection
    rounds: list
    added: ConfigSet | None
    train_starts: int
    seed: int
    timings: dict = field(default_factory=dict)
    candidates: list = field(default_factory=list)
    chosen: str = ""
    admittance: np.ndarray | None = None


def _simulate(task, A, starts, frames, record, max_steps):
    """{frame: Rollouts} of one A: every frame in one batch (:func:`simulate_many`)."""
    return _simulate_all(task, [A], starts, frames, record, max_steps)[0]


def _simulate_all(task, As, starts, frames, record, max_steps):
    """[{frame: Rollouts}] of several A from the same starts, all in one batch."""
    from ..simulate import simulate_many
    return simulate_many(task, As, starts, frames=frames, record=record, max_steps=max_steps)


def _own_paths(task, ext: InsertionProblem, grid: ConfigSet, params, res) -> dict:
    """An A judged on its own paths: ``certified`` (feasible on the unassembled extremals
    and the grid), the training ``failures`` per frame, its visited configurations
    ``vis``, the violating ones ``bad`` (worst first) and which of those are ``wedge``d;
    ``closed`` when certified, no path failed and none violates; ``vm_worst``."""
    p = np.asarray(params, float)[None]
    fails = {f: int(np.sum(np.asarray(r.outcome) != 0)) for f, r in res.items()}
    tfc = [r.time_from_contact[np.isfinite(r.time_from_contact)] for r in res.values()]
    # the median time from the first contact over the assembled training paths, the larger
    # over the frames (inf where a frame assembled none)
    t_med = max((float(np.median(t)) if len(t) else math.inf) for t in tfc)
    parts = [v for v in (visited_configs(task, r) for r in res.values()) if v is not None]
    vis = ConfigSet.concat(parts) if parts else None
    bad, wedge = np.zeros(0, int), np.zeros(0, bool)
    if vis is not None:
        bad = worst_rows(evaluate_insertion(p, ext, vis), ext, len(vis))
        # a wedged configuration rests under every A: it is not added (no selection
        # can meet it); the configurations on the way there are
        wedge = wedged(vis.wn[bad], vis.wt[bad], vis.nc[bad], task.mu)
    ev = evaluate_insertion(p, ext)
    certified = bool(ev.feasible[0] and evaluate_insertion(p, ext, grid).feasible[0])
    return {"failures": fails, "tfc_median": t_med,
            "vis": vis, "visited": int(len(vis) if vis is not None else 0),
            "bad": bad, "wedge": wedge, "certified": certified, "vm_worst": float(ev.worst[0]),
            "closed": certified and not len(bad) and not any(fails.values())}


def _judge_all(task, ext, grid, sources, As, train, frames, max_steps) -> list:
    """Admittances judged on their own training paths, as the rounds are, all simulated in
    one batch: a candidate entry per A, named by ``sources``."""
    out = []
    if not len(As):
        return out
    every = _simulate_all(task, list(As), train, frames, True, max_steps)
    for name, A, res in zip(sources, As, every):
        rep = _own_paths(task, ext, grid, params_from_admittance(A), res)
        out.append({"source": name, "admittance": np.asarray(A).tolist(),
                    **{k: rep[k] for k in ("closed", "certified", "failures", "vm_worst",
                                           "tfc_median")},
                    "violating": int(len(rep["bad"]))})
    return out


def _judge_seeds(task, ext, grid, known, train, frames, max_steps) -> list:
    """The known admittances judged on their own training paths, as the rounds are."""
    return _judge_all(task, ext, grid, [f"seed {i}" for i in range(len(known))], known, train,
                      frames, max_steps)


def _rcc_ladder(task, ext, grid, train, frames, max_steps, ratios, log) -> list:
    """Step 6 of the module doc: the rungs' RCCs judged on their own training paths, up
    to the first rung where one fails no training path."""
    from ..simulate.admittances import TUNE_DEPTHS, rcc_admittance
    out = []
    for rho in ratios:
        As = [rcc_admittance(task, angular=1.0 / rho, depth=d * task.length) for d in TUNE_DEPTHS]
        rung = _judge_all(task, ext, grid, [f"rcc ladder (ratio {rho:g}, depth {d:g} L)"
                                            for d in TUNE_DEPTHS], As, train, frames, max_steps)
        out += rung
        log(f"RCC ladder, ratio {rho:g}: training failures "
            + ", ".join(f"depth {d:g} L {c['failures']}" for d, c in zip(TUNE_DEPTHS, rung)))
        if any(not sum(c["failures"].values()) for c in rung):
            break
    return out


def pick(cands: list, minimise: str = "time") -> dict:
    """The candidate the design keeps: of the closed ones, the least median training time
    (``time``; times within :data:`TIME_TIE` are a tie, broken by the worst Vm) or the
    least worst Vm (``vm``); with none closed, the one that failed the fewest training
    paths, then the least worst Vm (so a worse last round is not taken).

    >>> c = [dict(source="a", closed=True, tfc_median=5.0, vm_worst=0.5, failures={"tool": 0}),
    ...      dict(source="b", closed=True, tfc_median=4.0, vm_worst=0.9, failures={"tool": 0})]
    >>> pick(c)["source"], pick(c, "vm")["source"]
    ('b', 'a')
    """
    closed = [c for c in cands if c["closed"]]
    if not closed:
        return min(cands, key=lambda c: (sum(c["failures"].values()), c["vm_worst"]))
    if minimise == "time":
        return min(closed, key=lambda c: (round(c["tfc_median"] / TIME_TIE), c["vm_worst"]))
    return min(closed, key=lambda c: c["vm_worst"])


def close_over_paths(task: Task, *, frames=FRAMES, phi_max: float | None = None,
                     u_min: float = U_MIN, train_starts: int = 200, seed: int = 1,
                     rounds: int = 4, add: int = 64, max_steps: int = 20000,
                     keep: str = "all", extra_seeds=None, select_kw: dict | None = None,
                     minimise: str = "time", ladder=RCC_LADDER, log=lambda m: None) -> Closure:
    """The loop of the module doc.  ``keep``: ``all`` accumulates the added configurations
    over the rounds; ``current`` keeps only those the last A's paths visited (an active
    set: a pose an earlier A reached and the last one does not is dropped).
    ``extra_seeds``: admittances (m, 3, 3) that start every round's search (with the last
    round's A); ``select_kw``: passed to :func:`select_insertion` (``size``, ``maxiter``,
    ``rounds``, ``grid``); ``ladder``: the RCC ladder's ratios (step 6; empty: none)."""
    if keep not in ("all", "current"):
        raise ValueError(f"keep must be 'all' or 'current', got {keep!r}")
    if minimise not in MINIMISE:
        raise ValueError(f"minimise must be one of {', '.join(MINIMISE)}, got {minimise!r}")
    kw = dict(select_kw or {})
    timings = {"select": 0.0, "simulate": 0.0, "visited": 0.0}
    t = time.perf_counter()
    an = analyse(task)
    train = _starts(task, train_starts, seed, TRAIN_STREAM)
    timings["states"] = time.perf_counter() - t
    known = np.zeros((0, 3, 3)) if extra_seeds is None else np.asarray(extra_seeds, float)
    ext = InsertionProblem(task, unassembled(task, an.constraint), an.velocity, tuple(frames),
                           phi_max, u_min)
    kw["grid"] = unassembled(task, kw.get("grid") or certification_grid(task, an.states))
    added, seeds, out, status = None, known, [], "open"
    for rnd in range(rounds + 1):
        t = time.perf_counter()
        sel = select_insertion(task, frames=frames, phi_max=phi_max, u_min=u_min, seed=seed,
                               extra_seeds=seeds, extra=added, analysis=an, **kw)
        timings["select"] += time.perf_counter() - t
        t = time.perf_counter()
        res = _simulate(task, sel.admittance, train, frames, True, max_steps)
        timings["simulate"] += time.perf_counter() - t
        t = time.perf_counter()
        rep = _own_paths(task, ext, kw["grid"], sel.params, res)
        timings["visited"] += time.perf_counter() - t
        out.append({"round": rnd, "status": sel.status, "vm_worst": sel.vm_worst,
                    "constraint": int(len(ext.constraint) + (len(added) if added is not None else 0)),
                    "certified": rep["certified"], "closed": rep["closed"],
                    "failures": rep["failures"], "tfc_median": rep["tfc_median"],
                    "visited": rep["visited"], "violating": int(len(rep["bad"])),
                    "wedged": int(rep["wedge"].sum()), "admittance": sel.admittance.tolist()})
        log(f"round {rnd}: search {sel.status}, certified {rep['certified']}, worst Vm "
            f"{sel.vm_worst:.4f}, failures {rep['failures']}, {rep['visited']} visited, "
            f"{len(rep['bad'])} violating ({int(rep['wedge'].sum())} wedged)")
        if rep["closed"]:
            status = "closed"
            break
        bad = rep["bad"][~rep["wedge"]]
        if rnd == rounds or not len(bad):
            status = "open" if rep["certified"] else "infeasible"
            break                    # failures no configuration explains: left open
        new = rep["vis"].subset(bad[:add]).with_use("constraint")
        added = new if added is None or keep == "current" else ConfigSet.concat([added, new])
        seeds = np.concatenate([sel.admittance[None], known])
    t = time.perf_counter()
    cands = [{"source": f"round {r['round']}", **{k: r[k] for k in (
        "admittance", "certified", "closed", "failures", "violating", "vm_worst", "tfc_median")}}
        for r in out]
    cands += _judge_seeds(task, ext, kw["grid"], known, train, frames, max_steps)
    timings["seeds"] = time.perf_counter() - t
    if (len(ladder) and not any(c["closed"] for c in cands)
            and all(sum(c["failures"].values()) for c in cands)):
        t = time.perf_counter()
        cands += _rcc_ladder(task, ext, kw["grid"], train, frames, max_steps, ladder, log)
        timings["ladder"] = time.perf_counter() - t
    best = pick(cands, minimise)
    closed = [c for c in cands if c["closed"]]
    if closed:
        status = "closed"
    log(f"chosen: {best['source']} (worst Vm {best['vm_worst']:.4f}; closed: "
        f"{', '.join(c['source'] for c in closed) or 'none'})")
    return Closure(status, sel, out, added, train_starts, seed, timings, cands,
                   best["source"], np.array(best["admittance"]))


@dataclass
class Validation:
    """Fresh-start success of one A per frame: ``n``, ``assembled``, outcome counts, the
    95 % upper bound on the failure rate, the peak φ and the median time from the first
    contact over the assembled paths."""

    n: int
    seed: int
    by_frame: dict

    def passed(self, rate: float = 1e-3) -> bool:
        return all(v["failure_upper_95"] < rate for v in self.by_frame.values())


def validate(task: Task, A, *, frames=FRAMES, n: int = 3000, seed: int = 1,
             max_steps: int = 20000) -> Validation:
    """Simulate n fresh validation starts (their own seed stream) in every frame."""
    from ..simulate import OUTCOMES
    starts = validation_starts(task, n, seed)
    res = _simulate(task, np.asarray(A, float), starts, frames, False, max_steps)
    by = {}
    for f, r in res.items():
        o = np.asarray(r.outcome)
        ok = int(np.sum(o == 0))
        tfc = (np.asarray(r.time) - np.asarray(r.first_contact))[(o == 0) & np.isfinite(r.first_contact)]
        by[f] = {"assembled": ok, "outcomes": {k: int(np.sum(o == i)) for i, k in enumerate(OUTCOMES)},
                 "failure_upper_95": failure_upper_bound(n - ok, n),
                 "phi_max": float(np.nanmax(r.phi_max)) if len(o) else 0.0,
                 "time_from_contact_median": float(np.median(tfc)) if len(tfc) else None}
    return Validation(n, seed, by)
