"""The admittances the insertions compare (issue 10): selected ones from the run cache,
a remote-centre-compliance wrist, and the identity (docs/theory.md §9).

- ``velocity`` / ``friction``: the A of the cached run record of the task's shape and
  AR under ``data/runs/<shape>/<objective>/`` (the velocity record at the task's μ; the
  friction record at the task's μ if there is one, else at any μ, since the
  friction objective does not depend on the evaluation μ).  Records are read through
  :func:`admlib.records.read_record`, never by hard-coded numbers.
- ``rcc``: a remote centre compliance, the industrial wrist (Whitney 1982): decoupled
  at the peg tip T, A_T = diag(a_x, a_y, a_θ).  **Stiffness ratios:** translation is
  isotropic at the tip (a_y = a_x), and a_θ = a_x / W² (W = 1, the peg width): a unit
  lateral force at T and a unit moment of one width's lever give the same compliant
  motion scale.  A is then referred to the top-centre, A = Tᵀ·A_T·T with the tip offset,
  and scaled so that a11 = 1 (the motion is invariant to the scale, docs/theory.md §9).
- ``identity``: A = I at the top-centre.

>>> from admlib.geometry import rect_task
>>> A = rcc_admittance(rect_task(6))
>>> from admlib.screws import compliance_center
>>> compliance_center(A).tolist()
[-0.0, -6.0]
>>> admittance(rect_task(6), "identity").tolist()
[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import Task
from ..screws import AdmittanceError, check_admittance

__all__ = ["KINDS", "MissingRecord", "admittance", "rcc_admittance", "selected_record",
           "DATA_DIR"]

KINDS = ("velocity", "friction", "rcc", "identity")
from ..paths import DATA_DIR   # admlib/paths.py: the repository's folders


class MissingRecord(ValueError):
    """No cached run record for the task and objective."""


def rcc_admittance(task: Task, lateral: float = 1.0, axial: float = 1.0,
                   angular: float = 1.0) -> np.ndarray:
    """Remote centre compliance at the tip T: A_T = diag(lateral, axial, angular) in
    tip-referred units (W = 1), moved to the top-centre and scaled to a11 = 1."""
    for name, v in (("lateral", lateral), ("axial", axial), ("angular", angular)):
        if not (np.isfinite(v) and v > 0):
            raise AdmittanceError(f"RCC {name} compliance must be > 0, got {v!r}")
    cx, cy = task.tip
    # w_T = Tw·w (torque about T); t_o = Twᵀ·t_T (velocity of the top-centre)
    Tw = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [cy, -cx, 1.0]])
    A = Tw.T @ np.diag([lateral, axial, angular]) @ Tw
    return check_admittance(A / A[0, 0])


def selected_record(task: Task, objective: str, data_dir=DATA_DIR) -> tuple[Path, dict]:
    """The cached run record of the task's shape and AR for an objective: (path, record).

    Prefers the task's μ, seed 1, two-point constraints; raises :class:`MissingRecord`
    naming the folder searched when there is none."""
    from ..records import read_record          # imported here: records pulls in the optimiser
    if objective not in ("velocity", "friction"):
        raise ValueError(f"objective must be velocity or friction, got {objective!r}")
    folder = Path(data_dir) / "runs" / task.shape / objective
    pat = f"{task.shape}-ar{task.aspect_ratio:05.2f}-mu*.json"
    found = []
    for p in sorted(folder.glob(pat)):
        rec = read_record(p)
        t = rec["task"]
        if (abs(t["aspect_ratio"] - task.aspect_ratio) > 1e-9 or t["shape"] != task.shape
                or not rec["options"].get("two_point", True)
                or rec["result"].get("status") == "failed"):
            continue
        key = (abs(t["mu"] - task.mu) > 1e-9, rec["options"].get("seed", 1) != 1, p.name)
        found.append((key, p, rec))
    if objective == "velocity":
        found = [f for f in found if not f[0][0]]
    if not found:
        raise MissingRecord(f"no {objective} run record for {task.shape} AR "
                                f"{task.aspect_ratio:g} μ {task.mu:g} in {folder}")
    _, p, rec = min(found, key=lambda f: f[0])
    return p, rec


def admittance(task: Task, kind: str, data_dir=DATA_DIR) -> np.ndarray:
    """A of a kind in :data:`KINDS`, or of the run record at path ``kind``."""
    if kind == "identity":
        return np.eye(3)
    if kind == "rcc":
        return rcc_admittance(task)
    if kind in ("velocity", "friction"):
        _, rec = selected_record(task, kind, data_dir)
    else:
        p = Path(kind)
        if not p.exists():
            raise ValueError(f"admittance must be one of {', '.join(KINDS)} or a run record "
                             f"path, got {kind!r}")
        from ..records import read_record
        rec = read_record(p)
    A = np.array(rec["result"]["admittance"], float)
    try:
        return check_admittance(A)
    except AdmittanceError as e:
        raise AdmittanceError(f"admittance {A.tolist()!r} of {kind}: {e}") from None
