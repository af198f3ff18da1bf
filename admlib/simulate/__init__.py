"""Quasi-static insertion simulation (issue 10): rollouts of the control law from
random starts, the admittances to compare, and the ``simulate`` command.

See :mod:`admlib.simulate.core` for the simulator (:mod:`~admlib.simulate.stepper`,
:mod:`~admlib.simulate.branches` and :mod:`~admlib.simulate.batch` for its parts),
:mod:`admlib.simulate.starts` for the start protocols,
:mod:`admlib.simulate.admittances` for the admittance kinds and
:mod:`admlib.simulate.montecarlo` for the cached Monte Carlo set (``rollouts``).
"""
from .cli import add_commands as _add_simulate
from .cli import random_starts, summary
from .core import (JAM_CAUSES, OUTCOMES, SIM_VERSION, Rollouts, Settings, StartError,
                   check_starts, simulate, simulate_many)
from .pairs import Pairs, expo, state_id, task_pairs
from .starts import PROTOCOLS, START_GAP, draw_starts
from .stepper import FRAMES

__all__ = ["add_commands", "random_starts", "summary", "OUTCOMES", "JAM_CAUSES", "SIM_VERSION",
           "Rollouts", "Settings", "StartError", "check_starts", "simulate", "simulate_many", "Pairs", "expo",
           "state_id", "task_pairs", "FRAMES", "PROTOCOLS", "START_GAP", "draw_starts"]


def add_commands(sub):
    """Register ``simulate`` and ``rollouts`` on an argparse subparsers object."""
    from .montecarlo import add_commands as add_rollouts
    _add_simulate(sub)
    add_rollouts(sub)
