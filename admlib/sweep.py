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

import argparse
import csv
from contextlib import contextmanager
import io
import math
import os
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path


from .records import RecordError, read_record, task_key, write_record

__all__ = ["RunSpec", "thesis_specs", "grid_specs", "run_spec", "record_path", "run_sweep",
           "write_summary", "load_records", "parse_range", "add_commands", "DATA_DIR",
           "friction_seeds", "check_neighbours", "refine_pass", "scan_records"]

from .paths import DATA_DIR   # admlib/paths.py: the repository's folders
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
    ValueError: range 5:1:1 is inverted or empty
    """
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"range must be start:stop:step, got {text!r}")
        a, b, s = (float(x) for x in parts)
        if s <= 0 or b < a:
            raise ValueError(f"range {text} is inverted or empty")
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        return [round(a + k * s, 10) for k in range(n)]
    return [float(x) for x in text.split(",") if x.strip()]


VARIANTS = ("default", "no-two-point")


def check_variants(text: str) -> list[str]:
    """``--variant``: a comma list of default, no-two-point (a typo is an error, not the
    default).

    >>> check_variants("default,no-two-point")
    ['default', 'no-two-point']
    >>> check_variants("no2p")
    Traceback (most recent call last):
    ...
    ValueError: variant must be one of default, no-two-point, got 'no2p'
    """
    out = [v.strip() for v in str(text).split(",") if v.strip()]
    for v in out or [""]:
        if v not in VARIANTS:
            raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {v!r}")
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


def _cached(path: Path, log) -> bool:
    if not path.exists():
        return False
    try:
        rec = read_record(path)
    except RecordError as e:
        log(f"corrupt cache file, recomputing: {e}")
        bad = path.with_suffix(".corrupt")
        os.replace(path, bad)
        return False
    return rec["result"]["status"] != "failed"


@contextmanager
def _pool(executor, workers, needed=True):
    """The executor given, or (when ``needed``) a local pool of ``workers`` spawned
    processes with single-threaded BLAS, shut down on exit."""
    if executor is not None or not needed:
        yield executor
        return
    import multiprocessing as mp
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"          # workers inherit it: thread-count-free results
    ex = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                             mp_context=mp.get_context("spawn"))
    try:
        yield ex
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def run_sweep(specs, data_dir=DATA_DIR, *, executor=None, workers: int | None = None,
              progress: bool | None = None, log=None) -> dict:
    """Run every spec not already cached; write records atomically as they finish.

    ``executor``: any concurrent.futures-style executor (``submit`` returning futures).
    Without one, a local process pool of ``workers`` processes (default: all cores).
    Returns counts {"done", "cached", "failed", "total"} and writes ``summary.csv``."""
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
    bar = None
    show = sys.stderr.isatty() if progress is None else progress
    if show:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), initial=counts["cached"], desc="sweep", unit="run",
                   file=sys.stderr, dynamic_ncols=True)

    def post():
        if bar is not None:
            bar.set_postfix(done=counts["done"], cached=counts["cached"],
                            failed=counts["failed"],
                            remaining=len(specs) - counts["done"] - counts["cached"] - counts["failed"])

    post()
    t_start = time.perf_counter()
    every = max(1, len(todo) // 20)

    def note():
        """Without a terminal, a status line every 5 % of the runs (with an ETA)."""
        n = counts["done"] + counts["failed"]
        if bar is None and todo and (n % every == 0 or n == len(todo)):
            el = time.perf_counter() - t_start
            eta = el / n * (len(todo) - n) if n else float("nan")
            log(f"sweep: {n}/{len(todo)} to run ({counts['done']} done, {counts['cached']} "
                f"cached, {counts['failed']} failed), {el / 60:.1f} min, ETA {eta / 60:.1f} min")

    index = _index(specs)
    try:
        with _pool(executor, workers, bool(todo)) as executor:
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
                        if bar is not None:
                            bar.update(1)
                        post()
                        note()
    finally:
        if bar is not None:
            bar.close()
    write_summary(specs, data_dir)
    return counts


def _index(specs) -> dict:
    return {(s.shape, s.ar, s.mu, s.objective, s.two_point): s for s in specs}


def _load(spec, data_dir):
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
            rec = _load(s, data_dir)
            if rec is not None and rec["result"]["status"] != "failed":
                out.append({"source": f"velocity:{s.shape}:{s.ar:g}:{s.mu:g}",
                            "admittance": rec["result"]["admittance"]})
    return out


def _check_job(spec, rec, seeds, rtol):
    from .continuation import beaten_by
    return [s for s, _ in beaten_by(rec, seeds, rtol=rtol)]


def _value(rec):
    """What a run optimises, as a number to minimise."""
    r = rec["result"]
    if r["status"] != "optimal":
        return math.inf
    return -r["mu_max"] if rec["objective"] == "friction" else r["vm_worst"]


def _map(executor, fn, args, bar_desc=None, show=False):
    """Results of fn(*a) for every a in args, in order, on the executor."""
    futs = [executor.submit(fn, *a) for a in args]
    bar = None
    if show and futs:
        from tqdm import tqdm
        bar = tqdm(total=len(futs), desc=bar_desc, unit="run", file=sys.stderr)
    out = []
    for f in futs:
        out.append(f.result())
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return out


def check_neighbours(specs, data_dir=DATA_DIR, *, executor=None, workers=None,
                     rtol: float = 0.005, progress=None, cache=None):
    """Runs beaten by more than ``rtol`` by a neighbour's or the other objective's
    admittance evaluated on their own task: [(spec, beating seeds)].  ``cache``: a dict
    that keeps each check's answer keyed by the record and the seeds it was checked
    against, so a later call re-checks only the runs whose record or neighbours changed
    (the refine pass's second and later passes)."""
    import hashlib
    import json
    from .continuation import neighbour_seeds
    index = _index(specs)
    jobs, keys, found = [], [], {}
    for s in specs:
        rec = _load(s, data_dir)
        if rec is None or rec["result"]["status"] == "failed":
            continue
        seeds = neighbour_seeds(s, index, lambda x: _load(x, data_dir))
        if not seeds:
            continue
        key = None
        if cache is not None:
            h = hashlib.sha256(json.dumps({k: v for k, v in rec.items() if k != "provenance"},
                                          sort_keys=True).encode())
            h.update(json.dumps(seeds, sort_keys=True).encode())
            key = (s, rtol, h.hexdigest())
            if key in cache:
                found[s] = cache[key]
                continue
        jobs.append((s, rec, seeds, rtol))
        keys.append(key)
    with _pool(executor, workers, needed=bool(jobs)) as ex:
        res = _map(ex, _check_job, jobs, "check", sys.stderr.isatty() if progress is None else progress)
    for j, k, r in zip(jobs, keys, res):
        found[j[0]] = r
        if cache is not None:
            cache[k] = r
    return [(s, found[s]) for s in specs if found.get(s)]


def refine_pass(specs, data_dir=DATA_DIR, *, executor=None, workers=None, max_passes=4,
                log=None, progress=None, summary=True) -> dict:
    """Re-optimise every run that a neighbour's or the other objective's admittance beats
    on its own task, seeded with those admittances and its own, until no run is beaten
    (at most ``max_passes``).  A new record replaces the old only when it is better.  The
    checks are cached across passes (:func:`check_neighbours`); ``summary``: rewrite
    ``summary.csv`` at the end.
    Returns {"passes", "checked", "beaten", "improved", "gains": [relative gains]}."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    specs = list(dict.fromkeys(specs))
    report = {"passes": 0, "checked": 0, "beaten": 0, "improved": 0, "gains": []}
    cache = {}
    for n in range(max_passes):
        beaten = check_neighbours(specs, data_dir, executor=executor, workers=workers,
                                  rtol=1e-6, progress=progress, cache=cache)
        report["passes"] = n + 1
        report["beaten"] += len(beaten)
        log(f"refine pass {n + 1}: {len(beaten)} runs beaten by a neighbour")
        if not beaten:
            break
        jobs = []
        for s, seeds in beaten:
            own = _load(s, data_dir)
            mine = {"source": "self", "admittance": own["result"]["admittance"]}
            before = [x for x in own["result"].get("seeds", []) if x["source"] != "self"]
            jobs.append((s, list(seeds) + [mine] + before))
        with _pool(executor, workers) as ex:
            recs = _map(ex, run_spec, jobs, f"refine {n + 1}",
                        sys.stderr.isatty() if progress is None else progress)
        improved = 0
        for (s, _), rec in zip(jobs, recs):
            old = _load(s, data_dir)
            if rec["result"]["status"] != "failed" and _value(rec) < _value(old) - 1e-12:
                gain = ((_value(old) - _value(rec)) / abs(_value(old))
                        if math.isfinite(_value(old)) and _value(old) else math.inf)
                report["gains"].append(gain)
                rec.setdefault("provenance", {})["refined"] = {"pass": n + 1,
                                                               "previous": _value(old)}
                write_record(rec, record_path(s, data_dir))
                improved += 1
        report["improved"] += improved
        if not improved:
            break
    if summary:
        write_summary(specs, data_dir)
    return report


def scan_records(specs, data_dir=DATA_DIR, *, executor=None, workers=None, stride=1,
                 factor=10, progress=None):
    """:func:`admlib.continuation.scan_record` on every ``stride``-th optimal record, as
    [(record, result)], grouped by task geometry.  The records of one task geometry (shape
    and AR: every μ, both objectives, both variants) go to one job, which builds that
    geometry's scan grid once."""
    from .continuation import _geometry_key
    groups = {}
    for s in specs[::stride]:
        rec = _load(s, data_dir)
        if rec is not None and rec["result"]["status"] == "optimal":
            groups.setdefault(_geometry_key(rec["task"]), []).append(rec)
    jobs = [(recs, factor) for recs in groups.values()]
    with _pool(executor, workers) as ex:
        res = _map(ex, _scan_job, jobs, "scan", sys.stderr.isatty() if progress is None else progress)
    return [(rec, r) for (recs, _), rs in zip(jobs, res) for rec, r in zip(recs, rs)]


def _scan_job(recs, factor):
    from .continuation import scan_records as scan
    return scan(recs, factor=factor)


SUMMARY_FIELDS = ["shape", "aspect_ratio", "mu", "objective", "variant", "seed", "status",
                  "a11", "a12", "a13", "a22", "a23", "a33", "xcc", "ycc", "vm_worst",
                  "vm_lower_bound", "gap", "mu_max", "min_margin", "dominating",
                  "certification_violations", "elapsed_s", "file"]


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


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
    """Write ``<data_dir>/summary.csv`` (atomically) and return its path: one row per
    run of ``specs`` whose record is cached and readable, in the order of ``specs``, with
    the columns :data:`SUMMARY_FIELDS` (:func:`summary_row`; a failed run has only its
    spec, status, file and time).  Specs without a record, and corrupt or schema-invalid
    files, get no row.  ``elapsed_s`` is the run's own recorded time, not the time of
    this call, so rebuilding the summary from the same records gives the same bytes."""
    data_dir = Path(data_dir)
    buf = io.StringIO()
    w = csv.DictWriter(buf, SUMMARY_FIELDS, lineterminator="\n")
    w.writeheader()
    for s in specs:
        p = record_path(s, data_dir)
        if not p.exists():
            continue
        try:
            rec = read_record(p)
        except RecordError:
            continue
        w.writerow({k: _fmt(v) for k, v in summary_row(s, rec, p, data_dir).items()})
    out = data_dir / "summary.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".csv.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, out)
    return out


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


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------
def _executor_for(a):
    if a.scheduler:
        from distributed import Client
        client = Client(a.scheduler)
        return client.get_executor(), client
    return None, None


