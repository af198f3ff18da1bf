"""The thesis's figures, from cached runs, and the papermill driver (issue 6).

Every figure of the chapter notebooks is drawn by one function here; the notebooks
only call them (``from admlib import figures as F``; every name below is importable
from the package).  The same functions serve the three shape chapters (3–5), the
intermediate-configuration chapter (6) and the appendices (A–D), so there is one code
path per kind of figure.  The package by role:

- :mod:`~admlib.figures.manifest`: every figure's number, stable identifier (file stem),
  notebook and data; :func:`save` writes ``figures/<stem>.png`` and ``.pdf`` with the
  dates and versions stripped, so a rebuild from the same data is byte-identical, and
  :class:`Show` saves and displays a figure in a notebook;
- :mod:`~admlib.figures.runs`: :func:`load_runs` and :func:`load_run` read the cached run
  records (``data/runs``), computing missing ones in smoke or recompute mode; in
  allow-missing mode the mode travels with the data and a figure of missing runs is a
  labelled placeholder;
- :mod:`~admlib.figures.sweeps`: results against the aspect ratio (chapters 3–5,
  appendices A–D);
- :mod:`~admlib.figures.drawing`: the ``draw_*`` helpers (tasks, contact configurations,
  extremals) and the task figures;
- :mod:`~admlib.figures.concepts`: the concept figures of chapters 1–2;
- :mod:`~admlib.figures.surfaces`: Vm over a state's (δ, θ) box (chapter 6; the
  configurations and motions come from :mod:`admlib.surfaces`);
- :mod:`~admlib.figures.tables`: the comparison tables (docs/theory.md §12);
- :mod:`~admlib.figures.findings`: the shape chapters' findings as sentences computed
  from the runs (every number the prose of chapters 3–5 states);
- :mod:`~admlib.figures.insertion_data`, :mod:`~admlib.figures.insertion_stats`,
  :mod:`~admlib.figures.insertion_report`, :mod:`~admlib.figures.insertion_plots` and
  :mod:`~admlib.figures.insertion_paths`: chapter 8, the Monte Carlo rollouts as data,
  statistics, tables and figures (imported as modules; :mod:`admlib.simulate` is the physics and
  imports nothing from here);
- :mod:`~admlib.figures.driver`: ``python -m admlib figures [--recompute] [--smoke]
  [--only NB]`` executes ``notebooks/*.ipynb`` with papermill into ``build/notebooks/``.

The plotting backend (Agg) is chosen once, in :mod:`admlib.figures.base`.  Units:
lengths in peg widths W, Vm in units of the nominal speed, angles in degrees.

>>> rows = manifest_rows()
>>> len(rows), rows[0].number, rows[0].stem
(137, '1.2', 'fig-1-2-contact-state')
>>> sorted({r.notebook for r in rows})[:2]
['01-introduction', '02-method']
"""
from __future__ import annotations

from ..paths import BUILD_DIR, FIGURES_DIR, NOTEBOOKS_DIR, REPO, SMOKE_CACHE
from .base import (APPENDIX, CH6_AR, CH6_MU, CHAPTER, IN_HOLE, MU_COLOR, MUS, NO2P_MU, NOTEBOOK,
                   SHAPES, SMOKE_AR, SMOKE_GENERATIONS, chapter_shape, peg_name)
from .concepts import (plot_assembled_extremal, plot_box_extremals, plot_compliance_center,
                       plot_configurations, plot_constraint_extremals, plot_contact_state,
                       plot_ev_extremals, plot_flowchart, plot_ideal_motion,
                       plot_impossible_extremal, plot_instant_centres, plot_variables,
                       plot_velocity_extremals)
from .drawing import (draw_configuration, draw_extremals, draw_task, plot_bounds, plot_dims,
                      plot_features, plot_shapes)
from .driver import add_commands, notebook_parameters, notebooks, run_notebooks
from .findings import (bounds_markdown, components_markdown, detail_markdown, vm_markdown,
                       ycc_markdown)
from .manifest import (Row, Show, figure, figure_html, manifest_markdown, manifest_rows, png_size,
                       save)
from .runs import MissingRun, NoData, Runs, load_run, load_runs, motion_at, shape_specs, smoke_specs
from .surfaces import (dominating_single_state, in_hole_state, plot_corners, plot_state,
                       plot_surface, surface, surface_summary)
from .sweeps import (cross_evaluation, plot_a12_a23, plot_a22_vm, plot_admittance,
                     plot_cc_on_pegs, plot_component, plot_cross, plot_dominating,
                     plot_friction_admittance, plot_no2p, plot_velocities, plot_velocity_detail,
                     plot_vm, plot_ycc, vertex_discrepancy)
from .tables import (THESIS, THESIS_STATES, appendix_markdown, comparison, comparison_markdown,
                     gap_markdown, states_markdown)

__all__ = [
    # folders and constants
    "REPO", "FIGURES_DIR", "BUILD_DIR", "NOTEBOOKS_DIR", "SMOKE_CACHE", "SHAPES", "MUS",
    "CHAPTER", "APPENDIX", "NOTEBOOK", "NO2P_MU", "SMOKE_AR", "SMOKE_GENERATIONS", "CH6_AR",
    "CH6_MU", "IN_HOLE", "MU_COLOR", "peg_name", "chapter_shape",
    # manifest
    "Row", "manifest_rows", "manifest_markdown", "figure", "figure_html", "png_size", "Show", "save",
    # runs
    "Runs", "NoData", "MissingRun", "load_runs", "load_run", "shape_specs", "smoke_specs",
    "motion_at",
    # sweep plots
    "plot_admittance", "plot_component", "plot_a22_vm", "plot_a12_a23", "plot_ycc", "plot_vm",
    "plot_no2p", "cross_evaluation", "plot_cross", "plot_dominating", "plot_velocities",
    "vertex_discrepancy", "plot_velocity_detail", "plot_friction_admittance", "plot_cc_on_pegs",
    # concepts
    "draw_task", "draw_configuration", "draw_extremals", "plot_dims", "plot_features",
    "plot_bounds", "plot_shapes", "plot_contact_state", "plot_compliance_center",
    "plot_configurations", "plot_variables", "plot_box_extremals", "plot_ev_extremals",
    "plot_constraint_extremals", "plot_impossible_extremal", "plot_assembled_extremal",
    "plot_velocity_extremals", "plot_ideal_motion", "plot_instant_centres", "plot_flowchart",
    # surfaces
    "surface", "dominating_single_state", "in_hole_state", "plot_surface", "plot_state",
    "plot_corners", "surface_summary",
    # findings (the shape chapters' prose, computed)
    "vm_markdown", "components_markdown", "ycc_markdown", "detail_markdown", "bounds_markdown",
    # tables
    "THESIS", "THESIS_STATES", "comparison", "comparison_markdown", "states_markdown",
    "gap_markdown", "appendix_markdown",
    # driver
    "notebooks", "notebook_parameters", "run_notebooks", "add_commands",
]
