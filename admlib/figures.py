"""The thesis's figures, from cached runs, and the papermill driver (issue 6).

Every figure of the chapter notebooks is drawn by one function here; the notebooks
only call them.  The same functions serve the three shape chapters (3–5), the
intermediate-configuration chapter (6) and the appendices (A–D), so there is one code
path per kind of figure.

- **Data.** :func:`load_runs` reads a shape's cached run records (``data/runs``).  With
  ``smoke=True`` it uses a handful of aspect ratios and few GA generations, computing
  any missing run into the given cache; otherwise a missing run is an error naming it
  (unless ``recompute=True``, which runs it).
- **Saving.** :func:`save` writes ``figures/<stem>.png`` and ``.pdf`` with the dates and
  versions stripped, so a rebuild from the same data is byte-identical.  Every stem is
  a row of :func:`manifest_rows`, which ``figures/MANIFEST.md`` lists.
- **Driver.** ``python -m admlib figures [--recompute] [--smoke] [--only NB]`` executes
  ``notebooks/*.ipynb`` with papermill into ``build/notebooks/``.

Units: lengths in peg widths W, Vm in units of the nominal speed, angles in degrees.

>>> rows = manifest_rows()
>>> len(rows), rows[0].number, rows[0].stem
(127, '1.2', 'fig-1-2-contact-state')
>>> sorted({r.notebook for r in rows})[:2]
['01-introduction', '02-method']
"""
from __future__ import annotations

import math
import sys
import time
from collections import Counter
from concurrent.futures import Future
from dataclasses import dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt                      # noqa: E402
import numpy as np                                   # noqa: E402
from matplotlib.patches import FancyBboxPatch, Polygon as _Poly   # noqa: E402

from .configs import ConfigSet, contact_geometry, parse_state, single_config  # noqa: E402
from .geometry import Task, make_task, peg_world, penetration_depth, polygon_centroid, rot2  # noqa: E402
from .metric import ideal_twist, velocity_metric     # noqa: E402
from .motion import resolve_motion                   # noqa: E402

__all__ = ["REPO", "FIGURES_DIR", "BUILD_DIR", "NOTEBOOKS_DIR", "SMOKE_AR", "SMOKE_GENERATIONS",
           "Row", "manifest_rows", "manifest_markdown", "figure", "Show", "save", "Runs", "load_runs",
           "smoke_specs", "shape_specs", "add_commands", "run_notebooks"]

REPO = Path(__file__).resolve().parent.parent
FIGURES_DIR = REPO / "figures"
BUILD_DIR = REPO / "build"
NOTEBOOKS_DIR = REPO / "notebooks"
SMOKE_CACHE = BUILD_DIR / "smoke-cache"

SHAPES = ("rect", "tri", "stake")
MUS = (0.3, 0.5, 0.7)
CHAPTER = {"rect": 3, "tri": 4, "stake": 5}
APPENDIX = {"rect": "A", "tri": "B", "stake": "C"}
NOTEBOOK = {"rect": "03-rectangular", "tri": "04-triangular", "stake": "05-stake"}
NAME = {"rect": "rectangular", "tri": "triangular", "stake": "stake"}
NO2P_MU = {"rect": (0.3, 0.7), "tri": (0.3, 0.7), "stake": (0.3, 0.5)}
SMOKE_AR = (1.0, 3.0, 6.0)        # below and above the two-point threshold; AR 6 for ch. 6
SMOKE_GENERATIONS = 3
CH6_AR, CH6_MU = 6.0, 0.3          # thesis ch. 6: "an aspect ratio of 6", μ 0.3
IN_HOLE = {"rect": "E6-V4", "tri": "E5-V3", "stake": "E4-V2"}   # thesis figs 6.3, 6.7, 6.11
MU_COLOR = {0.3: "tab:blue", 0.5: "tab:orange", 0.7: "tab:green"}
DPI = 150
PNG_META = {"Software": None}
PDF_META = {"Creator": None, "Producer": None, "CreationDate": None}


# ----------------------------------------------------------------------------
# The manifest: every figure, its file, its notebook and the data it reads
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    """One figure: thesis number, file stem, notebook, data read."""

    number: str
    stem: str
    notebook: str
    data: str
    caption: str


def _shape_rows(shape: str) -> list[Row]:
    c, s, nb = CHAPTER[shape], shape, NOTEBOOK[shape]
    runs = f"data/runs/{s}/"
    vel, fr, no2 = runs + "velocity", runs + "friction", runs + "velocity-no2p"
    out = [("dims", "—", "peg dimensions"),
           ("features", "— (geometry)", "feature enumeration, AR 3"),
           ("bounds", "— (geometry)", "misalignment bounds of the tip, AR 3")]
    out += [(f"admittance-mu{_m(mu)}", vel, f"admittance components vs AR, μ {mu}")
            for mu in MUS]
    out += [("a22-vm", vel, "a22 against Vm, μ 0.3"),
            ("a12-a23", vel, "a12 and a23 vs AR, μ 0.3"),
            ("ycc", vel, "compliance centre ycc vs AR"),
            ("dominating", vel, "dominating contact states"),
            ("vm", vel, "worst Vm vs AR, with the lower bound LB"),
            ("velocities", vel, "velocities at the dominating configuration")]
    if shape == "rect":
        out += [("velocity-detail", vel, "vertex velocity discrepancy, short vs long peg")]
    out += [(f"no2p-mu{_m(mu)}", f"{vel}, {no2}", f"with and without two-point constraints, μ {mu}")
            for mu in NO2P_MU[shape]]
    out += [("friction-admittance", fr, "admittance of the friction (Wiemer) optimisation"),
            ("cross-mu03", f"{vel}, {fr}", "cross-evaluation at μ_e 0.3 (records.recompute)")]
    return [Row(f"{c}.{k + 1}", f"fig-{c}-{k + 1}-{slug}-{s}", nb, data, cap)
            for k, (slug, data, cap) in enumerate(out)]


def _m(mu: float) -> str:
    """μ in a file name: 0.3 → '03'."""
    return f"{mu:.1f}".replace(".", "")


def manifest_rows() -> list[Row]:
    """Every figure the notebooks write, in reading order."""
    rows = []
    ch1 = [("2", "contact-state", "an edge-vertex contact configuration"),
           ("3", "compliance-center", "the compliance centre"),
           ("4", "configurations", "several configurations of one E-V state"),
           ("5", "variables", "δ and θ of a contact configuration"),
           ("6", "ev-extremals", "E-V extremals (δ, θ box corners)"),
           ("7", "shapes", "the three pegs")]
    ch1_data = {"3": "data/runs/rect/velocity (AR 6, μ 0.3)"}
    rows += [Row(f"1.{n}", f"fig-1-{n}-{slug}", "01-introduction", ch1_data.get(n, "— (geometry)"), c)
             for n, slug, c in ch1]
    ch2 = [("1", "flowchart", "program flowchart (drawn simply)"),
           ("2", "constraint-extremals", "constraint extremals of a V-E state, 13 pieces"),
           ("3", "impossible-extremal", "a penetrating box corner"),
           ("4", "assembled-extremal", "an extremal at the assembled region"),
           ("5", "velocity-extremals", "velocity extremals of an E-V state"),
           ("6", "ideal-motion", "the ideal unconstrained motion"),
           ("7", "instant-centres", "instant centres of t_i, t_ic and t")]
    ch2_data = {"4": "data/runs/rect/velocity (AR 6, μ 0.3)", "7": "data/runs/rect/velocity (AR 6, μ 0.3)"}
    rows += [Row(f"2.{n}", f"fig-2-{n}-{slug}", "02-method", ch2_data.get(n, "— (geometry)"), c)
             for n, slug, c in ch2]
    for s in SHAPES:
        rows += _shape_rows(s)
    n = 1
    for s in SHAPES:
        order = ["corners", "surface"] if s == "stake" else ["surface", "corners"]
        for kind in order + ["state", "surface-inhole"]:
            stem = {"surface": "surface-dominating", "corners": "corners-dominating",
                    "state": "state-inhole", "surface-inhole": "surface-inhole"}[kind]
            cap = {"surface": "Vm over (δ, θ), dominating state",
                   "corners": "configurations at the corners of the dominating state's box",
                   "state": "the in-hole contact state",
                   "surface-inhole": "Vm over (δ, θ), in-hole state"}[kind]
            data = f"data/runs/{s}/velocity (AR 6, μ 0.3)" if "surface" in kind else "— (geometry)"
            rows.append(Row(f"6.{n}", f"fig-6-{n}-{stem}-{s}", "06-intermediate", data, cap))
            n += 1
    for s in SHAPES:
        L = APPENDIX[s]
        k = 1
        for what, cap in (("a22", "a22 vs AR"), ("vm", "Vm vs AR"), ("ycc", "ycc vs AR"),
                          ("ycc-peg", "ycc drawn on the pegs")):
            for mu in MUS:
                rows.append(Row(f"{L}.{k}", f"fig-{L}-{k}-{what}-mu{_m(mu)}-{s}", "07-appendices",
                                f"data/runs/{s}/velocity", f"{cap}, μ {mu}"))
                k += 1
    for k, s in enumerate(SHAPES):
        rows.append(Row(f"D.{k + 2}", f"fig-D-{k + 2}-friction-{s}", "07-appendices",
                        f"data/runs/{s}/friction", "friction optimisation: admittance and μ_max"))
    from .simulate.plots import ROWS as INSERTION_ROWS     # chapter 8, notebooks/08-insertion
    rows += [Row(*r) for r in INSERTION_ROWS]
    return rows


_OMITTED = [("1.1", "a photograph of a compliant wrist: no data to draw"),
            ("D.1", "a MATLAB flowchart of the friction optimisation: the same three stages "
                    "as fig 2.1, with μ as the objective (see `02-method`)")]


def manifest_markdown() -> str:
    """The text of figures/MANIFEST.md."""
    lines = ["# Figure manifest", "",
             "Every thesis figure regenerated by the notebooks (`make figures`). Each row gives "
             "the thesis figure number, the file (`.png` and `.pdf`, in this folder), the notebook "
             "that draws it and the cached data it reads. Generated by "
             "`python -m admlib figures --manifest` from `admlib.figures.manifest_rows()`.", "",
             "| thesis fig | file | notebook | data read | content |",
             "| --- | --- | --- | --- | --- |"]
    for r in manifest_rows():
        lines.append(f"| {r.number} | `{r.stem}.png` | `notebooks/{r.notebook}.ipynb` | "
                     f"{r.data} | {r.caption} |")
    lines += ["", "Omitted:", ""]
    lines += [f"- Fig {n}: {why}." for n, why in _OMITTED]
    return "\n".join(lines) + "\n"


def figure(key: str, shape: str | None = None) -> Row:
    """The manifest row a notebook names: a thesis figure number (``"2.1"``, ``"A.4"``),
    or, in a shape chapter, the figure's slug in that shape's chapter
    (``figure("admittance-mu03", "tri")`` is fig 4.4, ``fig-4-4-admittance-mu03-tri``).
    The row's ``stem`` is the figure's stable identifier: its file name in ``figures/``
    and its anchor in the book (``build/book/<notebook>.html#<stem>``).

    >>> figure("3.4").stem, figure("admittance-mu03", "tri").number
    ('fig-3-4-admittance-mu03-rect', '4.4')
    """
    rows = manifest_rows()
    if shape is None:
        hit = [r for r in rows if r.number == key]
    else:
        if shape not in CHAPTER:
            raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
        pre = f"fig-{CHAPTER[shape]}-"
        hit = [r for r in rows if r.stem.startswith(pre)
               and r.stem[len(pre):].split("-", 1)[-1] == f"{key}-{shape}"]
    if len(hit) != 1:
        where = f"chapter {CHAPTER[shape]} ({shape})" if shape else "the manifest"
        raise KeyError(f"no figure {key!r} in {where} (admlib.figures.manifest_rows)")
    return hit[0]


