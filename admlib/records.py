"""The run record (../shared/RUN_RECORD.md): building, validating, reading, writing,
and recomputing it from the record alone.

The record is the public contract: an outside tool can check a published admittance
from it without admlib, because it carries the task's full geometry and, for every
configuration, its state ID and q.  :func:`recompute` does that check with the core
functions.

>>> check_record({"schema": "admlib.run/0"})
Traceback (most recent call last):
...
admlib.records.RecordError: record schema must be 'admlib.run/1', got 'admlib.run/0'
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .configs import ConfigSet
from .geometry import Task
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion
from .select import constraint_margins

__all__ = ["SCHEMA", "RecordError", "check_record", "read_record", "write_record",
           "recompute", "task_key", "dumps"]

SCHEMA = "admlib.run/1"
STATUSES = ("optimal", "infeasible", "failed")
OBJECTIVES = ("velocity", "friction")


EXTREMAL_DIGITS = 11     # per-configuration numbers: q to ~1e-11 W, ample to recompute


class RecordError(ValueError):
    """A run record that is unreadable or breaks the schema."""


def _req(d, key, kind, where):
    if not isinstance(d, dict) or key not in d:
        raise RecordError(f"record {where} is missing {key!r}")
    v = d[key]
    if kind == "number":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise RecordError(f"record {where}.{key} must be a finite number, got {v!r}")
    elif kind == "number?":
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v)):
            raise RecordError(f"record {where}.{key} must be a finite number or null, got {v!r}")
    elif not isinstance(v, kind):
        raise RecordError(f"record {where}.{key} must be {getattr(kind, '__name__', kind)}, "
                          f"got {type(v).__name__}")
    return v


def _matrix(v, shape, where):
    try:
        a = np.array(v, float)
    except (TypeError, ValueError):
        raise RecordError(f"record {where} is not numeric") from None
    if shape is not None and a.shape != shape:
        raise RecordError(f"record {where} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise RecordError(f"record {where} has non-finite entries")
    return a


def check_record(rec: dict) -> dict:
    """Validate a run record against the schema; return it, or raise RecordError."""
    if not isinstance(rec, dict):
        raise RecordError(f"record must be a JSON object, got {type(rec).__name__}")
    if rec.get("schema") != SCHEMA:
        raise RecordError(f"record schema must be {SCHEMA!r}, got {rec.get('schema')!r}")
    res = _req(rec, "result", dict, "")
    if res.get("status") == "failed":        # a failed run carries its error, not results
        _req(res, "error", str, "result")
        _req(rec, "task", dict, "")
        _req(rec, "provenance", dict, "")
        return rec
    task = _req(rec, "task", dict, "")
    for k in ("aspect_ratio", "mu", "y_assembled", "margin_min"):
        _req(task, k, "number", "task")
    _req(task, "shape", str, "task")
    _req(task, "bounds", dict, "task")
    _matrix(_req(task, "peg", list, "task"), None, "task.peg")
    _matrix(_req(task, "fixed", list, "task"), None, "task.fixed")
    obj = _req(rec, "objective", str, "")
    if obj not in OBJECTIVES:
        raise RecordError(f"record objective must be one of {OBJECTIVES}, got {obj!r}")
    _req(rec, "options", dict, "")
    st = _req(res, "status", str, "result")
    if st not in STATUSES:
        raise RecordError(f"record result.status must be one of {STATUSES}, got {st!r}")
    A = _matrix(_req(res, "admittance", list, "result"), (3, 3), "result.admittance")
    if not np.allclose(A, A.T, atol=1e-12) or np.linalg.eigvalsh(A)[0] <= 0:
        raise RecordError("record result.admittance is not symmetric positive definite")
    for k in ("vm_worst", "vm_lower_bound"):
        _req(res, k, "number", "result")
    _req(res, "min_margin", "number?", "result")
    _req(res, "mu_max", "number?", "result")
    _matrix(_req(res, "compliance_center", list, "result"), (2,), "result.compliance_center")
    dom = _req(res, "dominating", dict, "result")
    _req(dom, "state", str, "result.dominating")
    _matrix(_req(dom, "q", list, "result.dominating"), (3,), "result.dominating.q")
    ext = _req(rec, "extremals", list, "")
    for k, e in enumerate(ext):
        w = f"extremals[{k}]"
        _req(e, "state", str, w)
        _matrix(_req(e, "q", list, w), (3,), w + ".q")
        if _req(e, "use", str, w) not in ("velocity", "constraint", "certification"):
            raise RecordError(f"record {w}.use must be velocity, constraint or certification")
        _req(e, "vm", "number?", w)
        _req(e, "margin", "number?", w)
    cert = _req(rec, "certification", dict, "")
    for k in ("configurations", "violations"):
        _req(cert, k, "number", "certification")
    _req(rec, "provenance", dict, "")
    return rec


def _clean(x, digits: int = 17):
    """JSON-ready: numpy to Python, non-finite floats to None, floats to ``digits``
    significant digits (17: exact)."""
    if isinstance(x, dict):
        return {k: _clean(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist(), digits)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        if not math.isfinite(v):
            return None
        return v if digits >= 17 else float(f"{v:.{digits}g}")
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def dumps(rec: dict) -> str:
    """Canonical JSON text of a record: one top-level field per line and one
    configuration per line, configuration numbers to 11 significant digits (the rest exact), a trailing newline.

    >>> print(dumps({"a": [1.0, 2.0], "extremals": [{"q": [0.1, 0.2]}]}))
    {
     "a": [1.0, 2.0],
     "extremals": [
      {"q": [0.1, 0.2]}
     ]
    }
    <BLANKLINE>
    """
    rec = _clean(rec)
    sep = (", ", ": ")
    parts = []
    for k, v in rec.items():
        if k == "extremals" and isinstance(v, list):
            inner = ",\n  ".join(json.dumps(_clean(e, EXTREMAL_DIGITS), separators=sep,
                                             allow_nan=False) for e in v)
            parts.append(f' "{k}": [\n  {inner}\n ]' if v else f' "{k}": []')
        else:
            parts.append(f" {json.dumps(k)}: {json.dumps(v, separators=sep, allow_nan=False)}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def write_record(rec: dict, path) -> Path:
    """Write atomically: a temporary file in the same folder, then a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = dumps(rec)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_record(path) -> dict:
    """Read and validate a record; a corrupt or schema-invalid file raises RecordError
    naming the file."""
    path = Path(path)
    try:
        rec = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RecordError(f"{path}: unreadable run record ({e})") from None
    try:
        return check_record(rec)
    except RecordError as e:
        raise RecordError(f"{path}: {e}") from None


