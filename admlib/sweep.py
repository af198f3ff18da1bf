"""Sweeps, the run cache and the executors (thesis §11, appendix F).

A sweep is a list of :class:`RunSpec` (shape, AR, μ, objective, variant, seed).  Each
run's record lives in the cache under ``data/runs/<shape>/<objective>[-no2p]/``, named
by a stable hash of its task and options.  Records are written atomically by the
parent process only, so an interrupted sweep leaves no partial file and a rerun
resumes where it stopped.  A corrupt or schema-invalid file is reported and recomputed.

Runs execute on any ``concurrent.futures``-style executor: local worker processes by
default, or a Dask cluster (``distributed.Client(address).get_executor()``).  Each run
seeds its own randomness inside the worker (:func:`admlib.selection.genetic_search`).

>>> specs = thesis_specs()
>>> len(specs)
1800
>>> specs[0]
RunSpec(shape='rect', ar=0.2, mu=0.3, objective='velocity', two_point=True, seed=1, generations=None, invariant=False)
"""
from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from .records import csv_value


from .errors import AdmlibError
from .executors import BLAS_VARS, blas_single_thread, executor_for, pool
from .records import RecordError, read_record, task_key, write_record, write_text_atomic

__all__ = ["RunSpec", "thesis_specs", "grid_specs", "run_spec", "record_path", "run_sweep",
           "write_summary", "load_records", "load_cached", "parse_range", "DATA_DIR",
           "friction_seeds", "stale_reason", "SweepError", "blas_single_thread", "pool",
           "spec_index", "executor_for", "BLAS_VARS"]

from .paths import DATA_DIR   # admlib/paths.py: the repository's folders


class SweepError(AdmlibError):
    """A sweep's grid that names no runs, or names them wrongly (a range, a variant)."""


THESIS_AR = tuple(round(0.2 * k, 1) for k in range(1, 101))


@dataclass(frozen=True)
class RunSpec:
    """One optimisation of a sweep."""

    shape: str
    ar: float
    mu: float
    objective: str = "velocity"
    two_point: bool = True
    seed: int = 1
    generations: int | None = None     # GA generations (None: the thesis's 300)
    invariant: bool = False            # the invariant-bounds formulation (docs/theory.md §16)

    def task(self):
        from .geometry import make_task
        task = make_task(self.shape, self.ar, self.mu)
        return task.with_invariant_bounds() if self.invariant else task

    def settings(self):
        from .selection import GASettings
        if self.generations is None:
            return GASettings()
        return GASettings(generations=self.generations, runs=1 if self.generations < 20 else 4)

    def options(self) -> dict:
        from .run import options_of
        return options_of(self.two_point, self.seed, self.settings(),
                          invariant_bounds=self.invariant)

    def key(self) -> str:
        return task_key(self.task().to_json(), self.objective, self.options())

    @property
    def variant(self) -> str:
        if self.invariant:
            return "invariant" if self.two_point else "invariant-no-two-point"
        return "default" if self.two_point else "no-two-point"

    def label(self) -> str:
        return (f"{self.shape} AR {self.ar:g} μ {self.mu:g} {self.objective}"
                + ("" if self.two_point else " no-two-point")
                + (" invariant" if self.invariant else ""))


def record_path(spec: RunSpec, data_dir=DATA_DIR) -> Path:
    sub = (spec.objective + ("" if spec.two_point else "-no2p")
           + ("-invariant" if spec.invariant else ""))
    name = f"{spec.shape}-ar{spec.ar:05.2f}-mu{spec.mu:.2f}-{spec.key()}.json"
    return Path(data_dir) / "runs" / spec.shape / sub / name


def thesis_specs(seed: int = 1) -> list[RunSpec]:
    """The thesis's full data set (docs/theory.md §11): 3 shapes × 100 AR × (velocity at μ 0.3,
    0.5, 0.7; the friction baseline, evaluated at μ 0.3; no-two-point velocity at μ 0.3
    and 0.7, for the stake 0.3 and 0.5) = 1,800 runs."""
    out = []
    for shape in ("rect", "tri", "stake"):
        no2p = (0.3, 0.5) if shape == "stake" else (0.3, 0.7)
        for ar in THESIS_AR:
            for mu in (0.3, 0.5, 0.7):
                out.append(RunSpec(shape, ar, mu, "velocity", True, seed))
            out.append(RunSpec(shape, ar, 0.3, "friction", True, seed))
            for mu in no2p:
                out.append(RunSpec(shape, ar, mu, "velocity", False, seed))
    return out


