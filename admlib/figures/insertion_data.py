"""The Monte Carlo rollouts of the insertion chapter (notebooks/08-insertion.ipynb), as data:
loading them, per-task statistics and the examples the figures draw.  The chapter's tables
and prose are :mod:`admlib.figures.insertion_report`, its figures
:mod:`admlib.figures.insertion_plots`; the simulator and the rollout cache are
:mod:`admlib.simulate` (physics only).

Every number the chapter states comes from here, computed from the cached per-path
columns (:mod:`admlib.simulate.montecarlo`) or from paths re-simulated from their
cached starts.  Times are in nominal-speed units, lengths in peg widths W.

- **Fair times.** Starts are drawn at random heights up to 24.5 W above the hole, so
  the time from the start is mostly free fall, the same for every admittance from the
  same start.  The tables give it (``time``) and the time from the first contact
  (``from contact``); the paired comparison uses the starts both admittances assembled.
- **Certified.** A selected admittance is certified on a task when its run record is
  optimal with no certification violation and its design covers the task's μ (the
  velocity record's μ is the task's; the friction record's μ_max ≥ μ).
"""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..paths import SMOKE_CACHE
from ..simulate.admittances import DATA_DIR, KINDS, rcc_admittance
from ..simulate.core import OUTCOMES, simulate
from ..simulate.montecarlo import load_rollouts, mc_specs, run_rollouts, spec_starts
from ..simulate.rollfile import columns, starts_digest, summary_row

__all__ = ["SMOKE_AR", "SMOKE_STARTS", "PATH_AR", "PATH_MU", "NAMES", "MonteCarlo", "load",
           "speed_table", "failures", "excursions", "strip_starts", "rcc_sensitivity"]

SMOKE_AR = (3.0, 6.0)        # AR of the smoke run cache (admlib.figures.SMOKE_AR)
SMOKE_STARTS = 24
PATH_AR, PATH_MU = 6.0, 0.3  # the task of the path strips and the animations
NAMES = {"velocity": "velocity-selected", "friction": "friction-selected", "rcc": "RCC",
         "identity": "identity"}


