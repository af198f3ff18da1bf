"""The repository's folders, in one place.

The package lives in ``admlib/`` at the top of the repository; every default folder of
the library is a fixed place relative to it:

- :data:`DATA_DIR` (``data/``): the run cache (``data/runs``), the rollouts
  (``data/rollouts``) and their ``summary.csv`` files;
- :data:`FIGURES_DIR` (``figures/``): the figures ``make figures`` writes and their
  manifest;
- :data:`NOTEBOOKS_DIR` (``notebooks/``): the chapter notebooks, stored without outputs;
- :data:`BUILD_DIR` (``build/``): everything generated and not committed: the executed
  notebooks, the smoke cache (:data:`SMOKE_CACHE`) and the book (:data:`BOOK_DIR`).

Each command that reads or writes one of them takes a ``--data-dir``/``--figures-dir``/
``--out`` option; these are only the defaults.

>>> DATA_DIR.relative_to(REPO).as_posix(), SMOKE_CACHE.relative_to(REPO).as_posix()
('data', 'build/smoke-cache')
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["REPO", "DATA_DIR", "FIGURES_DIR", "NOTEBOOKS_DIR", "BUILD_DIR", "SMOKE_CACHE",
           "BOOK_DIR"]

REPO = Path(__file__).resolve().parent.parent
DATA_DIR = REPO / "data"
FIGURES_DIR = REPO / "figures"
NOTEBOOKS_DIR = REPO / "notebooks"
BUILD_DIR = REPO / "build"
SMOKE_CACHE = BUILD_DIR / "smoke-cache"
BOOK_DIR = BUILD_DIR / "book"
