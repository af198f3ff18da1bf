"""The run record (docs/run-record.md): validating, reading, writing, and recomputing
it from the record alone.

Validation uses the JSON Schemas shipped in ``admlib/schema/`` (draft 2020-12) through
the ``jsonschema`` package; only what a schema cannot express (finite numbers, a
symmetric positive-definite admittance) is checked in code.  Every error names the path
of the bad value.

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

import functools
import hashlib
import json
import math
import os
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from .configs import USES, ConfigSet
from .errors import AdmlibError
from .geometry import Task, TaskError
from .metric import ideal_twist, velocity_metric
from .motion import resolve_motion
from .reduction import constraint_margins

__all__ = ["csv_value", "SCHEMA", "RecordError", "check_record", "check_insertion_record", "check_task", "validator", "read_record",
           "read_task", "write_record", "recompute", "evaluate_on_task", "same_geometry", "task_key", "dumps", "write_text_atomic"]

SCHEMA = "admlib.run/1"
SCHEMA_FILES = ("run-record", "task", "insertion-record")   # admlib/schema/<name>.schema.json


EXTREMAL_DIGITS = 11     # per-configuration numbers: q to ~1e-11 W, ample to recompute


class RecordError(AdmlibError):
    """A run record that is unreadable or breaks the schema."""


def _schema(name: str) -> dict:
    """A JSON Schema shipped with the package (``admlib/schema/<name>.schema.json``)."""
    return json.loads(resources.files(__package__).joinpath(
        "schema", f"{name}.schema.json").read_text(encoding="utf-8"))


@functools.lru_cache(maxsize=None)
def validator(name: str = "run-record"):
    """The compiled draft 2020-12 validator of a shipped schema: ``"run-record"``,
    ``"task"`` or ``"insertion-record"``.  Built once per process; the run-record schema resolves the task schema
    through a registry, so neither file needs a network or a path to find the other.

    >>> validator("task").is_valid({"shape": "rect"})
    False
    """
    if name not in SCHEMA_FILES:
        raise ValueError(f"schema must be one of {SCHEMA_FILES}, got {name!r}")
    from jsonschema import Draft202012Validator
    from referencing import Registry, Resource
    schemas = {n: _schema(n) for n in SCHEMA_FILES}
    for s in schemas.values():
        Draft202012Validator.check_schema(s)
    registry = Registry().with_resources(
        (s["$id"], Resource.from_contents(s)) for s in schemas.values())
    return Draft202012Validator(schemas[name], registry=registry)


def _where(path) -> str:
    """A JSON location as ``result.admittance[0][2]`` (empty for the root)."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _json_type(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    return {str: "string", list: "array", dict: "object"}.get(type(v), type(v).__name__)


def _short(v, n: int = 60) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def _describe(err, root: str) -> str:
    """One line naming the path of the bad value and the rule it broke."""
    where = _where(err.absolute_path)
    kind, rule, v = err.validator, err.validator_value, err.instance
    if kind == "required":
        missing = [k for k in rule if isinstance(v, dict) and k not in v]
        key = missing[0] if missing else "?"
        return f"{root} {where + '.' if where else ''}{key} is missing"
    if kind == "additionalProperties" and isinstance(v, dict):
        known = set(err.schema.get("properties", {}))
        extra = sorted(k for k in v if k not in known)
        key = extra[0] if extra else "?"
        return f"{root} {where + '.' if where else ''}{key} is not a field of the schema"
    at = f"{root} {where}" if where else root
    if kind == "type":
        want = " or ".join(rule) if isinstance(rule, list) else rule
        got = _json_type(v)
        return f"{at} must be of type {want}, got {got}" + ("" if v is None else f" {_short(v)}")
    if kind == "enum":
        return f"{at} must be one of {', '.join(map(repr, rule))}, got {_short(v)}"
    if kind == "const":
        return f"{at} must be {rule!r}, got {_short(v)}"
    if kind in ("minItems", "maxItems"):
        return f"{at} must have {'at least' if kind == 'minItems' else 'at most'} {rule} items, got {len(v)}"
    if kind in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        op = {"minimum": "≥", "exclusiveMinimum": ">", "maximum": "≤", "exclusiveMaximum": "<"}[kind]
        return f"{at} must be {op} {rule}, got {_short(v)}"
    if kind == "pattern":
        return f"{at} {_short(v)} is not a valid state ID (Vi-Ej, Ei-Vj, or two joined by a space)"
    return f"{at}: {err.message if len(err.message) <= 200 else err.message[:197] + '...'}"


def _branches(err) -> int:
    """How many conditional branches (then/else) led to an error: an error in a field
    itself beats the consequence it has on a conditional (a bad ``use`` before the ``vm``
    that ``use`` would require)."""
    return sum(1 for p in err.schema_path if p in ("then", "else"))


