"""Monte Carlo insertions over the task grid (issue 10), cached like the sweep's runs.

The set: rect, tri and stake × AR 2, 6, 12 × μ 0.3, 0.7, each under the four
admittances of :data:`admlib.simulate.admittances.KINDS`, from ``starts`` (1,000)
random starts drawn uniformly over the misalignment bounds
(:func:`admlib.simulate.random_starts`).  The starts of a task depend only on the
task and the seed, so all four admittances of a task start from the same poses (a
paired comparison).

- **Cache.** One file per (task, admittance):
  ``data/rollouts/<shape>/<shape>-ar06.00-mu0.30-<admittance>.json`` holding the
  per-path outcomes and statistics in columns (no paths: a path is recomputed from its
  start, which the seed gives back), the admittance used and where it came from.
  Files are written atomically by the parent process (a temporary file, then a
  rename), so an interrupted run leaves no partial file and a rerun resumes.  A file
  that does not parse, breaks the format or fails its checksum is reported, renamed
  ``.corrupt`` and recomputed; a valid file made for another admittance (the run
  records changed), other starts or other settings is *stale* and recomputed.
- **Executors.** As the sweep (:mod:`admlib.sweep`): any concurrent.futures-style
  executor, local worker processes by default, a Dask cluster with ``--scheduler``.
- **Summary.** ``data/rollouts/summary.csv``, a row per task and admittance computed
  from the cached per-path columns (:func:`summary_row`).

``python -m admlib rollouts [--workers N] [--scheduler ADDR]``; ``make rollouts``.

>>> s = mc_specs()
>>> len(s), s[0]
(72, RolloutSpec(shape='rect', ar=2.0, mu=0.3, admittance='velocity', starts=1000, seed=1))
>>> rollout_path(s[0], "data").as_posix()
'data/rollouts/rect/rect-ar02.00-mu0.30-velocity.json'
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .admittances import DATA_DIR, KINDS, admittance, selected_record
from .core import OUTCOMES, Settings, simulate

__all__ = ["MC_SHAPES", "MC_AR", "MC_MU", "MC_STARTS", "SCHEMA", "COLUMNS", "SUMMARY_FIELDS",
           "RolloutError", "RolloutSpec", "mc_specs", "rollout_path", "spec_starts",
           "resolve_admittance", "run_rollout", "check_doc", "dumps_doc", "write_doc",
           "read_doc", "summary_row", "run_rollouts", "write_summary", "load_rollouts",
           "read_summary", "add_commands", "columns"]

MC_SHAPES = ("rect", "tri", "stake")
MC_AR = (2.0, 6.0, 12.0)
MC_MU = (0.3, 0.7)
MC_STARTS = 1000
SCHEMA = "admlib.rollouts/1"
DIGITS = 6                      # significant digits of the per-path numbers
# per-path columns: name → kind ("int", "bool", "float", "float?" = may be null, "index")
COLUMNS = {"outcome": "int", "time": "float", "first_contact": "float?",
           "contact_time": "float", "path_length": "float", "phi_max": "float",
           "vm_worst": "float?", "theta_max": "float", "xtip_max": "float",
           "left_bounds": "bool", "final_rms": "float", "events": "int",
           "last_state": "index", "reason": "index"}


class RolloutError(ValueError):
    """A rollout cache file that is unreadable, malformed or fails its checksum."""


@dataclass(frozen=True)
class RolloutSpec:
    """The rollouts of one task under one admittance kind."""

    shape: str
    ar: float
    mu: float
    admittance: str = "velocity"
    starts: int = MC_STARTS
    seed: int = 1

    def task(self):
        from ..geometry import make_task
        return make_task(self.shape, self.ar, self.mu)

    def label(self) -> str:
        return f"{self.shape} AR {self.ar:g} μ {self.mu:g} {self.admittance}"

    def rng(self) -> np.random.Generator:
        """The starts' generator: the task and the seed, not the admittance."""
        return np.random.default_rng([self.seed, MC_SHAPES.index(self.shape),
                                      round(self.ar * 1000), round(self.mu * 1000)])


