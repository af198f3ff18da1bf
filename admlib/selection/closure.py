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
   ``rounds`` rounds; or a round *stalls*: it fails no fewer training paths (and some)
   than the round before, so the configurations added did not help.  (On the 24
   designs of ``data/runs/*/insertion/`` before this rule, the rounds it cuts, after
   round 1 of rect AR 2 μ 0.7 and round 2 of rect AR 6 and 12 μ 0.7, were none of them
   closed or kept.)  The configurations added from earlier rounds' paths steer the
   search, but an A is judged on its own paths, not on poses only an earlier A reached;
5. judge the known admittances (``extra_seeds``) on their own paths the same way, and
   take the closed candidate that ``minimise`` names.  A known admittance is simulated
   first from the first :data:`SCREEN` training starts of each frame, all of them in one
   batch; one that fails a path there cannot be closed and goes no further (its entry
   counts those ``starts``), the others are simulated from the rest of the starts.  The
   visited configurations of a candidate that failed a path are not evaluated
   (``violating`` None): it cannot be closed.  The pick: ``time`` (the default), the least
   median time from the first contact over its assembled training paths (the larger of
   the frames'; a difference below :data:`TIME_TIE` is a tie, broken by the worst Vm),
   or ``vm``, the least worst Vm.  With none closed: the candidate with the fewest
   training failures, then the least worst Vm; the screened-out candidates are then
   simulated from every training start first (:func:`_complete`), so the counts compared
   are over the same starts.  The rounds' searches minimise the worst
   Vm; the time criterion picks among the candidates, it is not searched over A
   (docs/theory.md §17.9 measures why Vm alone does not track the time).
6. if no candidate is closed and every one fails some training path, climb the RCC
   ladder (:data:`RCC_LADDER`): remote centre compliances from the top of
   ``rcc-tuned``'s grid (ρ 300, there judged on 40 tuning starts in one frame) up,
   ρ = K_θ/(K_x·W²) at each rung and the compliance
   centre at each of :data:`admlib.simulate.admittances.TUNE_DEPTHS`, every rung's
   admittances simulated from all the training starts in every frame (one batch, no
   screen: a batch's time goes mostly into its longest paths, and a rung's RCCs are
   expected to assemble) and judged as the rounds are; an RCC equal to a candidate
   already judged (rcc-tuned) takes its judgement.  The climb stops at the first rung
   where one fails no training path.  This is a search that simulates, for tasks whose paths reach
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
# training starts (per frame) a known admittance is first simulated from (step 5 of the
# module doc): one that fails a path there cannot be closed
SCREEN = 50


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


def _failures(res) -> dict:
    """Training failures per frame of {frame: Rollouts}."""
    return {f: int(np.sum(np.asarray(r.outcome) != 0)) for f, r in res.items()}


def _tfc_median(res) -> float:
    """The median time from the first contact over the assembled paths, the larger over
    the frames (inf where a frame assembled none)."""
    tfc = [r.time_from_contact[np.isfinite(r.time_from_contact)] for r in res.values()]
    return max((float(np.median(t)) if len(t) else math.inf) for t in tfc)


def _own_paths(task, ext: InsertionProblem, grid: ConfigSet, params, res,
               visited: bool = True) -> dict:
    """An A judged on its own paths: ``certified`` (feasible on the unassembled extremals
    and the grid), the training ``failures`` per frame, its visited configurations
    ``vis``, the violating ones ``bad`` (worst first) and which of those are ``wedge``d;
    ``closed`` when certified, no path failed and none violates; ``vm_worst``.  With
    ``visited`` false, an A that failed a path is not evaluated at its visited
    configurations (it cannot be closed): ``vis`` and ``bad`` are None."""
    p = np.asarray(params, float)[None]
    fails = _failures(res)
    vis, bad, wedge = None, np.zeros(0, int), np.zeros(0, bool)
    if visited or not any(fails.values()):
        parts = [v for v in (visited_configs(task, r) for r in res.values()) if v is not None]
        vis = ConfigSet.concat(parts) if parts else None
        if vis is not None:
            bad = worst_rows(evaluate_insertion(p, ext, vis), ext, len(vis))
            # a wedged configuration rests under every A: it is not added (no selection
            # can meet it); the configurations on the way there are
            wedge = wedged(vis.wn[bad], vis.wt[bad], vis.nc[bad], task.mu)
    else:
        bad = None
    ev = evaluate_insertion(p, ext)
    certified = bool(ev.feasible[0] and evaluate_insertion(p, ext, grid).feasible[0])
    return {"failures": fails, "tfc_median": _tfc_median(res),
            "vis": vis, "visited": int(len(vis) if vis is not None else 0),
            "bad": bad, "wedge": wedge, "certified": certified, "vm_worst": float(ev.worst[0]),
            "closed": (certified and bad is not None and not len(bad)
                       and not any(fails.values()))}


def _judge_all(task, ext, grid, sources, As, train, frames, max_steps,
               screen: int = SCREEN) -> list:
    """Admittances judged on their own training paths, as the rounds are, all simulated in
    one batch: a candidate entry per A, named by ``sources``.  Each is simulated first
    from the first ``screen`` training starts (per frame); one that fails a path there
    cannot be closed and goes no further (its ``failures`` and ``tfc_median`` count
    those ``starts``); the others from the rest of the starts too.  The visited
    configurations of an A that failed a path are not evaluated (``violating`` None)."""
    out = []
    if not len(As):
        return out
    n = len(train)
    m = n if not screen or screen >= n else int(screen)
    every = _simulate_all(task, list(As), train[:m], frames, True, max_steps)
    go = [j for j, res in enumerate(every) if m < n and not any(_failures(res).values())]
    if go:
        more = _simulate_all(task, [As[j] for j in go], train[m:], frames, True, max_steps)
        for j, res in zip(go, more):
            every[j] = {f: type(r).concat([r, res[f]]) for f, r in every[j].items()}
    for name, A, res in zip(sources, As, every):
        rep = _own_paths(task, ext, grid, params_from_admittance(A), res, visited=False)
        out.append({"source": name, "admittance": np.asarray(A).tolist(),
                    **{k: rep[k] for k in ("closed", "certified", "failures", "vm_worst",
                                           "tfc_median")},
                    "starts": len(next(iter(res.values()))),
                    "violating": None if rep["bad"] is None else int(len(rep["bad"]))})
    return out


def _complete(task, cands, train, frames, max_steps) -> None:
    """The candidates screened out on fewer than all training starts, simulated from all
    of them: their ``failures`` and ``tfc_median`` then count every start (the pick
    among candidates none of which is closed compares those)."""
    short = [c for c in cands if c["starts"] < len(train)]
    if not short:
        return
    every = _simulate_all(task, [np.array(c["admittance"]) for c in short], train, frames,
                          False, max_steps)
    for c, res in zip(short, every):
        c.update(failures=_failures(res), tfc_median=_tfc_median(res), starts=len(train))


def _judge_seeds(task, ext, grid, known, train, frames, max_steps, screen=SCREEN) -> list:
    """The known admittances judged on their own training paths, as the rounds are."""
    return _judge_all(task, ext, grid, [f"seed {i}" for i in range(len(known))], known, train,
                      frames, max_steps, screen)


def _rcc_ladder(task, ext, grid, train, frames, max_steps, ratios, log, judged=()) -> list:
    """Step 6 of the module doc: the rungs' RCCs judged on their own training paths, up
    to the first rung where one fails no training path.  An RCC equal to a candidate
    already ``judged`` (rcc-tuned is one of the first rung's) takes its judgement, not
    simulated again: the same A from the same starts has the same paths (to the rounding
    of a batch's products, :func:`admlib.simulate.simulate_many`)."""
    from ..simulate.admittances import TUNE_DEPTHS, rcc_admittance
    out = []
    for rho in ratios:
        names = [f"rcc ladder (ratio {rho:g}, depth {d:g} L)" for d in TUNE_DEPTHS]
        As = [rcc_admittance(task, angular=1.0 / rho, depth=d * task.length) for d in TUNE_DEPTHS]
        same = [next((c for c in [*judged, *out] if np.array_equal(c["admittance"], A)), None)
                for A in As]
        new = [j for j, c in enumerate(same) if c is None]
        fresh = iter(_judge_all(task, ext, grid, [names[j] for j in new], [As[j] for j in new],
                                train, frames, max_steps, 0))
        rung = [next(fresh) if c is None else {**c, "source": n} for n, c in zip(names, same)]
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


def _round_entry(rnd, sel, n_ext, added, rep, log):
    """Round ``rnd``'s entry of the record (its search ``sel``, its constraint set's size:
    ``n_ext`` extremals and the ``added`` configurations; the judgement ``rep`` of its
    own paths), logged."""
    constraint = n_ext + (0 if added is None else len(added))
    log(f"round {rnd}: search {sel.status}, certified {rep['certified']}, worst Vm "
        f"{sel.vm_worst:.4f}, failures {rep['failures']}, {rep['visited']} visited, "
        f"{len(rep['bad'])} violating ({int(rep['wedge'].sum())} wedged)")
    return {"round": rnd, "status": sel.status, "vm_worst": sel.vm_worst,
            "constraint": int(constraint), "certified": rep["certified"],
            "closed": rep["closed"], "failures": rep["failures"],
            "tfc_median": rep["tfc_median"], "visited": rep["visited"],
            "violating": int(len(rep["bad"])), "wedged": int(rep["wedge"].sum()),
            "admittance": sel.admittance.tolist()}


def close_over_paths(task: Task, *, frames=FRAMES, phi_max: float | None = None,
                     u_min: float = U_MIN, train_starts: int = 200, seed: int = 1,
                     rounds: int = 4, add: int = 64, max_steps: int = 20000,
                     keep: str = "all", extra_seeds=None, select_kw: dict | None = None,
                     minimise: str = "time", ladder=RCC_LADDER, screen: int = SCREEN,
                     log=lambda m: None) -> Closure:
    """The loop of the module doc.  ``keep``: ``all`` accumulates the added configurations
    over the rounds; ``current`` keeps only those the last A's paths visited (an active
    set: a pose an earlier A reached and the last one does not is dropped).
    ``extra_seeds``: admittances (m, 3, 3) that start every round's search (with the last
    round's A); ``select_kw``: passed to :func:`select_insertion` (``size``, ``maxiter``,
    ``rounds``, ``grid``); ``ladder``: the RCC ladder's ratios (step 6; empty: none);
    ``screen``: the training starts per frame the known admittances are screened on
    (step 5; 0: none)."""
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
        out.append(_round_entry(rnd, sel, len(ext.constraint), added, rep, log))
        if rep["closed"]:
            status = "closed"
            break
        bad = rep["bad"][~rep["wedge"]]
        fails = sum(rep["failures"].values())
        # stalled: the configurations added last round did not cut the training failures
        stalled = rnd > 0 and fails > 0 and fails >= sum(out[-2]["failures"].values())
        if rnd == rounds or not len(bad) or stalled:
            status = "open" if rep["certified"] else "infeasible"
            if stalled:
                log(f"round {rnd}: no fewer training failures than round {rnd - 1}: stopped")
            break                    # failures no configuration explains: left open
        new = rep["vis"].subset(bad[:add]).with_use("constraint")
        added = new if added is None or keep == "current" else ConfigSet.concat([added, new])
        seeds = np.concatenate([sel.admittance[None], known])
    t = time.perf_counter()
    cands = [{"source": f"round {r['round']}", **{k: r[k] for k in (
        "admittance", "certified", "closed", "failures", "violating", "vm_worst", "tfc_median")},
        "starts": len(train)} for r in out]
    cands += _judge_seeds(task, ext, kw["grid"], known, train, frames, max_steps, screen)
    timings["seeds"] = time.perf_counter() - t
    if (len(ladder) and not any(c["closed"] for c in cands)
            and all(sum(c["failures"].values()) for c in cands)):
        t = time.perf_counter()
        cands += _rcc_ladder(task, ext, kw["grid"], train, frames, max_steps, ladder, log,
                            cands)
        timings["ladder"] = time.perf_counter() - t
    closed = [c for c in cands if c["closed"]]
    if closed:
        status = "closed"
    else:                           # the pick compares failures over every training start
        t = time.perf_counter()
        _complete(task, cands, train, frames, max_steps)
        timings["complete"] = time.perf_counter() - t
    best = pick(cands, minimise)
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
