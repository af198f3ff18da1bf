"""Admittance selection (docs/theory.md §8–§10), one module per concept:

- :mod:`~admlib.selection.problem` — the problem and the vectorised evaluation of a
  population of candidates (objective and constraints);
- :mod:`~admlib.selection.ga` — the thesis's GA (DEAP), the documented first stage;
- :mod:`~admlib.selection.local` — pattern search and SLSQP on the epigraph problem;
- :mod:`~admlib.selection.evolve` — differential evolution where the constraints bind;
- :mod:`~admlib.selection.bound` — the lower bound LB and the seeds it suggests;
- :mod:`~admlib.selection.certify` — certification without gaps, and the exchange method;
- :mod:`~admlib.selection.velocity` — the velocity selection (the thesis's method);
- :mod:`~admlib.selection.friction` — Wiemer's maximum-friction baseline.
"""
from ..reduction import constraint_margins
from .bound import bound_seeds, lower_bound
from .certify import Certificate, certify
from .common import Selection, mirror_symmetric
from .friction import mu_max_of, select_friction
from .ga import GAResult, GASettings, genetic_search
from .local import multi_polish, pattern_search, polish
from .problem import Evaluation, Problem, evaluate, keys
from .velocity import canonical, select_velocity

__all__ = ["GASettings", "GAResult", "Problem", "Evaluation", "evaluate", "keys",
           "genetic_search", "polish", "pattern_search", "multi_polish", "lower_bound",
           "bound_seeds", "mu_max_of", "select_velocity", "select_friction", "Selection",
           "constraint_margins", "certify", "Certificate", "canonical", "mirror_symmetric"]