def mc_specs(shapes=MC_SHAPES, ars=MC_AR, mus=MC_MU, kinds=KINDS, starts=MC_STARTS,
             seed=1) -> list[RolloutSpec]:
    """The grid shapes × AR × μ × admittance kinds, in that order."""
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"admittance must be one of {', '.join(KINDS)}, got {k!r}")
    if starts < 1:
        raise ValueError(f"starts must be ≥ 1, got {starts!r}")
    return [RolloutSpec(s, float(a), float(m), k, int(starts), int(seed))
            for s in shapes for a in ars for m in mus for k in kinds]


def rollout_path(spec: RolloutSpec, data_dir=DATA_DIR) -> Path:
    return (Path(data_dir) / "rollouts" / spec.shape /
            f"{spec.shape}-ar{spec.ar:05.2f}-mu{spec.mu:.2f}-{spec.admittance}.json")


def spec_starts(spec: RolloutSpec) -> np.ndarray:
    """The spec's starts (N, 3), the same for every admittance of its task."""
    from .cli import random_starts
    return random_starts(spec.task(), spec.starts, spec.rng())


def _digest(x) -> str:
    return hashlib.sha256(json.dumps(x, sort_keys=True, separators=(",", ":"),
                                     allow_nan=False).encode()).hexdigest()[:16]


def _starts_digest(q) -> str:
    return _digest(np.round(np.asarray(q, float), 10).tolist())


def resolve_admittance(spec: RolloutSpec, data_dir=DATA_DIR) -> tuple[list, str]:
    """(A as nested lists, its source): a run record path relative to ``data_dir``
    for the selected kinds, else the kind's name."""
    task = spec.task()
    A = admittance(task, spec.admittance, data_dir)
    if spec.admittance in ("velocity", "friction"):
        p, _ = selected_record(task, spec.admittance, data_dir)
        src = Path(p).relative_to(Path(data_dir)).as_posix()      # runs/<shape>/<objective>/…
    else:
        src = spec.admittance
    return np.asarray(A, float).tolist(), src


def _round(v: float):
    if v is None or not math.isfinite(v):
        return None
    return float(f"{v:.{DIGITS}g}")


def run_rollout(spec: RolloutSpec, A, source: str, settings: dict | None = None) -> dict:
    """Simulate the spec's starts under A (in a worker) and return the cache document."""
    from .. import __version__
    st = Settings(**(settings or {}))
    task = spec.task()
    q = spec_starts(spec)
    res = simulate(task, np.array(A, float), q, settings=st)
    last = [s[-1] if s else "" for s in res.states]
    tables = {"last_state": sorted(set(last)), "reason": sorted(set(res.reason))}
    cols = {
        "outcome": res.outcome.astype(int).tolist(),
        "time": res.time, "first_contact": res.first_contact, "contact_time": res.contact_time,
        "path_length": res.path_length, "phi_max": res.phi_max, "vm_worst": res.vm_worst,
        "theta_max": res.theta_max, "xtip_max": res.xtip_max,
        "left_bounds": [bool(v) for v in res.left_bounds], "final_rms": res.final_rms,
        "events": res.events.astype(int).tolist(),
        "last_state": [tables["last_state"].index(s) for s in last],
        "reason": [tables["reason"].index(r) for r in res.reason]}
    for k, kind in COLUMNS.items():
        if kind.startswith("float"):
            cols[k] = [_round(float(v)) for v in cols[k]]
    doc = {"schema": SCHEMA,
           "task": {"shape": spec.shape, "aspect_ratio": spec.ar, "mu": spec.mu,
                    "bounds": task.bounds.to_json()},
           "admittance": {"kind": spec.admittance, "source": source,
                          "matrix": np.asarray(A, float).tolist()},
           "starts": {"n": len(q), "seed": spec.seed, "digest": _starts_digest(q)},
           "settings": asdict(st),
           "outcomes": list(OUTCOMES),
           "counts": res.counts(),
           "tables": tables,
           "paths": cols,
           "provenance": {"admlib": __version__, "elapsed_s": round(res.wall_s, 3)}}
    doc["checksum"] = _digest(doc["paths"])
    return doc


