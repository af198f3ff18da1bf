"""Monte Carlo insertions over the task grid (issues 10, 16), cached like the sweep's runs.

The set: rect, tri and stake × AR 2, 6, 12 × μ 0.3, 0.7, each under the admittances of
:data:`admlib.simulate.admittances.KINDS` (velocity, friction, rcc, identity,
rcc-tuned, insertion), in both nominal frames (``tool``, ``world``, :data:`FRAMES`), from
``starts`` (1,000) random starts per task (:func:`spec_starts`, the ``gap`` protocol
of :mod:`admlib.simulate.starts` by default; ``height`` is the earlier one).  The
starts of a task depend only on the task, the seed and the protocol, so every
admittance and frame of a task starts from the same poses (a paired comparison).

- **Engines.** ``quasistatic`` (:func:`admlib.simulate.simulate`) or ``mujoco``
  (``admlib.simulate.mjengine.simulate_mujoco``, where that module exists).
- **Cache.** One file per (task, admittance, frame, engine):
  ``data/rollouts/<shape>/<shape>-ar06.00-mu0.30-<admittance>-<frame>.json`` (a
  ``-mujoco`` suffix for that engine), in the format of :mod:`admlib.simulate.rollfile`.
  Files are written atomically by the parent process (a temporary file, then a
  rename), so an interrupted run leaves no partial file and a rerun resumes.  A file
  that does not parse, breaks the format or fails its checksum is reported, renamed
  ``.corrupt`` and recomputed; a valid file made by another simulator version
  (:data:`admlib.simulate.core.SIM_VERSION`), for another admittance, other starts or
  other settings is *stale* and recomputed.
- **rcc-tuned.** Tuned on its own starts with the quasi-static simulator whatever the
  engine; a MuJoCo file takes the tuned RCC of the current quasi-static file of its
  task and frame where there is one (:func:`tuned_sibling`), so run the quasi-static
  set first.
- **Executors.** As the sweep (:mod:`admlib.sweep`): any concurrent.futures-style
  executor, local worker processes by default, a Dask cluster with ``--scheduler``.
- **Summary.** ``data/rollouts/summary.csv``, a row per file
  (:func:`admlib.simulate.rollfile.summary_row`).

``python -m admlib rollouts [--workers N] [--scheduler ADDR] [--nominal-frame tool,world]
[--engine quasistatic|mujoco]``; ``make rollouts``.

>>> s = mc_specs(kinds=KINDS, frames=FRAMES)
>>> len(s), s[0]
(216, RolloutSpec(shape='rect', ar=2.0, mu=0.3, admittance='velocity', starts=1000, seed=1, frame='tool', engine='quasistatic', protocol='gap', gap=0.2))
>>> rollout_path(s[1], "data").as_posix()
'data/rollouts/rect/rect-ar02.00-mu0.30-velocity-world.json'
"""
from __future__ import annotations

import os
import re
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .admittances import DATA_DIR, KINDS, admittance, insertion_record, selected_record
from .core import OUTCOMES, SIM_VERSION, Settings, simulate
from .rollfile import (COLUMNS, SCHEMA, SUMMARY_FIELDS, RolloutError, check_doc, columns,
                       digest, doc_columns, dumps_doc, read_doc, read_summary, starts_digest,
                       summary_row, write_doc)
from .rollfile import write_summary as _write_summary_paths
from .starts import PROTOCOLS, START_GAP, draw_starts
from .stepper import FRAMES

__all__ = ["MC_SHAPES", "MC_AR", "MC_MU", "MC_STARTS", "MC_KINDS", "FRAMES", "ENGINES",
           "SCHEMA", "COLUMNS", "SUMMARY_FIELDS", "RolloutError", "RolloutSpec", "mc_specs",
           "rollout_path", "spec_starts", "tuning_starts", "resolve_admittance", "run_rollout",
           "check_doc", "dumps_doc", "write_doc", "read_doc", "summary_row", "run_rollouts", "digest",
           "write_summary", "load_rollouts", "read_summary", "add_commands", "columns",
           "tuned_sibling"]

