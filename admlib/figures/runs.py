"""The cached runs the figures read, and what a figure does when a run is not cached.

- :func:`load_runs` reads a shape's run records (``data/runs``).  With ``smoke=True`` it
  uses the :func:`smoke_specs` set, computing any missing run into the given cache;
  otherwise a missing run is a FileNotFoundError naming it, unless ``recompute`` (run it)
  or ``allow_missing`` (load what exists).
- A record file that exists but cannot be read, or does not validate, is never taken for
  a missing run: it is a :class:`~admlib.records.RecordError` naming the file (with
  ``smoke`` or ``recompute`` the sweep reports it and computes the run again).
- **Allow-missing mode travels with the data**, not in a module flag: a :class:`Runs`
  loaded with ``allow_missing=True`` carries it, and :func:`load_run` returns a
  :class:`MissingRun` for a run that is not cached.  A figure function marked
  :func:`tolerant` given either draws a labelled placeholder where the runs it needs are
  missing (:class:`NoData`); any other error propagates.
"""
from __future__ import annotations

import functools
import sys
from concurrent.futures import Future
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..paths import DATA_DIR, SMOKE_CACHE
from .base import CH6_AR, CH6_MU, SHAPES, SMOKE_AR, SMOKE_GENERATIONS, plt

__all__ = ["NoData", "MissingRun", "Runs", "tolerant", "load_runs", "load_run", "shape_specs",
           "smoke_specs", "record_task", "motion_at"]


def shape_specs(shape: str):
    """The thesis set (docs/theory.md §11) of one shape."""
    from ..sweep import thesis_specs
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    return [s for s in thesis_specs() if s.shape == shape]


def smoke_specs(shape: str):
    """The smoke set: the thesis set at :data:`SMOKE_AR` with few GA generations."""
    return [replace(s, generations=SMOKE_GENERATIONS) for s in shape_specs(shape)
            if any(abs(s.ar - a) < 1e-9 for a in SMOKE_AR)]


class NoData(KeyError):
    """No cached run for what a figure needs."""

    def __str__(self):
        return str(self.args[0]) if self.args else "no cached run"


@dataclass(frozen=True)
class MissingRun:
    """Stands for a run record that is not cached, in allow-missing mode
    (:func:`load_run`): figures given it draw a placeholder naming the run."""

    label: str
    path: Path

    def __str__(self):
        return f"{self.label} is not cached ({self.path})"


class Runs:
    """The cached runs of one shape: records by (objective, two_point, μ, AR).

    ``table(...)`` gives sorted numpy columns; ``record(...)`` one run record; both raise
    :class:`NoData` when no run of the kind asked for is cached.  ``allow_missing``: the
    runs were loaded in allow-missing mode, so a figure of them draws a placeholder for
    the kinds of run that are missing (``missing``: their specs)."""

    def __init__(self, shape: str, pairs, smoke: bool = False, data_dir=None, *,
                 allow_missing: bool = False, missing=()):
        self.shape = shape
        self.smoke = smoke
        self.data_dir = data_dir
        self.allow_missing = bool(allow_missing)
        self.missing = list(missing)
        self._rec = {}
        for spec, rec in pairs:
            if rec["result"]["status"] == "failed":
                raise ValueError(f"{spec.label()}: a failed run has no admittance to draw; "
                                 "leave it out (it counts as missing)")
            self._rec[(spec.objective, spec.two_point, round(spec.mu, 6), round(spec.ar, 6))] = rec
        self._tables = {}

    def __len__(self):
        return len(self._rec)

    def __repr__(self):
        mode = ", allow_missing" if self.allow_missing else ""
        return f"Runs({self.shape!r}, {len(self)} runs, {len(self.missing)} missing{mode})"

    def ars(self, objective="velocity", two_point=True, mu=0.3) -> np.ndarray:
        return np.array(sorted(a for (o, t, m, a) in self._rec
                               if o == objective and t == two_point and m == round(mu, 6)))

    def has(self, mu=0.3, objective="velocity", two_point=True) -> bool:
        """Whether any run of this kind is cached."""
        return len(self.ars(objective, two_point, mu)) > 0

    def _need(self, mu, objective, two_point) -> np.ndarray:
        a = self.ars(objective, two_point, mu)
        if not len(a):
            variant = "" if two_point else " no-two-point"
            raise NoData(f"no {objective}{variant} runs at μ {mu:g} for {self.shape} "
                         f"in {self.data_dir}")
        return a

    def record(self, ar, mu=0.3, objective="velocity", two_point=True) -> dict:
        """The record at the available AR nearest ``ar``."""
        a = self._need(mu, objective, two_point)
        best = float(a[np.argmin(np.abs(a - ar))])
        return self._rec[(objective, two_point, round(mu, 6), best)]

    def table(self, mu=0.3, objective="velocity", two_point=True) -> dict:
        """Columns over AR (sorted): ar, a11…a33, xcc, ycc, vm, lb, gap, mu_max,
        min_margin, status, dominating, violations, two_point_states (whether the task
        has any)."""
        key = (objective, two_point, round(mu, 6))
        if key in self._tables:
            return self._tables[key]
        ars = self._need(mu, objective, two_point)
        cols = {k: [] for k in ("ar", "a11", "a12", "a13", "a22", "a23", "a33", "xcc", "ycc",
                                "vm", "lb", "gap", "mu_max", "min_margin", "status",
                                "dominating", "violations", "two_point_states")}
        for a in ars:
            rec = self._rec[key + (float(a),)]
            r = rec["result"]
            A = r["admittance"]
            cols["ar"].append(float(a))
            for name, (i, j) in (("a11", (0, 0)), ("a12", (0, 1)), ("a13", (0, 2)),
                                 ("a22", (1, 1)), ("a23", (1, 2)), ("a33", (2, 2))):
                cols[name].append(A[i][j])
            cols["xcc"].append(r["compliance_center"][0])
            cols["ycc"].append(r["compliance_center"][1])
            cols["vm"].append(r["vm_worst"])
            cols["lb"].append(r["vm_lower_bound"])
            cols["gap"].append(r["vm_worst"] - r["vm_lower_bound"])
            cols["mu_max"].append(np.nan if r["mu_max"] is None else r["mu_max"])
            cols["min_margin"].append(np.nan if r["min_margin"] is None else r["min_margin"])
            cols["status"].append(r["status"])
            cols["dominating"].append(r["dominating"]["state"])
            cols["violations"].append(rec["certification"]["violations"])
            cols["two_point_states"].append(any(" " in s for s in rec.get("states", [])))
        out = {k: (np.array(v, float) if k not in ("status", "dominating", "two_point_states")
                   else np.array(v)) for k, v in cols.items()}
        self._tables[key] = out
        return out