def check_doc(doc) -> dict:
    """The document if it is a well-formed rollout file, else :class:`RolloutError`
    naming the fault."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise RolloutError(f"rollout file schema must be {SCHEMA!r}, got {got!r}")
    for k in ("task", "admittance", "starts", "settings", "outcomes", "counts", "tables",
              "paths", "checksum"):
        if k not in doc:
            raise RolloutError(f"rollout file {k} is missing")
    for k, keys in (("task", ("shape", "aspect_ratio", "mu")),
                    ("admittance", ("kind", "source", "matrix")),
                    ("starts", ("n", "seed", "digest")), ("tables", ("last_state", "reason"))):
        if not isinstance(doc[k], dict) or any(x not in doc[k] for x in keys):
            raise RolloutError(f"rollout file {k} must be an object with {', '.join(keys)}")
    if not isinstance(doc["paths"], dict):
        raise RolloutError("rollout file paths must be an object of columns")
    if doc["outcomes"] != list(OUTCOMES):
        raise RolloutError(f"rollout file outcomes {doc['outcomes']!r} are not {list(OUTCOMES)}")
    n = doc["starts"].get("n")
    P = doc["paths"]
    for k, kind in COLUMNS.items():
        col = P.get(k)
        if not isinstance(col, list) or len(col) != n:
            raise RolloutError(f"rollout column {k} must hold {n} values, got "
                               f"{len(col) if isinstance(col, list) else type(col).__name__}")
        ok = {"int": lambda v: isinstance(v, int) and not isinstance(v, bool),
              "bool": lambda v: isinstance(v, bool),
              "float": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v),
              "float?": lambda v: v is None or (isinstance(v, (int, float))
                                                and not isinstance(v, bool) and math.isfinite(v)),
              "index": lambda v: isinstance(v, int) and 0 <= v < len(doc["tables"].get(k, []))}[kind]
        bad = [j for j, v in enumerate(col) if not ok(v)]
        if bad:
            raise RolloutError(f"rollout column {k}[{bad[0]}] = {col[bad[0]]!r} is not a valid {kind}")
    if any(not 0 <= v < len(OUTCOMES) for v in P["outcome"]):
        raise RolloutError("rollout column outcome holds an unknown outcome")
    if _digest(P) != doc["checksum"]:
        raise RolloutError("rollout file checksum does not match its paths")
    counts = {name: P["outcome"].count(j) for j, name in enumerate(OUTCOMES)}
    if counts != doc["counts"]:
        raise RolloutError(f"rollout file counts {doc['counts']} do not match its paths {counts}")
    return doc


def dumps_doc(doc: dict) -> str:
    """Canonical text: one top-level field per line, one column per line."""
    parts = []
    for k, v in doc.items():
        if k == "paths":
            inner = ",\n  ".join(f"{json.dumps(c)}: {json.dumps(x, separators=(',', ':'), allow_nan=False)}"
                                 for c, x in v.items())
            parts.append(f' "paths": {{\n  {inner}\n }}')
        else:
            parts.append(f" {json.dumps(k)}: {json.dumps(v, separators=(', ', ': '), allow_nan=False)}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def write_doc(doc: dict, path) -> Path:
    """Write atomically (:func:`admlib.records.write_text_atomic`)."""
    from ..records import write_text_atomic
    return write_text_atomic(dumps_doc(check_doc(doc)), path)


def read_doc(path) -> dict:
    """Read and check a rollout file; any fault is a :class:`RolloutError` naming it."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RolloutError(f"{path}: unreadable rollout file ({e})") from None
    try:
        return check_doc(doc)
    except (RolloutError, AttributeError, TypeError, KeyError) as e:
        raise RolloutError(f"{path}: {e}") from None