def parse_range(text: str) -> list[float]:
    """``0.2:20:0.2`` (inclusive) or ``2,6,12``.

    >>> parse_range("0.2:1:0.2"), parse_range("2,6")
    ([0.2, 0.4, 0.6, 0.8, 1.0], [2.0, 6.0])
    >>> parse_range("5:1:1")
    Traceback (most recent call last):
    ...
    admlib.sweep.SweepError: range 5:1:1 is inverted or empty
    """
    def num(x):
        try:
            v = float(x)
        except ValueError:
            raise SweepError(f"range {text!r}: {x.strip()!r} is not a number") from None
        if not math.isfinite(v):
            raise SweepError(f"range {text!r}: {x.strip()!r} is not finite")
        return v
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise SweepError(f"range must be start:stop:step, got {text!r}")
        a, b, s = (num(x) for x in parts)
        if s <= 0 or b < a:
            raise SweepError(f"range {text} is inverted or empty")
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        return [round(a + k * s, 10) for k in range(n)]
    out = [num(x) for x in text.split(",") if x.strip()]
    if not out:
        raise SweepError(f"range {text!r} names no values")
    return out


VARIANTS = ("default", "no-two-point")


def check_variants(text: str) -> list[str]:
    """``--variant``: a comma list of default, no-two-point (a typo is an error, not the
    default).

    >>> check_variants("default,no-two-point")
    ['default', 'no-two-point']
    >>> check_variants("no2p")
    Traceback (most recent call last):
    ...
    admlib.sweep.SweepError: variant must be one of default, no-two-point, got 'no2p'
    """
    out = [v.strip() for v in str(text).split(",") if v.strip()]
    for v in out or [""]:
        if v not in VARIANTS:
            raise SweepError(f"variant must be one of {', '.join(VARIANTS)}, got {v!r}")
    return out


def grid_specs(shapes, ars, mus, objectives, variants=("default",), seed=1,
               generations=None, invariant: bool = False) -> list[RunSpec]:
    """The specs of a grid; ``invariant``: every run in the invariant-bounds formulation."""
    check_variants(",".join(variants))
    out = []
    for shape in shapes:
        for ar in ars:
            for obj in objectives:
                for var in variants:
                    for mu in (mus if obj == "velocity" else mus[:1]):
                        out.append(RunSpec(shape, float(ar), float(mu), obj,
                                           var != "no-two-point", seed, generations,
                                           bool(invariant)))
    return list(dict.fromkeys(out))


def run_spec(spec: RunSpec, seeds=None) -> dict:
    """Run one spec (in a worker) and return its record; a failure returns a ``failed``
    record carrying the error instead of raising.  ``seeds``: admittances known for the
    task (``[{"source", "admittance"}]``), recorded in the record."""
    from .run import git_revision, optimize
    git_revision()
    t = time.perf_counter()
    try:
        task = spec.task()
        return optimize(task, spec.objective, two_point=spec.two_point, seed=spec.seed,
                        settings=spec.settings(), seeds=seeds)
    except Exception as exc:   # recorded, and the sweep goes on
        return _failed_record(spec, exc, time.perf_counter() - t)


def _failed_record(spec: RunSpec, exc: BaseException, elapsed: float) -> dict:
    """A ``failed`` record: the spec's task and options, the error and its traceback."""
    from . import __version__
    try:
        tj = spec.task().to_json()
    except Exception:
        tj = {"shape": spec.shape, "aspect_ratio": spec.ar, "mu": spec.mu}
    return {"schema": "admlib.run/1", "task": tj, "objective": spec.objective,
            "options": spec.options() if _safe_options(spec) else {},
            "result": {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                       "traceback": "".join(traceback.format_exception(exc, limit=5))},
            "provenance": {"admlib": __version__, "elapsed_s": round(elapsed, 3)}}


def _safe_options(spec):
    try:
        spec.options()
        return True
    except Exception:
        return False


def stale_reason(rec: dict) -> str | None:
    """Why a cached record may not be reused, or None.  A record is keyed by its inputs
    (the task and options: the hash in its file name, :func:`record_path`), by the code
    version that computed it (``provenance.admlib`` against ``admlib.__version__``, bumped
    whenever a change alters results) and by its certification method
    (``certification.method`` against :data:`admlib.selection.certify.METHOD`); a record
    whose version or method differs is stale and is recomputed.

    >>> from admlib import __version__
    >>> stale_reason({"provenance": {"admlib": "0.0.1"}, "certification": {}})
    'computed by admlib 0.0.1, not 0.1.0'
    """
    from . import __version__
    from .selection.certify import METHOD
    got = rec.get("provenance", {}).get("admlib")
    if got != __version__:
        return f"computed by admlib {got}, not {__version__}"
    method = rec.get("certification", {}).get("method")
    if rec["result"]["status"] != "failed" and method != METHOD:
        return f"certified by {method!r}, not {METHOD!r}"
    return None


