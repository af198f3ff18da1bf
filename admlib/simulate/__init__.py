"""Quasi-static insertion simulation (issue 10): rollouts of the control law from
random starts, the admittances to compare, and the ``simulate`` command.

See :mod:`admlib.simulate.core` for the simulator and
:mod:`admlib.simulate.admittances` for the admittance kinds.
"""
from .cli import add_commands, random_starts, summary
from .core import OUTCOMES, Rollouts, Settings, StartError, check_starts, simulate
from .pairs import Pairs, expo, state_id, task_pairs

__all__ = ["add_commands", "random_starts", "summary", "OUTCOMES", "Rollouts", "Settings", "StartError", "check_starts", "simulate",
           "Pairs", "expo", "state_id", "task_pairs"]