def cmd_sweep(a) -> int:
    shapes = [s.strip() for s in a.shape.split(",") if s.strip()]
    for s in shapes:
        if s not in ("rect", "tri", "stake"):
            raise ValueError(f"shape must be rect, tri or stake, got {s!r}")
    objectives = [o.strip() for o in a.objective.split(",")]
    for o in objectives:
        if o not in ("velocity", "friction"):
            raise ValueError(f"objective must be velocity or friction, got {o!r}")
    specs = grid_specs(shapes, parse_range(a.ar), parse_range(a.mu), objectives, a.variant,
                       a.seed, a.generations, invariant=a.invariant_bounds)
    return _sweep_cli(a, specs)


def _sweep_cli(a, specs) -> int:
    """Run specs on the executor the arguments ask for; exit 1 if any run failed.  With
    ``--check-neighbours`` or ``--scan`` only check the cached records; with ``--refine``
    run the continuation pass after the sweep."""
    ex, client = _executor_for(a)
    try:
        if getattr(a, "check_neighbours", False):
            beaten = check_neighbours(specs, a.data_dir, executor=ex, workers=a.workers)
            for s, seeds in beaten:
                print(f"beaten: {s.label()} by {', '.join(x['source'] for x in seeds)}")
            print(f"{len(beaten)} runs beaten by more than 0.5 % by a neighbour's or the "
                  f"other objective's admittance")
            return 0
        if getattr(a, "scan", False):
            res = scan_records(specs, a.data_dir, executor=ex, workers=a.workers,
                               stride=a.stride)
            n_cfg = sum(r["configurations"] for _, r in res)
            n_bad = sum(r["not_guided"] for _, r in res)
            for rec, r in res:
                if r["not_guided"]:
                    t = rec["task"]
                    print(f"not force-guided: {t['shape']} AR {t['aspect_ratio']:g} μ "
                          f"{t['mu']:g} {rec['objective']}: {r['not_guided']} "
                          f"configurations, worst {r['worst']}")
            print(f"scan: {len(res)} optimal records, {n_cfg} configurations, {n_bad} not "
                  f"force-guided")
            return 0
        c = run_sweep(specs, a.data_dir, executor=ex, workers=a.workers)
        if getattr(a, "refine", False):
            r = refine_pass(specs, a.data_dir, executor=ex, workers=a.workers)
            g = sorted(r["gains"])
            print(f"refine: {r['passes']} passes, {r['beaten']} beaten, {r['improved']} "
                  f"improved" + (f", gain median {100 * g[len(g) // 2]:.2f} %, max "
                                 f"{100 * g[-1]:.2f} %" if g else ""), file=sys.stderr)
    finally:
        if client is not None:
            client.close()
    print(f"{c['total']} runs: {c['done']} done, {c['cached']} cached, {c['failed']} failed",
          file=sys.stderr)
    return 0 if c["failed"] == 0 else 1


