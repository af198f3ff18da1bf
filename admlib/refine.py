"""The continuation checks of a sweep's cached records (thesis §11; docs/theory.md
§11): runs that a neighbour's or the other objective's admittance beats on their own task,
the refine pass that re-optimises them, and the scan of optimal records at a finer
resolution.  Every check runs on a ``concurrent.futures``-style executor, like the sweep
(:mod:`admlib.sweep`)."""
from __future__ import annotations

import math
import sys

from .records import write_record
from .sweep import (DATA_DIR, load_cached, pool, record_path, run_spec, spec_index,
                    write_summary)

__all__ = ["check_neighbours", "refine_pass", "scan_records"]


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
    index = spec_index(specs)
    jobs, keys, found = [], [], {}
    for s in specs:
        rec = load_cached(s, data_dir)
        if rec is None or rec["result"]["status"] == "failed":
            continue
        seeds = neighbour_seeds(s, index, lambda x: load_cached(x, data_dir))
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
    with pool(executor, workers, needed=bool(jobs)) as ex:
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
            own = load_cached(s, data_dir)
            mine = {"source": "self", "admittance": own["result"]["admittance"]}
            before = [x for x in own["result"].get("seeds", []) if x["source"] != "self"]
            jobs.append((s, list(seeds) + [mine] + before))
        with pool(executor, workers) as ex:
            recs = _map(ex, run_spec, jobs, f"refine {n + 1}",
                        sys.stderr.isatty() if progress is None else progress)
        improved = 0
        for (s, _), rec in zip(jobs, recs):
            old = load_cached(s, data_dir)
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
    from .continuation import geometry_key
    groups = {}
    for s in specs[::stride]:
        rec = load_cached(s, data_dir)
        if rec is not None and rec["result"]["status"] == "optimal":
            groups.setdefault(geometry_key(rec["task"]), []).append(rec)
    jobs = [(recs, factor) for recs in groups.values()]
    with pool(executor, workers) as ex:
        res = _map(ex, _scan_job, jobs, "scan", sys.stderr.isatty() if progress is None else progress)
    return [(rec, r) for (recs, _), rs in zip(jobs, res) for rec, r in zip(recs, rs)]


def _scan_job(recs, factor):
    from .continuation import scan_records as scan
    return scan(recs, factor=factor)
