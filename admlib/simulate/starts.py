"""Start protocols of the insertion rollouts (docs/theory.md §3, §16.1).

Two protocols, named by :data:`PROTOCOLS`:

- ``gap`` (the default): the tip's lateral position x_T and the rotation θ uniform over
  the misalignment bounds (a row of two uniforms per start), and the peg lowered so that its lowest point is
  :data:`START_GAP` (0.2 W) above the fixed part's top.  A start is then a robot that
  has reached the part, and no failure can come from the free fall itself: in the
  ``world`` nominal frame the peg falls straight down and keeps x_T and θ; in the
  ``tool`` frame it falls along its own axis, and over the short gap it drifts by at
  most (gap + chamfer depth)·tan θ_max sideways.
- ``height``: the earlier protocol, (x_T, tip height, θ) uniform over the whole bounds
  box, up to 24.5 W above the assembled height (:func:`admlib.simulate.cli.random_starts`).
  A tilted peg falling along its own axis from up to 24.5 W drifts up to
  24.5·tan 5° = 2.1 W sideways, beyond the 1.87 W bound: its failures are the protocol's.

>>> from admlib.geometry import rect_task, peg_world
>>> task = rect_task(6)
>>> q = draw_starts(task, 4, np.random.default_rng(1))
>>> low = peg_world(task, q)[..., 1].min(-1)
>>> np.allclose(low, task.fixed[:, 1].max() + START_GAP)
True

The starts are drawn a row at a time, so a smaller set from the same seed is the
first rows of a larger one (a MuJoCo set of 200 shares its starts with the
quasi-static set of 1,000):

>>> big = draw_starts(task, 1000, np.random.default_rng(7))
>>> bool(np.array_equal(draw_starts(task, 200, np.random.default_rng(7)), big[:200]))
True
"""
from __future__ import annotations

import numpy as np

from ..geometry import Task, rot2

__all__ = ["PROTOCOLS", "START_GAP", "draw_starts", "gap_starts"]

PROTOCOLS = ("gap", "height")
START_GAP = 0.2     # W: the peg's lowest point above the fixed part's top (protocol gap)


def gap_starts(task: Task, n: int, rng, gap: float = START_GAP) -> np.ndarray:
    """n starts (N, 3): x_T and θ uniform over the task's bounds, the peg's lowest
    vertex ``gap`` (W) above the fixed part's highest point."""
    if n < 1:
        raise ValueError(f"starts must be ≥ 1, got {n!r}")
    if not (np.isfinite(gap) and gap > 0):
        raise ValueError(f"start gap must be a finite length > 0 (W), got {gap!r}")
    b = task.bounds
    u = rng.uniform(size=(n, 2))        # a start per row: the first m of n starts are m's
    xt = b.x_tip[0] + (b.x_tip[1] - b.x_tip[0]) * u[:, 0]
    th = b.theta[0] + (b.theta[1] - b.theta[0]) * u[:, 1]
    R = rot2(th)                                               # (n, 2, 2)
    tip = R @ np.asarray(task.tip)                             # tip offset in the world
    low = np.einsum("kij,mj->kmi", R, task.peg)[..., 1].min(-1)
    y = task.fixed[:, 1].max() + gap - low
    q = np.stack([xt - tip[:, 0], y, th], 1)
    dy = y + tip[:, 1] - task.tip[1]
    if np.any(dy > b.y_tip[1]):
        raise ValueError(f"start gap {gap!r} puts the tip above the bounds' height "
                         f"{b.y_tip[1]!r} for {task!r}")
    return q


def draw_starts(task: Task, n: int, rng, protocol: str = "gap",
                gap: float = START_GAP) -> np.ndarray:
    """n starts by a protocol of :data:`PROTOCOLS` (see the module doc)."""
    if protocol == "gap":
        return gap_starts(task, n, rng, gap)
    if protocol == "height":
        from .cli import random_starts
        return random_starts(task, n, rng)
    raise ValueError(f"start protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}")
