"""Compatibility: the selection lives in :mod:`admlib.selection` (a package by concept).
Every public name of the former module stays importable from here."""
from .selection import *  # noqa: F401,F403
from .selection import __all__  # noqa: F401
from .selection.problem import keys as _keys  # noqa: F401