MC_SHAPES = ("rect", "tri", "stake")
MC_AR = (2.0, 6.0, 12.0)
MC_MU = (0.3, 0.7)
MC_STARTS = 1000
MC_KINDS = KINDS[:4]       # mc_specs' default: the chapter's four (all of KINDS: --admittance)
ENGINES = ("quasistatic", "mujoco")
_starts_digest = starts_digest      # the earlier name (admlib.simulate.report reads it)


@dataclass(frozen=True)
class RolloutSpec:
    """The rollouts of one task under one admittance kind, nominal frame and engine."""

    shape: str
    ar: float
    mu: float
    admittance: str = "velocity"
    starts: int = MC_STARTS
    seed: int = 1
    frame: str = "tool"
    engine: str = "quasistatic"
    protocol: str = "gap"
    gap: float = START_GAP

    def task(self):
        from ..geometry import make_task
        return make_task(self.shape, self.ar, self.mu)

    def label(self) -> str:
        return (f"{self.shape} AR {self.ar:g} μ {self.mu:g} {self.admittance} {self.frame}"
                + ("" if self.engine == "quasistatic" else f" {self.engine}"))

    def words(self) -> list[int]:
        return [self.seed, MC_SHAPES.index(self.shape), round(self.ar * 1000), round(self.mu * 1000)]

    def rng(self) -> np.random.Generator:
        """The starts' generator: the task and the seed, not the admittance or frame."""
        return np.random.default_rng(self.words())