def cmd_runs(a) -> int:
    return _sweep_cli(a, thesis_specs(a.seed))


def _variant_arg(text):
    try:
        return check_variants(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_commands(sub):
    s = sub.add_parser("sweep", help="run a sweep over shapes × AR × μ × objective")
    s.add_argument("--shape", default="rect,tri,stake")
    s.add_argument("--ar", default="0.2:20:0.2")
    s.add_argument("--mu", default="0.3,0.5,0.7")
    s.add_argument("--objective", default="velocity,friction")
    s.add_argument("--variant", default=["default"], type=_variant_arg,
                   help="default and/or no-two-point (comma list)")
    s.add_argument("--invariant-bounds", action="store_true",
                   help="the invariant-bounds formulation (docs/theory.md §16)")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--generations", type=int, default=None, help=argparse_suppress())
    s.add_argument("--workers", type=int, default=None)
    s.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786)")
    s.add_argument("--data-dir", default=str(DATA_DIR))
    _checks(s)
    s.set_defaults(fn=cmd_sweep)
    r = sub.add_parser("runs", help="refresh the thesis's full data set (1,800 runs)")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--workers", type=int, default=None)
    r.add_argument("--scheduler", default=None)
    r.add_argument("--data-dir", default=str(DATA_DIR))
    _checks(r)
    r.set_defaults(fn=cmd_runs)


def _checks(p):
    p.add_argument("--refine", action="store_true",
                   help="after the sweep, re-optimise runs a neighbour's admittance beats")
    p.add_argument("--check-neighbours", action="store_true",
                   help="only count the cached runs beaten by a neighbour by more than 0.5 %%")
    p.add_argument("--scan", action="store_true",
                   help="only scan the optimal cached records at 10x resolution, 8 friction steps")
    p.add_argument("--stride", type=int, default=1, help="with --scan: every N-th run")


def argparse_suppress():
    import argparse
    return argparse.SUPPRESS
