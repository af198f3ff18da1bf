"""The project's own error classes: a bad input a user can fix (docs/run-record.md).

Every error a user can cause by what they typed or wrote — a task, a task file, a
record, a start, an admittance — derives from :class:`AdmlibError`, so the command line
(:mod:`admlib.cli`) turns exactly these into one line and exit status 2, and lets any
other exception (a bug) through as a traceback.  AdmlibError is a ValueError, so code
that catches ValueError keeps working.

>>> from admlib.geometry import TaskError
>>> issubclass(TaskError, AdmlibError) and issubclass(AdmlibError, ValueError)
True
"""
from __future__ import annotations

__all__ = ["AdmlibError", "TaskError", "is_user_error"]


class AdmlibError(ValueError):
    """A bad input a user can fix: the message names the value and the rule it broke."""


class TaskError(AdmlibError):
    """A task, peg, fixed part or bound that breaks a rule of docs/theory.md §2–§3."""


TaskError.__module__ = "admlib.geometry"     # its public home (admlib.geometry.TaskError)


# Error classes of modules that keep their own base (ValueError) for now; an exception
# can only be one of them if its module is loaded, so they are looked up in sys.modules
# and checking one never imports a module.
_OTHER = (("admlib.screws", "AdmittanceError"), ("admlib.simulate.core", "StartError"),
          ("admlib.simulate.admittances", "MissingRecord"),
          ("admlib.simulate.montecarlo", "RolloutError"), ("admlib.simulate.rollfile", "RolloutError"))


def is_user_error(exc: BaseException) -> bool:
    """Whether ``exc`` is one of the project's own input errors (not a bug).

    >>> is_user_error(AdmlibError("x")), is_user_error(ValueError("x"))
    (True, False)
    """
    import sys
    if isinstance(exc, AdmlibError):
        return True
    for mod, name in _OTHER:
        cls = getattr(sys.modules.get(mod), name, None)
        if cls is not None and isinstance(exc, cls):
            return True
    return False