class MonteCarlo:
    """The cached rollout documents of a set of specs, keyed (shape, AR, μ, kind)."""

    def __init__(self, pairs, data_dir, smoke=False):
        self.data_dir = Path(data_dir)
        self.smoke = smoke
        self.docs = {(s.shape, s.ar, s.mu, s.admittance): d for s, d in pairs}
        # the starts the files were made from (their count and seed, not the request's)
        self.specs = {(s.shape, s.ar, s.mu, s.admittance):
                      replace(s, starts=d["starts"]["n"], seed=d["starts"]["seed"]) for s, d in pairs}
        self._cols, self._rec, self._paths, self._starts = {}, {}, {}, {}

    def __len__(self):
        return len(self.docs)

    def _axis(self, i):
        return tuple(sorted({k[i] for k in self.docs}, key=lambda v: (
            ("rect", "tri", "stake").index(v) if i == 0 else KINDS.index(v) if i == 3 else v)))

    shapes = property(lambda self: self._axis(0))
    ars = property(lambda self: self._axis(1))
    mus = property(lambda self: self._axis(2))
    kinds = property(lambda self: self._axis(3))

    def tasks(self):
        return sorted({k[:3] for k in self.docs}, key=lambda k: (self.shapes.index(k[0]), k[1], k[2]))

    def has(self, shape, ar, mu, kind):
        return (shape, ar, mu, kind) in self.docs

    def cols(self, shape, ar, mu, kind) -> dict:
        key = (shape, ar, mu, kind)
        if key not in self._cols:
            self._cols[key] = columns(self.docs[key])
        return self._cols[key]

    def row(self, shape, ar, mu, kind) -> dict:
        return summary_row(self.docs[(shape, ar, mu, kind)])

    def rows(self) -> list[dict]:
        return [summary_row(d) for d in self.docs.values()]

    def record(self, shape, ar, mu, kind):
        """The run record a selected kind's A came from (None for rcc and identity)."""
        key = (shape, ar, mu, kind)
        if kind not in ("velocity", "friction"):
            return None
        if key not in self._rec:
            from ..records import read_record
            p = self.data_dir / self.docs[key]["admittance"]["source"]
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

    def vm_at(self, shape, ar, mu, kind):
        """Worst Vm of a selected kind's A at the task's μ over its record's
        configurations (:func:`admlib.records.recompute`)."""
        rec = self.record(shape, ar, mu, kind)
        if rec is None:
            return None
        if abs(rec["task"]["mu"] - mu) < 1e-9:
            return rec["result"]["vm_worst"]
        from ..records import recompute
        return recompute(rec, mu)["vm_worst"]

    def starts(self, shape, ar, mu) -> np.ndarray:
        key = (shape, ar, mu)
        if key not in self._starts:
            k, spec = next((k, s) for k, s in self.specs.items() if k[:3] == key)
            q = spec_starts(spec)
            if starts_digest(q) != self.docs[k]["starts"]["digest"]:
                raise ValueError(f"the starts of {spec.label()} do not reproduce the cached "
                                 f"ones (digest); recompute with `make rollouts`")
            self._starts[key] = q
        return self._starts[key]

    def path(self, shape, ar, mu, kind, k):
        """The recorded path of start k (re-simulated with the cached A and settings):
        a dict of ``time``, ``q``, ``state`` with the run's outcome and reason."""
        key = (shape, ar, mu, kind, int(k))
        if key not in self._paths:
            d = self.docs[key[:4]]
            spec = self.specs[key[:4]]
            st = {k2: v for k2, v in d["settings"].items() if k2 != "record"}
            r = simulate(spec.task(), np.array(d["admittance"]["matrix"]),
                         self.starts(shape, ar, mu)[int(k)][None], record=True, **st)
            p = dict(r.paths[0])
            p.update(outcome=r.outcomes[0], reason=r.reason[0], states=r.states[0],
                     left=bool(r.left_bounds[0]), task=spec.task(), kind=kind, k=int(k))
            self._paths[key] = p
        return self._paths[key]


    def places(self, shape, ar, mu, kind, ks) -> list[str]:
        """Where the paths of starts ``ks`` stopped (re-simulated in one batch): "before
        any contact" (out of bounds in the free fall), "on the flat top beyond the
        chamfer" (the peg's lowest vertex at the top's height), "on the chamfer's outer
        corner" (the peg touches it), "on the chamfer" (the tip above the mouth) or "in
        the hole"."""
        from ..geometry import peg_world, tip_world
        if not len(ks):
            return []
        d, spec = self.docs[(shape, ar, mu, kind)], self.specs[(shape, ar, mu, kind)]
        task = spec.task()
        st = {k: v for k, v in d["settings"].items() if k != "record"}
        r = simulate(task, np.array(d["admittance"]["matrix"]),
                     self.starts(shape, ar, mu)[np.asarray(ks)], **st)
        top = task.fixed[:, 1].max()
        pegs = peg_world(task, r.q_final)                         # (K, n, 2)
        low = pegs[..., 1].min(-1)
        b = task.chamfer_half_width
        edge = np.full(len(ks), np.inf)          # distance of the chamfer's outer corners to the peg
        for cx in (-b, b):
            a, e = pegs, np.roll(pegs, -1, axis=1)
            d = e - a
            u = np.clip(np.einsum("kni,kni->kn", np.array([cx, top]) - a, d)
                        / np.einsum("kni,kni->kn", d, d), 0, 1)
            gap = np.linalg.norm(a + u[..., None] * d - [cx, top], axis=-1).min(-1)
            edge = np.minimum(edge, gap)
        out = []
        for j in range(len(ks)):
            if not np.isfinite(r.first_contact[j]) and r.outcome[j] != 1:
                out.append("before any contact")
            elif low[j] >= top - 1e-6:
                out.append("on the flat top beyond the chamfer")
            elif edge[j] < 1e-6:
                out.append("on the chamfer's outer corner")
            elif tip_world(task, r.q_final[j])[1] > 0:
                out.append("on the chamfer")
            else:
                out.append("in the hole")
        return out


