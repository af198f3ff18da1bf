"""The selection problem and the vectorised evaluation of a population of candidate
admittances: worst velocity metric over the velocity extremals and the error-reduction
margins over the constraint extremals (docs/theory.md §9–§10).

The search space is the five Cholesky parameters of A with a11 = 1 (positive definite by
construction, :func:`admlib.screws.admittance_from_params`).  Every evaluation is one
vectorised call over a whole population of candidates.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..configs import ConfigSet
from ..geometry import Task
from ..metric import ideal_twist, second_moments, velocity_metric
from ..motion import resolve_motion
from ..reduction import constraint_margins
from ..screws import admittance_from_params

__all__ = ["PARAM_LO", "PARAM_HI", "BOUND_LO", "BOUND_HI", "INVALID_MARGIN", "MU_CAP",
           "Problem", "Evaluation", "evaluate", "velocity_values", "keys"]

# Initial range of the five parameters (l21, log l22, l31, l32, log l33).
PARAM_LO = np.array([-2.0, -3.0, -4.0, -3.0, -5.0])
PARAM_HI = np.array([2.0, 2.0, 4.0, 3.0, 1.0])
# Hard bounds of the search: keep A well conditioned (a22, a33 not vanishing).
BOUND_LO = np.array([-4.0, -3.0, -8.0, -6.0, -6.0])
BOUND_HI = np.array([4.0, 3.0, 8.0, 6.0, 2.0])
INVALID_MARGIN = -1.0      # stand-in margin of an invalid motion, for the search only
MU_CAP = 2.0               # friction selection searches μ in [0, MU_CAP]


@dataclass
class Problem:
    """A selection problem: the constraint set (force guidance at every friction corner
    for μ' ∈ [0, mu]) and the velocity set (Vm at μ' = mu)."""

    task: Task
    constraint: ConfigSet
    velocity: ConfigSet | None
    mu: float
    evaluations: int = 0
    _ti: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        self._S = second_moments(self.task.peg)
        if self.velocity is not None and len(self.velocity):
            self._ti = ideal_twist(self.task, self.velocity.q)


@dataclass
class Evaluation:
    """Objective and constraints of C candidates.

    ``vm`` (C, Kv); ``margin`` (C, Kc): worst margin over the friction corners, with
    invalid motions at −inf; ``valid`` (C, Kc); ``worst`` (C,): max Vm; ``violation``
    (C,): Σ max(0, m_min − m) with invalid motions counted at INVALID_MARGIN.
    """

    vm: np.ndarray
    margin: np.ndarray
    valid: np.ndarray
    worst: np.ndarray
    violation: np.ndarray

    @property
    def feasible(self):
        return self.violation <= 0

    @property
    def min_margin(self):
        return self.margin.min(-1) if self.margin.shape[-1] else np.full(len(self.worst), np.inf)


def velocity_values(A, problem: Problem):
    """Vm of every velocity extremal at μ' = mu, shape (C, Kv)."""
    vs = problem.velocity
    A = np.asarray(A, float)
    if vs is None or not len(vs):
        return np.zeros((A.shape[0], 0))
    mot = resolve_motion(A, vs.wn, vs.wt, vs.nc, problem.task.t0, problem.mu)
    return velocity_metric(mot.t, problem._ti[None], problem.task.peg, moments=problem._S)


def evaluate(params, problem: Problem, *, objective: bool = True) -> Evaluation:
    """Evaluate a population of parameter vectors (C, 5) in one vectorised call."""
    P = np.atleast_2d(np.asarray(params, float))
    A = admittance_from_params(P)
    problem.evaluations += len(P)
    if len(problem.constraint):
        cm, valid = constraint_margins(A, problem.task, problem.constraint, problem.mu)
        m = cm.min(0)
        capped = np.where(np.isfinite(m), m, INVALID_MARGIN)
        capped = np.minimum(capped, problem.task.margin_min + 1.0)
        viol = np.maximum(0.0, problem.task.margin_min - capped).sum(-1)
    else:
        m = np.zeros((len(P), 0))
        valid = np.ones((len(P), 0), bool)
        viol = np.zeros(len(P))
    if objective:
        vm = velocity_values(A, problem)
        worst = vm.max(-1) if vm.shape[-1] else np.zeros(len(P))
    else:
        vm = np.zeros((len(P), 0))
        worst = -np.where(np.isfinite(m), m, INVALID_MARGIN).min(-1) if m.shape[-1] else np.zeros(len(P))
    return Evaluation(vm, m, valid, worst, viol)


def keys(ev: Evaluation) -> np.ndarray:
    """Feasibility first, then the objective: one scalar key to minimise."""
    return np.where(ev.violation > 0, 1e6 + ev.violation, ev.worst)