def _validate(doc, name: str, root: str):
    from jsonschema.exceptions import best_match
    errors = list(validator(name).iter_errors(doc))
    if errors:
        fewest = min(map(_branches, errors))
        err = best_match(e for e in errors if _branches(e) == fewest)
        raise RecordError(_describe(err, root))


def _non_finite(x, path=()):
    """The path of the first non-finite float in a JSON-like document, or None."""
    if isinstance(x, float):
        return None if math.isfinite(x) else path
    if isinstance(x, dict):
        items = x.items()
    elif isinstance(x, list):
        items = enumerate(x)
    else:
        return None
    for k, v in items:
        if isinstance(v, (dict, list, float)):
            p = _non_finite(v, path + (k,))
            if p is not None:
                return p
    return None


def _check_admittance(A, where: str):
    """Symmetric (to 1e-9 of its largest entry) and positive definite: what a schema
    cannot say about a 3×3 array."""
    a = np.array(A, float)
    tol = 1e-9 * max(float(np.abs(a).max()), 1e-300)
    for i in range(3):
        for j in range(i + 1, 3):
            if abs(a[i, j] - a[j, i]) > tol:
                raise RecordError(f"record {where} is not symmetric: a{i + 1}{j + 1} = "
                                  f"{float(a[i, j])!r} but a{j + 1}{i + 1} = {float(a[j, i])!r}")
    ev = float(np.linalg.eigvalsh(0.5 * (a + a.T))[0])
    if ev <= 0:
        raise RecordError(f"record {where} is not positive definite: smallest eigenvalue "
                          f"{ev:.6g}")


def check_insertion_record(rec: dict) -> dict:
    """Validate an insertion record (:mod:`admlib.insertion_run`) against
    ``insertion-record.schema.json``, and its ``result.admittance`` as symmetric positive
    definite; return it, or raise RecordError naming the path of the bad value."""
    _validate(rec, "insertion-record", "insertion record")
    _check_admittance(rec["result"]["admittance"], "result.admittance")
    return rec


def check_task(task: dict) -> dict:
    """Validate a task file (or a record's ``task``) against ``task.schema.json``;
    return it, or raise RecordError naming the path of the bad value.  The polygon
    rules (convex, counter-clockwise peg; simple, clockwise fixed part) are checked
    when the task is built, by :class:`admlib.geometry.Task`.

    >>> from admlib.geometry import rect_task
    >>> check_task({**rect_task(6).to_json(), "mu": "0.3"})
    Traceback (most recent call last):
    ...
    admlib.records.RecordError: task mu must be of type number, got string '0.3'
    """
    _validate(task, "task", "task")
    bad = _non_finite(task)
    if bad is not None:
        raise RecordError(f"task {_where(bad)} must be finite")
    return task


def check_record(rec: dict) -> dict:
    """Validate a run record against ``run-record.schema.json`` (docs/run-record.md);
    return it, or raise RecordError naming the path of the bad value.

    Beyond the schema: every number finite, and ``result.admittance`` symmetric positive
    definite.

    >>> check_record({"schema": "admlib.run/1", "result": {"status": "optimal"}})
    Traceback (most recent call last):
    ...
    admlib.records.RecordError: record task is missing
    """
    if not isinstance(rec, dict):
        raise RecordError(f"record must be a JSON object, got {type(rec).__name__}")
    if rec.get("schema") != SCHEMA:
        raise RecordError(f"record schema must be {SCHEMA!r}, got {rec.get('schema')!r}")
    _validate(rec, "run-record", "record")
    bad = _non_finite(rec)
    if bad is not None:
        raise RecordError(f"record {_where(bad)} must be finite")
    if rec["result"]["status"] != "failed":
        _check_admittance(rec["result"]["admittance"], "result.admittance")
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
    return write_text_atomic(dumps(rec), path)


def write_text_atomic(text: str, path) -> Path:
    """Write ``text`` to ``path`` atomically: a temporary file in the same folder, flushed
    to disk, then a rename; an interrupted write leaves no partial file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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


_VALID = set()      # SHA-256 digests of record texts that passed check_record (this process)


def read_record(path) -> dict:
    """Read and validate a record; a corrupt or schema-invalid file raises RecordError
    naming the file.  A text already validated in this process (the same bytes, by
    SHA-256) is parsed but not validated again: schema validation costs ~0.1 s a record,
    and the rollout and chapter code reads the same records many times."""
    import hashlib
    path = Path(path)
    try:
        raw = path.read_bytes()
        rec = json.loads(raw)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RecordError(f"{path}: unreadable run record ({e})") from None
    digest = hashlib.sha256(raw).digest()
    if digest in _VALID:
        return rec
    try:
        check_record(rec)
    except RecordError as e:
        raise RecordError(f"{path}: {e}") from None
    _VALID.add(digest)
    return rec


def read_task(path) -> Task:
    """Read a task file (docs/run-record.md, ``task``): JSON valid against
    ``task.schema.json`` whose polygons and bounds make a :class:`admlib.geometry.Task`.
    Any fault is one RecordError or TaskError naming the file and the field or vertex.

    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.json"
    >>> _ = f.write_text('{"shape": "rect"}')
    >>> read_task(f)                                  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    admlib.records.RecordError: .../t.json: task aspect_ratio is missing
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RecordError(f"{path}: unreadable task file ({e})") from None
    try:
        check_task(doc)
        return Task.from_json(doc)
    except (RecordError, TaskError) as e:
        raise type(e)(f"{path}: {e}") from None


