"""The rollout cache file and the summary (issues 10, 16; data/rollouts/README.md).

One JSON document per (task, admittance, nominal frame, engine), schema
:data:`SCHEMA`: the task, the admittance and its source, the starts (count, seed,
protocol, digest), the simulator (engine and :data:`admlib.simulate.core.SIM_VERSION`),
the settings, the outcome counts and the per-path columns :data:`COLUMNS` (outcomes,
not paths: a path is recomputed from its start).  :func:`summary_row` computes a row
of ``summary.csv`` from the columns.

>>> doc = {"paths": {"outcome": [0, 1]}}
>>> sorted(COLUMNS)[:3]
['ambiguous', 'branch', 'contact_time']
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from ..records import csv_value

from .core import JAM_CAUSES, OUTCOMES

__all__ = ["SCHEMA", "COLUMNS", "OPTIONAL", "SUMMARY_FIELDS", "RolloutError", "digest", "starts_digest",
           "round_sig", "doc_columns", "check_doc", "dumps_doc", "write_doc", "read_doc",
           "columns", "summary_row", "write_summary", "read_summary"]

SCHEMA = "admlib.rollouts/2"
DIGITS = 6                      # significant digits of the per-path numbers
# per-path columns: name → kind ("int", "bool", "float", "float?" = may be null, "index")
COLUMNS = {"outcome": "int", "time": "float", "first_contact": "float?",
           "contact_time": "float", "path_length": "float", "phi_max": "float",
           "vm_worst": "float?", "theta_max": "float", "xtip_max": "float",
           "left_bounds": "bool", "final_rms": "float", "events": "int",
           "ambiguous": "int", "last_state": "index", "branch": "index", "reason": "index",
           "x_final": "float", "y_final": "float", "theta_final": "float"}
TABLES = ("last_state", "branch", "reason")
# per-path columns of one engine only: MuJoCo's largest penetration (W) along the path
OPTIONAL = {"penetration": "float"}


def _kinds(paths) -> dict:
    """The column kinds a file's ``paths`` must have: :data:`COLUMNS` and the
    :data:`OPTIONAL` ones it holds."""
    return {**COLUMNS, **{k: v for k, v in OPTIONAL.items() if k in paths}}


class RolloutError(ValueError):
    """A rollout cache file that is unreadable, malformed or fails its checksum."""


def digest(x) -> str:
    return hashlib.sha256(json.dumps(x, sort_keys=True, separators=(",", ":"),
                                     allow_nan=False).encode()).hexdigest()[:16]


def starts_digest(q) -> str:
    return digest(np.round(np.asarray(q, float), 10).tolist())


def round_sig(v: float):
    if v is None or not math.isfinite(v):
        return None
    return float(f"{v:.{DIGITS}g}")


def doc_columns(res) -> tuple[dict, dict]:
    """(tables, columns) of a :class:`admlib.simulate.Rollouts` for the document."""
    last = [s[-1] if s else "" for s in res.states]
    branch = list(res.branch_final) if res.branch_final is not None else [""] * len(last)
    raw = {"last_state": last, "branch": branch, "reason": list(res.reason)}
    tables = {k: sorted(set(v)) for k, v in raw.items()}
    cols = {
        "outcome": res.outcome.astype(int).tolist(),
        "time": res.time, "first_contact": res.first_contact, "contact_time": res.contact_time,
        "path_length": res.path_length, "phi_max": res.phi_max, "vm_worst": res.vm_worst,
        "theta_max": res.theta_max, "xtip_max": res.xtip_max,
        "left_bounds": [bool(v) for v in res.left_bounds], "final_rms": res.final_rms,
        "events": res.events.astype(int).tolist(),
        "ambiguous": np.asarray(res.ambiguous).astype(int).tolist(),
        **{k: [tables[k].index(s) for s in v] for k, v in raw.items()},
        "x_final": res.q_final[:, 0], "y_final": res.q_final[:, 1],
        "theta_final": res.q_final[:, 2]}
    for k in OPTIONAL:
        if getattr(res, k, None) is not None:
            cols[k] = np.asarray(getattr(res, k), float)
    kinds = _kinds(cols)
    for k, kind in kinds.items():
        if kind.startswith("float"):
            cols[k] = [round_sig(float(v)) for v in cols[k]]
    return tables, {k: cols[k] for k in kinds}


_KIND_OK = {
    "int": lambda v, n: isinstance(v, int) and not isinstance(v, bool),
    "bool": lambda v, n: isinstance(v, bool),
    "float": lambda v, n: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
    "float?": lambda v, n: v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                                         and math.isfinite(v)),
    "index": lambda v, n: isinstance(v, int) and 0 <= v < n}


def check_doc(doc) -> dict:
    """The document if it is a well-formed rollout file, else :class:`RolloutError`
    naming the fault."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise RolloutError(f"rollout file schema must be {SCHEMA!r}, got {got!r}")
    for k in ("task", "admittance", "starts", "simulator", "settings", "outcomes", "counts",
              "tables", "paths", "checksum"):
        if k not in doc:
            raise RolloutError(f"rollout file {k} is missing")
    for k, keys in (("task", ("shape", "aspect_ratio", "mu")),
                    ("admittance", ("kind", "source", "matrix")),
                    ("starts", ("n", "seed", "protocol", "digest")),
                    ("simulator", ("engine", "version", "nominal_frame")), ("tables", TABLES)):
        if not isinstance(doc[k], dict) or any(x not in doc[k] for x in keys):
            raise RolloutError(f"rollout file {k} must be an object with {', '.join(keys)}")
    if not isinstance(doc["paths"], dict):
        raise RolloutError("rollout file paths must be an object of columns")
    if doc["outcomes"] != list(OUTCOMES):
        raise RolloutError(f"rollout file outcomes {doc['outcomes']!r} are not {list(OUTCOMES)}")
    n = doc["starts"].get("n")
    P = doc["paths"]
    for k, kind in _kinds(P).items():
        col = P.get(k)
        if not isinstance(col, list) or len(col) != n:
            raise RolloutError(f"rollout column {k} must hold {n} values, got "
                               f"{len(col) if isinstance(col, list) else type(col).__name__}")
        m = len(doc["tables"].get(k, []))
        bad = [j for j, v in enumerate(col) if not _KIND_OK[kind](v, m)]
        if bad:
            raise RolloutError(f"rollout column {k}[{bad[0]}] = {col[bad[0]]!r} is not a valid {kind}")
    if any(not 0 <= v < len(OUTCOMES) for v in P["outcome"]):
        raise RolloutError("rollout column outcome holds an unknown outcome")
    if digest(P) != doc["checksum"]:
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