class Show:
    """The notebooks' one display helper: ``show = Show(figures_dir[, shape])``, then
    ``show(fig, "2.1")`` (or ``show(fig, "vm")`` in a shape chapter) saves the figure under
    its manifest name (:func:`save`) and displays it with its number, caption and
    identifier, anchored at the stem."""

    def __init__(self, figures_dir=FIGURES_DIR, shape: str | None = None):
        self.figures_dir, self.shape = Path(figures_dir or FIGURES_DIR), shape

    def __call__(self, fig, key: str) -> Row:
        from html import escape

        from IPython.display import HTML, Image, display
        row = figure(key, self.shape)
        png = save(fig, row.stem, self.figures_dir)[0]
        display(Image(filename=str(png), width=640))
        display(HTML(f'<p id="{row.stem}" class="admlib-figure"><b>Fig {row.number}</b> · '
                     f'{escape(row.caption)} · <code>{row.stem}</code></p>'))
        return row


_STEMS = None


def _known_stems():
    global _STEMS
    if _STEMS is None:
        _STEMS = {r.stem for r in manifest_rows()}
    return _STEMS


def save(fig, stem: str, figures_dir=FIGURES_DIR, *, check: bool = True) -> list[Path]:
    """Save a figure as ``<stem>.png`` and ``<stem>.pdf``, byte-reproducibly, and close it.

    The stem must be a manifest row (``check``).  PNG and PDF carry no software version or
    date, the dpi is fixed and the font is DejaVu Sans (``matplotlibrc``).
    """
    if check and stem not in _known_stems():
        raise ValueError(f"figure {stem!r} is not in the manifest (admlib.figures.manifest_rows)")
    d = Path(figures_dir)
    d.mkdir(parents=True, exist_ok=True)
    out = [d / f"{stem}.png", d / f"{stem}.pdf"]
    with plt.rc_context({"svg.hashsalt": "admlib", "pdf.compression": 6}):
        fig.savefig(out[0], dpi=DPI, metadata=PNG_META)
        fig.savefig(out[1], dpi=DPI, metadata=PDF_META)
    plt.close(fig)
    return out


# ----------------------------------------------------------------------------
# The cached runs
# ----------------------------------------------------------------------------
def shape_specs(shape: str):
    """The thesis set (docs/theory.md §11) of one shape."""
    from .sweep import thesis_specs
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    return [s for s in thesis_specs() if s.shape == shape]


def smoke_specs(shape: str):
    """The smoke set: the thesis set at :data:`SMOKE_AR` with few GA generations."""
    return [replace(s, generations=SMOKE_GENERATIONS) for s in shape_specs(shape)
            if any(abs(s.ar - a) < 1e-9 for a in SMOKE_AR)]


class _Inline:
    """A concurrent.futures-style executor that runs each task at submit time."""

    def submit(self, fn, *args):
        f = Future()
        try:
            f.set_result(fn(*args))
        except Exception as exc:       # pragma: no cover - run_spec never raises
            f.set_exception(exc)
        return f


class NoData(KeyError):
    """No cached run for what a figure needs."""


_TOLERANT = [False]      # set by load_runs(allow_missing=True): draw placeholders for no data


def _tolerant(fn):
    """In allow-missing mode, a figure whose runs are not cached yet becomes a labelled
    placeholder (and a helper returns None) instead of failing the notebook."""
    import functools

    def fallback():
        if fn.__name__.startswith("plot_"):
            return _placeholder(fn.__name__)
        return "*(no cached runs yet)*" if fn.__name__.endswith(("_markdown", "_summary")) else None

    @functools.wraps(fn)
    def wrap(*a, **kw):
        if _TOLERANT[0] and any(x is None for x in a):
            return fallback()
        try:
            return fn(*a, **kw)
        except (NoData, ValueError, IndexError, TypeError):
            if not _TOLERANT[0]:
                raise
            plt.close("all")
            return fallback()
    return wrap


def _placeholder(name, exc=None):
    fig, ax = plt.subplots(figsize=(6.4, 2.0))
    ax.text(0.5, 0.5, f"{name}: no cached runs yet (allow-missing mode)", ha="center", va="center")
    ax.axis("off")
    return fig


class Runs:
    """The cached runs of one shape: records by (objective, two_point, μ, AR).

    ``table(...)`` gives sorted numpy columns; ``record(...)`` one run record."""

    def __init__(self, shape: str, pairs, smoke: bool = False, data_dir=None):
        self.shape = shape
        self.smoke = smoke
        self.data_dir = data_dir
        self._rec = {}
        for spec, rec in pairs:
            self._rec[(spec.objective, spec.two_point, round(spec.mu, 6), round(spec.ar, 6))] = rec
        self._tables = {}

    def __len__(self):
        return len(self._rec)

    def ars(self, objective="velocity", two_point=True, mu=0.3) -> np.ndarray:
        return np.array(sorted(a for (o, t, m, a) in self._rec
                               if o == objective and t == two_point and m == round(mu, 6)))

    def record(self, ar, mu=0.3, objective="velocity", two_point=True) -> dict:
        """The record at the available AR nearest ``ar``."""
        a = self.ars(objective, two_point, mu)
        if not len(a):
            raise NoData(f"no {objective} runs at μ {mu} for {self.shape}")
        best = float(a[np.argmin(np.abs(a - ar))])
        return self._rec[(objective, two_point, round(mu, 6), best)]

    def table(self, mu=0.3, objective="velocity", two_point=True) -> dict:
        """Columns over AR (sorted): ar, a11…a33, xcc, ycc, vm, lb, gap, mu_max, status,
        dominating, violations, two_point_states (whether the task has any)."""
        key = (objective, two_point, round(mu, 6))
        if key in self._tables:
            return self._tables[key]
        ars = self.ars(objective, two_point, mu)
        cols = {k: [] for k in ("ar", "a11", "a12", "a13", "a22", "a23", "a33", "xcc", "ycc",
                                "vm", "lb", "gap", "mu_max", "min_margin", "status",
                                "dominating", "violations", "two_point_states")}
        for a in ars:
            rec = self._rec[key + (float(a),)]
            r = rec["result"]
            if r["status"] == "failed":
                continue
            A = r["admittance"]
            cols["ar"].append(float(a))
            for name, (i, j) in (("a11", (0, 0)), ("a12", (0, 1)), ("a13", (0, 2)),
                                 ("a22", (1, 1)), ("a23", (1, 2)), ("a33", (2, 2))):
                cols[name].append(A[i][j])
            cols["xcc"].append(r["compliance_center"][0])
            cols["ycc"].append(r["compliance_center"][1])
            cols["vm"].append(r["vm_worst"])
            cols["lb"].append(r["vm_lower_bound"])
            cols["gap"].append(r["vm_worst"] - r["vm_lower_bound"])
            cols["mu_max"].append(np.nan if r["mu_max"] is None else r["mu_max"])
            cols["min_margin"].append(np.nan if r["min_margin"] is None else r["min_margin"])
            cols["status"].append(r["status"])
            cols["dominating"].append(r["dominating"]["state"])
            cols["violations"].append(rec["certification"]["violations"])
            cols["two_point_states"].append(any(" " in s for s in rec.get("states", [])))
        out = {k: (np.array(v, float) if k not in ("status", "dominating", "two_point_states")
                   else np.array(v)) for k, v in cols.items()}
        self._tables[key] = out
        return out


def load_runs(shape: str, data_dir=None, *, smoke: bool = False, recompute: bool = False,
              allow_missing: bool = False, workers: int | None = None, select=None) -> Runs:
    """Read a shape's runs from the cache ``data_dir``.

    - ``smoke``: the :func:`smoke_specs` set, computed into ``data_dir`` (default
      ``build/smoke-cache``) where missing.
    - otherwise the thesis set from ``data_dir`` (default ``data/``); a missing run raises
      FileNotFoundError naming it, unless ``recompute`` (run it) or ``allow_missing``.
    - ``select``: a predicate on RunSpec to load only some runs.
    """
    from .sweep import DATA_DIR, run_sweep
    specs = smoke_specs(shape) if smoke else shape_specs(shape)
    if select is not None:
        specs = [s for s in specs if select(s)]
    data_dir = Path(data_dir) if data_dir else (SMOKE_CACHE if smoke else DATA_DIR)
    pairs, missing = _read_cached(specs, data_dir)
    _TOLERANT[0] = bool(allow_missing)
    if missing and (smoke or recompute):
        ex = _Inline() if workers == 0 else None
        run_sweep(missing, data_dir, executor=ex, workers=workers, progress=False,
                  log=lambda m: print(m, file=sys.stderr))
        pairs, missing = _read_cached(specs, data_dir)
    if missing and not allow_missing:
        names = "; ".join(s.label() for s in missing[:8])
        more = f" and {len(missing) - 8} more" if len(missing) > 8 else ""
        raise FileNotFoundError(
            f"{len(missing)} of {len(specs)} {shape} runs are missing or failed in {data_dir}/runs: "
            f"{names}{more}. Run `make runs` (or `make figures RECOMPUTE=1`), or use smoke=True.")
    return Runs(shape, pairs, smoke=smoke, data_dir=data_dir)


def load_run(shape: str, ar: float = CH6_AR, mu: float = CH6_MU, objective: str = "velocity",
             data_dir=None, **kw) -> dict:
    """One run record (the thesis set's run nearest ``ar``), via :func:`load_runs`."""
    smoke = kw.get("smoke", False)
    pool = SMOKE_AR if smoke else [s.ar for s in shape_specs(shape)]
    a = min(pool, key=lambda x: abs(x - ar))
    runs = load_runs(shape, data_dir, select=lambda s: (abs(s.ar - a) < 1e-9 and abs(s.mu - mu) < 1e-9
                                                        and s.objective == objective and s.two_point), **kw)
    try:
        return runs.record(a, mu, objective)
    except NoData:
        if kw.get("allow_missing"):
            return None
        raise


def _read_cached(specs, data_dir):
    """(spec, record) pairs of the valid cached runs, and the specs missing, unreadable or
    failed."""
    from .records import RecordError, read_record
    from .sweep import record_path
    pairs, missing = [], []
    for s in specs:
        p = record_path(s, data_dir)
        try:
            rec = read_record(p) if p.exists() else None
        except RecordError:
            rec = None
        if rec is None or rec["result"]["status"] == "failed":
            missing.append(s)
        else:
            pairs.append((s, rec))
    return pairs, missing


# ----------------------------------------------------------------------------
# Small plotting helpers
# ----------------------------------------------------------------------------
def _fig(w=6.4, h=4.0, n=1, m=1, **kw):
    fig, ax = plt.subplots(n, m, figsize=(w, h), **kw)
    return fig, ax


def _mark_infeasible(ax, x, y, status, label=True):
    bad = np.asarray(status) != "optimal"
    if bad.any():
        ax.plot(np.asarray(x)[bad], np.asarray(y)[bad], "x", color="k", ms=5, mew=1.0,
                label="infeasible (least-violating A)" if label else None, zorder=5)


def _fit_feasible(ax, tables):
    """Scale the y axis to the optimal runs, so one infeasible run (its least-violating
    A can have a huge Vm) does not flatten the curves; off-scale infeasible points are
    drawn as ▲ on the top edge with their value."""
    ok = [np.asarray(T["vm"])[np.asarray(T["status"]) == "optimal"] for T in tables]
    ok = np.concatenate([v[np.isfinite(v)] for v in ok]) if ok else np.zeros(0)
    if not len(ok):
        return
    top = 1.15 * float(ok.max())
    ax.set_ylim(0, top)
    for T in tables:
        st, y, x = np.asarray(T["status"]), np.asarray(T["vm"]), np.asarray(T["ar"])
        off = (st != "optimal") & (y > top)
        for xi, yi in zip(x[off], y[off]):
            ax.plot([xi], [top], "^", color="k", ms=6, clip_on=False, zorder=6)
            ax.annotate(f"{yi:.2f}", (xi, top), xytext=(4, -10), textcoords="offset points",
                        fontsize=7)


def _ar_axis(ax):
    ax.set_xlabel("aspect ratio L/W")


