"""admlib: admittance selection for force-guided assembly with optimal motion.

A Python reimplementation of Rodriguez Anton (2013), *Admittance Selection for
Force-Guided Assembly with Optimal Motion*.  The mathematics is fixed by docs/theory.md
(its section numbers are given below); modules follow the thesis's concepts:

- :mod:`admlib.geometry` — tasks, pegs, holes, penetration (§2–§3), with
  :mod:`admlib.polygons` (polygon measures and checks), :mod:`admlib.bounds` (the
  misalignment bounds) and :mod:`admlib.taskfile` (a task file's parameters against its
  polygons)
- :mod:`admlib.screws` — twists, wrenches, the admittance and compliance centre (§1, §9)
- :mod:`admlib.configs` — contact-state IDs and configuration sets (§4)
- :mod:`admlib.contact` — contact-state enumeration and extremals (§4, §8)
- :mod:`admlib.motion` — the control law, friction and the LCP (§5)
- :mod:`admlib.reduction` — error reduction margins (§6)
- :mod:`admlib.metric` — the ideal motion and the velocity metric Vm (§7)
- :mod:`admlib.select` — the optimisers and the lower bound (§10)
- :mod:`admlib.records`, :mod:`admlib.run` — the run record and one optimisation
- :mod:`admlib.design` — what to build: A in physical units, the compliance centre,
  three line dampers realising A, a rollout check (§1, §9)
- :mod:`admlib.sweep`, :mod:`admlib.refine`, :mod:`admlib.executors` — sweeps, the run
  cache, the continuation checks and the executors (§11)
- :mod:`admlib.errors` — the project's own input errors (one line at the command line)
- :mod:`admlib.cli` — ``python -m admlib`` (README "Commands")
"""
import os as _os

# Records must not depend on how many BLAS threads a machine uses (multi-threaded
# kernels sum in a different order); admlib's arrays are small, so one thread costs
# nothing.  This takes effect when admlib is imported before numpy (the CLI, sweep
# workers); sweep workers and Dask workers are started single-threaded as well.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