def _matches(doc, spec, A, source, settings, digest=None) -> str:
    """Why a valid file is stale for the spec ('' if it is current)."""
    t = doc["task"]
    if (t["shape"], t["aspect_ratio"], t["mu"]) != (spec.shape, spec.ar, spec.mu):
        return "another task"
    a = doc["admittance"]
    if a["kind"] != spec.admittance or a["source"] != source:
        return f"admittance source {a['source']} is not {source}"
    if not np.allclose(a["matrix"], A, rtol=0, atol=1e-14):
        return "the admittance changed"
    s = doc["starts"]
    if s["n"] != spec.starts or s["seed"] != spec.seed or (digest and s["digest"] != digest):
        return "other starts"
    if doc["settings"] != settings:
        return "other settings"
    return ""


# ----------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------
SUMMARY_FIELDS = ["shape", "aspect_ratio", "mu", "admittance", "starts", *OUTCOMES,
                  "success_rate", "time_median", "time_p95", "time_from_contact_median",
                  "time_from_contact_p95", "contact_time_median", "contact_time_p95",
                  "assembled_without_contact", "force_peak", "force_p95", "force_median",
                  "vm_worst", "left_bounds", "failed_in_bounds", "failed_after_leaving",
                  "theta_peak", "theta_p95", "xtip_peak", "a11", "a12", "a13", "a22", "a23",
                  "a33", "source", "file"]


def columns(doc) -> dict:
    """The per-path columns as numpy arrays (null → NaN, bool → bool)."""
    out = {}
    for k, kind in COLUMNS.items():
        v = doc["paths"][k]
        if kind.startswith("float"):
            out[k] = np.array([np.nan if x is None else x for x in v], float)
        elif kind == "bool":
            out[k] = np.array(v, bool)
        else:
            out[k] = np.array(v, int)
    return out


def _q(x, p):
    return float(np.percentile(x, p)) if len(x) else None


def summary_row(doc, path=None, data_dir=None) -> dict:
    """The summary fields of one rollout file, from its per-path columns.

    Times are over the assembled paths: ``time`` from the start (free fall from the
    random start height included), ``time_from_contact`` from the first contact (paths
    that touched), ``contact_time`` the time spent holding a contact.  ``force_*``: of
    the per-path peak φ.  ``failed_in_bounds``: paths that did not assemble although
    they never left the certified bounds; ``failed_after_leaving``: those that left and
    did not assemble.  θ in radians, x_T in peg widths."""
    c = columns(doc)
    n = len(c["outcome"])
    asm = c["outcome"] == 0
    tt = c["time"][asm]
    touched = asm & np.isfinite(c["first_contact"])
    tfc = (c["time"] - c["first_contact"])[touched]
    tc = c["contact_time"][asm]
    t, A = doc["task"], doc["admittance"]["matrix"]
    vm = c["vm_worst"][np.isfinite(c["vm_worst"])]
    row = {"shape": t["shape"], "aspect_ratio": t["aspect_ratio"], "mu": t["mu"],
           "admittance": doc["admittance"]["kind"], "starts": n,
           **{name: int(np.sum(c["outcome"] == j)) for j, name in enumerate(OUTCOMES)},
           "success_rate": float(asm.mean()),
           "time_median": _q(tt, 50), "time_p95": _q(tt, 95),
           "time_from_contact_median": _q(tfc, 50), "time_from_contact_p95": _q(tfc, 95),
           "contact_time_median": _q(tc, 50), "contact_time_p95": _q(tc, 95),
           "assembled_without_contact": int(np.sum(asm & ~np.isfinite(c["first_contact"]))),
           "force_peak": float(c["phi_max"].max()), "force_p95": _q(c["phi_max"], 95),
           "force_median": _q(c["phi_max"], 50),
           "vm_worst": float(vm.max()) if len(vm) else None,
           "left_bounds": int(c["left_bounds"].sum()),
           "failed_in_bounds": int(np.sum(~asm & ~c["left_bounds"])),
           "failed_after_leaving": int(np.sum(~asm & c["left_bounds"])),
           "theta_peak": float(c["theta_max"].max()), "theta_p95": _q(c["theta_max"], 95),
           "xtip_peak": float(c["xtip_max"].max()),
           "a11": A[0][0], "a12": A[0][1], "a13": A[0][2], "a22": A[1][1], "a23": A[1][2],
           "a33": A[2][2], "source": doc["admittance"]["source"]}
    if path is not None:
        p = Path(path)
        row["file"] = (p.resolve().relative_to(Path(data_dir).resolve()).as_posix()
                       if data_dir is not None else p.name)
    return row


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def write_summary(specs, data_dir=DATA_DIR) -> Path:
    """``rollouts/summary.csv``: a row per cached rollout file of ``specs``."""
    data_dir = Path(data_dir)
    buf = io.StringIO()
    w = csv.DictWriter(buf, SUMMARY_FIELDS, lineterminator="\n")
    w.writeheader()
    for s in specs:
        p = rollout_path(s, data_dir)
        if not p.exists():
            continue
        try:
            doc = read_doc(p)
        except RolloutError:
            continue
        w.writerow({k: _fmt(v) for k, v in summary_row(doc, p, data_dir).items()})
    out = data_dir / "rollouts" / "summary.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".csv.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, out)
    return out