# ----------------------------------------------------------------------------
# Figures of runs that may be missing
# ----------------------------------------------------------------------------
def _placeholder(name: str, why) -> object:
    fig, ax = plt.subplots(figsize=(6.4, 2.0))
    ax.text(0.5, 0.5, f"{name}: no cached runs yet (allow-missing mode)\n{why}", ha="center",
            va="center", fontsize=8, wrap=True)
    ax.axis("off")
    return fig


def _tolerated(args) -> bool:
    """Whether the arguments are data loaded in allow-missing mode."""
    for x in args:
        if isinstance(x, MissingRun) or (isinstance(x, Runs) and x.allow_missing):
            return True
        if isinstance(x, dict) and any(isinstance(v, Runs) and v.allow_missing
                                       for v in x.values()):
            return True
    return False


def tolerant(kind: str):
    """Mark a figure function whose runs may be missing in allow-missing mode.

    Given a :class:`MissingRun`, the function is not called; for a ``"figure"`` or
    ``"markdown"`` function given data loaded in allow-missing mode, a :class:`NoData` it
    raises (a kind of run not cached) is caught.  Either way it returns, by ``kind``:
    ``"figure"``, a placeholder figure naming what is missing; ``"markdown"``, a line
    saying so; ``"value"``, the MissingRun itself (so the figure given the value draws the
    placeholder).  Without allow-missing data NoData propagates, and no other exception
    is ever caught."""
    if kind not in ("figure", "markdown", "value"):
        raise ValueError(f"kind must be 'figure', 'markdown' or 'value', got {kind!r}")

    def deco(fn):
        def fallback(why):
            if kind == "figure":
                return _placeholder(fn.__name__, why)
            if kind == "markdown":
                return f"*(no cached runs yet, allow-missing mode: {why})*"
            return why

        @functools.wraps(fn)
        def wrap(*a, **kw):
            args = (*a, *kw.values())
            gone = next((x for x in args if isinstance(x, MissingRun)), None)
            if gone is not None:
                return fallback(gone)
            before = set(plt.get_fignums())
            try:
                return fn(*a, **kw)
            except NoData as exc:
                if kind == "value" or not _tolerated(args):
                    raise
                for n in set(plt.get_fignums()) - before:      # the half-drawn figure
                    plt.close(n)
                return fallback(exc)
        return wrap
    return deco


# ----------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------
class _Inline:
    """A concurrent.futures-style executor that runs each task at submit time."""

    def submit(self, fn, *args):
        f = Future()
        try:
            f.set_result(fn(*args))
        except Exception as exc:       # run_spec records failures; this is the worker dying
            f.set_exception(exc)
        return f


