"""The task a command names: ``--task FILE`` or ``--shape/--ar`` and ``--mu`` (shared by
``admlib.cli`` and ``admlib.simulate.cli``; light to import, for ``--help``)."""
from __future__ import annotations

__all__ = ["add_task_arguments", "task_from_args"]


def add_task_arguments(p, mu_help: str = "design friction μ"):
    """``--task FILE`` or ``--shape/--ar``, and ``--mu`` (default 0.3, or the file's μ)."""
    from .geometry import SHAPES
    g = p.add_argument_group("task", "a thesis shape (--shape, --ar) or a task file (--task)")
    g.add_argument("--task", metavar="FILE", default=None,
                   help="a task file (python -m admlib task; admlib/schema/task.schema.json)")
    g.add_argument("--shape", choices=SHAPES, default=None)
    g.add_argument("--ar", type=float, default=None, help="aspect ratio L/W")
    g.add_argument("--mu", type=float, default=None,
                   help=f"{mu_help} (default 0.3, or the task file's)")
    g.add_argument("--invariant-bounds", action="store_true", default=None,
                   help="require the motion to keep the bounds invariant "
                        "(docs/theory.md §16; default: the task file's setting, else off)")


def task_from_args(a):
    """The task the arguments of :func:`add_task_arguments` name (TaskError if they
    name none, or both)."""
    from .geometry import TaskError, make_task
    from .records import read_task
    if a.task is not None:
        if a.shape is not None or a.ar is not None:
            raise TaskError("give either --task FILE or --shape and --ar, not both")
        task = read_task(a.task)
        task = task if a.mu is None else task.with_mu(a.mu)
    else:
        if a.shape is None or a.ar is None:
            raise TaskError("a task needs --shape and --ar, or --task FILE")
        task = make_task(a.shape, a.ar, 0.3 if a.mu is None else a.mu)
    if getattr(a, "invariant_bounds", None):
        task = task.with_invariant_bounds()
    return task
