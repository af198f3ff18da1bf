"""The Monte Carlo rollouts of the insertion chapter (notebooks/08-insertion.ipynb), as
data: loading them, per-path columns, re-simulated paths and the examples the figures
draw.  The chapter's statistics are :mod:`admlib.figures.insertion_stats`, its tables
and prose :mod:`admlib.figures.insertion_report`, its figures
:mod:`admlib.figures.insertion_plots`; the simulators and the rollout cache are
:mod:`admlib.simulate` (physics only).

A rollout file is one task (shape, AR, μ) under one admittance kind, one nominal frame
(``tool``: t0 = (0, −1, 0) in the body frame, a move along the peg's axis; ``world``: a
Cartesian move straight down, docs/theory.md §1, §16.1) and one engine
(``quasistatic``, :func:`admlib.simulate.simulate`; ``mujoco``,
:mod:`admlib.simulate.mjengine`).  Every file of a task starts from the same poses: a
MuJoCo file of 200 starts holds the first 200 of the quasi-static 1,000
(:mod:`admlib.simulate.starts`), which :meth:`MonteCarlo.starts` checks by digest.
Times are in nominal-speed units (W of nominal travel), lengths in peg widths W, φ in
the units of t = t0 + A·W·φ with a11 = 1 (docs/theory.md §1, §5, §9).

- **Certified.** A selected admittance is certified on a task when its run record is
  optimal with no certification violation and its design covers the task's μ (the
  velocity record's μ is the task's; the friction record's μ_max ≥ μ).  The
  certificate is in the ``tool`` frame, the thesis's.
"""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..paths import SMOKE_CACHE
from ..simulate.admittances import DATA_DIR, KINDS, THESIS_KINDS, TUNE_RATIOS, rcc_admittance
from ..simulate.core import OUTCOMES, simulate
from ..simulate.montecarlo import (ENGINES, FRAMES, MC_KINDS, MC_STARTS, load_rollouts,
                                   mc_specs, run_rollouts, spec_starts)
from ..simulate.rollfile import columns, starts_digest, summary_row

__all__ = ["SMOKE_AR", "SMOKE_STARTS", "SMOKE_MJ_STARTS", "MJ_STARTS", "PATH_AR", "PATH_MU",
           "NAMES", "FRAME_NAMES", "ENGINE_NAMES", "MonteCarlo", "specs", "load", "failures",
           "excursions", "strip_starts", "rcc_sensitivity"]

SMOKE_AR = (3.0, 6.0)        # AR of the smoke run cache (admlib.figures.SMOKE_AR)
SMOKE_STARTS = 12            # quasi-static starts per smoke file
SMOKE_MJ_STARTS = 4          # MuJoCo starts per smoke file (the first of the 12)
MJ_STARTS = 200              # MuJoCo starts per file of the full set
PATH_AR, PATH_MU = 6.0, 0.3  # the task of the path strips and the animations
NAMES = {"velocity": "velocity-selected", "friction": "friction-selected", "rcc": "RCC",
         "identity": "identity", "rcc-tuned": "tuned RCC", "insertion": "insertion-designed"}
FRAME_NAMES = {"tool": "tool frame (along the peg's axis)",
               "world": "world frame (straight down)"}
ENGINE_NAMES = {"quasistatic": "quasi-static", "mujoco": "MuJoCo"}
_ORDER = {0: ("rect", "tri", "stake"), 3: KINDS, 4: FRAMES, 5: ENGINES}