def load(data_dir=None, *, smoke=False, recompute=False, allow_missing=False, log=None):
    """The chapter's rollouts.  ``smoke``: AR :data:`SMOKE_AR`, :data:`SMOKE_STARTS`
    starts, computed here into the smoke run cache (its runs computed too, through
    :func:`admlib.figures.load_runs`); otherwise the full set from ``data_dir``
    (default data/), computed if ``recompute``, missing files skipped if
    ``allow_missing`` and an error naming them and ``make rollouts`` otherwise."""
    log = log or (lambda m: None)
    if smoke:
        from .runs import load_runs
        data_dir = Path(data_dir) if data_dir else SMOKE_CACHE
        for s in ("rect", "tri", "stake"):
            load_runs(s, data_dir, smoke=True)
        specs = mc_specs(ars=SMOKE_AR, starts=SMOKE_STARTS)
        with ThreadPoolExecutor(max_workers=1) as ex:
            run_rollouts(specs, data_dir, executor=ex, progress=False, log=log)
    else:
        data_dir = Path(data_dir) if data_dir else DATA_DIR
        specs = mc_specs()
        if recompute:
            run_rollouts(specs, data_dir, log=log)
    pairs = load_rollouts(specs, data_dir, missing="skip" if allow_missing else "raise")
    return MonteCarlo(pairs, data_dir, smoke)


def speed_table(mc: MonteCarlo) -> list[dict]:
    """Per task: velocity vs friction times (median, p95; from the start and from the
    first contact), worst Vm at the task's μ, and the paired comparison over the
    starts both assembled (share where velocity was faster from first contact)."""
    out = []
    for t in mc.tasks():
        if not (mc.has(*t, "velocity") and mc.has(*t, "friction")):
            continue
        rv, rf = mc.row(*t, "velocity"), mc.row(*t, "friction")
        cv, cf = mc.cols(*t, "velocity"), mc.cols(*t, "friction")
        both = (cv["outcome"] == 0) & (cf["outcome"] == 0)
        dv = (cv["time"] - cv["first_contact"])[both]
        df = (cf["time"] - cf["first_contact"])[both]
        ok = np.isfinite(dv) & np.isfinite(df)
        diff = dv[ok] - df[ok]
        tie = np.abs(diff) <= 1e-4 * np.maximum(np.abs(df[ok]), 1.0)   # stored to 6 digits
        out.append({"task": t, "vm_velocity": mc.vm_at(*t, "velocity"),
                    "vm_friction": mc.vm_at(*t, "friction"),
                    **{f"{k}_{w}": r[k] for w, r in (("velocity", rv), ("friction", rf))
                       for k in ("time_median", "time_p95", "time_from_contact_median",
                                 "time_from_contact_p95", "success_rate")},
                    "paired": int(ok.sum()),
                    "velocity_faster": float(np.mean((diff < 0) & ~tie)) if ok.any() else None,
                    "velocity_slower": float(np.mean((diff > 0) & ~tie)) if ok.any() else None,
                    "paired_median_diff": float(np.median(diff)) if ok.any() else None})
    return out