def _read_cached(specs, data_dir, *, corrupt: str = "raise"):
    """(spec, record) pairs of the cached runs, and the specs without a usable record: no
    file, or a failed run.  A file that exists but is unreadable or schema-invalid raises
    RecordError naming it (``corrupt="raise"``), or, with ``corrupt="rerun"``, counts
    among the specs to run again (the sweep reports it and keeps it aside)."""
    from ..records import RecordError, read_record
    from ..sweep import record_path
    pairs, missing = [], []
    for s in specs:
        p = record_path(s, data_dir)
        if not p.exists():
            missing.append(s)
            continue
        try:
            rec = read_record(p)
        except RecordError:
            if corrupt == "raise":
                raise
            missing.append(s)
            continue
        if rec["result"]["status"] == "failed":
            missing.append(s)
        else:
            pairs.append((s, rec))
    return pairs, missing


def load_runs(shape: str, data_dir=None, *, smoke: bool = False, recompute: bool = False,
              allow_missing: bool = False, workers: int | None = None, select=None) -> Runs:
    """Read a shape's runs from the cache ``data_dir``.

    - ``smoke``: the :func:`smoke_specs` set, computed into ``data_dir`` (default
      ``build/smoke-cache``) where missing.
    - otherwise the thesis set from ``data_dir`` (default ``data/``); a missing (or
      failed) run raises FileNotFoundError naming it, unless ``recompute`` (run it) or
      ``allow_missing`` (the returned :class:`Runs` carries the mode and the missing
      specs).
    - a corrupt record file raises RecordError naming it, in every mode but ``smoke`` and
      ``recompute``, where the sweep reports it and computes the run again.
    - ``select``: a predicate on RunSpec to load only some runs; ``workers``: processes
      for the runs computed (0: in this process).
    """
    from ..sweep import run_sweep
    specs = smoke_specs(shape) if smoke else shape_specs(shape)
    if select is not None:
        specs = [s for s in specs if select(s)]
    data_dir = Path(data_dir) if data_dir else (SMOKE_CACHE if smoke else DATA_DIR)
    compute = smoke or recompute
    pairs, missing = _read_cached(specs, data_dir, corrupt="rerun" if compute else "raise")
    if missing and compute:
        ex = _Inline() if workers == 0 else None
        run_sweep(missing, data_dir, executor=ex, workers=workers, progress=False,
                  log=lambda m: print(m, file=sys.stderr))
        pairs, missing = _read_cached(specs, data_dir)
    if missing and not allow_missing:
        names = "; ".join(s.label() for s in missing[:8])
        more = f" and {len(missing) - 8} more" if len(missing) > 8 else ""
        raise FileNotFoundError(
            f"{len(missing)} of {len(specs)} {shape} runs are missing or failed in {data_dir}/runs: "
            f"{names}{more}. Run `make runs` (or `make figures RECOMPUTE=1`), or use smoke=True.")
    return Runs(shape, pairs, smoke=smoke, data_dir=data_dir, allow_missing=allow_missing,
                missing=missing)


def load_run(shape: str, ar: float = CH6_AR, mu: float = CH6_MU, objective: str = "velocity",
             data_dir=None, **kw):
    """One run record (the thesis set's run nearest ``ar``), via :func:`load_runs` (the
    same options).  In allow-missing mode a run that is not cached gives a
    :class:`MissingRun` instead of a record."""
    from ..sweep import record_path
    pool = SMOKE_AR if kw.get("smoke", False) else [s.ar for s in shape_specs(shape)]
    a = min(pool, key=lambda x: abs(x - ar))

    def select(s):
        return (abs(s.ar - a) < 1e-9 and abs(s.mu - mu) < 1e-9 and s.objective == objective
                and s.two_point)
    runs = load_runs(shape, data_dir, select=select, **kw)
    if runs.missing:
        s = runs.missing[0]
        return MissingRun(s.label(), record_path(s, runs.data_dir))
    return runs.record(a, mu, objective)


def record_task(rec: dict):
    """The task and the admittance (3 × 3) of a run record."""
    from ..geometry import Task
    return Task.from_json(rec["task"]), np.array(rec["result"]["admittance"], float)


def motion_at(rec: dict, sid: str, q, mu: float | None = None):
    """``(task, t, t_i)``: a record's task, and the resolved and ideal twists (body frame)
    of its admittance at configuration q of state sid (:func:`admlib.surfaces.motion_at`)."""
    from ..surfaces import motion_at as motion
    task, A = record_task(rec)
    t, ti = motion(task, A, sid, q, mu)
    return task, t, ti