def _legend(ax, **kw):
    h, l = ax.get_legend_handles_labels()
    seen, hh, ll = set(), [], []
    for a, b in zip(h, l):
        if b and b not in seen:
            seen.add(b)
            hh.append(a)
            ll.append(b)
    if hh:
        ax.legend(hh, ll, fontsize=8, **kw)


def _peg_name(shape):
    return {"rect": "rectangular peg", "tri": "triangular peg", "stake": "stake peg"}[shape]


# ----------------------------------------------------------------------------
# Chapters 3–5 and appendices A–D: results against the aspect ratio
# ----------------------------------------------------------------------------
_COMP = (("a12", "a12", "tab:purple"), ("a13", "a13 [1/W]", "tab:red"),
         ("a23", "a23 [1/W]", "tab:brown"), ("a33", "a33 [1/W²]", "tab:cyan"))


@_tolerant
def plot_admittance(runs: Runs, mu: float = 0.3, objective: str = "velocity", ax=None,
                    title: str | None = None):
    """a12, a13, a23, a33 against AR (figs 3.4–3.6, 3.16; a11 = 1)."""
    fig, ax = _fig() if ax is None else (ax.figure, ax)
    T = runs.table(mu, objective)
    for k, lab, col in _COMP:
        ax.plot(T["ar"], T[k], ".-", color=col, ms=3, lw=0.8, label=lab)
        _mark_infeasible(ax, T["ar"], T[k], T["status"], label=(k == "a12"))
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set_yscale("symlog", linthresh=0.1, linscale=0.5)
    _ar_axis(ax)
    ax.set_ylabel("admittance component (a11 = 1; symlog)")
    what = "velocity metric" if objective == "velocity" else "maximised friction"
    ax.set_title(title or f"{_peg_name(runs.shape)}: {what}, μ = {mu:g}")
    _legend(ax, ncol=2)
    return fig


@_tolerant
def plot_component(runs: Runs, name: str, mu: float = 0.3, ax=None):
    """One column of the table against AR (figs A.1–A.3 a22, A.7–A.9 ycc, …)."""
    fig, ax = _fig() if ax is None else (ax.figure, ax)
    T = runs.table(mu)
    ax.plot(T["ar"], T[name], ".-", color=MU_COLOR.get(mu, "k"), ms=3, lw=0.8,
            label=f"{name}, μ = {mu:g}")
    _mark_infeasible(ax, T["ar"], T[name], T["status"])
    if name == "ycc":
        ax.plot(T["ar"], -T["ar"], "--", color="0.4", lw=0.8, label="peg tip (y = −L)")
    _ar_axis(ax)
    if name == "a22":
        ax.set_yscale("log")
    ax.set_ylabel({"a22": "a22 (a11 = 1; log scale)", "ycc": "ycc / W (from the peg top)"}.get(name, name))
    ax.set_title(f"{_peg_name(runs.shape)}: {name}, μ = {mu:g}")
    _legend(ax)
    return fig


@_tolerant
def plot_a22_vm(runs: Runs, mu: float = 0.3):
    """a22 against the worst Vm, coloured by AR (figs 3.7, 4.7, 5.7)."""
    fig, ax = _fig(6.4, 4.2)
    T = runs.table(mu)
    sc = ax.scatter(T["a22"], T["vm"], c=T["ar"], cmap="viridis", s=14)
    fig.colorbar(sc, ax=ax, label="aspect ratio L/W")
    ax.set_xscale("log")
    ax.set_xlabel("a22 (a11 = 1, log scale)")
    ax.set_ylabel("worst Vm / nominal speed")
    ax.set_title(f"{_peg_name(runs.shape)}: a22 against Vm, μ = {mu:g}")
    return fig


@_tolerant
def plot_a12_a23(runs: Runs, mu: float = 0.3):
    """a12 and a23 against AR (figs 3.8, 4.8, 5.8)."""
    fig, ax = _fig()
    T = runs.table(mu)
    ax.plot(T["ar"], T["a12"], ".-", color="tab:purple", ms=3, lw=0.8, label="a12")
    ax.plot(T["ar"], T["a23"], ".-", color="tab:brown", ms=3, lw=0.8, label="a23 [1/W]")
    _mark_infeasible(ax, T["ar"], T["a12"], T["status"])
    ax.axhline(0, color="0.5", lw=0.6)
    _ar_axis(ax)
    ax.set_ylabel("admittance component (a11 = 1)")
    ax.set_title(f"{_peg_name(runs.shape)}: a12 and a23, μ = {mu:g}")
    _legend(ax)
    return fig


@_tolerant
def plot_ycc(runs: Runs, mus=MUS):
    """ycc against AR for several μ, with the peg tip for reference (figs 3.9, 4.9, 5.9)."""
    fig, ax = _fig()
    for mu in mus:
        T = runs.table(mu)
        ax.plot(T["ar"], T["ycc"], ".-", color=MU_COLOR[mu], ms=3, lw=0.8, label=f"μ = {mu:g}")
        _mark_infeasible(ax, T["ar"], T["ycc"], T["status"])
    ar = runs.table(mus[0])["ar"]
    ax.plot(ar, -ar, "--", color="0.4", lw=0.8, label="peg tip (y = −L, an RCC)")
    _ar_axis(ax)
    ax.set_ylabel("ycc / W (from the peg top)")
    ax.set_title(f"{_peg_name(runs.shape)}: compliance centre")
    _legend(ax)
    return fig


@_tolerant
def plot_vm(runs: Runs, mus=MUS, *, lower_bound: bool = True, ax=None, title=None):
    """The worst Vm against AR for each μ, with the lower bound LB (figs 3.11, A.4–A.6)."""
    fig, ax = _fig() if ax is None else (ax.figure, ax)
    for mu in mus:
        T = runs.table(mu)
        ax.plot(T["ar"], T["vm"], ".-", color=MU_COLOR[mu], ms=3, lw=0.9, label=f"Vm, μ = {mu:g}")
        _mark_infeasible(ax, T["ar"], T["vm"], T["status"])
    if lower_bound:
        T = runs.table(mus[0])
        ax.plot(T["ar"], T["lb"], "--", color="0.3", lw=0.9, label="lower bound LB (any μ)")
    _ar_axis(ax)
    ax.set_ylabel("worst Vm / nominal speed")
    ax.set_ylim(bottom=0)
    _fit_feasible(ax, [runs.table(mu) for mu in mus])
    ax.set_title(title or f"{_peg_name(runs.shape)}: velocity quality")
    _legend(ax)
    return fig


@_tolerant
def plot_no2p(runs: Runs, mu: float):
    """Vm with and without the two-point constraints (figs 3.14–3.15, 4.13–4.14, 5.13–5.14)."""
    fig, ax = _fig()
    for tp, style, lab in ((True, ".-", "all constraints"), (False, "s-", "no two-point constraints")):
        T = runs.table(mu, two_point=tp)
        ax.plot(T["ar"], T["vm"], style, color=MU_COLOR[mu] if tp else "tab:red", ms=3, lw=0.9,
                label=lab, mfc="none" if not tp else None)
        _mark_infeasible(ax, T["ar"], T["vm"], T["status"])
    T = runs.table(mu)
    ax.plot(T["ar"], T["lb"], "--", color="0.3", lw=0.9, label="lower bound LB")
    _ar_axis(ax)
    ax.set_ylabel("worst Vm / nominal speed")
    ax.set_ylim(bottom=0)
    _fit_feasible(ax, [runs.table(mu, two_point=tp) for tp in (True, False)])
    ax.set_title(f"{_peg_name(runs.shape)}: varying constraints, μ = {mu:g}")
    _legend(ax)
    return fig


def cross_evaluation(runs: Runs, mu_e: float = 0.3) -> dict:
    """Worst Vm at μ_e of the admittances designed at each μ_d ≥ μ_e (records.recompute),
    and of the friction-optimised admittance: {label: (ar, vm)}."""
    from .records import recompute
    out = {}
    for mu_d in MUS:
        if mu_d < mu_e - 1e-12:
            continue
        ars, vms = [], []
        for a in runs.ars("velocity", True, mu_d):
            rec = runs.record(a, mu_d)
            if rec["result"]["status"] == "failed":
                continue
            v = rec["result"]["vm_worst"] if abs(mu_d - mu_e) < 1e-12 else recompute(rec, mu_e)["vm_worst"]
            ars.append(a)
            vms.append(v)
        out[f"velocity, designed at μ = {mu_d:g}"] = (np.array(ars), np.array(vms))
    T = runs.table(0.3, "friction")
    if abs(mu_e - 0.3) < 1e-12:
        out["maximised friction"] = (T["ar"], T["vm"])
    return out


@_tolerant
def plot_cross(runs: Runs, mu_e: float = 0.3, data: dict | None = None):
    """Admittances designed at μ_d, evaluated at μ_e ≤ μ_d, and the friction-based one
    (figs 3.17, 4.16, 5.16)."""
    data = cross_evaluation(runs, mu_e) if data is None else data
    fig, ax = _fig()
    colors = [MU_COLOR[0.3], MU_COLOR[0.5], MU_COLOR[0.7]]
    for (lab, (x, y)), col in zip(data.items(), colors + ["k"]):
        style = "^-" if "friction" in lab else ".-"
        ax.plot(x, y, style, color=col, ms=3, lw=0.9, label=lab)
    T = runs.table(mu_e)
    ax.plot(T["ar"], T["lb"], "--", color="0.5", lw=0.9, label="lower bound LB")
    _ar_axis(ax)
    ax.set_ylabel(f"worst Vm at μ = {mu_e:g} / nominal speed")
    # scale to the bulk of the curves: a few least-violating admittances of infeasible
    # runs (tiny AR) would otherwise flatten them; those points are marked on the edge
    vals = np.concatenate([np.asarray(y, float) for _, (x, y) in data.items()] or [np.zeros(1)])
    vals = vals[np.isfinite(vals)]
    if len(vals):
        top = 1.15 * float(np.percentile(vals, 99))
        ax.set_ylim(0, top)
        for (lab, (x, y)), col in zip(data.items(), colors + ["k"]):
            x, y = np.asarray(x, float), np.asarray(y, float)
            off = y > top
            ax.plot(x[off], np.full(off.sum(), top), "^", color=col, ms=6, clip_on=False)
    else:
        ax.set_ylim(bottom=0)
    ax.set_title(f"{_peg_name(runs.shape)}: motion quality at μ = {mu_e:g}")
    _legend(ax)
    return fig


@_tolerant
def plot_dominating(runs: Runs, mus=MUS, draw_ar: float = 6.0):
    """Which state dominates (attains the worst Vm) at each AR and μ, and drawings of the
    two most frequent dominating configurations (figs 3.10, 4.10, 5.10)."""
    fig = plt.figure(figsize=(10, 4.4))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.5, 1, 1])
    ax = fig.add_subplot(gs[0])
    states = []
    for mu in mus:
        states += list(runs.table(mu)["dominating"])
    order = [s for s, _ in Counter(states).most_common()]
    idx = {s: k for k, s in enumerate(order)}
    for j, mu in enumerate(mus):
        T = runs.table(mu)
        y = np.array([idx[s] for s in T["dominating"]], float) + (j - 1) * 0.12
        ax.plot(T["ar"], y, "o", color=MU_COLOR[mu], ms=3, label=f"μ = {mu:g}")
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels(order, fontsize=8)
    ax.set_ylim(len(order) - 0.5, -0.5)
    _ar_axis(ax)
    ax.set_ylabel("dominating contact state")
    ax.set_title(f"{_peg_name(runs.shape)}: dominating states")
    _legend(ax, loc="lower right")
    single = [s for s in order if " " not in s][:2] or order[:2]
    for k, sid in enumerate(single[:2]):
        axk = fig.add_subplot(gs[k + 1])
        rec = _record_dominated_by(runs, sid, draw_ar)
        task = Task.from_json(rec["task"])
        q = rec["result"]["dominating"]["q"]
        _draw_config(task, sid, q, axk)
        axk.set_title(f"({'ab'[k]}) {sid}, AR {task.aspect_ratio:g}, μ {task.mu:g}", fontsize=9)
    fig.tight_layout()
    return fig