def read_summary(path) -> list[dict]:
    """summary.csv as a list of dicts with numbers parsed (empty cells → None)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            out = {}
            for k, v in r.items():
                if k in ("shape", "admittance", "source", "file"):
                    out[k] = v
                elif v == "":
                    out[k] = None
                else:
                    x = float(v)
                    out[k] = int(x) if x.is_integer() and k in ("starts", *OUTCOMES, "left_bounds",
                                                                 "failed_in_bounds", "failed_after_leaving",
                                                                 "assembled_without_contact") else x
            rows.append(out)
    return rows


# ----------------------------------------------------------------------------
# Running
# ----------------------------------------------------------------------------
def _cached(spec, A, source, settings, data_dir, log, digest=None) -> bool:
    p = rollout_path(spec, data_dir)
    if not p.exists():
        return False
    try:
        doc = read_doc(p)
    except RolloutError as e:
        log(f"corrupt rollout file, recomputing: {e}")
        os.replace(p, p.with_suffix(".corrupt"))
        return False
    why = _matches(doc, spec, A, source, settings, digest)
    if why:
        log(f"stale rollout file ({why}), recomputing: {p}")
        return False
    return True


def run_rollouts(specs, data_dir=DATA_DIR, *, executor=None, workers: int | None = None,
                 settings: Settings | None = None, progress: bool | None = None,
                 log=None) -> dict:
    """Compute every spec whose cache file is missing, corrupt or stale; write each
    file atomically as it finishes, then ``summary.csv``.

    ``executor``: any concurrent.futures-style executor; without one a local process
    pool of ``workers`` processes (default: all cores).  The admittances are read from
    the run records here, before anything runs (a missing record is an error naming
    it).  Returns counts {"done", "cached", "failed", "total", "wall_s"}."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    data_dir = Path(data_dir)
    specs = list(dict.fromkeys(specs))
    st = asdict(settings or Settings())
    if (data_dir / "rollouts").exists():
        for tmp in (data_dir / "rollouts").rglob(".tmp-*.json"):
            tmp.unlink()
    adm = {s: resolve_admittance(s, data_dir) for s in specs}
    counts = {"done": 0, "cached": 0, "failed": 0, "total": len(specs)}
    todo, digests = [], {}
    for s in specs:
        tk = (s.shape, s.ar, s.mu, s.starts, s.seed)
        if tk not in digests:
            digests[tk] = _starts_digest(spec_starts(s))
        if _cached(s, *adm[s], st, data_dir, log, digests[tk]):
            counts["cached"] += 1
        else:
            todo.append(s)
    todo.sort(key=lambda s: -s.ar)               # the long pegs first: they take longest
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    if show:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), initial=counts["cached"], desc="rollouts", unit="task",
                   file=sys.stderr, dynamic_ncols=True)
    t0 = time.perf_counter()
    every = max(1, len(todo) // 20)
    own = executor is None and todo
    if own:
        import multiprocessing as mp
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = "1"
        executor = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                       mp_context=mp.get_context("spawn"))
    try:
        pending = {executor.submit(run_rollout, s, adm[s][0], adm[s][1], st): s for s in todo}
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for f in finished:
                s = pending.pop(f)
                try:
                    write_doc(f.result(), rollout_path(s, data_dir))
                    counts["done"] += 1
                except Exception as exc:           # recorded; the others go on
                    counts["failed"] += 1
                    log(f"failed: {s.label()}: {type(exc).__name__}: {exc}")
                n = counts["done"] + counts["failed"]
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(done=counts["done"], cached=counts["cached"],
                                    failed=counts["failed"])
                elif n % every == 0 or n == len(todo):
                    el = time.perf_counter() - t0
                    log(f"rollouts: {n}/{len(todo)} to run ({counts['cached']} cached, "
                        f"{counts['failed']} failed), {el / 60:.1f} min, "
                        f"ETA {el / n * (len(todo) - n) / 60:.1f} min")
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    counts["wall_s"] = time.perf_counter() - t0
    write_summary(specs, data_dir)
    return counts