class MonteCarlo:
    """The cached rollout documents of a set of specs, keyed
    (shape, AR, μ, kind, frame, engine); every accessor takes ``frame`` (default
    ``tool``) and ``engine`` (default ``quasistatic``) by keyword."""

    def __init__(self, pairs, data_dir, smoke=False, strict=True):
        self.data_dir = Path(data_dir)
        self.smoke = smoke
        self.strict = strict      # False (allow_missing): a figure says what it cannot draw
        self.docs = {self._key(s): d for s, d in pairs}
        # the starts the files were made from (their count and seed, not the request's)
        self.specs = {self._key(s): replace(s, starts=d["starts"]["n"], seed=d["starts"]["seed"])
                      for s, d in pairs}
        self._cols, self._rec, self._paths, self._starts = {}, {}, {}, {}

    @staticmethod
    def _key(s):
        return (s.shape, s.ar, s.mu, s.admittance, s.frame, s.engine)

    def __len__(self):
        return len(self.docs)

    def _axis(self, i):
        vals = {k[i] for k in self.docs}
        return tuple(sorted(vals, key=lambda v: _ORDER[i].index(v) if i in _ORDER else v))

    shapes = property(lambda self: self._axis(0))
    ars = property(lambda self: self._axis(1))
    mus = property(lambda self: self._axis(2))
    kinds = property(lambda self: self._axis(3))
    frames = property(lambda self: self._axis(4))
    engines = property(lambda self: self._axis(5))

    def tasks(self):
        return sorted({k[:3] for k in self.docs}, key=lambda k: (self.shapes.index(k[0]), k[1], k[2]))

    def has(self, shape, ar, mu, kind, frame="tool", engine="quasistatic"):
        return (shape, ar, mu, kind, frame, engine) in self.docs

    def doc(self, shape, ar, mu, kind, frame="tool", engine="quasistatic") -> dict:
        return self.docs[(shape, ar, mu, kind, frame, engine)]

    def cols(self, shape, ar, mu, kind, frame="tool", engine="quasistatic") -> dict:
        key = (shape, ar, mu, kind, frame, engine)
        if key not in self._cols:
            self._cols[key] = columns(self.docs[key])
        return self._cols[key]

    def row(self, shape, ar, mu, kind, frame="tool", engine="quasistatic") -> dict:
        return summary_row(self.docs[(shape, ar, mu, kind, frame, engine)])

    def rows(self) -> list[dict]:
        return [summary_row(d) for d in self.docs.values()]

    def record(self, shape, ar, mu, kind):
        """The run record a selected kind's A came from (None for the other kinds)."""
        if kind not in ("velocity", "friction"):
            return None
        key = (shape, ar, mu, kind)
        if key not in self._rec:
            from ..records import read_record
            d = next(d for k, d in self.docs.items() if k[:4] == key)
            p = self.data_dir / d["admittance"]["source"]
            if not p.exists():
                raise FileNotFoundError(f"the run record {p} of the {kind} rollouts of {shape} AR "
                                        f"{ar:g} μ {mu:g} is gone: the rollouts are stale, run "
                                        "`make rollouts`")
            self._rec[key] = read_record(p)
        return self._rec[key]

    def certified(self, shape, ar, mu, kind) -> bool:
        rec = self.record(shape, ar, mu, kind)
        if rec is None or rec["result"]["status"] != "optimal":
            return False
        if rec.get("certification", {}).get("violations", 1):
            return False
        if kind == "velocity":
            return abs(rec["task"]["mu"] - mu) < 1e-9
        return rec["result"]["mu_max"] >= mu - 1e-9

    def reproducible(self, shape, ar, mu) -> bool:
        """Whether the task's files pair start by start, and how that is known: True when
        the current start protocol (:func:`admlib.simulate.montecarlo.spec_starts`)
        redraws every file's starts (each file's digest is that of the first n of the
        task's largest draw); False when it does not but every file holds the same n and
        digest (paired by row, but no path can be re-simulated).  Files of a task with
        other starts than each other are a ValueError naming one: nothing pairs them."""
        key = (shape, ar, mu)
        if key not in self._starts:
            mine = {k: s for k, s in self.specs.items() if k[:3] == key}
            if not mine:
                raise KeyError(f"no rollouts of {shape} AR {ar:g} μ {mu:g}")
            big = max(mine.values(), key=lambda s: s.starts)
            q = spec_starts(big)
            if all(starts_digest(q[:s.starts]) == self.docs[k]["starts"]["digest"]
                   for k, s in mine.items()):
                self._starts[key] = q
            else:
                ids = {k: (s.starts, self.docs[k]["starts"]["digest"]) for k, s in mine.items()}
                first = next(iter(ids.values()))
                k = next((k for k, v in ids.items() if v != first), None)
                if k is not None:
                    raise ValueError(f"the starts of {mine[k].label()} are not those of the "
                                     f"task's other files (digest): the files do not pair; "
                                     "recompute with `make rollouts`")
                self._starts[key] = None
        return self._starts[key] is not None

    def starts(self, shape, ar, mu) -> np.ndarray:
        """The task's starts (N, 3), N the largest file's count, redrawn by the current
        start protocol; ValueError when that does not reproduce the files' starts
        (:meth:`reproducible`)."""
        if not self.reproducible(shape, ar, mu):
            raise ValueError(f"the cached starts of {shape} AR {ar:g} μ {mu:g} are not those the "
                             "current start protocol draws (digest): their paths cannot be "
                             "re-simulated; recompute with `make rollouts`")
        return self._starts[(shape, ar, mu)]

    def _simulate(self, shape, ar, mu, kind, frame, ks, record=False):
        d = self.docs[(shape, ar, mu, kind, frame, "quasistatic")]
        st = {k: v for k, v in d["settings"].items() if k != "record"}
        task = self.specs[(shape, ar, mu, kind, frame, "quasistatic")].task()
        return task, simulate(task, np.array(d["admittance"]["matrix"]),
                              self.starts(shape, ar, mu)[np.asarray(ks)], record=record, **st)

    def path(self, shape, ar, mu, kind, k, frame="tool"):
        """The quasi-static path of start k (re-simulated with the cached A and settings):
        a dict of ``time``, ``q``, ``state`` with the run's outcome and reason."""
        key = (shape, ar, mu, kind, int(k), frame)
        if key not in self._paths:
            task, r = self._simulate(shape, ar, mu, kind, frame, [int(k)], record=True)
            p = dict(r.paths[0])
            p.update(outcome=r.outcomes[0], reason=r.reason[0], states=r.states[0],
                     left=bool(r.left_bounds[0]), task=task, kind=kind, k=int(k), frame=frame)
            self._paths[key] = p
        return self._paths[key]

    def places(self, shape, ar, mu, kind, ks, frame="tool", engine="quasistatic") -> list[str]:
        """Where the paths of starts ``ks`` stopped, from their recorded final poses:
        "on the flat top beyond the chamfer" (the peg's lowest vertex at the top's
        height), "on the chamfer's outer corner" (the peg touches it), "on the chamfer"
        (the tip above the mouth), "in the hole", or "before any contact"."""
        from ..geometry import peg_world, tip_world
        ks = np.asarray(ks, int)
        if not len(ks):
            return []
        c = self.cols(shape, ar, mu, kind, frame, engine)
        task = self.specs[(shape, ar, mu, kind, frame, engine)].task()
        qf = np.stack([c["x_final"], c["y_final"], c["theta_final"]], 1)[ks]
        top = task.fixed[:, 1].max()
        pegs = peg_world(task, qf)                                # (K, n, 2)
        low = pegs[..., 1].min(-1)
        b = task.chamfer_half_width
        edge = np.full(len(ks), np.inf)          # distance of the chamfer's outer corners to the peg
        for cx in (-b, b):
            a, e = pegs, np.roll(pegs, -1, axis=1)
            d = e - a
            u = np.clip(np.einsum("kni,kni->kn", np.array([cx, top]) - a, d)
                        / np.einsum("kni,kni->kn", d, d), 0, 1)
            edge = np.minimum(edge, np.linalg.norm(a + u[..., None] * d - [cx, top], axis=-1).min(-1))
        out = []
        tol = 1e-4                               # the final poses are stored to 6 digits
        for j, k in enumerate(ks):
            if not np.isfinite(c["first_contact"][k]) and c["outcome"][k] != 1:
                out.append("before any contact")
            elif low[j] >= top - tol:
                out.append("on the flat top beyond the chamfer")
            elif edge[j] < tol:
                out.append("on the chamfer's outer corner")
            elif tip_world(task, qf[j])[1] > 0:
                out.append("on the chamfer")
            else:
                out.append("in the hole")
        return out