def _record_dominated_by(runs: Runs, sid: str, ar: float):
    best, bd = None, math.inf
    for mu in MUS:
        T = runs.table(mu)
        for a, s in zip(T["ar"], T["dominating"]):
            d = abs(a - ar) + 0.01 * mu
            if s == sid and d < bd:
                best, bd = runs.record(a, mu), d
    return best if best is not None else runs.record(ar, MUS[0])


def _draw_config(task, sid, q, ax, zoom=True, normals=True, extra=None):
    from .drawing import draw_configuration
    draw_configuration(task, sid, q, ax=ax, normals=normals)
    if zoom:
        pts = peg_world(task, np.asarray(q, float))
        if extra is not None:
            pts = np.concatenate([pts, np.asarray(extra).reshape(-1, 2)])
        lo, hi = pts.min(0), pts.max(0)
        c = 0.5 * (lo + hi)
        h = max(hi[1] - lo[1], 2.0) / 2 + 0.8
        w = max(hi[0] - lo[0], 2.0) / 2 + 1.2
        ax.set_xlim(c[0] - w, c[0] + w)
        ax.set_ylim(c[1] - h, c[1] + h)
    return ax


def motion_at(rec: dict, sid: str, q, mu: float | None = None):
    """The resolved twist t and the ideal twist t_i (body frame) of a record's admittance at
    configuration q of state sid."""
    task = Task.from_json(rec["task"])
    mu = task.mu if mu is None else mu
    A = np.array(rec["result"]["admittance"], float)
    cs = ConfigSet.from_ids(task, [sid], np.asarray(q, float)[None], "velocity")
    m = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, mu)
    return task, m.t[0, 0], ideal_twist(task, np.asarray(q, float))


def vertex_velocities(task: Task, q, t) -> np.ndarray:
    """World velocities of the peg vertices under body twist t at q: R(θ)(v + ω·(−y, x))."""
    P = task.peg
    vb = t[:2] + t[2] * np.stack([-P[:, 1], P[:, 0]], -1)
    return vb @ rot2(q[2]).T


def _velocity_panel(ax, rec, label):
    sid = rec["result"]["dominating"]["state"]
    q = np.array(rec["result"]["dominating"]["q"], float)
    task, t, ti = motion_at(rec, sid, q)
    pts = peg_world(task, q)
    vt, vi = vertex_velocities(task, q, t), vertex_velocities(task, q, ti)
    _draw_config(task, sid, q, ax, normals=False, extra=np.concatenate([pts + vt, pts + vi]))
    for vv, col, lab in ((vt, "tab:purple", "actual t"), (vi, "tab:green", "ideal t_i")):
        ax.quiver(pts[:, 0], pts[:, 1], vv[:, 0], vv[:, 1], color=col, angles="xy",
                  scale_units="xy", scale=1.0, width=0.006, label=lab)
    ax.set_title(f"{label} AR {task.aspect_ratio:g}, μ {task.mu:g}: {sid}\n"
                 f"Vm = {rec['result']['vm_worst']:.3f}", fontsize=8)
    _legend(ax, loc="lower left")


@_tolerant
def plot_velocities(runs: Runs, ars=(2.0, 10.0), mus=(0.3, 0.7)):
    """Vertex velocities of the actual and ideal motions at the dominating configuration,
    short and long pegs at low and high friction (figs 3.12, 4.12, 5.12)."""
    fig, axs = plt.subplots(len(mus), len(ars), figsize=(8, 8.4), squeeze=False)
    k = 0
    for i, mu in enumerate(mus):
        for j, ar in enumerate(ars):
            _velocity_panel(axs[i, j], runs.record(ar, mu), f"({'abcd'[k]})")
            k += 1
    fig.suptitle(f"{_peg_name(runs.shape)}: velocities at the dominating configuration "
                 "(arrows in W per unit time)", fontsize=9)
    fig.tight_layout()
    return fig


def vertex_discrepancy(rec: dict) -> np.ndarray:
    """|v_k − v_i,k| at each peg vertex at the dominating configuration (fig 3.13)."""
    sid = rec["result"]["dominating"]["state"]
    q = np.array(rec["result"]["dominating"]["q"], float)
    task, t, ti = motion_at(rec, sid, q)
    return np.hypot(*(vertex_velocities(task, q, t) - vertex_velocities(task, q, ti)).T)


@_tolerant
def plot_velocity_detail(runs: Runs, ars=(2.0, 10.0), mu: float = 0.3):
    """Per-vertex velocity discrepancy at the dominating configuration of a short and a long
    peg, with their means (fig 3.13: the thesis quotes 0.643 and 0.550)."""
    fig, ax = _fig(6.4, 3.8)
    w = 0.38
    for j, ar in enumerate(ars):
        rec = runs.record(ar, mu)
        d = vertex_discrepancy(rec)
        x = np.arange(len(d)) + (j - 0.5) * w
        a = rec["task"]["aspect_ratio"]
        ax.bar(x, d, w, label=f"AR {a:g}: mean {d.mean():.3f}, Vm {rec['result']['vm_worst']:.3f}",
               color=("tab:blue", "tab:orange")[j])
    n = len(runs.record(ars[0], mu)["task"]["peg"])
    ax.set_xticks(range(n))
    ax.set_xticklabels([f"V{k + 1}" for k in range(n)])
    ax.set_xlabel("peg vertex")
    ax.set_ylabel("|v − v_i| / nominal speed")
    ax.set_title(f"{_peg_name(runs.shape)}: vertex discrepancy at the dominating "
                 f"configuration, μ = {mu:g}", fontsize=9)
    _legend(ax)
    return fig