def task_key(task_json: dict, objective: str, options: dict) -> str:
    """Stable hash of a task and its options: the cache name."""
    blob = json.dumps(_clean({"task": task_json, "objective": objective, "options": options}),
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def same_geometry(a: dict, b: dict) -> bool:
    """Whether two task objects (docs/run-record.md) are the same task but for μ: the
    same polygons, bounds, tip, nominal twist, margin and formulation.

    >>> from admlib.geometry import rect_task
    >>> same_geometry(rect_task(6).to_json(), rect_task(6, 0.7).to_json())
    True
    >>> same_geometry(rect_task(6).to_json(), rect_task(4).to_json())
    False
    """
    strip = lambda d: {k: v for k, v in _clean(d).items() if k != "mu"}
    return strip(a) == strip(b)


def recompute(rec: dict, mu: float | None = None) -> dict:
    """Recompute Vm and margins of a record's configurations from the record alone.

    ``mu`` defaults to the record's design friction; a negative μ is an AdmlibError.
    Returns a dict with four keys:

    - ``"vm"``: per extremal, in the record's order, Vm at μ' = mu for velocity use,
      else None (None too where Vm is not finite);
    - ``"margin"``: per extremal, the least margin over the friction corners for
      μ' ∈ [0, mu] (docs/theory.md §6), or None where it is not finite (an invalid
      motion, −inf; every vertex home, +inf);
    - ``"vm_worst"``: the largest finite Vm over the velocity extremals (0.0 if there are
      none);
    - ``"min_margin"``: the least margin over the constraint (and certification)
      extremals, or over all of them if the record has none of those; −inf if a motion
      there is invalid, +inf if the record has no extremals.
    """
    check_record(rec)
    task = Task.from_json(rec["task"])
    ext = rec["extremals"]
    cs = ConfigSet.from_ids(task, [e["state"] for e in ext], np.array([e["q"] for e in ext],
                                                                      float),
                            [e["use"] for e in ext])
    return _evaluate(np.array(rec["result"]["admittance"], float), task, cs, mu)


def evaluate_on_task(A, task: Task, mu: float | None = None, two_point: bool = True) -> dict:
    """Vm and margins of an admittance on a task's own extremal configurations: the
    task's contact states and extremals are analysed afresh (docs/theory.md §4, §8), so a
    record's A can be judged on another geometry.  The keys are those of
    :func:`recompute`, plus ``"extremals"``: the configurations, as in a record
    (``state``, ``q``, ``use``)."""
    from .contact import analyse
    an = analyse(task, two_point=True)
    cons = an.constraint
    if not two_point:
        cons = cons.subset(np.nonzero(cons.nc == 1)[0])
    if task.invariant_bounds:
        from .invariance import face_extremals
        states = an.states if two_point else [s for s in an.states if s.kind == "single"]
        cons = ConfigSet.concat([cons, face_extremals(task, states)])
    cs = ConfigSet.concat([an.velocity, cons])
    out = _evaluate(np.asarray(A, float), task, cs, mu)
    out["extremals"] = [{"state": cs.states[cs.state[k]], "q": cs.q[k].tolist(),
                         "use": USES[cs.use[k]]}
                        for k in range(len(cs))]
    return out


def _evaluate(A, task: Task, cs: ConfigSet, mu) -> dict:
    """:func:`recompute`'s numbers for an admittance on a configuration set."""
    mu = task.mu if mu is None else float(mu)
    if not mu >= 0:
        raise AdmlibError(f"mu must be ≥ 0, got {mu!r}")
    A = A[None]
    cm, valid = constraint_margins(A, task, cs, mu)
    m = cm.min(0)[0]
    vel = cs.use == USES.index("velocity")
    vm = np.full(len(cs), np.nan)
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


def csv_value(v) -> str:
    """One summary-CSV cell: empty for None, floats to 10 significant digits.

    >>> csv_value(None), csv_value(0.1 + 0.2), csv_value(3)
    ('', '0.3', '3')
    """
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)