def task_key(task_json: dict, objective: str, options: dict) -> str:
    """Stable hash of a task and its options: the cache name."""
    blob = json.dumps(_clean({"task": task_json, "objective": objective, "options": options}),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def recompute(rec: dict, mu: float | None = None) -> dict:
    """Recompute Vm and margins of a record's configurations from the record alone.

    Returns {"vm": [...], "margin": [...], "vm_worst": float, "min_margin": float,
    "mu_max_ok": bool} where margins are the minimum over the friction corners for
    μ' ∈ [0, mu] (mu defaults to the record's design friction) and Vm is at μ' = mu.
    Invalid motions give margin None.
    """
    check_record(rec)
    task = Task.from_json(rec["task"])
    mu = task.mu if mu is None else float(mu)
    if mu < 0:
        raise ValueError(f"mu must be ≥ 0, got {mu!r}")
    A = np.array(rec["result"]["admittance"], float)[None]
    ext = rec["extremals"]
    ids = [e["state"] for e in ext]
    q = np.array([e["q"] for e in ext], float)
    cs = ConfigSet.from_ids(task, ids, q, [e["use"] for e in ext])
    cm, valid = constraint_margins(A, task, cs, mu)
    m = cm.min(0)[0]
    vel = np.array([e["use"] == "velocity" for e in ext])
    vm = np.full(len(ext), np.nan)
    if vel.any():
        vs = cs.subset(np.nonzero(vel)[0])
        mot = resolve_motion(A, vs.wn, vs.wt, vs.nc, task.t0, mu)
        vm[vel] = velocity_metric(mot.t[0], ideal_twist(task, vs.q), task.peg)
    cons = ~vel
    mins = m[cons] if cons.any() else m
    return {
        "vm": [float(v) if np.isfinite(v) else None for v in vm],
        "margin": [float(v) if np.isfinite(v) else None for v in m],
        "vm_worst": float(np.nanmax(vm)) if vel.any() else 0.0,
        "min_margin": float(mins.min()) if len(mins) else math.inf,
    }