@_tolerant
def plot_friction_admittance(runs: Runs):
    """Friction-optimised admittance components and μ_max against AR (figs D.2–D.4)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
    plot_admittance(runs, 0.3, "friction", ax=a1,
                    title=f"{_peg_name(runs.shape)}: maximised-friction optimisation")
    a1.set_xlabel("")
    T = runs.table(0.3, "friction")
    a2.plot(T["ar"], T["mu_max"], ".-", color="k", ms=3, lw=0.9, label="μ_max of the admittance")
    V = runs.table(0.3)
    a2.plot(V["ar"], V["mu_max"], ".-", color=MU_COLOR[0.3], ms=3, lw=0.8,
            label="μ_max of the velocity A (μ = 0.3)")
    a2.set_ylabel("μ_max")
    _ar_axis(a2)
    _legend(a2)
    fig.tight_layout()
    return fig


@_tolerant
def plot_cc_on_pegs(runs: Runs, mu: float = 0.3, ars=(1, 2, 4, 6, 8, 10, 14, 20)):
    """The compliance centre drawn on the pegs (figs A.10–A.12, B.10–B.12, C.10–C.12)."""
    avail = runs.ars("velocity", True, mu)
    ars = sorted({float(avail[np.argmin(np.abs(avail - a))]) for a in ars})
    fig, ax = _fig(9, 5.2)
    x0 = 0.0
    for a in ars:
        rec = runs.record(a, mu)
        P = np.array(rec["task"]["peg"])
        xcc, ycc = rec["result"]["compliance_center"]
        ax.add_patch(_Poly(P + [x0, 0], closed=True, facecolor="tab:blue", alpha=0.25,
                           edgecolor="navy", lw=0.8))
        ax.plot(x0 + xcc, ycc, "o", color="crimson", ms=5,
                mfc="crimson" if rec["result"]["status"] == "optimal" else "none",
                label="compliance centre")
        ax.annotate(f"AR {a:g}", (x0, 0.4), ha="center", fontsize=7)
        x0 += 1.8
    ax.set_xlim(-1.0, x0 - 0.8)
    T = runs.table(mu)
    lo = min(-max(ars), np.nanmin(T["ycc"]) if len(T["ycc"]) else 0) - 0.5
    ax.set_ylim(lo, 1.2)
    ax.set_xticks([])
    ax.set_xlabel("pegs side by side (1.8 W apart)")
    ax.set_ylabel("y / W (peg top at 0)")
    ax.set_title(f"{_peg_name(runs.shape)}: compliance centre on the peg, μ = {mu:g}"
                 " (hollow: infeasible run)", fontsize=9)
    _legend(ax, loc="lower left")
    return fig


# ----------------------------------------------------------------------------
# Task drawings (figs 1.7, c.1–c.3)
# ----------------------------------------------------------------------------
def plot_dims(shape: str, ar: float = 3.0):
    """Peg dimensions L and W (figs 3.1, 4.1, 5.1)."""
    t = make_task(shape, ar if shape != "stake" else max(ar, 6.0))
    fig, ax = _fig(3.6, 5.0)
    ax.add_patch(_Poly(t.peg, closed=True, facecolor="tab:blue", alpha=0.3, edgecolor="navy"))
    L = t.length
    ax.annotate("", (-0.8, -L), (-0.8, 0), arrowprops=dict(arrowstyle="<->"))
    ax.text(-0.9, -L / 2, "L", ha="right", va="center")
    ax.annotate("", (0.5, 0.35), (-0.5, 0.35), arrowprops=dict(arrowstyle="<->"))
    ax.text(0, 0.45, "W = 1", ha="center", va="bottom")
    if shape == "stake":
        l = t.stake_tip
        ax.annotate("", (0.8, -L), (0.8, -(L - l)), arrowprops=dict(arrowstyle="<->"))
        ax.text(0.9, -(L - l / 2), "l = 3W", ha="left", va="center")
    ax.set_aspect("equal")
    ax.set_xlim(-1.6, 1.8)
    ax.set_ylim(-L - 0.5, 1.0)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{_peg_name(shape)}, AR = L/W = {t.aspect_ratio:g}", fontsize=9)
    return fig


def plot_features(shape: str, ar: float = 3.0):
    """Vertex and edge numbering of the fixed part and of the peg, side by side so the labels
    do not collide (figs 3.2, 4.2, 5.2)."""
    from .drawing import FIXED_STYLE, PEG_STYLE, _label_polygon
    t = make_task(shape, ar if shape != "stake" else max(ar, 6.0))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8.4, 5.6), gridspec_kw={"width_ratios": [2.2, 1]})
    a1.add_patch(_Poly(t.fixed, closed=True, **FIXED_STYLE))
    _label_polygon(a1, t.fixed, 1.0, "V", "E", "0.1", fs=8)        # edge labels in the material
    b, L = t.chamfer_half_width, t.length
    a1.set_xlim(-b - 1.6, b + 1.6)
    a1.set_ylim(-L - 1.6, b + 0.6)
    a1.set_title("fixed part (clockwise)", fontsize=9)
    a2.add_patch(_Poly(t.peg, closed=True, **PEG_STYLE))
    _label_polygon(a2, t.peg, 1.0, "V", "E", "navy", fs=8)
    a2.set_xlim(-1.2, 1.2)
    a2.set_ylim(-L - 0.6, 0.6)
    a2.set_title("peg, body frame (counter-clockwise)", fontsize=9)
    for ax in (a1, a2):
        ax.set_aspect("equal")
        ax.set_xlabel("x / W")
        ax.set_ylabel("y / W")
    fig.suptitle(f"{_peg_name(shape)}: feature numbering, AR {t.aspect_ratio:g}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_bounds(shape: str, ar: float = 3.0):
    """The misalignment bounds: the region of tip positions and the ±5° rotation
    (figs 3.3, 4.3, 5.3)."""
    t = make_task(shape, ar if shape != "stake" else max(ar, 6.0))
    b = t.bounds
    fig, ax = _fig(5.0, 6.4)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    y0 = -t.length
    ax.add_patch(plt.Rectangle((b.x_tip[0], y0 + b.y_tip[0]), b.x_tip[1] - b.x_tip[0],
                               b.y_tip[1] - b.y_tip[0], fill=False, ls="--", color="crimson",
                               label="tip region X_RB × Y_RB"))
    for th, col in ((b.theta[0], "tab:orange"), (0.0, "tab:blue"), (b.theta[1], "tab:green")):
        T = np.array([0.6 * b.x_tip[1], y0 + 0.4 * b.y_tip[1]])       # tip inside the region
        q = np.r_[T - rot2(th) @ np.array(t.tip), th]
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=col, lw=1.0,
                           label=f"θ = {math.degrees(th):+.0f}°"))
    ax.plot(0, y0, "k+", ms=8, label="tip T assembled")
    ax.set_aspect("equal")
    ax.set_xlim(-t.chamfer_half_width - 1.2, t.chamfer_half_width + 1.2)
    ax.set_ylim(y0 - 1, y0 + b.y_tip[1] + 1)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{_peg_name(shape)}: bounds x_T ∈ ±{b.x_tip[1]:g} W, "
                 f"Δy_T ∈ [0, {b.y_tip[1]:g}] W, θ ∈ ±{math.degrees(b.theta[1]):.0f}°", fontsize=8)
    _legend(ax, loc="upper left")
    return fig


def plot_shapes(ars={"rect": 3.0, "tri": 3.0, "stake": 6.0}):
    """The three pegs (fig 1.7)."""
    fig, axs = plt.subplots(1, 3, figsize=(7.2, 4.6))
    for ax, s in zip(axs, SHAPES):
        t = make_task(s, ars[s])
        ax.add_patch(_Poly(t.peg, closed=True, facecolor="tab:blue", alpha=0.3, edgecolor="navy"))
        for k, p in enumerate(t.peg):
            ax.annotate(f"V{k + 1}", p, xytext=(4, 2), textcoords="offset points", fontsize=7)
        ax.set_aspect("equal")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-6.4, 0.6)
        ax.set_title(f"{_peg_name(s)}\nAR {t.aspect_ratio:g}", fontsize=9)
        ax.set_xlabel("x / W")
    axs[0].set_ylabel("y / W (peg top at 0)")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------
# Chapters 1–2: concepts
# ----------------------------------------------------------------------------
def _task_q(shape, ar, sid, delta, theta_deg):
    t = make_task(shape, ar)
    return t, single_config(t, sid, delta, math.radians(theta_deg))


def plot_contact_state(shape="rect", ar=3.0, sid="E3-V3", delta=1.0, theta_deg=-3.0):
    """One edge-vertex contact configuration with its normal force (fig 1.2)."""
    t, q = _task_q(shape, ar, sid, delta, theta_deg)
    fig, ax = _fig(5, 5.2)
    _draw_config(t, sid, q, ax)
    ax.set_title(f"contact state {sid}: fixed edge E3 on peg vertex V3\n(arrow: unit normal "
                 "force on the peg)", fontsize=9)
    return fig


@_tolerant
def plot_compliance_center(rec: dict):
    """The compliance centre: a force through it translates the peg; the same force
    elsewhere turns it too (fig 1.3).  Uses the admittance of a run record."""
    task = Task.from_json(rec["task"])
    A = np.array(rec["result"]["admittance"], float)
    xcc, ycc = rec["result"]["compliance_center"]
    fig, axs = plt.subplots(1, 2, figsize=(7.4, 5.4), sharey=True)
    P = task.peg
    for ax, (px, py), lab in ((axs[0], (xcc, ycc), "force through CC: pure translation"),
                              (axs[1], (xcc, 0.0), "same force at the peg top: rotation too")):
        ax.add_patch(_Poly(P, closed=True, facecolor="tab:blue", alpha=0.25, edgecolor="navy"))
        w = np.array([1.0, 0.0, -py * 1.0])          # unit force +x at (px, py): τ = x·fy − y·fx
        tw = A @ w
        vv = vertex_velocities(task, np.zeros(3), tw)
        ax.quiver(P[:, 0], P[:, 1], vv[:, 0], vv[:, 1], color="tab:red", angles="xy",
                  scale_units="xy", scale=1.0, width=0.008, label="vertex velocity A·w")
        ax.annotate("", (px + 0.9, py), (px, py), arrowprops=dict(arrowstyle="-|>", color="k"))
        ax.text(px + 0.5, py + 0.15, "F", fontsize=9)
        ax.plot(xcc, ycc, "o", color="crimson", ms=6, label="compliance centre CC")
        ax.set_aspect("equal")
        ax.set_xlim(-2.2, 2.6)
        ax.set_ylim(-task.length - 0.8, 1.0)
        ax.set_xlabel("x / W")
        ax.set_title(lab, fontsize=9)
        _legend(ax, loc="lower left")
    axs[0].set_ylabel("y / W (peg top at 0)")
    fig.suptitle(f"rectangular peg AR {task.aspect_ratio:g}, A from the μ = {task.mu:g} run: "
                 f"CC = ({xcc:.2f}, {ycc:.2f}) W", fontsize=9)
    fig.tight_layout()
    return fig


def plot_configurations(shape="rect", ar=3.0, sid="E3-V3", n=5):
    """Several configurations within one E-V contact state (fig 1.4)."""
    from .contact import analyse
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    d0, d1 = s.delta[0]
    fig, ax = _fig(5, 5.2)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    cmap = plt.get_cmap("viridis")
    for k, (d, th) in enumerate(zip(np.linspace(d0 + 0.1 * (d1 - d0), d0 + 0.9 * (d1 - d0), n),
                                    np.linspace(s.theta[0] * 0.8, s.theta[1] * 0.8, n))):
        q = single_config(t, sid, d, th)
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=cmap(k / (n - 1)),
                           lw=1.0, label=f"δ = {d:.2f} W, θ = {math.degrees(th):+.1f}°"))
    ax.set_aspect("equal")
    ax.set_xlim(-3.2, 1.5)
    ax.set_ylim(-t.length - 0.5, 4.2)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{sid}: configurations keeping the same contact", fontsize=9)
    _legend(ax, loc="lower left")
    return fig


def plot_variables(shape="rect", ar=3.0, sid="E3-V3", delta=1.2, theta_deg=-4.0):
    """δ (along the fixed edge from its start) and θ of a configuration (fig 1.5)."""
    t, q = _task_q(shape, ar, sid, delta, theta_deg)
    (c,) = parse_state(t, sid)
    a1 = t.fixed[c.fixed]
    a2 = t.fixed[(c.fixed + 1) % len(t.fixed)]
    u = (a2 - a1) / np.hypot(*(a2 - a1))
    p = a1 + delta * u
    fig, ax = _fig(5, 5.2)
    _draw_config(t, sid, q, ax)
    ax.annotate("", p, a1, arrowprops=dict(arrowstyle="<->", color="darkorange", lw=1.5))
    ax.text(*(0.5 * (a1 + p) + 0.3 * np.array([u[1], -u[0]])), "δ", color="darkorange", fontsize=12,
            ha="center", va="center")
    top = peg_world(t, q)[[0, 1]].mean(0)
    axis = rot2(q[2]) @ np.array([0.0, -1.0])
    ax.plot([top[0], top[0]], [top[1], top[1] - 2.2], ":", color="k", lw=0.8)
    ax.plot([top[0], top[0] + 2.2 * axis[0]], [top[1], top[1] + 2.2 * axis[1]], "-", color="k", lw=0.8)
    ax.text(top[0] + 0.1, top[1] - 2.4, f"θ = {theta_deg:+.0f}°", fontsize=10)
    ax.plot(*a1, "s", color="darkorange", ms=4)
    ax.set_title(f"{sid}: δ from the start of fixed edge E{c.fixed + 1}, θ the peg's rotation",
                 fontsize=9)
    return fig


def _box_corners(t, s):
    (d0, d1), (th0, th1) = s.delta[0], s.theta
    names, qs = [], []
    for d, dn in ((d0, "δmin"), (d1, "δmax")):
        for th, tn in ((th0, "θmin"), (th1, "θmax")):
            names.append(f"{dn}, {tn}")
            qs.append(single_config(t, s.id, d, th))
    return names, np.array(qs)


def plot_box_extremals(t: Task, sid: str, ax=None, title=None):
    """The four (δ, θ) box corners of a single-point state, penetrating ones dashed red
    (figs 1.6, 6.2, 6.6, 6.9)."""
    from .contact import analyse, is_feasible
    s = analyse(t).state(sid)
    names, qs = _box_corners(t, s)
    ok = is_feasible(t, qs)
    fig, ax = _fig(5, 5.4) if ax is None else (ax.figure, ax)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    cols = ["tab:blue", "tab:orange", "tab:green", "tab:purple"]
    for nm, q, good, col in zip(names, qs, ok, cols):
        ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, edgecolor=col,
                           ls="-" if good else "--", lw=1.1,
                           label=f"{nm}{'' if good else ' (penetrates)'}"))
    pts = peg_world(t, qs).reshape(-1, 2)
    ax.set_aspect("equal")
    ax.set_xlim(min(pts[:, 0].min(), -t.chamfer_half_width) - 0.5, max(pts[:, 0].max(), 1.0) + 0.5)
    ax.set_ylim(pts[:, 1].min() - 0.6, max(pts[:, 1].max(), t.chamfer_half_width) + 0.6)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(title or f"{sid}: extremals at the corners of the (δ, θ) box", fontsize=9)
    _legend(ax, loc="lower left")
    return fig


def plot_ev_extremals(shape="rect", ar=3.0, sid="E3-V3"):
    """E-V extremals for constraints: the four (δ, θ) box corners (fig 1.6)."""
    return plot_box_extremals(make_task(shape, ar), sid)


def plot_constraint_extremals(shape="rect", ar=6.0, sid="V4-E2"):
    """Constraint extremals of a V-E state: the 13 δ-pieces' (δ, θ) boxes over the feasible
    set, and the whole box's corner configurations, which penetrate (fig 2.2)."""
    from .contact import analyse, is_feasible
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.5, 4.6))
    D, TH = np.meshgrid(np.linspace(*s.delta[0], 121), np.linspace(*s.theta, 81))
    q = single_config(t, sid, D, TH)
    ok = is_feasible(t, q.reshape(-1, 3)).reshape(D.shape)
    a1.contourf(D, np.degrees(TH), ok.astype(float), levels=[0.5, 1.5], colors=["#cde6c7"])
    a1.plot([], [], "s", color="#cde6c7", label="feasible (no penetration)")
    for k, pc in enumerate(s.pieces):
        d0, d1, lo, hi = pc[:4]
        a1.add_patch(plt.Rectangle((d0, math.degrees(lo)), d1 - d0, math.degrees(hi - lo),
                                   fill=False, color="tab:blue", lw=0.7,
                                   label="13 δ-pieces: corners are constraints" if k == 0 else None))
    a1.add_patch(plt.Rectangle((s.delta[0][0], math.degrees(s.theta[0])), s.delta[0][1] - s.delta[0][0],
                               math.degrees(s.theta[1] - s.theta[0]), fill=False, color="crimson",
                               ls="--", lw=1.0, label="whole (δ, θ) box"))
    a1.set_xlabel("δ / W (along peg edge)")
    a1.set_ylabel("θ / degrees")
    a1.set_title(f"{sid}, rectangular AR {ar:g}: feasible set", fontsize=9)
    _legend(a1, loc="lower right")
    plot_box_extremals(t, sid, ax=a2, title=f"{sid}: whole-box corners")
    a2.set_xlim(-3.5, 2.5)
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    a1.set_xlim(s.delta[0][0] - 0.2, s.delta[0][1] + 0.2)
    a1.set_ylim(math.degrees(s.theta[0]) - 0.3, math.degrees(s.theta[1]) + 0.3)
    fig.tight_layout()
    return fig


def plot_impossible_extremal(shape="rect", ar=6.0, sid="V4-E2"):
    """A box corner that penetrates the fixed part: it cannot occur (fig 2.3)."""
    from .contact import analyse, is_feasible
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    names, qs = _box_corners(t, s)
    depth = penetration_depth(t, qs)
    k = int(np.argmax(depth))
    fig, ax = _fig(5, 5.2)
    _draw_config(t, sid, qs[k], ax)
    ax.set_title(f"{sid} at ({names[k]}): penetration {depth[k]:.3f} W — not a real "
                 "configuration", fontsize=9)
    assert not is_feasible(t, qs[k:k + 1])[0]
    return fig


