"""``rcc-tuned``: the best remote centre compliance over a stated grid (issue 16).

The grid is :data:`admlib.simulate.admittances.TUNE_RATIOS` (the angular ratio
ρ = K_θ/(K_x·W²)) × :data:`admlib.simulate.admittances.TUNE_DEPTHS` (the compliance
centre's depth below the top-centre, in peg lengths L; 1 is the tip).  Each candidate
is simulated from :data:`TUNE_STARTS` tuning starts, drawn from their own seed stream
(:data:`TUNE_STREAM` joined to the task's seed), so they are never the starts the
tuned RCC is then reported on.  The best is the one with the highest success rate,
then the lowest median insertion time, then the grid order.
"""
from __future__ import annotations

import numpy as np

from ..geometry import Task
from .admittances import TUNE_DEPTHS, TUNE_RATIOS, rcc_admittance
from .core import Settings, simulate_pairs

__all__ = ["TUNE_STARTS", "TUNE_STREAM", "tune_rcc"]

TUNE_STARTS = 40
TUNE_STREAM = 16016      # joined to a task's seed words: the tuning starts' own stream


def tune_rcc(task: Task, q_tune, *, mu: float | None = None, settings: Settings | None = None,
             ratios=TUNE_RATIOS, depths=TUNE_DEPTHS) -> tuple[np.ndarray, list[dict]]:
    """(A of the best RCC, the grid's table of {ratio, depth, success_rate,
    time_median}) on the tuning starts ``q_tune``, the whole grid in one batch
    (:func:`admlib.simulate.core.simulate_pairs`)."""
    grid = [(float(rho), float(d)) for rho in ratios for d in depths]
    frame = (settings or Settings()).nominal_frame
    res = simulate_pairs(task, [(rcc_admittance(task, angular=1.0 / rho, depth=d * task.length),
                                 frame) for rho, d in grid], q_tune, mu=mu, settings=settings)
    table = []
    for (rho, d), r in zip(grid, res):           # the whole grid in one batch
        t = r.insertion_time
        table.append({"ratio": rho, "depth": d, "success_rate": float(np.mean(r.outcome == 0)),
                      "time_median": float(np.nanmedian(t)) if np.isfinite(t).any() else None})
    best = min(range(len(table)), key=lambda i: (-table[i]["success_rate"],
                                                 table[i]["time_median"] if table[i]["time_median"]
                                                 is not None else np.inf, i))
    b = table[best]
    return rcc_admittance(task, angular=1.0 / b["ratio"], depth=b["depth"] * task.length), table