def failures(mc: MonteCarlo, kinds=("velocity", "friction"), places=False) -> list[dict]:
    """Every failed path of a certified admittance: task, kind, start index, outcome,
    reason, last state, whether it left the bounds, its peak |θ| and |x_T|, and with
    ``places`` where it stopped (:meth:`MonteCarlo.places`)."""
    out = []
    for t in mc.tasks():
        for k in kinds:
            if not mc.has(*t, k) or not mc.certified(*t, k):
                continue
            d = mc.docs[(*t, k)]
            c = mc.cols(*t, k)
            for j in np.nonzero(c["outcome"] != 0)[0]:
                out.append({"task": t, "kind": k, "start": int(j),
                            "outcome": OUTCOMES[c["outcome"][j]],
                            "reason": d["tables"]["reason"][c["reason"][j]],
                            "last_state": d["tables"]["last_state"][c["last_state"][j]],
                            "left": bool(c["left_bounds"][j]),
                            # a path that jams as it first touches has no first contact time
                            "touched": bool(np.isfinite(c["first_contact"][j])
                                            or c["outcome"][j] == OUTCOMES.index("jammed")),
                            "theta_max": float(c["theta_max"][j]),
                            "xtip_max": float(c["xtip_max"][j])})
    if places:
        for key in dict.fromkeys((f["task"], f["kind"]) for f in out):
            f = [x for x in out if (x["task"], x["kind"]) == key]
            for x, w in zip(f, mc.places(*key[0], key[1], [x["start"] for x in f])):
                x["place"] = w
    return out


def excursions(mc: MonteCarlo) -> list[dict]:
    """Per task and admittance: share of paths leaving the certified bounds, the share
    leaving by θ (|θ| > the θ bound) and by x_T, and the 95th percentile and largest
    |θ| (degrees) and |x_T| reached by the paths that left."""
    out = []
    for t in mc.tasks():
        for k in mc.kinds:
            if not mc.has(*t, k):
                continue
            d, c = mc.docs[(*t, k)], mc.cols(*t, k)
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


def strip_starts(mc: MonteCarlo, shape, ar=PATH_AR, mu=PATH_MU) -> list[int]:
    """Three starts to draw: the one furthest out on x_T, the most tilted, and the one
    whose velocity and friction times from contact differ most (both assembled)."""
    from ..geometry import tip_world
    q = mc.starts(shape, ar, mu)
    task = mc.specs[(shape, ar, mu, mc.kinds[0])].task()
    k1 = int(np.argmax(np.abs(tip_world(task, q)[:, 0])))
    k2 = int(np.argmax(np.abs(q[:, 2]) - 10.0 * (np.arange(len(q)) == k1)))
    k3 = (k1 + k2 + 1) % len(q)
    if mc.has(shape, ar, mu, "velocity") and mc.has(shape, ar, mu, "friction"):
        cv, cf = mc.cols(shape, ar, mu, "velocity"), mc.cols(shape, ar, mu, "friction")
        d = np.abs((cv["time"] - cv["first_contact"]) - (cf["time"] - cf["first_contact"]))
        d[~((cv["outcome"] == 0) & (cf["outcome"] == 0))] = np.nan
        d[[k1, k2]] = np.nan
        if np.isfinite(d).any():
            k3 = int(np.nanargmax(d))
    return [k1, k2, k3]


def rcc_sensitivity(mc: MonteCarlo, ratios=("W", "sqrtWL", "L"), mu=0.3, starts=100) -> list[dict]:
    """The RCC's assembled share at angular compliance a_θ = a_x/ℓ² for ℓ = W, √(W·L)
    and L, on the first ``starts`` cached starts of each shape and AR at μ."""
    out = []
    for shape in mc.shapes:
        for ar in mc.ars:
            if not any(k[:3] == (shape, ar, mu) for k in mc.docs):
                continue
            task = mc.specs[next(k for k in mc.docs if k[:3] == (shape, ar, mu))].task()
            q = mc.starts(shape, ar, mu)[:starts]
            for r in ratios:
                ell2 = {"W": 1.0, "sqrtWL": task.length, "L": task.length ** 2}[r]
                res = simulate(task, rcc_admittance(task, angular=1.0 / ell2), q)
                c = res.counts()
                out.append({"shape": shape, "ar": ar, "ratio": r, "n": len(q),
                            "assembled": c["assembled"] / len(q), "jammed": c["jammed"] / len(q),
                            "time_median": float(np.nanmedian(res.insertion_time))
                            if c["assembled"] else None})
    return out