@_tolerant
def plot_assembled_extremal(rec: dict, sid="E4-V3"):
    """An extremal at the assembled region: the peg at the hole bottom, misaligned by the
    clearance; the ideal motion is nearly sideways (fig 2.4)."""
    from .contact import analyse
    task = Task.from_json(rec["task"])
    s = analyse(task).state(sid)
    d, lo, hi = s.ends[1]
    q = single_config(task, sid, d, lo if abs(lo) > abs(hi) else hi)
    q = single_config(task, sid, d - 0.03 / np.cos(q[2]), q[2])   # just above the assembled region
    _, t, ti = motion_at(rec, sid, q)
    fig, ax = _fig(5.6, 5.2)
    _draw_config(task, sid, q, ax, zoom=False)
    G = rot2(q[2]) @ polygon_centroid(task.peg) + q[:2]
    g = polygon_centroid(task.peg)
    for tw, col, lab, wd in ((task.t0, "0.6", "v0 (nominal)", 0.02), (t, "tab:purple", "v (resolved; = v0 here)", 0.008),
                             (ti, "tab:green", "v_i (ideal)", 0.008)):
        v = rot2(q[2]) @ (tw[:2] + tw[2] * np.array([-g[1], g[0]]))
        ax.quiver(*G, *v, color=col, angles="xy", scale_units="xy", scale=0.5, width=wd,
                  label=lab + " ×2")
    ax.set_xlim(-2.5, 2.5)
    ax.set_ylim(-task.length - 0.5, 1.5)
    ax.set_title(f"{sid} near the hole bottom (y = {q[1]:.3f} W, θ = {math.degrees(q[2]):+.2f}°):\n"
                 "such extremals are dropped (counted as assembled)", fontsize=9)
    _legend(ax, loc="upper left")
    return fig


def plot_velocity_extremals(shape="rect", ar=6.0, sid="E4-V3"):
    """The velocity extremals of an E-V state: smallest and largest feasible θ at δmin and
    δmax; those in the assembled region are dropped (fig 2.5)."""
    from .contact import analyse
    t = make_task(shape, ar)
    s = analyse(t).state(sid)
    fig, ax = _fig(7.6, 6.0)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    k = 0
    for d, lo, hi in s.ends:
        for th in (lo, hi):
            q = single_config(t, sid, d, th)
            keep = q[1] > t.y_assembled + 1e-9
            k += 1
            ax.add_patch(_Poly(peg_world(t, q), closed=True, fill=False, lw=1.1,
                               edgecolor=("tab:blue", "tab:orange", "tab:green", "tab:purple")[k - 1],
                               ls="-" if keep else ":",
                               label=f"extremal {k}: δ = {d:.2f}, θ = {math.degrees(th):+.2f}°"
                                     + ("" if keep else " (assembled: dropped)")))
    ax.set_aspect("equal")
    ax.set_xlim(-3, 3)
    ax.set_ylim(-t.length - 0.5, t.chamfer_half_width + 5)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title(f"{sid}, rectangular AR {ar:g}: velocity extremals", fontsize=9)
    _legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    return fig


def plot_ideal_motion(shape="rect", ar=3.0, q=(0.9, 4.2, math.radians(4.0))):
    """The ideal motion: the centroid heads straight home at unit speed while the peg turns
    home (fig 2.6)."""
    t = make_task(shape, ar)
    q = np.array(q, float)
    ti = ideal_twist(t, q)
    g = polygon_centroid(t.peg)
    G = rot2(q[2]) @ g + q[:2]
    fig, ax = _fig(5, 5.4)
    ax.add_patch(_Poly(t.fixed, closed=True, facecolor="0.85", edgecolor="0.2"))
    ax.add_patch(_Poly(peg_world(t, np.zeros(3)), closed=True, fill=False, edgecolor="0.4", ls=":",
                       label="assembled"))
    ax.add_patch(_Poly(peg_world(t, q), closed=True, facecolor="tab:blue", alpha=0.3, edgecolor="navy",
                       label=f"q = ({q[0]:.1f}, {q[1]:.1f}, {math.degrees(q[2]):+.0f}°)"))
    ax.annotate("", g, G, arrowprops=dict(arrowstyle="->", color="0.2", ls="--"))
    ax.text(*(0.5 * (G + g) + [0.15, 0]), "p_gg′", fontsize=9)
    v = rot2(q[2]) @ (ti[:2] + ti[2] * np.array([-g[1], g[0]]))
    ax.quiver(*G, *v, color="tab:green", angles="xy", scale_units="xy", scale=1.0, width=0.008,
              label=f"v_i (unit speed), ω_i = {ti[2]:+.4f} rad per unit time")
    ax.plot(*G, "ko", ms=3)
    ax.plot(*g, "k*", ms=6, label="G* (assembled centroid)")
    ax.set_aspect("equal")
    ax.set_xlim(-3, 3.5)
    ax.set_ylim(-t.length - 0.5, 4)
    ax.set_xlabel("x / W")
    ax.set_ylabel("y / W")
    ax.set_title("ideal unconstrained motion t_i", fontsize=9)
    _legend(ax, loc="lower left")
    return fig


def _ic(t):
    """Instant centre (body frame) of a planar twist, or None for a translation."""
    return None if abs(t[2]) < 1e-12 else np.array([-t[1], t[0]]) / t[2]


@_tolerant
def plot_instant_centres(rec: dict):
    """Instant centres of t_i (ideal), t_ic (best constrained, the lower bound's motion) and
    t (the run's), and Vm over the plane of contact-keeping motions (fig 2.7)."""
    from .select import lower_bound
    from .metric import second_moments
    task = Task.from_json(rec["task"])
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and " " not in e["state"]
           and e.get("vm_lower_bound") is not None]
    loaded = []
    for e in vel:
        cs = ConfigSet.from_ids(task, [e["state"]], np.array(e["q"])[None], "velocity")
        if cs.wn[0, 0] @ task.t0 < 0:
            loaded.append(e)
    e = max(loaded or vel, key=lambda e: e["vm"] - e["vm_lower_bound"])
    sid, q = e["state"], np.array(e["q"], float)
    _, t, ti = motion_at(rec, sid, q)
    cs = ConfigSet.from_ids(task, [sid], q[None], "velocity")
    lb, _, tic, _ = lower_bound(task, cs, twists=True)
    tic = tic[0]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.8))
    # (a) body frame drawing with instant centres
    P = task.peg
    a1.add_patch(_Poly(P, closed=True, facecolor="tab:blue", alpha=0.25, edgecolor="navy"))
    r, n, _ = contact_geometry(task, parse_state(task, sid)[0], q)
    a1.plot(*r, "o", color="crimson", ms=4, label="contact point")
    a1.plot([r[0] - 20 * n[0], r[0] + 20 * n[0]], [r[1] - 20 * n[1], r[1] + 20 * n[1]], "-",
            color="crimson", lw=0.8, label="contact normal")
    ics = []
    for tw, m, lab in ((ti, "*", "t_i (ideal)"), (tic, "s", "t_ic (best constrained)"),
                       (t, "o", "t (selected A)")):
        c = _ic(tw)
        if c is not None and np.all(np.abs(c) < 60):
            a1.plot(*c, m, ms=8, label=f"IC of {lab}: ({c[0]:.1f}, {c[1]:.1f})")
            ics.append(c)
        else:
            a1.plot([], [], m, ms=8, label=f"IC of {lab}: far away (near-translation)")
    pts = np.concatenate([P, np.array(ics).reshape(-1, 2)])
    a1.set_aspect("equal")
    a1.set_xlim(pts[:, 0].min() - 1.5, pts[:, 0].max() + 1.5)
    a1.set_ylim(pts[:, 1].min() - 1.5, pts[:, 1].max() + 1.5)
    a1.set_xlabel("body x / W")
    a1.set_ylabel("body y / W")
    a1.set_title(f"(a) {sid} at θ = {math.degrees(q[2]):+.1f}°, rectangular AR {task.aspect_ratio:g}: "
                 "instant centres (body frame)", fontsize=9)
    _legend(a1, loc="lower left")
    # (b) Vm over the plane {w_n·t = 0} of contact-keeping twists
    wn = cs.wn[0, 0]
    B = np.linalg.svd(wn[None])[2][1:].T
    z_ic, z_t = B.T @ tic, B.T @ t
    span = max(np.abs(z_t - z_ic).max() * 2.5, 0.6)
    Z1, Z2 = np.meshgrid(np.linspace(z_ic[0] - span, z_ic[0] + span, 121),
                         np.linspace(z_ic[1] - span, z_ic[1] + span, 121))
    tw = np.einsum("ij,abj->abi", B, np.stack([Z1, Z2], -1))
    vm = velocity_metric(tw, ti, task.peg, moments=second_moments(task.peg))
    cf = a2.contour(Z1, Z2, vm, levels=12, cmap="viridis", linewidths=0.8)
    a2.clabel(cf, fontsize=6, fmt="%.2f")
    a2.plot(*z_ic, "s", color="tab:orange", ms=7, label=f"t_ic: Vm = {lb:.3f}")
    a2.plot(*z_t, "o", color="tab:green", ms=7,
            label=f"t: Vm = {float(velocity_metric(t, ti, task.peg)):.3f}")
    a2.set_xlabel("z1 (twist coordinate in the plane w_n·t = 0)")
    a2.set_ylabel("z2")
    a2.set_title("(b) Vm(t, t_i) over the contact-keeping twists", fontsize=9)
    _legend(a2, loc="upper right")
    fig.tight_layout()
    return fig


def plot_flowchart():
    """The program's three stages (fig 2.1), drawn simply."""
    fig, ax = _fig(6.4, 4.2)
    steps = [("1. contact state identification", "admlib.contact.analyse: exact single- and\n"
              "two-point states within the bounds"),
             ("2. extremal generation", "constraint extremals (13 δ-pieces, arcs) and\n"
              "velocity extremals (δ ends × feasible θ)"),
             ("3. admittance selection", "GA + polish: minimise the worst Vm subject to\n"
              "error reduction; certify on a dense grid; LB")]
    for k, (head, body) in enumerate(steps):
        y = 0.78 - 0.3 * k
        ax.add_patch(FancyBboxPatch((0.08, y - 0.1), 0.84, 0.2, boxstyle="round,pad=0.01",
                                    facecolor=("#dbe9f6", "#e6f2dc", "#fbe5d6")[k], edgecolor="0.3"))
        ax.text(0.5, y + 0.04, head, ha="center", va="center", fontsize=10, weight="bold")
        ax.text(0.5, y - 0.04, body, ha="center", va="center", fontsize=8)
        if k < 2:
            ax.annotate("", (0.5, y - 0.2), (0.5, y - 0.1), arrowprops=dict(arrowstyle="->"))
    ax.text(0.5, 0.99, "geometry, bounds, μ  →", ha="center", va="top", fontsize=8)
    ax.text(0.5, 0.06, "→  run record: A, worst Vm, LB, μ_max, certification", ha="center",
            fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.grid(False)
    return fig


# ----------------------------------------------------------------------------
# Chapter 6: Vm over a state's (δ, θ) box
# ----------------------------------------------------------------------------
@_tolerant
def surface(rec: dict, sid: str, n_delta: int = 41, n_theta: int = 41) -> dict:
    """Vm of a record's admittance over the (δ, θ) box of single-point state ``sid``
    (at μ' = the design μ), with the feasibility of each grid point (thesis ch. 6).

    Returns {delta, theta (rad), vm, feasible, valid, box_vm_worst, rec_vm_worst}."""
    from .contact import analyse, is_feasible
    task = Task.from_json(rec["task"])
    s = analyse(task).state(sid)
    if s.kind != "single":
        raise ValueError(f"surface needs a single-point state, got {sid!r}")
    d = np.linspace(*s.delta[0], n_delta)
    th = np.linspace(*s.theta, n_theta)
    D, TH = np.meshgrid(d, th)
    q = single_config(task, sid, D, TH).reshape(-1, 3)
    ok = is_feasible(task, q)
    A = np.array(rec["result"]["admittance"], float)
    cs = ConfigSet.from_ids(task, [sid] * len(q), q, "velocity")
    mot = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu)
    vm = velocity_metric(mot.t[0], ideal_twist(task, q), task.peg)
    shp = D.shape
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and e["state"] == sid]
    return {"state": sid, "delta": D, "theta": TH, "vm": vm.reshape(shp), "feasible": ok.reshape(shp),
            "valid": mot.valid[0].reshape(shp), "task": task,
            "extremals": [(e["q"], e["vm"]) for e in vel],
            "state_vm_worst": max((e["vm"] for e in vel), default=float("nan")),
            "rec_vm_worst": rec["result"]["vm_worst"], "dominating": rec["result"]["dominating"]}


