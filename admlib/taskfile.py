"""A task file's one source of truth (docs/run-record.md, ``task``): the parameters of a
thesis shape must describe its polygons.

>>> from admlib.geometry import rect_task
>>> check_parameters(rect_task(6)).aspect_ratio
6.0
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import TaskError

if TYPE_CHECKING:
    from .geometry import Task

__all__ = ["check_parameters"]


def _first_difference(a, b) -> int:
    """The index of the first vertex where two polygons differ (or the shorter length)."""
    n = min(len(a), len(b))
    diff = [k for k in range(n) if not np.allclose(a[k], b[k], atol=1e-9, rtol=0)]
    return diff[0] if diff else n


def check_parameters(task: Task) -> Task:
    """One source of truth for a task file (docs/run-record.md, ``task``): return the
    task if its parameters describe its polygons, else raise a TaskError naming the field.

    - every task: ``aspect_ratio`` is the peg length L (the tip's depth below the
      top-centre, W = 1);
    - a thesis shape (rect, tri, stake): the peg, the fixed part and the tip are the ones
      :func:`make_task` builds from ``aspect_ratio``, ``clearance``,
      ``chamfer_half_width`` (and ``stake_tip``).  To use other polygons, give the part
      its own shape name (then clearance, chamfer_half_width and stake_tip are
      descriptive only: the polygons are the geometry).

    >>> from admlib.geometry import rect_task
    >>> t = rect_task(6)
    >>> check_parameters(t.replace(aspect_ratio=4.0))
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: aspect_ratio 4 does not match the peg: its tip lies 6 W below the top-centre (peg length L = 6)
    >>> check_parameters(t.replace(clearance=0.3))
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: clearance 0.3 does not match the fixed part: its hole is 1.1 W wide (clearance 0.1)
    """
    from .geometry import BUILDERS, make_task
    L = task.length
    if abs(task.aspect_ratio - L) > 1e-9 * max(1.0, L):
        raise TaskError(f"aspect_ratio {task.aspect_ratio:g} does not match the peg: its tip "
                        f"lies {L:g} W below the top-centre (peg length L = {L:g})")
    if task.shape not in BUILDERS:
        return task
    kw = {"clearance": task.clearance, "chamfer_half_width": task.chamfer_half_width}
    if task.shape == "stake":
        kw["stake_tip"] = task.stake_tip
    ref = make_task(task.shape, task.aspect_ratio, task.mu, **kw)
    same = lambda a, b: a.shape == b.shape and np.allclose(a, b, atol=1e-9, rtol=0)
    if not same(task.peg, ref.peg) or not same(np.asarray(task.tip), np.asarray(ref.tip)):
        k = _first_difference(task.peg, ref.peg)
        fields = "aspect_ratio" + (" and stake_tip" if task.shape == "stake" else "")
        where = (f"vertex V{k + 1} {task.peg[k].tolist()!r} should be {ref.peg[k].tolist()!r}"
                 if k < min(len(task.peg), len(ref.peg)) else
                 f"{len(task.peg)} vertices, not {len(ref.peg)}") if not same(
                     task.peg, ref.peg) else f"tip {list(task.tip)!r} should be {list(ref.tip)!r}"
        raise TaskError(f"peg is not the {task.shape} peg of its {fields} ({where}); give "
                        "another shape name to use your own polygons")
    if same(task.fixed, ref.fixed):
        return task
    f = task.fixed
    if len(f) == len(ref.fixed):
        # the thesis layout: vertex 3 is the mouth corner (-a, 0), vertex 2 the rim (-b, h)
        guess = {"clearance": 2.0 * -float(f[3][0]) - 1.0,
                 "chamfer_half_width": -float(f[2][0])}
        for name, v in guess.items():
            try:
                alt = make_task(task.shape, task.aspect_ratio, task.mu, **{**kw, name: v})
            except TaskError:
                continue
            if same(f, alt.fixed):
                what = (f"its hole is {1.0 + v:g} W wide (clearance {v:g})" if name == "clearance"
                        else f"its chamfer reaches x = ±{v:g}")
                raise TaskError(f"{name} {getattr(task, name):g} does not match the fixed "
                                f"part: {what}")
    k = _first_difference(f, ref.fixed)
    where = (f"vertex {k + 1} {f[k].tolist()!r} should be {ref.fixed[k].tolist()!r}"
             if k < min(len(f), len(ref.fixed)) else f"{len(f)} vertices, not {len(ref.fixed)}")
    raise TaskError(f"fixed part is not the {task.shape} part of its aspect_ratio, clearance "
                    f"and chamfer_half_width ({where}); give another shape name to use your "
                    "own polygons")