def specs(smoke=False, kinds=None) -> list:
    """Chapter 8's specs: the kinds of ``THESIS_KINDS`` (smoke: the four of ``MC_KINDS``;
    rcc-tuned's tuning is too long for a smoke run), or ``kinds``, in both frames, quasi-static with
    :data:`MC_STARTS` starts and MuJoCo with :data:`MJ_STARTS` (smoke: AR
    :data:`SMOKE_AR`, :data:`SMOKE_STARTS` and :data:`SMOKE_MJ_STARTS`)."""
    kinds = kinds or (MC_KINDS if smoke else THESIS_KINDS)
    kw = dict(ars=SMOKE_AR) if smoke else {}
    n_qs, n_mj = (SMOKE_STARTS, SMOKE_MJ_STARTS) if smoke else (MC_STARTS, MJ_STARTS)
    return (mc_specs(kinds=kinds, frames=FRAMES, starts=n_qs, **kw)
            + mc_specs(kinds=kinds, frames=FRAMES, starts=n_mj, engine="mujoco", **kw))


def load(data_dir=None, *, smoke=False, recompute=False, allow_missing=False, log=None,
         kinds=None):
    """The chapter's rollouts (:func:`specs`).  ``smoke``: computed here into the smoke
    run cache (its runs computed too, through :func:`admlib.figures.load_runs`);
    otherwise the full set from ``data_dir`` (default data/), computed if
    ``recompute``, missing files skipped if ``allow_missing`` and an error naming them
    and ``make rollouts`` otherwise."""
    log = log or (lambda m: None)
    sp = specs(smoke, kinds)
    if smoke:
        from .runs import load_runs
        data_dir = Path(data_dir) if data_dir else SMOKE_CACHE
        for s in ("rect", "tri", "stake"):
            load_runs(s, data_dir, smoke=True)
        with ThreadPoolExecutor(max_workers=1) as ex:
            run_rollouts(sp, data_dir, executor=ex, progress=False, log=log)
    else:
        data_dir = Path(data_dir) if data_dir else DATA_DIR
        if recompute:
            run_rollouts(sp, data_dir, log=log)
    pairs = load_rollouts(sp, data_dir, missing="skip" if allow_missing else "raise")
    return MonteCarlo(pairs, data_dir, smoke, strict=not allow_missing)