# ----------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------
JAM_FIELDS = [f"jammed_{k}" for k in JAM_CAUSES]
SUMMARY_FIELDS = ["shape", "aspect_ratio", "mu", "admittance", "engine", "nominal_frame",
                  "protocol", "starts", *OUTCOMES, *JAM_FIELDS, "ambiguous",
                  "success_rate", "time_median", "time_p95", "time_from_contact_median",
                  "time_from_contact_p95", "contact_time_median", "contact_time_p95",
                  "assembled_without_contact", "force_peak", "force_p95", "force_median",
                  "vm_worst", "left_bounds", "failed_in_bounds", "failed_after_leaving",
                  "theta_peak", "theta_p95", "xtip_peak", "a11", "a12", "a13", "a22", "a23",
                  "a33", "source", "file"]
TEXT_FIELDS = ("shape", "admittance", "engine", "nominal_frame", "protocol", "source", "file")
INT_FIELDS = ("starts", *OUTCOMES, *JAM_FIELDS, "ambiguous", "left_bounds", "failed_in_bounds",
              "failed_after_leaving", "assembled_without_contact")


def columns(doc) -> dict:
    """The per-path columns as numpy arrays (null → NaN, bool → bool), with the
    :data:`OPTIONAL` ones the file has; the table columns also as their strings,
    ``<name>_text``."""
    out = {}
    for k, kind in _kinds(doc["paths"]).items():
        v = doc["paths"][k]
        if kind.startswith("float"):
            out[k] = np.array([np.nan if x is None else x for x in v], float)
        elif kind == "bool":
            out[k] = np.array(v, bool)
        else:
            out[k] = np.array(v, int)
    for k in TABLES:
        out[f"{k}_text"] = np.array(doc["tables"][k], object)[out[k]] if len(out[k]) else \
            np.array([], object)
    return out


def _q(x, p):
    return float(np.percentile(x, p)) if len(x) else None


def summary_row(doc, path=None, data_dir=None) -> dict:
    """The summary fields of one rollout file, from its per-path columns.

    Times are over the assembled paths: ``time`` from the start (the free fall from the
    start included), ``time_from_contact`` from the first contact (paths that touched),
    ``contact_time`` the time spent holding a contact.  ``force_*``: of the per-path
    peak φ.  ``jammed_<cause>``: the jammed paths by cause
    (:data:`admlib.simulate.core.JAM_CAUSES`; ``jammed_no_progress`` is a defect of
    the simulator).  ``ambiguous``: paths with at least one event where the Coulomb
    problem had several answers.  ``failed_in_bounds``: paths that did not assemble
    although they never left the certified bounds; ``failed_after_leaving``: those
    that left and did not assemble.  θ in radians, x_T in peg widths."""
    c = columns(doc)
    n = len(c["outcome"])
    asm = c["outcome"] == 0
    tt = c["time"][asm]
    touched = asm & np.isfinite(c["first_contact"])
    tfc = (c["time"] - c["first_contact"])[touched]
    tc = c["contact_time"][asm]
    t, A, sim = doc["task"], doc["admittance"]["matrix"], doc["simulator"]
    vm = c["vm_worst"][np.isfinite(c["vm_worst"])]
    jam = c["outcome"] == OUTCOMES.index("jammed")
    row = {"shape": t["shape"], "aspect_ratio": t["aspect_ratio"], "mu": t["mu"],
           "admittance": doc["admittance"]["kind"], "engine": sim["engine"],
           "nominal_frame": sim["nominal_frame"], "protocol": doc["starts"]["protocol"],
           "starts": n,
           **{name: int(np.sum(c["outcome"] == j)) for j, name in enumerate(OUTCOMES)},
           **{f"jammed_{k}": int(np.sum(jam & (c["reason_text"] == v)))
              for k, v in JAM_CAUSES.items()},
           "ambiguous": int(np.sum(c["ambiguous"] > 0)),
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


def write_summary(paths, data_dir) -> Path:
    """``rollouts/summary.csv``: a row per readable rollout file of ``paths``."""
    data_dir = Path(data_dir)
    buf = io.StringIO()
    w = csv.DictWriter(buf, SUMMARY_FIELDS, lineterminator="\n")
    w.writeheader()
    for p in paths:
        if not p.exists():
            continue
        try:
            doc = read_doc(p)
        except RolloutError:
            continue
        w.writerow({k: csv_value(v) for k, v in summary_row(doc, p, data_dir).items()})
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
                if k in TEXT_FIELDS:
                    out[k] = v
                elif v == "":
                    out[k] = None
                else:
                    x = float(v)
                    out[k] = int(x) if x.is_integer() and k in INT_FIELDS else x
            rows.append(out)
    return rows