@_tolerant
def dominating_single_state(rec: dict) -> str:
    """The record's dominating state if single-point, else the single-point state with the
    worst velocity extremal."""
    sid = rec["result"]["dominating"]["state"]
    if " " not in sid:
        return sid
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and " " not in e["state"]]
    return max(vel, key=lambda e: e["vm"])["state"]


@_tolerant
def in_hole_state(rec: dict, shape: str) -> str:
    """The thesis's in-hole state for the shape (figs 6.3, 6.7, 6.11) if the task has it."""
    states = rec.get("states", [])
    if IN_HOLE[shape] in states:
        return IN_HOLE[shape]
    cands = [s for s in states if " " not in s and s.startswith("E") and s != dominating_single_state(rec)]
    return cands[-1]


@_tolerant
def plot_surface(sd: dict):
    """Vm over (δ, θ): a 3-D surface and a map with penetrating configurations marked and the
    velocity extremals and the state's worst value shown (figs 6.1, 6.4, 6.5, 6.8, 6.10, 6.12)."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401
    D, TH, vm, ok = sd["delta"], np.degrees(sd["theta"]), sd["vm"], sd["feasible"]
    vmf = np.where(ok, vm, np.nan)
    fig = plt.figure(figsize=(10.5, 4.6))
    a1 = fig.add_subplot(1, 2, 1, projection="3d")
    a1.plot_surface(D, TH, np.where(ok, vm, -0.05), cmap="viridis", linewidth=0, antialiased=False,
                    vmin=0, vmax=np.nanmax(vmf) if np.isfinite(vmf).any() else 1)
    a1.set_xlabel("δ / W", fontsize=8)
    a1.set_ylabel("θ / deg", fontsize=8)
    a1.set_zlabel("Vm / nominal speed", fontsize=8)
    a1.tick_params(labelsize=7)
    a1.set_title("surface (penetrating points set to −0.05, as the thesis's negatives)", fontsize=8)
    a1.view_init(elev=28, azim=-125)
    a2 = fig.add_subplot(1, 2, 2)
    pc = a2.pcolormesh(D, TH, vmf, cmap="viridis", shading="nearest", vmin=0,
                       vmax=np.nanmax(vmf) if np.isfinite(vmf).any() else 1)
    fig.colorbar(pc, ax=a2, label="Vm / nominal speed")
    bad = ~ok
    a2.plot(D[bad], TH[bad], "x", color="0.45", ms=2.5, mew=0.6, label="penetrating / outside bounds")
    inv = ok & ~sd["valid"]
    if inv.any():
        a2.plot(D[inv], TH[inv], "+", color="crimson", ms=3, label="no valid motion")
    t = sd["task"]
    for k, (q, v) in enumerate(sd["extremals"]):
        r, n, dd = contact_geometry(t, parse_state(t, sd["state"])[0], np.asarray(q))
        a2.plot(float(dd), math.degrees(q[2]), "o", mfc="none", mec="crimson", ms=7,
                label="velocity extremals" if k == 0 else None)
    if np.isfinite(vmf).any():
        i = np.nanargmax(vmf)
        a2.plot(D.flat[i], TH.flat[i], "*", color="w", mec="k", ms=10,
                label=f"grid max Vm = {np.nanmax(vmf):.3f}")
    a2.set_xlabel("δ / W")
    a2.set_ylabel("θ / degrees")
    _legend(a2, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.suptitle(f"{_peg_name(t.shape)} AR {t.aspect_ratio:g}, μ {t.mu:g}: {sd['state']}; worst "
                 f"extremal of this state {sd['state_vm_worst']:.3f}, run's worst Vm "
                 f"{sd['rec_vm_worst']:.3f} ({sd['dominating']['state']})", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.25, top=0.88, wspace=0.15)
    return fig


@_tolerant
def plot_state(rec: dict, sid: str):
    """A configuration in the middle of a state's feasible set (figs 6.3, 6.7, 6.11)."""
    from .contact import analyse
    task = Task.from_json(rec["task"])
    s = analyse(task).state(sid)
    k = len(s.pieces) // 2
    d0, d1, lo, hi = s.pieces[k][:4]
    q = single_config(task, sid, 0.5 * (d0 + d1), 0.5 * (lo + hi))
    fig, ax = _fig(5, 5.4)
    _draw_config(task, sid, q, ax)
    ax.set_title(f"{_peg_name(task.shape)} AR {task.aspect_ratio:g}: contact state {sid}\n"
                 f"q = ({q[0]:.3f}, {q[1]:.3f}, {math.degrees(q[2]):+.2f}°)", fontsize=9)
    return fig


@_tolerant
def plot_corners(rec: dict, sid: str):
    """The configurations at the corners of a state's (δ, θ) box (figs 6.2, 6.6, 6.9)."""
    task = Task.from_json(rec["task"])
    return plot_box_extremals(task, sid, title=f"{_peg_name(task.shape)} AR {task.aspect_ratio:g}: "
                                               f"corners of the {sid} box")