def _cached(path: Path, log) -> bool:
    """Whether the record at ``path`` can be reused: readable, not failed, not stale
    (:func:`stale_reason`).  A corrupt file is moved aside to ``.corrupt``."""
    if not path.exists():
        return False
    try:
        rec = read_record(path)
    except RecordError as e:
        log(f"corrupt cache file, recomputing: {e}")
        bad = path.with_suffix(".corrupt")
        os.replace(path, bad)
        return False
    if rec["result"]["status"] == "failed":
        return False
    why = stale_reason(rec)
    if why is not None:
        log(f"stale cache file, recomputing: {path}: {why}")
        return False
    return True


class _Progress:
    """A sweep's progress: a tqdm bar on a terminal, else a status line every 5 % of the
    runs to run (with an ETA)."""

    def __init__(self, total: int, counts: dict, todo: int, show: bool, log):
        self.counts, self.todo, self.log = counts, todo, log
        self.bar = None
        if show:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=counts["cached"], desc="sweep", unit="run",
                            file=sys.stderr, dynamic_ncols=True)
        self.t0 = time.perf_counter()
        self.every = max(1, todo // 20)
        self.total = total
        self.post()

    def post(self):
        c = self.counts
        if self.bar is not None:
            self.bar.set_postfix(done=c["done"], cached=c["cached"], failed=c["failed"],
                                 remaining=self.total - c["done"] - c["cached"] - c["failed"])

    def step(self):
        c = self.counts
        if self.bar is not None:
            self.bar.update(1)
            self.post()
            return
        n = c["done"] + c["failed"]
        if self.todo and (n % self.every == 0 or n == self.todo):
            el = time.perf_counter() - self.t0
            eta = el / n * (self.todo - n) if n else float("nan")
            self.log(f"sweep: {n}/{self.todo} to run ({c['done']} done, {c['cached']} cached, "
                     f"{c['failed']} failed), {el / 60:.1f} min, ETA {eta / 60:.1f} min")

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_sweep(specs, data_dir=DATA_DIR, *, executor=None, workers: int | None = None,
              progress: bool | None = None, log=None) -> dict:
    """Run every spec not already cached; write records atomically as they finish.

    ``executor``: any concurrent.futures-style executor (``submit`` returning futures).
    Without one, a local process pool of ``workers`` processes (default: all cores).
    Returns counts {"done", "cached", "failed", "total"} and merges the runs' rows into
    ``summary.csv`` (:func:`write_summary`)."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    data_dir = Path(data_dir)
    specs = list(dict.fromkeys(specs))
    todo, counts = [], {"done": 0, "cached": 0, "failed": 0, "total": len(specs)}
    # temporary files of writes that an interrupted sweep never renamed
    if (data_dir / "runs").exists():
        for tmp in (data_dir / "runs").rglob(".tmp-*.json"):
            tmp.unlink()
    for s in specs:
        if _cached(record_path(s, data_dir), log):
            counts["cached"] += 1
        else:
            todo.append(s)
    show = sys.stderr.isatty() if progress is None else progress
    prog = _Progress(len(specs), counts, len(todo), show, log)
    index = spec_index(specs)
    try:
        with pool(executor, workers, bool(todo)) as executor:
            # phase 1: the velocity runs; phase 2: the friction baseline, seeded with every
            # velocity admittance of its task and its neighbours (all of phase 1 is written
            # first, so the seeds do not depend on the executor's order)
            for phase in ("velocity", "friction"):
                batch = [s for s in todo if s.objective == phase]
                seeds = {s: (friction_seeds(s, index, data_dir) if phase == "friction" else None)
                         for s in batch}
                pending = {executor.submit(run_spec, s, seeds[s]): s for s in batch}
                while pending:
                    finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                    for f in finished:
                        s = pending.pop(f)
                        try:
                            rec = f.result()
                        except Exception as exc:        # the worker itself died
                            rec = _failed_record(s, exc, 0.0)
                        write_record(rec, record_path(s, data_dir))
                        if rec["result"]["status"] == "failed":
                            counts["failed"] += 1
                            log(f"failed: {s.label()}: {rec['result']['error']}")
                        else:
                            counts["done"] += 1
                        prog.step()
    finally:
        prog.close()
    write_summary(specs, data_dir)
    return counts


def spec_index(specs) -> dict:
    """Specs by (shape, AR, μ, objective, two-point): the neighbour look-up of a sweep."""
    return {(s.shape, s.ar, s.mu, s.objective, s.two_point): s for s in specs}


def load_cached(spec, data_dir):
    """The cached record of a spec, or None (missing, corrupt or schema-invalid)."""
    p = record_path(spec, data_dir)
    if not p.exists():
        return None
    try:
        return read_record(p)
    except RecordError:
        return None


def friction_seeds(spec: RunSpec, index: dict, data_dir=DATA_DIR) -> list:
    """Every velocity admittance known for a friction run's task: the velocity runs of
    its AR at each μ and of the neighbouring ARs (± 0.2, ± 0.4)."""
    out = []
    for k, s in sorted(index.items(), key=lambda kv: (kv[0][1], kv[0][2])):
        if (k[0] == spec.shape and k[3] == "velocity" and k[4] == spec.two_point
                and abs(k[1] - spec.ar) <= 0.4 + 1e-9):
            rec = load_cached(s, data_dir)
            if rec is not None and rec["result"]["status"] != "failed":
                out.append({"source": f"velocity:{s.shape}:{s.ar:g}:{s.mu:g}",
                            "admittance": rec["result"]["admittance"]})
    return out


SUMMARY_FIELDS = ["shape", "aspect_ratio", "mu", "objective", "variant", "seed", "status",
                  "a11", "a12", "a13", "a22", "a23", "a33", "xcc", "ycc", "vm_worst",
                  "vm_lower_bound", "gap", "mu_max", "min_margin", "dominating",
                  "certification_violations", "elapsed_s", "file"]


def summary_row(spec: RunSpec, rec: dict, path: Path, data_dir: Path) -> dict:
    r = rec["result"]
    row = {"shape": spec.shape, "aspect_ratio": spec.ar, "mu": spec.mu,
           "objective": spec.objective, "variant": spec.variant, "seed": spec.seed,
           "status": r["status"], "file": str(path.relative_to(data_dir)),
           "elapsed_s": rec.get("provenance", {}).get("elapsed_s")}
    if r["status"] != "failed":
        A = r["admittance"]
        row.update(a11=A[0][0], a12=A[0][1], a13=A[0][2], a22=A[1][1], a23=A[1][2],
                   a33=A[2][2], xcc=r["compliance_center"][0], ycc=r["compliance_center"][1],
                   vm_worst=r["vm_worst"], vm_lower_bound=r["vm_lower_bound"],
                   gap=r["vm_worst"] - r["vm_lower_bound"], mu_max=r["mu_max"],
                   min_margin=r["min_margin"], dominating=r["dominating"]["state"],
                   certification_violations=rec["certification"]["violations"])
    return row


def write_summary(specs, data_dir=DATA_DIR) -> Path:
    """Merge the rows of ``specs`` into ``<data_dir>/summary.csv`` (atomically) and return
    its path.  A row is keyed by its record's ``file``: the row of a spec whose record is
    cached and readable replaces the row of the same file in place, or is appended (in
    the order of ``specs``); every other row of the file is kept, so a sweep of a few runs
    never drops the rows of the others.  The columns are :data:`SUMMARY_FIELDS`
    (:func:`summary_row`; a failed run has only its spec, status, file and time).  Specs
    without a record, and corrupt or schema-invalid files, add no row.  ``elapsed_s`` is
    the run's own recorded time, not the time of this call, so rebuilding the summary
    from the same records gives the same bytes."""
    data_dir = Path(data_dir)
    out = data_dir / "summary.csv"
    rows = {}
    if out.exists():
        with out.open(newline="") as f:
            for row in csv.DictReader(f):
                rows[row.get("file", "")] = {k: row.get(k) or "" for k in SUMMARY_FIELDS}
    for s in specs:
        p = record_path(s, data_dir)
        if not p.exists():
            continue
        try:
            rec = read_record(p)
        except RecordError:
            continue
        row = {k: csv_value(v) for k, v in summary_row(s, rec, p, data_dir).items()}
        rows[row["file"]] = {k: row.get(k, "") for k in SUMMARY_FIELDS}
    buf = io.StringIO()
    w = csv.DictWriter(buf, SUMMARY_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows.values())
    return write_text_atomic(buf.getvalue(), out)


def load_records(specs, data_dir=DATA_DIR, *, missing="skip"):
    """Records of the specs from the cache, as a list of (spec, record)."""
    out = []
    for s in specs:
        p = record_path(s, data_dir)
        if not p.exists():
            if missing == "raise":
                raise FileNotFoundError(f"no cached run for {s.label()}: {p}")
            continue
        out.append((s, read_record(p)))
    return out


# The refine pass and the command line live in admlib.refine and admlib.sweep_cli; their
# names stay importable from here (loaded on first use: they import this module).
_MOVED = {"check_neighbours": "refine", "refine_pass": "refine", "scan_records": "refine",
          "add_commands": "sweep_cli", "cmd_sweep": "sweep_cli", "cmd_runs": "sweep_cli"}


def __getattr__(name):
    if name in _MOVED:
        import importlib
        return getattr(importlib.import_module(f".{_MOVED[name]}", __package__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
