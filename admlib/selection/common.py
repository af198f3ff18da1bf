"""What both selections share: the :class:`Selection` result and its status, feasibility
restoration by continuation in friction, and the symmetry of a task (docs/theory.md §8,
§10)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..configs import ConfigSet
from ..geometry import Task
from .ga import GASettings, genetic_search
from .local import multi_polish
from .problem import Problem, evaluate

__all__ = ["Selection", "status_of", "STATUSES", "restore_feasibility", "mirror_symmetric",
           "SYMMETRIC_FREE"]

# What a run's status says it has shown (docs/run-record.md, ``result.status``).
STATUSES = ("optimal", "uncertified", "infeasible")

# Free Cholesky parameters of a mirror-symmetric admittance (a12 = a23 = 0): with
# L21 = 0, a23 = L22·L32, so L32 = 0 too; (l21, log l22, l31, l32, log l33) → 1, 2, 4 free.
SYMMETRIC_FREE = np.array([False, True, True, False, True])


@dataclass
class Selection:
    """What a selection found (turned into a run record by :mod:`admlib.run`).

    ``status``: :func:`status_of`; ``stop``: why the search ended (``lower_bound``,
    ``search``, ``mu_max``); ``chosen_by``: the rule that picked A among equally good ones
    (``best``, ``max_margin``, ``symmetric``, ``max_mu``, ``seed``); ``stages``: the worst
    Vm after each stage of the search, in order; ``certification_method``: the final
    certificate's stats (its ``mu``: the certificate covers μ' ∈ [0, mu])."""

    status: str
    params: np.ndarray
    admittance: np.ndarray
    ga_vm_worst: float
    vm_worst: float
    min_margin: float
    constraint: ConfigSet
    rounds: list
    timings: dict
    evaluations: int
    mu_max: float | None = None
    generations: int = 0
    restarts: int = 0
    stop: str = "search"
    chosen_by: str = "best"
    stages: list = field(default_factory=list)
    mu_max_method: dict | None = None
    asymmetric_advantage: float | None = None
    certification_method: dict | None = None
    certified_points: ConfigSet | None = None


def status_of(feasible: bool, violations: int, incomplete=()) -> str:
    """The status of a selected admittance (docs/theory.md §8): ``infeasible`` when it is
    not force-guided on the constraint set (``feasible`` false) or its certificate found
    ``violations``; ``uncertified`` when the certificate found none but stopped at its
    point budget in the states ``incomplete``, so it did not show those states' whole
    sets; else ``optimal``.

    >>> status_of(True, 0), status_of(True, 0, ["E3-V3"]), status_of(True, 2, ["E3-V3"])
    ('optimal', 'uncertified', 'infeasible')
    """
    if not feasible or violations:
        return "infeasible"
    return "uncertified" if len(incomplete) else "optimal"


def restore_feasibility(problem: Problem, starts, seed: int, settings: GASettings,
                        progress=None):
    """A feasibility search on the constraints alone, by continuation in friction: at
    μ' = μ/2, 3μ/4, 0.9μ and μ in turn, a GA on the margins (seeded with the previous
    point, stopped at the first feasible candidate) and then a local ascent of the
    worst margin, which moves the point deep inside the feasible set before μ grows and
    the set shrinks.  Returns (params, feasible at μ)."""
    starts = np.atleast_2d(starts)
    short = GASettings(**{**settings.__dict__, "runs": 2})
    ok = False
    for frac in (0.5, 0.75, 0.9, 1.0):
        fp = Problem(problem.task, problem.constraint, None, problem.mu * frac)
        p = genetic_search(fp, seed, short, init=starts, objective=False,
                           stop_when_feasible=True, progress=progress).params
        p = multi_polish(fp, [p], objective=False, seed=seed, max_starts=1)
        ok = bool(evaluate(p[None], fp, objective=False).feasible[0])
        problem.evaluations += fp.evaluations
        starts = np.vstack([p, starts])[: settings.population // 2]
    return p, ok


def mirror_symmetric(task: Task, tol: float = 1e-9) -> bool:
    """True when the peg, the fixed part and the bounds are symmetric under x → −x (and
    θ → −θ): then A and its mirror M·A·M (M = diag(−1, 1, −1)) perform alike, and the
    symmetric admittances (a12 = a23 = 0) are worth searching."""
    def same(P):
        P = np.asarray(P, float)
        Q = P * [-1.0, 1.0]
        d = np.abs(P[:, None, :] - Q[None, :, :]).max(-1)
        return bool(np.all(d.min(1) <= tol) and np.all(d.min(0) <= tol))

    b = task.bounds
    sym_b = (abs(b.theta[0] + b.theta[1]) <= tol and abs(b.x_tip[0] + b.x_tip[1]) <= tol)
    return same(task.peg) and same(task.fixed) and sym_b