@_tolerant
def surface_summary(sds) -> str:
    """A markdown table: per surface, grid max Vm over feasible points vs the state's worst
    extremal and the run's worst Vm (the thesis's ch. 6 claim)."""
    lines = ["| shape | state | grid max Vm (feasible) | worst extremal of state | run's worst Vm | "
             "feasible points | max ≤ run's worst? |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for sd in (x for x in sds if x is not None):
        vmf = np.where(sd["feasible"], sd["vm"], np.nan)
        mx = float(np.nanmax(vmf)) if np.isfinite(vmf).any() else float("nan")
        lines.append(f"| {sd['task'].shape} | {sd['state']} | {mx:.3f} | {sd['state_vm_worst']:.3f} | "
                     f"{sd['rec_vm_worst']:.3f} | {int(sd['feasible'].sum())}/{sd['feasible'].size} | "
                     f"{'yes' if mx <= sd['rec_vm_worst'] + 1e-9 else 'no'} |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------
# Comparison with docs/theory.md §12
# ----------------------------------------------------------------------------
THESIS = {
    "rect": {"plateau": {0.3: "0.55", 0.5: "0.60 (0.65 in fig A.5)", 0.7: "0.75"},
             "dominating": "E3-V3, E7-V4 (chamfer bottom)", "discontinuity": "AR 1.2 (two-point states appear)",
             "a33": "small positive", "a13": "small negative", "a12_a23": "→ 0",
             "ycc": "moves down with AR, not at the peg bottom (not an RCC)"},
    "tri": {"plateau": {0.3: "≈ 0.27", 0.5: "≈ 0.27", 0.7: "≈ 0.27"},
            "dominating": "E3-V3, E6-V3", "discontinuity": "none reported",
            "a33": "≈ 0.4", "a13": "→ −0.5 (positive at small AR)", "a12_a23": "→ 0",
            "ycc": "moves down with AR"},
    "stake": {"plateau": {0.3: "noisy", 0.5: "noisy", 0.7: "noisy"},
              "dominating": "E3-V3, E8-V3", "discontinuity": "AR 3 (the shank appears)",
              "a33": "→ ≈ 0.1", "a13": "→ ≈ −0.1", "a12_a23": "→ 0",
              "ycc": "no downward trend"},
}


def _long(T, frac_min=10.0):
    """Rows of the long pegs: AR ≥ 10, or the upper third of the available ARs."""
    ar = T["ar"]
    sel = ar >= frac_min
    if sel.sum() < 2:
        sel = ar >= np.quantile(ar, 2 / 3) if len(ar) else sel
    return sel


def _fmt_range(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return "—"
    return f"{np.median(x):.3f} (range {x.min():.3f}–{x.max():.3f})"


def _jump(T):
    """Where the worst Vm peaks, and its largest jump between consecutive ARs above AR 1."""
    if len(T["ar"]) < 2:
        return "—"
    k0 = int(np.argmax(T["vm"]))
    sel = np.nonzero(T["ar"][:-1] >= 1.0)[0]
    out = f"peak Vm {T['vm'][k0]:.3f} at AR {T['ar'][k0]:g}"
    if len(sel):
        d = np.abs(np.diff(T["vm"]))
        k = sel[int(np.argmax(d[sel]))]
        out += f"; largest step above AR 1: ΔVm = {d[k]:.3f} between AR {T['ar'][k]:g} and {T['ar'][k + 1]:g}"
    return out


def _binds(runs: Runs, mu: float):
    """The first AR where the two-point constraints raise the worst Vm (default run above
    the no-two-point run by more than 1e-3)."""
    A, B = runs.table(mu), runs.table(mu, two_point=False)
    common = np.intersect1d(A["ar"], B["ar"])
    if not len(common):
        return "—"
    va = A["vm"][np.isin(A["ar"], common)]
    vb = B["vm"][np.isin(B["ar"], common)]
    up = np.nonzero(va > vb + 1e-3)[0]
    return (f"from AR {common[up[0]]:g} ({len(up)}/{len(common)} AR)" if len(up)
            else f"never ({len(common)} AR)")


def comparison(runs: Runs) -> dict:
    """Numbers of this data set for the docs/theory.md §12 comparison: plateaus, dominating states,
    discontinuities, components, optimality gap, certification, velocity vs friction."""
    s = runs.shape
    out = {}
    for mu in MUS:
        T = runs.table(mu)
        L = _long(T)
        out[f"plateau {mu}"] = _fmt_range(T["vm"][L])
        out[f"lb plateau {mu}"] = _fmt_range(T["lb"][L])
    T = runs.table(0.3)
    L = _long(T)
    doms = Counter()
    for mu in MUS:
        Tm = runs.table(mu)
        doms.update(Tm["dominating"][Tm["ar"] >= min(2.0, Tm["ar"].max() if len(Tm["ar"]) else 2.0)])
    tot = sum(doms.values()) or 1
    out["dominating"] = ", ".join(f"{k} ({100 * v / tot:.0f}%)" for k, v in doms.most_common(3))
    tp = T["ar"][T["two_point_states"]]
    out["two-point from"] = f"AR {tp.min():g}" if len(tp) else "none in range"
    out["jump"] = _jump(T)
    out["binds"] = _binds(runs, NO2P_MU[s][-1])
    for k in ("a33", "a13", "a12", "a23", "ycc"):
        out[k] = _fmt_range(T[k][L])
    allrows = [runs.table(mu) for mu in MUS]
    gaps = np.concatenate([x["gap"] for x in allrows])
    st = np.concatenate([x["status"] for x in allrows])
    viol = np.concatenate([x["violations"] for x in allrows])
    n = len(gaps)
    out["n"] = n
    out["gap<1e-6"] = f"{int(np.sum(gaps < 1e-6))}/{n}" if n else "—"
    out["gap median"] = f"{np.median(gaps):.2e}" if n else "—"
    out["optimal"] = f"{int(np.sum(st == 'optimal'))}/{n}"
    out["cert violations"] = f"{int(np.sum(viol > 0))}/{n} runs"
    F = runs.table(0.3, "friction")
    common = np.intersect1d(T["ar"], F["ar"])
    if len(common):
        v = T["vm"][np.isin(T["ar"], common)]
        f = F["vm"][np.isin(F["ar"], common)]
        out["vel<fric"] = f"{int(np.sum(v <= f + 1e-9))}/{len(common)} AR"
        out["fric mu_max"] = _fmt_range(F["mu_max"])
    else:
        out["vel<fric"] = out["fric mu_max"] = "—"
    out["ycc trend"] = ("down" if len(T["ar"]) > 2 and np.polyfit(T["ar"], T["ycc"], 1)[0] < 0
                        else "not down")
    out["at peg bottom"] = f"{int(np.sum(np.abs(T['ycc'] + T['ar']) < 0.1 * T['ar']))}/{len(T['ar'])} AR"
    return out


@_tolerant
def comparison_markdown(runs: Runs) -> str:
    """The side-by-side table: the thesis's findings (docs/theory.md §12, quoted) and this
    data set's."""
    s = runs.shape
    th = THESIS[s]
    c = comparison(runs)
    long = "AR ≥ 10" if not runs.smoke else "the longest smoke pegs"
    rows = [(f"worst Vm plateau, μ {mu} ({long})", th["plateau"][mu], c[f"plateau {mu}"]) for mu in MUS]
    rows += [("lower bound LB, long pegs", "— (not computed)", c["lb plateau 0.3"]),
             ("dominating states (AR ≥ 2, all μ)", th["dominating"], c["dominating"]),
             ("discontinuity", th["discontinuity"],
              f"two-point states from {c['two-point from']}; μ 0.3: {c['jump']}; two-point constraints "
              f"raise Vm at μ {NO2P_MU[s][-1]} {c['binds']}"),
             ("a33, long pegs (μ 0.3)", th["a33"], c["a33"]),
             ("a13, long pegs (μ 0.3)", th["a13"], c["a13"]),
             ("a12, a23, long pegs (μ 0.3)", th["a12_a23"], f"a12 {c['a12']}; a23 {c['a23']}"),
             ("ycc (μ 0.3)", th["ycc"], f"{c['ycc']} for long pegs; linear trend {c['ycc trend']}; "
                                        f"within 10% of the tip at {c['at peg bottom']}"),
             ("velocity A beats friction A at μ 0.3", "at every AR", c["vel<fric"]),
             ("friction optimisation μ_max", "up to ≈ 0.8 (Wiemer)", c["fric mu_max"]),
             ("optimality gap Vm − LB < 1e-6", "— (no bound)", f"{c['gap<1e-6']} runs (median {c['gap median']})"),
             ("status optimal (force-guided, certified)", "—", f"{c['optimal']} runs; "
                                                               f"certification violations in {c['cert violations']}")]
    lines = ["| quantity | thesis (docs/theory.md §12) | this data set |", "| --- | --- | --- |"]
    lines += [f"| {a} | {b} | {d} |" for a, b, d in rows]
    return "\n".join(lines)


THESIS_STATES = {
    ("rect", 6.0): "V4-E2, V7-E4, E3-V3, E4-V3, E6-V4, E7-V4, V4-E2 E6-V4, V7-E4 E4-V3",
    ("tri", 3.0): "V4-E2, V6-E3, E3-V3, E4-V3, E5-V3, E6-V3, V4-E2 E5-V3, V6-E3 E4-V3 "
                  "(printed as E6-V4, a typo)",
    ("stake", 6.0): "includes V4-E1, V4-E2, V8-E3, V8-E4, E3-V3, E4-V2, E5-V3, E6-V3, E7-V4, "
                    "E8-V3, V4-E1 E6-V3, V8-E4 E5-V3",
}


def states_markdown() -> str:
    """The thesis's contact-state lists (docs/theory.md §4) against our exact enumeration, and the
    AR where two-point states first appear for the rectangular peg."""
    from .contact import analyse
    lines = ["| task | thesis's states | our enumeration |", "| --- | --- | --- |"]
    for (shape, ar), th in THESIS_STATES.items():
        ids = analyse(make_task(shape, ar)).ids
        lines.append(f"| {shape}, AR {ar:g} | {th} | {', '.join(ids)} ({len(ids)} states) |")
    first = None
    for ar in np.arange(1.0, 1.31, 0.05):
        if any(" " in i for i in analyse(make_task("rect", float(ar))).ids):
            first = float(ar)
            break
    lines.append(f"| rect, two-point states from | AR 1.2 (where L·sin 5° + cos 5° reaches the "
                 f"hole width 1.1) | AR {first:.2f} (first of 1.00, 1.05, …: a two-point state needs a "
                 "feasible configuration with both δ strictly inside their edges) |")
    return "\n".join(lines)


@_tolerant
def gap_markdown(data_dir=None, **opts) -> str:
    """Per shape and μ: runs, optimality gap Vm − LB, status, certification (chapter 2)."""
    lines = ["| shape | objective, μ | runs | gap < 1e-6 | median gap | largest gap | optimal | "
             "certification violations |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in SHAPES:
        runs = load_runs(s, data_dir, **opts)
        for obj, mu in [("velocity", m) for m in MUS] + [("friction", 0.3)]:
            T = runs.table(mu, obj)
            n = len(T["ar"])
            if not n:
                continue
            g = T["gap"]
            lines.append(f"| {s} | {obj}, {mu:g} | {n} | {int(np.sum(g < 1e-6))} | {np.median(g):.1e} | "
                         f"{g.max():.3f} (AR {T['ar'][np.argmax(g)]:g}) | "
                         f"{int(np.sum(T['status'] == 'optimal'))} | {int(np.sum(T['violations'] > 0))} |")
    return "\n".join(lines)


@_tolerant
def appendix_markdown(runs_by_shape: dict) -> str:
    """Long-peg medians of a22, worst Vm, LB and ycc per shape and μ (appendices A–C)."""
    lines = ["| shape | μ | a22 | worst Vm | LB | ycc / W | thesis's caption (Vm) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    cap = {"rect": {0.3: "→ 0.55", 0.5: "→ 0.65", 0.7: "→ 0.75"},
           "tri": {0.3: "→ 0.55*", 0.5: "→ 0.65*", 0.7: "→ 0.75*"},
           "stake": {0.3: "—", 0.5: "—", 0.7: "—"}}
    for s, runs in runs_by_shape.items():
        for mu in MUS:
            T = runs.table(mu)
            if not len(T["ar"]):
                continue
            L = _long(T)
            med = lambda k: f"{np.median(T[k][L]):.3f}"
            lines.append(f"| {s} | {mu:g} | {med('a22')} | {med('vm')} | {med('lb')} | {med('ycc')} | "
                         f"{cap[s][mu]} |")
    lines.append("")
    lines.append("\\* the triangular appendix captions repeat the rectangular numbers; the thesis's "
                 "chapter 4 gives ≈ 0.27.")
    return "\n".join(lines)


# ----------------------------------------------------------------------------
# The papermill driver
# ----------------------------------------------------------------------------
def notebooks(only=None) -> list[Path]:
    nbs = sorted(NOTEBOOKS_DIR.glob("[0-9][0-9]-*.ipynb"))
    if only:
        keys = [o.strip() for o in (only.split(",") if isinstance(only, str) else only)]
        nbs = [p for p in nbs if any(p.stem == k or p.stem.startswith(k) for k in keys)]
        if not nbs:
            raise ValueError(f"no notebook matches {only!r} in {NOTEBOOKS_DIR}")
    return nbs


def notebook_parameters(nb: Path) -> set:
    """Names in the notebook's ``parameters`` cell."""
    import nbformat
    d = nbformat.read(nb, as_version=4)
    for c in d.cells:
        if c.cell_type == "code" and "parameters" in c.get("metadata", {}).get("tags", []):
            names = set()
            for line in c.source.splitlines():
                if "=" in line and not line.lstrip().startswith("#"):
                    names.add(line.split("=")[0].strip())
            return names
    return set()


def run_notebooks(names=None, *, data_dir=None, figures_dir=FIGURES_DIR, out_dir=None,
                  smoke=False, recompute=False, allow_missing=False, jobs=2, log=print,
                  parameters=None) -> dict:
    """Execute the chapter notebooks with papermill; return {notebook: seconds}.

    Every notebook gets ``data_dir``, ``figures_dir``, ``smoke``, ``recompute`` and
    ``allow_missing`` (and ``parameters``, extra ones); a parameter its parameters cell
    does not declare is a ValueError, before any kernel starts.  Notebooks run ``jobs``
    at a time (each in its own kernel)."""
    import papermill as pm
    from concurrent.futures import ThreadPoolExecutor
    out_dir = Path(out_dir or (BUILD_DIR / "notebooks"))
    out_dir.mkdir(parents=True, exist_ok=True)
    nbs = notebooks(names)
    if smoke and data_dir is None:
        data_dir = SMOKE_CACHE
    want = {"data_dir": str(data_dir) if data_dir else "", "figures_dir": str(figures_dir),
            "smoke": bool(smoke), "recompute": bool(recompute), "allow_missing": bool(allow_missing),
            **(parameters or {})}
    for nb in nbs:
        undeclared = sorted(set(want) - notebook_parameters(nb))
        if undeclared:
            raise ValueError(f"{nb.name} does not declare the parameters {', '.join(undeclared)} "
                             "in its parameters cell")

    if smoke or recompute:                # compute the missing runs once, up front, in parallel
        for s in SHAPES:
            load_runs(s, data_dir, smoke=smoke, recompute=recompute, allow_missing=allow_missing)
    elif not allow_missing:               # fail fast, before any kernel starts
        from .sweep import DATA_DIR, record_path
        for s in SHAPES:
            gone = [x for x in shape_specs(s) if not record_path(x, data_dir or DATA_DIR).exists()]
            if gone:
                raise FileNotFoundError(
                    f"{len(gone)} of {len(shape_specs(s))} {s} runs are missing from "
                    f"{data_dir or DATA_DIR}/runs, e.g. {'; '.join(x.label() for x in gone[:5])}. "
                    "Run `make runs` (or `make figures RECOMPUTE=1`), or pass --smoke or --allow-missing.")

    def one(nb):
        t = time.perf_counter()
        pm.execute_notebook(str(nb), str(out_dir / nb.name), kernel_name="python3",
                            parameters=want,
                            cwd=str(REPO), progress_bar=False, log_output=False)
        dt = time.perf_counter() - t
        log(f"{nb.stem}: {dt:.1f} s")
        return nb.stem, dt

    # longest first, so the two kernels finish together
    order = sorted(nbs, key=lambda p: ("03" not in p.stem and "04" not in p.stem and "05" not in p.stem
                                       and "07" not in p.stem, p.stem))
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as ex:
        res = dict(ex.map(one, order))
    return {k: res[k] for k in sorted(res)}


def cmd_figures(a) -> int:
    if a.manifest:
        p = Path(a.figures_dir) / "MANIFEST.md"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(manifest_markdown())
        print(f"wrote {p}", file=sys.stderr)
        return 0
    t = time.perf_counter()
    try:
        res = run_notebooks(a.only, data_dir=a.data_dir, figures_dir=a.figures_dir, smoke=a.smoke,
                            recompute=a.recompute, allow_missing=a.allow_missing, jobs=a.jobs,
                            log=lambda m: print(m, file=sys.stderr))
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(res)} notebooks in {time.perf_counter() - t:.1f} s → {a.figures_dir}", file=sys.stderr)
    return 0


def add_commands(sub):
    f = sub.add_parser("figures", help="regenerate the thesis figures from the cached runs")
    f.add_argument("--recompute", action="store_true", help="run missing runs (the full sweep)")
    f.add_argument("--smoke", action="store_true",
                   help="a few AR values and GA generations, computed into build/smoke-cache")
    f.add_argument("--only", default=None, help="notebooks to run, e.g. 03,06-intermediate")
    f.add_argument("--data-dir", default=None, help="run cache (default data/, or the smoke cache)")
    f.add_argument("--figures-dir", default=str(FIGURES_DIR))
    f.add_argument("--allow-missing", action="store_true",
                   help="plot the runs that exist instead of failing on missing ones")
    f.add_argument("--jobs", type=int, default=2, help="notebooks executed at once")
    f.add_argument("--manifest", action="store_true", help="write figures/MANIFEST.md and exit")
    f.set_defaults(fn=cmd_figures)