def failures(mc: MonteCarlo, kinds=("velocity", "friction"), places=False) -> list[dict]:
    """Every failed quasi-static path of a certified admittance in the tool frame (the
    certificate's): task, kind, start index, outcome, reason, last state, whether it
    left the bounds, its peak |θ| and |x_T|, and with ``places`` where it stopped."""
    out = []
    for t in mc.tasks():
        for k in kinds:
            if not mc.has(*t, k) or not mc.certified(*t, k):
                continue
            c = mc.cols(*t, k)
            for j in np.nonzero(c["outcome"] != 0)[0]:
                out.append({"task": t, "kind": k, "start": int(j),
                            "outcome": OUTCOMES[c["outcome"][j]],
                            "reason": c["reason_text"][j], "last_state": c["last_state_text"][j],
                            "left": bool(c["left_bounds"][j]),
                            "theta_max": float(c["theta_max"][j]),
                            "xtip_max": float(c["xtip_max"][j])})
    if places:
        for key in dict.fromkeys((f["task"], f["kind"]) for f in out):
            f = [x for x in out if (x["task"], x["kind"]) == key]
            for x, w in zip(f, mc.places(*key[0], key[1], [x["start"] for x in f])):
                x["place"] = w
    return out


def excursions(mc: MonteCarlo, frame="tool") -> list[dict]:
    """Per task and admittance (quasi-static, one frame): share of paths leaving the
    certified bounds, the share leaving by θ (|θ| > the θ bound) and by x_T, and the
    95th percentile and largest |θ| (degrees) and |x_T| (W) of the paths that left."""
    out = []
    for t in mc.tasks():
        for k in mc.kinds:
            if not mc.has(*t, k, frame):
                continue
            d, c = mc.doc(*t, k, frame), mc.cols(*t, k, frame)
            b = d["task"]["bounds"]
            th, xb = float(np.max(np.abs(b["theta"]))), float(np.max(np.abs(b["x_tip"])))
            L = c["left_bounds"]
            thd = np.degrees(c["theta_max"][L])
            out.append({"task": t, "kind": k, "n": len(L), "left": float(L.mean()),
                        "by_theta": float(np.mean(c["theta_max"] > th + 1e-9)),
                        "by_x": float(np.mean(c["xtip_max"] > xb + 1e-9)),
                        "theta_p95": float(np.percentile(thd, 95)) if L.any() else None,
                        "theta_max": float(thd.max()) if L.any() else None,
                        "xtip_max": float(c["xtip_max"][L].max()) if L.any() else None,
                        "theta_bound": math.degrees(th), "x_bound": xb})
    return out


