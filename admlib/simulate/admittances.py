"""The admittances the insertions compare (issues 10, 16): selected ones from the run
cache, remote-centre-compliance wrists, and the identity (docs/theory.md §9).

- ``velocity`` / ``friction``: the A of the cached run record of the task's shape and
  AR under ``data/runs/<shape>/<objective>/`` (the velocity record at the task's μ; the
  friction record at the task's μ if there is one, else at any μ, since the
  friction objective does not depend on the evaluation μ).  Records are read through
  :func:`admlib.records.read_record`, never by hard-coded numbers.
- ``rcc``: a remote centre compliance (Whitney 1982) with a commercial device's
  stiffness ratio, decoupled at the peg tip T (the compliance centre at the tip):
  A_T = diag(a_x, a_y, a_θ) with a_y = a_x and a_θ = a_x/(ρ·W²), where
  ρ = K_θ/(K_x·W²) is the device's cocking stiffness over its lateral stiffness times
  the squared peg width.  **The device** (:data:`RCC_DEVICE`): ATI Industrial
  Automation's RCC 9115-001-A, lateral stiffness 5.78 N/mm and cocking stiffness
  181 N·m/rad.  These figures are from a *secondary source* (the numbers quoted in
  the repository's issue 16, from ATI's compliance-device catalogue); they have not
  been checked against the datasheet here.  **The peg width** W in millimetres is a
  parameter (:data:`RCC_WIDTH_MM`, default 20 mm): ρ = 313, 78 and 50 at W = 10, 20
  and 25 mm (:func:`rcc_ratio`).  A user enters their own device's lateral and cocking
  stiffness through :func:`device_admittance`.  The axial stiffness is not part of
  the ratio and is taken equal to the lateral one.
- ``rcc-tuned``: the best RCC over :data:`TUNE_RATIOS` × :data:`TUNE_DEPTHS` (angular
  ratio ρ × compliance-centre depth below the top-centre, in peg lengths L), chosen
  by success rate, then median insertion time, on tuning starts drawn from their own
  seed stream (:mod:`admlib.simulate.tuning`).
- ``identity``: A = I at the top-centre.
- ``insertion``: the A of the task's insertion record
  ``data/runs/<shape>/insertion/<task>-both.json`` (``optimize --objective insertion``
  for both approach frames, no force bound: :mod:`admlib.insertion_run`), whatever its
  status; the record says whether it closed.

A is referred to the top-centre, A = Tᵀ·A_T·T with the centre's offset, and scaled so
that a11 = 1 (the motion is invariant to the scale, docs/theory.md §9).

>>> from admlib.geometry import rect_task
>>> round(rcc_ratio(5.78, 181.0, 20.0), 1), round(rcc_ratio(5.78, 181.0, 10.0))
(78.3, 313)
>>> A = rcc_admittance(rect_task(6))
>>> from admlib.screws import compliance_center
>>> compliance_center(A).round(9).tolist()
[-0.0, -6.0]
>>> round(float(A[0, 0] / A[2, 2]) - 36.0, 1)          # (a_x + L²·a_θ)/a_θ − L², = ρ
78.3
>>> admittance(rect_task(6), "identity").tolist()
[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import Task
from ..screws import AdmittanceError, check_admittance

__all__ = ["KINDS", "THESIS_KINDS", "MissingRecord", "insertion_record", "admittance", "rcc_admittance", "device_admittance",
           "rcc_ratio", "selected_record", "DATA_DIR", "RCC_DEVICE", "RCC_WIDTH_MM",
           "TUNE_RATIOS", "TUNE_DEPTHS"]

KINDS = ("velocity", "friction", "rcc", "identity", "rcc-tuned", "insertion")
THESIS_KINDS = KINDS[:5]        # chapter 8's: the thesis's two, the RCCs and the identity
from ..paths import DATA_DIR   # admlib/paths.py: the repository's folders

# ATI 9115-001-A as quoted by a secondary source (see the module doc): N/mm, N·m/rad
RCC_DEVICE = {"name": "ATI 9115-001-A", "lateral_n_per_mm": 5.78, "cocking_nm_per_rad": 181.0}
RCC_WIDTH_MM = 20.0             # the peg width W the device's ratio is taken at (mm)
TUNE_RATIOS = (1.0, 10.0, 30.0, 100.0, 300.0)   # ρ = K_θ/(K_x·W²) of rcc-tuned's grid
TUNE_DEPTHS = (0.5, 0.75, 1.0, 1.25)            # compliance-centre depth / peg length L


class MissingRecord(ValueError):
    """No cached run record for the task and objective."""


def rcc_ratio(k_lateral_n_per_mm: float, k_cocking_nm_per_rad: float,
              width_mm: float = RCC_WIDTH_MM) -> float:
    """ρ = K_θ/(K_x·W²), dimensionless, from a device's lateral stiffness (N/mm), its
    cocking stiffness (N·m/rad) and the peg width W (mm)."""
    for name, v in (("lateral stiffness", k_lateral_n_per_mm),
                    ("cocking stiffness", k_cocking_nm_per_rad), ("peg width", width_mm)):
        if not (np.isfinite(v) and v > 0):
            raise AdmittanceError(f"RCC {name} must be a finite number > 0, got {v!r}")
    kx = k_lateral_n_per_mm * 1e3                    # N/m
    return float(k_cocking_nm_per_rad / (kx * (width_mm * 1e-3) ** 2))


def rcc_admittance(task: Task, lateral: float = 1.0, axial: float = 1.0,
                   angular: float | None = None, depth: float | None = None) -> np.ndarray:
    """Remote centre compliance A_T = diag(lateral, axial, angular) in centre-referred
    units (W = 1), the centre on the peg's axis ``depth`` (W) below the top-centre
    (default: the tip T), moved to the top-centre and scaled to a11 = 1.  ``angular``
    defaults to the device's: lateral/ρ with ρ of :data:`RCC_DEVICE` at
    :data:`RCC_WIDTH_MM`."""
    if angular is None:
        angular = lateral / rcc_ratio(RCC_DEVICE["lateral_n_per_mm"],
                                      RCC_DEVICE["cocking_nm_per_rad"], RCC_WIDTH_MM)
    for name, v in (("lateral", lateral), ("axial", axial), ("angular", angular)):
        if not (np.isfinite(v) and v > 0):
            raise AdmittanceError(f"RCC {name} compliance must be > 0, got {v!r}")
    cx, cy = task.tip if depth is None else (0.0, -float(depth))
    # w_T = Tw·w (torque about T); t_o = Twᵀ·t_T (velocity of the top-centre)
    Tw = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [cy, -cx, 1.0]])
    A = Tw.T @ np.diag([lateral, axial, angular]) @ Tw
    return check_admittance(A / A[0, 0])


def device_admittance(task: Task, k_lateral_n_per_mm: float, k_cocking_nm_per_rad: float,
                      width_mm: float = RCC_WIDTH_MM, depth: float | None = None) -> np.ndarray:
    """The RCC of a user's device: its lateral (N/mm) and cocking (N·m/rad) stiffness
    at a peg width W (mm), the centre ``depth`` (W) below the top-centre (default the
    tip)."""
    rho = rcc_ratio(k_lateral_n_per_mm, k_cocking_nm_per_rad, width_mm)
    return rcc_admittance(task, angular=1.0 / rho, depth=depth)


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


def insertion_record(task: Task, data_dir=DATA_DIR) -> tuple[Path, dict]:
    """The task's insertion record for both approach frames without a force bound:
    (path, record); raises :class:`MissingRecord` naming the path when there is none."""
    import json
    from ..insertion_run import record_path
    from ..records import check_insertion_record
    p = record_path(task, ("tool", "world"), data_dir)
    if not p.exists():
        raise MissingRecord(f"no insertion record for {task.shape} AR {task.aspect_ratio:g} "
                            f"μ {task.mu:g}: {p} (make insertion-runs)")
    rec = check_insertion_record(json.loads(p.read_text()))
    if rec["task"] != task.to_json() or rec["force_max"] is not None:
        raise MissingRecord(f"the insertion record {p} is not of this task without a force bound")
    return p, rec


def admittance(task: Task, kind: str, data_dir=DATA_DIR) -> np.ndarray:
    """A of a kind in :data:`KINDS`, or of the run record at path ``kind``."""
    if kind == "identity":
        return np.eye(3)
    if kind == "rcc":
        return rcc_admittance(task)
    if kind == "rcc-tuned":
        raise ValueError("the rcc-tuned admittance is tuned on rollouts: "
                         "admlib.simulate.tuning.tune_rcc(task, ...)")
    if kind in ("velocity", "friction"):
        _, rec = selected_record(task, kind, data_dir)
    elif kind == "insertion":
        _, rec = insertion_record(task, data_dir)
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