def mc_specs(shapes=MC_SHAPES, ars=MC_AR, mus=MC_MU, kinds=MC_KINDS, starts=MC_STARTS,
             seed=1, frames=("tool",), engine="quasistatic", protocol="gap",
             gap=START_GAP) -> list[RolloutSpec]:
    """The grid shapes × AR × μ × admittance kinds × frames, in that order."""
    for k in kinds:
        if k not in KINDS:
            raise RolloutError(f"admittance must be one of {', '.join(KINDS)}, got {k!r}")
    for f in frames:
        if f not in FRAMES:
            raise RolloutError(f"nominal frame must be one of {', '.join(FRAMES)}, got {f!r}")
    if engine not in ENGINES:
        raise RolloutError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if protocol not in PROTOCOLS:
        raise RolloutError(f"start protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    if starts < 1:
        raise RolloutError(f"starts must be ≥ 1, got {starts!r}")
    return [RolloutSpec(s, float(a), float(m), k, int(starts), int(seed), f, engine, protocol,
                        float(gap))
            for s in shapes for a in ars for m in mus for k in kinds for f in frames]


def rollout_path(spec: RolloutSpec, data_dir=DATA_DIR) -> Path:
    eng = "" if spec.engine == "quasistatic" else f"-{spec.engine}"
    return (Path(data_dir) / "rollouts" / spec.shape /
            f"{spec.shape}-ar{spec.ar:05.2f}-mu{spec.mu:.2f}-{spec.admittance}-{spec.frame}{eng}.json")


def spec_starts(spec: RolloutSpec) -> np.ndarray:
    """The spec's starts (N, 3), the same for every admittance and frame of its task."""
    return draw_starts(spec.task(), spec.starts, spec.rng(), spec.protocol, spec.gap)


def tuning_starts(spec: RolloutSpec) -> np.ndarray:
    """rcc-tuned's tuning starts: the spec's protocol from their own seed stream."""
    from .tuning import TUNE_STARTS, TUNE_STREAM
    rng = np.random.default_rng(spec.words() + [TUNE_STREAM])
    return draw_starts(spec.task(), TUNE_STARTS, rng, spec.protocol, spec.gap)


def resolve_admittance(spec: RolloutSpec, data_dir=DATA_DIR) -> tuple[list, str]:
    """(A as nested lists, its source): a run record path relative to ``data_dir``
    for the selected kinds, else the kind's name (rcc-tuned: no A yet, [] — it is
    tuned in the worker)."""
    if spec.admittance == "rcc-tuned":
        return [], "rcc-tuned"
    task = spec.task()
    A = admittance(task, spec.admittance, data_dir)
    if spec.admittance in ("velocity", "friction", "insertion"):
        p, _ = (insertion_record(task, data_dir) if spec.admittance == "insertion"
                else selected_record(task, spec.admittance, data_dir))
        src = Path(p).relative_to(Path(data_dir)).as_posix()      # runs/<shape>/<objective>/…
    else:
        src = spec.admittance
    return np.asarray(A, float).tolist(), src


def _engine(spec, st: Settings):
    """(the engine's simulate function (task, A, starts) → Rollouts, its settings as a
    dict): the quasi-static simulator under ``st``, or MuJoCo under its own defaults."""
    if spec.engine == "quasistatic":
        return (lambda task, A, q: simulate(task, A, q, settings=st)), asdict(st)
    try:
        from .mjengine import simulate_mujoco
        from .mjmodel import MjSettings
    except ImportError as e:
        raise ValueError(f"engine mujoco needs admlib.simulate.mjengine ({e})") from None
    ms = MjSettings()
    return ((lambda task, A, q: simulate_mujoco(task, A, q, mu=task.mu, nominal_frame=spec.frame,
                                                settings=ms)),
            {**asdict(ms), "nominal_frame": spec.frame})


def run_rollout(spec: RolloutSpec, A, source: str, settings: dict | None = None,
                tuning: dict | None = None) -> dict:
    """Simulate the spec's starts under A (in a worker) and return the cache document;
    for rcc-tuned, tune the RCC first on the tuning starts (quasi-static), unless
    ``tuning`` (a current quasi-static file's ``tuning``, with A its matrix) is given."""
    st = Settings(**{**(settings or {}), "nominal_frame": spec.frame})
    task = spec.task()
    q = spec_starts(spec)
    extra = {}
    if spec.admittance == "rcc-tuned" and tuning is not None:
        extra = {"tuning": tuning}
    elif spec.admittance == "rcc-tuned":
        from .tuning import TUNE_STARTS, tune_rcc
        A, table = tune_rcc(task, tuning_starts(spec), settings=st)
        extra = {"tuning": {"starts": TUNE_STARTS, "grid": table}}
    run, st_doc = _engine(spec, st)
    res = run(task, np.array(A, float), q)
    return _document(spec, A, source, q, res, st_doc, extra)


def run_rollout_group(specs, As, sources, settings: dict | None = None) -> list:
    """The quasi-static specs of one task and start set (not rcc-tuned, which is tuned
    first), simulated in one batch (:func:`admlib.simulate.core.simulate_pairs`: each path
    as :func:`run_rollout` gives it, to rounding; many small batches cost NumPy's
    per-call overhead many times): their cache documents, in order."""
    from .core import simulate_pairs
    st = Settings(**(settings or {}))        # each pair carries its own frame
    task, q = specs[0].task(), spec_starts(specs[0])
    res = simulate_pairs(task, [(np.array(A, float), s.frame) for s, A in zip(specs, As)], q,
                         settings=st)
    for r in res:                 # each file's provenance: an equal share of the batch's time
        r.wall_s /= len(res)
    return [_document(s, A, src, q, r, {**asdict(st), "nominal_frame": s.frame}, {})
            for s, A, src, r in zip(specs, As, sources, res)]


def _group_key(spec: RolloutSpec):
    """Specs with the same key can share one batch (:func:`run_rollout_group`); None:
    run alone (MuJoCo, or rcc-tuned, which is tuned first)."""
    if spec.engine != "quasistatic" or spec.admittance == "rcc-tuned":
        return None
    return (spec.shape, spec.ar, spec.mu, spec.starts, spec.seed, spec.protocol, spec.gap)


def _document(spec, A, source, q, res, st_doc, extra) -> dict:
    """The cache document of one spec's rollouts ``res`` from starts q."""
    from .. import __version__
    task = spec.task()
    tables, cols = doc_columns(res)
    doc = {"schema": SCHEMA,
           "task": {"shape": spec.shape, "aspect_ratio": spec.ar, "mu": spec.mu,
                    "bounds": task.bounds.to_json()},
           "admittance": {"kind": spec.admittance, "source": source,
                          "matrix": np.asarray(A, float).tolist(), **extra},
           "starts": {"n": len(q), "seed": spec.seed, "protocol": spec.protocol,
                      "gap": spec.gap, "digest": starts_digest(q)},
           "simulator": {"engine": spec.engine, "version": SIM_VERSION,
                         "nominal_frame": spec.frame},
           "settings": st_doc,
           "outcomes": list(OUTCOMES),
           "counts": res.counts(),
           "tables": tables,
           "paths": cols,
           "provenance": {"admlib": __version__, "elapsed_s": round(res.wall_s, 3)}}
    doc["checksum"] = digest(doc["paths"])
    return doc


def _matches(doc, spec, A, source, settings, digest=None) -> str:
    """Why a valid file is stale for the spec ('' if it is current)."""
    t = doc["task"]
    if (t["shape"], t["aspect_ratio"], t["mu"]) != (spec.shape, spec.ar, spec.mu):
        return "another task"
    sim = doc["simulator"]
    if sim["version"] != SIM_VERSION or sim["engine"] != spec.engine:
        return f"simulator {sim['engine']} version {sim['version']} is not {spec.engine} {SIM_VERSION}"
    if sim["nominal_frame"] != spec.frame:
        return "another nominal frame"
    a = doc["admittance"]
    if a["kind"] != spec.admittance or a["source"] != source:
        return f"admittance source {a['source']} is not {source}"
    if spec.admittance != "rcc-tuned" and not np.allclose(a["matrix"], A, rtol=0, atol=1e-14):
        return "the admittance changed"
    s = doc["starts"]
    if (s["n"] != spec.starts or s["seed"] != spec.seed or s["protocol"] != spec.protocol
            or (digest and s["digest"] != digest)):
        return "other starts"
    want = ({**settings, "nominal_frame": spec.frame} if spec.engine == "quasistatic"
            else _engine(spec, Settings())[1])       # MuJoCo: its model and contact settings
    if doc["settings"] != want:
        return "other settings"
    return ""


def write_summary(specs, data_dir=DATA_DIR) -> Path:
    """``rollouts/summary.csv``: a row per cached rollout file of the cache, those of
    ``specs`` and every other one already there (a run of some kinds keeps the others'
    rows), in one order whatever was run: engine, shape, AR, μ, kind, frame (the orders
    of :data:`ENGINES`, :data:`MC_SHAPES`, :data:`KINDS`, :data:`FRAMES`)."""
    root = Path(data_dir) / "rollouts"
    paths = {rollout_path(s, data_dir) for s in specs}
    paths |= {p for sh in MC_SHAPES for p in (root / sh).glob(f"{sh}-*.json")}
    keyed = []
    for p in paths:
        m = _FILE_NAME.match(p.name)
        if m and m[1] in MC_SHAPES and m[4] in KINDS:
            keyed.append(((ENGINES.index(m[6] or "quasistatic"), MC_SHAPES.index(m[1]),
                           float(m[2]), float(m[3]), KINDS.index(m[4]), FRAMES.index(m[5])), p))
    return _write_summary_paths([p for _, p in sorted(keyed)], data_dir)


# rollout_path's file name: shape, AR, μ, kind, frame and the engine suffix
_FILE_NAME = re.compile(r"^([a-z]+)-ar([0-9.]+)-mu([0-9.]+)-(.+)-(tool|world)(?:-(mujoco))?\.json$")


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


BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def tuned_sibling(spec: RolloutSpec, settings: dict, data_dir=DATA_DIR):
    """rcc-tuned's (A, tuning) from the current quasi-static file of the same task and
    frame, or None.  The tuning is quasi-static in both engines and depends only on the
    task, the seed, the protocol and gap, the frame and the settings, so the MuJoCo run
    takes the same RCC without tuning it again."""
    if spec.engine == "quasistatic" or spec.admittance != "rcc-tuned":
        return None
    p = rollout_path(replace(spec, engine="quasistatic"), data_dir)
    try:
        doc = read_doc(p)
    except (OSError, RolloutError):
        return None
    sib = replace(spec, engine="quasistatic", starts=doc["starts"]["n"])
    if _matches(doc, sib, [], "rcc-tuned", settings, starts_digest(spec_starts(sib))):
        return None
    return doc["admittance"]["matrix"], doc["admittance"]["tuning"]


def _collect(executor, todo, adm, st, data_dir, counts, bar, log, t0):
    """Submit the specs to run, write each file as it finishes, report progress."""
    every = max(1, len(todo) // 50)
    pending, groups = {}, {}
    for s in todo:
        k = _group_key(s)
        if k is not None:
            groups.setdefault(k, []).append(s)
            continue
        sib = tuned_sibling(s, st, data_dir)
        args = (sib[0], adm[s][1], st, sib[1]) if sib else (adm[s][0], adm[s][1], st)
        pending[executor.submit(run_rollout, s, *args)] = [s]
    for G in groups.values():
        pending[executor.submit(run_rollout_group, G, [adm[s][0] for s in G],
                                [adm[s][1] for s in G], st)] = G
    while pending:
        finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for f in finished:
            G = pending.pop(f)
            written = 0
            try:
                docs = f.result()
                for s, doc in zip(G, docs if isinstance(docs, list) else [docs]):
                    write_doc(doc, rollout_path(s, data_dir))
                    written += 1
                    counts["done"] += 1
            except Exception as exc:           # recorded; the others go on
                counts["failed"] += len(G) - written
                log(f"failed: {', '.join(s.label() for s in G)}: {type(exc).__name__}: {exc}")
            n = counts["done"] + counts["failed"]
            if bar is not None:
                bar.update(len(G))
                bar.set_postfix(done=counts["done"], cached=counts["cached"],
                                failed=counts["failed"])
            elif n % every == 0 or n == len(todo):
                el = time.perf_counter() - t0
                log(f"rollouts: {n}/{len(todo)} to run ({counts['cached']} cached, "
                    f"{counts['failed']} failed), {el / 60:.1f} min, "
                    f"ETA {el / n * (len(todo) - n) / 60:.1f} min")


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
        tk = (s.shape, s.ar, s.mu, s.starts, s.seed, s.protocol, s.gap)
        if tk not in digests:
            digests[tk] = starts_digest(spec_starts(s))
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
    own = executor is None and todo
    saved = {}
    if own:
        import multiprocessing as mp
        saved = {v: os.environ.get(v) for v in BLAS_VARS}
        os.environ.update({v: "1" for v in BLAS_VARS})     # one thread per worker process
        executor = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                       mp_context=mp.get_context("spawn"))
    try:
        _collect(executor, todo, adm, st, data_dir, counts, bar, log, t0)
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
            for v, old in saved.items():                       # the caller's values back
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old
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
    from ..sweep import executor_for, parse_range
    shapes = [s.strip() for s in a.shape.split(",") if s.strip()]
    for s in shapes:
        if s not in MC_SHAPES:
            raise RolloutError(f"shape must be rect, tri or stake, got {s!r}")
    kinds = [k.strip() for k in a.admittance.split(",") if k.strip()]
    frames = [f.strip() for f in a.nominal_frame.split(",") if f.strip()]
    specs = mc_specs(shapes, parse_range(a.ar), parse_range(a.mu), kinds, a.starts, a.seed,
                     frames, a.engine, a.protocol, a.gap)
    ex, client = executor_for(a)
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
    r.add_argument("--nominal-frame", default=",".join(FRAMES),
                   help="frames of the nominal motion, comma-separated: tool (along the "
                        "peg's axis), world (straight down)")
    r.add_argument("--engine", default="quasistatic", choices=ENGINES)
    r.add_argument("--protocol", default="gap", choices=PROTOCOLS,
                   help="starts: gap (the peg lowered to --gap above the part) or height")
    r.add_argument("--gap", type=float, default=START_GAP, help="start gap (W)")
    r.add_argument("--workers", type=int, default=None, help="local worker processes")
    r.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786)")
    r.add_argument("--data-dir", default=str(DATA_DIR))
    r.set_defaults(fn=cmd_rollouts)