def load_rollouts(specs, data_dir=DATA_DIR, *, missing: str = "raise") -> list:
    """[(spec, document)] of the cached specs; a missing file raises (``missing="raise"``)
    naming it and ``make rollouts``, or is skipped."""
    out = []
    for s in specs:
        p = rollout_path(s, data_dir)
        if not p.exists():
            if missing == "raise":
                raise FileNotFoundError(f"no cached rollouts for {s.label()}: {p}; run "
                                        "`make rollouts` (python -m admlib rollouts)")
            continue
        out.append((s, read_doc(p)))
    return out


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------
def cmd_rollouts(a) -> int:
    from ..sweep import _executor_for, parse_range
    shapes = [s.strip() for s in a.shape.split(",") if s.strip()]
    for s in shapes:
        if s not in MC_SHAPES:
            raise ValueError(f"shape must be rect, tri or stake, got {s!r}")
    kinds = [k.strip() for k in a.admittance.split(",") if k.strip()]
    specs = mc_specs(shapes, parse_range(a.ar), parse_range(a.mu), kinds, a.starts, a.seed)
    ex, client = _executor_for(a)
    try:
        c = run_rollouts(specs, a.data_dir, executor=ex, workers=a.workers)
    finally:
        if client is not None:
            client.close()
    print(f"{c['total']} rollout sets: {c['done']} done, {c['cached']} cached, {c['failed']} "
          f"failed in {c['wall_s']:.1f} s → {Path(a.data_dir) / 'rollouts' / 'summary.csv'}",
          file=sys.stderr)
    return 0 if c["failed"] == 0 else 1


def add_commands(sub):
    """Register ``rollouts`` on an argparse subparsers object (see admlib.cli)."""
    r = sub.add_parser("rollouts", help="refresh the Monte Carlo insertions (data/rollouts)")
    r.add_argument("--shape", default=",".join(MC_SHAPES))
    r.add_argument("--ar", default=",".join(f"{a:g}" for a in MC_AR))
    r.add_argument("--mu", default=",".join(f"{m:g}" for m in MC_MU))
    r.add_argument("--admittance", default=",".join(KINDS), help="kinds, comma-separated")
    r.add_argument("--starts", type=int, default=MC_STARTS, help="random starts per task")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--workers", type=int, default=None, help="local worker processes")
    r.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786)")
    r.add_argument("--data-dir", default=str(DATA_DIR))
    r.set_defaults(fn=cmd_rollouts)