def strip_starts(mc: MonteCarlo, shape, ar=PATH_AR, mu=PATH_MU, frame="tool") -> list[int]:
    """Three starts to draw: the one furthest out on x_T, the most tilted, and the one
    whose velocity and friction outcomes or times from contact differ most."""
    from ..geometry import tip_world
    q = mc.starts(shape, ar, mu)
    task = next(s for k, s in mc.specs.items() if k[:3] == (shape, ar, mu)).task()
    k1 = int(np.argmax(np.abs(tip_world(task, q)[:, 0])))
    k2 = int(np.argmax(np.abs(q[:, 2]) - 10.0 * (np.arange(len(q)) == k1)))
    k3 = (k1 + k2 + 1) % len(q)
    if mc.has(shape, ar, mu, "velocity", frame) and mc.has(shape, ar, mu, "friction", frame):
        cv, cf = mc.cols(shape, ar, mu, "velocity", frame), mc.cols(shape, ar, mu, "friction", frame)
        d = np.abs((cv["time"] - cv["first_contact"]) - (cf["time"] - cf["first_contact"]))
        ok_v, ok_f = cv["outcome"] == 0, cf["outcome"] == 0
        d = np.where(ok_v != ok_f, np.inf, np.where(ok_v & ok_f, d, np.nan))  # one assembles: first
        d[[k1, k2]] = np.nan
        score = np.nan_to_num(d, nan=-1.0, posinf=1e300)
        if (score >= 0).any():
            k3 = int(np.argmax(score))
    return [k1, k2, k3]


def _tuning_rows(mc, depth):
    out = []
    for k, d in mc.docs.items():
        tu = d["admittance"].get("tuning")
        if k[3] != "rcc-tuned" or k[5] != "quasistatic" or not tu:
            continue
        for g in tu["grid"]:
            if abs(g["depth"] - depth) < 1e-9:
                out.append({"shape": k[0], "ar": k[1], "mu": k[2], "frame": k[4],
                            "ratio": g["ratio"], "n": tu["starts"],
                            "assembled": round(g["success_rate"] * tu["starts"]),
                            "time_median": g["time_median"], "source": "tuning starts"})
    return out


def rcc_sensitivity(mc: MonteCarlo, ratios=TUNE_RATIOS, depth=1.0, starts=2) -> list[dict]:
    """The RCC's assembled count against its angular ratio ρ = K_θ/(K_x·W²)
    (a_θ = a_x/(ρ·W²)), the compliance centre ``depth`` peg lengths below the
    top-centre (1: the tip), per task and frame, quasi-static: read from the tuned
    RCC's tuning grids where the set has them (their own tuning starts,
    :mod:`admlib.simulate.tuning`), else simulated here on the first ``starts`` starts
    of each task at the set's lowest μ (a smoke set has no tuned RCC, and simulates its
    first task only).  Rows {shape, ar, mu, frame, ratio, n, assembled, time_median
    (median insertion time of the assembled), source}."""
    rows = _tuning_rows(mc, depth)
    if rows:
        return sorted(rows, key=lambda r: (mc.tasks().index((r["shape"], r["ar"], r["mu"])),
                                           mc.frames.index(r["frame"]), r["ratio"]))
    out = []
    tasks = [t for t in mc.tasks() if t[2] == mc.mus[0] and (mc.strict or mc.reproducible(*t))]
    for t in tasks[:1] if mc.smoke else tasks:
        for frame in mc.frames:
            d = next((d for k, d in mc.docs.items() if k[:3] == t and k[4:] == (frame, "quasistatic")),
                     None)
            if d is None:
                continue
            task = next(s for k, s in mc.specs.items() if k[:3] == t).task()
            st = {k: v for k, v in d["settings"].items() if k != "record"}   # the files' own
            q = mc.starts(*t)[:starts]
            for rho in ratios:
                res = simulate(task, rcc_admittance(task, angular=1.0 / rho, depth=depth * task.length),
                               q, **st)
                ti = res.insertion_time[np.isfinite(res.insertion_time)]
                out.append({"shape": t[0], "ar": t[1], "mu": t[2], "frame": frame,
                            "ratio": float(rho), "n": len(q), "assembled": int(np.sum(res.outcome == 0)),
                            "time_median": float(np.median(ti)) if len(ti) else None,
                            "source": "the first starts"})
    return out
