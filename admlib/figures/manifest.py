"""The manifest: every figure, its stable identifier (file stem), its notebook and the
data it reads; and saving and showing a figure under its manifest name.

>>> figure("3.4").stem, figure("admittance-mu03", "tri").number
('fig-3-4-admittance-mu03-rect', '4.4')
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from ..paths import FIGURES_DIR
from .base import (APPENDIX, CHAPTER, DPI, MUS, NO2P_MU, NOTEBOOK, PDF_META, PNG_META, SHAPES,
                   mu_slug, plt)

__all__ = ["Row", "manifest_rows", "manifest_markdown", "figure", "figure_html", "png_size", "Show",
           "save"]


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
    out += [(f"admittance-mu{mu_slug(mu)}", vel, f"admittance components vs AR, μ {mu}")
            for mu in MUS]
    out += [("a22-vm", vel, "a22 against Vm, μ 0.3"),
            ("a12-a23", vel, "a12 and a23 vs AR, μ 0.3"),
            ("ycc", vel, "compliance centre ycc vs AR"),
            ("dominating", vel, "dominating contact states"),
            ("vm", vel, "worst Vm vs AR, with the lower bound LB"),
            ("velocities", vel, "velocities at the dominating configuration")]
    if shape == "rect":
        out += [("velocity-detail", vel, "vertex velocity discrepancy, short vs long peg")]
    out += [(f"no2p-mu{mu_slug(mu)}", f"{vel}, {no2}",
             f"with and without two-point constraints, μ {mu}") for mu in NO2P_MU[shape]]
    out += [("friction-admittance", fr, "admittance of the friction (Wiemer) optimisation"),
            ("cross-mu03", f"{vel}, {fr}", "cross-evaluation at μ_e 0.3 (records.recompute)")]
    return [Row(f"{c}.{k + 1}", f"fig-{c}-{k + 1}-{slug}-{s}", nb, data, cap)
            for k, (slug, data, cap) in enumerate(out)]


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
    rows += [Row(f"1.{n}", f"fig-1-{n}-{slug}", "01-introduction",
                 ch1_data.get(n, "— (geometry)"), c) for n, slug, c in ch1]
    ch2 = [("1", "flowchart", "program flowchart (drawn simply)"),
           ("2", "constraint-extremals", "constraint extremals of a V-E state, 13 pieces"),
           ("3", "impossible-extremal", "a penetrating box corner"),
           ("4", "assembled-extremal", "an extremal at the assembled region"),
           ("5", "velocity-extremals", "velocity extremals of an E-V state"),
           ("6", "ideal-motion", "the ideal unconstrained motion"),
           ("7", "instant-centres", "instant centres of t_i, t_ic and t")]
    ch2_data = {"4": "data/runs/rect/velocity (AR 6, μ 0.3)",
                "7": "data/runs/rect/velocity (AR 6, μ 0.3)"}
    rows += [Row(f"2.{n}", f"fig-2-{n}-{slug}", "02-method", ch2_data.get(n, "— (geometry)"), c)
             for n, slug, c in ch2]
    for s in SHAPES:
        rows += _shape_rows(s)
    n = 1
    stems = {"surface": "surface-dominating", "corners": "corners-dominating",
             "state": "state-inhole", "surface-inhole": "surface-inhole"}
    caps = {"surface": "Vm over (δ, θ), dominating state",
            "corners": "configurations at the corners of the dominating state's box",
            "state": "the in-hole contact state",
            "surface-inhole": "Vm over (δ, θ), in-hole state"}
    for s in SHAPES:
        order = ["corners", "surface"] if s == "stake" else ["surface", "corners"]
        for kind in order + ["state", "surface-inhole"]:
            data = f"data/runs/{s}/velocity (AR 6, μ 0.3)" if "surface" in kind else "— (geometry)"
            rows.append(Row(f"6.{n}", f"fig-6-{n}-{stems[kind]}-{s}", "06-intermediate", data,
                            caps[kind]))
            n += 1
    for s in SHAPES:
        L = APPENDIX[s]
        k = 1
        for what, cap in (("a22", "a22 vs AR"), ("vm", "Vm vs AR"), ("ycc", "ycc vs AR"),
                          ("ycc-peg", "ycc drawn on the pegs")):
            for mu in MUS:
                rows.append(Row(f"{L}.{k}", f"fig-{L}-{k}-{what}-mu{mu_slug(mu)}-{s}",
                                "07-appendices", f"data/runs/{s}/velocity", f"{cap}, μ {mu}"))
                k += 1
    for k, s in enumerate(SHAPES):
        rows.append(Row(f"D.{k + 2}", f"fig-D-{k + 2}-friction-{s}", "07-appendices",
                        f"data/runs/{s}/friction", "friction optimisation: admittance and μ_max"))
    rows += _insertion_rows()
    rows += _design_rows()
    return rows


def _insertion_rows() -> list[Row]:
    """Chapter 8 (notebooks/08-insertion): figures of the Monte Carlo rollouts."""
    nb, ro = "08-insertion", "data/rollouts"
    out = [("success-mu03", "assembled share vs AR with 95 % Wilson intervals, each shape, "
                            "admittance, nominal frame and engine, μ 0.3"),
           ("success-mu07", "assembled share vs AR with 95 % Wilson intervals, each shape, "
                            "admittance, nominal frame and engine, μ 0.7"),
           ("times-tool", "time from the first contact, every admittance, tool frame"),
           ("times-world", "time from the first contact, every admittance, world frame"),
           ("force", "peak contact force per admittance and nominal frame"),
           ("paths-rect", "path strips, rect AR 6 μ 0.3, tool frame (states coloured)"),
           ("paths-tri", "path strips, tri AR 6 μ 0.3, tool frame (states coloured)"),
           ("paths-stake", "path strips, stake AR 6 μ 0.3, tool frame (states coloured)"),
           ("animation-rect", "an insertion of the rect peg, animated (the PNG is its last frame)"),
           ("animation-tri", "an insertion of the tri peg, animated (the PNG is its last frame)"),
           ("animation-stake", "an insertion of the stake peg, animated (the PNG is its last "
                               "frame)"),
           ("failures", "failed paths of certified admittances: start, path, why"),
           ("excursions", "how often and how far paths leave the certified bounds"),
           ("excursion-path", "a path that leaves the bounds: θ(t) and x_T(t)"),
           ("paired", "the velocity-selected A against each other admittance, start by start"),
           ("engines", "quasi-static simulator against MuJoCo, start by start"),
           ("outcomes", "outcomes and jam causes per admittance, frame and engine")]
    return _numbered(8, nb, out, lambda slug: f"{ro}, data/runs" if slug == "failures" else ro)


def _design_rows() -> list[Row]:
    """Chapter 9 (notebooks/09-insertion-design): the insertion-designed A beside the others."""
    nb, data = "09-insertion-design", "data/runs/*/insertion, data/rollouts"
    out = [("success-mu03", "assembled share vs AR, the insertion-designed A beside the five "
                            "others, each frame and engine, μ 0.3"),
           ("success-mu07", "assembled share vs AR, the insertion-designed A beside the five "
                            "others, each frame and engine, μ 0.7"),
           ("times-tool", "time from the first contact, every admittance, tool frame"),
           ("times-world", "time from the first contact, every admittance, world frame"),
           ("force", "peak contact force per admittance and nominal frame"),
           ("medians", "median time from the first contact per task, every admittance "
                       "(hollow: success below 99 %)"),
           ("front", "the design under a force bound: peak force, median time and worst Vm")]
    return _numbered(9, nb, out, lambda slug: data)


def _numbered(chapter: int, nb: str, out, data) -> list[Row]:
    """A chapter's rows in order: (slug, caption) pairs numbered from 1, ``data(slug)``
    the data each reads."""
    return [Row(f"{chapter}.{k + 1}", f"fig-{chapter}-{k + 1}-{slug}", nb, data(slug), cap)
            for k, (slug, cap) in enumerate(out)]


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
    and its anchor in the book (``build/book/<notebook>.html#<stem>``)."""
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


def png_size(png) -> tuple[int, int]:
    """Width and height in pixels of a PNG file (from its IHDR chunk)."""
    head = Path(png).read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{png} is not a PNG file")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def figure_html(row: Row, png, animation=None) -> str:
    """A figure as HTML: the PNG (or, for an animation, its GIF) inline as a data URI, with
    the caption as its alt text and below it, anchored at the stem.  It is shown at the
    figure's own size (96 CSS px per inch of the matplotlib figure, so text is the same size
    in every figure) and never wider than the page (``max-width: 100%``)."""
    import base64
    from html import escape
    w_px, _ = png_size(png)
    width = round(w_px * 96 / DPI)
    src, mime = (Path(animation), "image/gif") if animation else (Path(png), "image/png")
    data = base64.b64encode(src.read_bytes()).decode()
    alt = escape(f"Fig {row.number}: {row.caption}", quote=True)
    return (f'<figure id="{row.stem}" class="admlib-figure">'
            f'<img src="data:{mime};base64,{data}" alt="{alt}" '
            f'style="width: {width}px; max-width: 100%; height: auto">'
            f'<figcaption><b>Fig {row.number}</b> · {escape(row.caption)} · '
            f'<code>{row.stem}</code></figcaption></figure>')


class Show:
    """The notebooks' one display helper: ``show = Show(figures_dir[, shape])``, then
    ``show(fig, "2.1")`` (or ``show(fig, "vm")`` in a shape chapter) saves the figure under
    its manifest name (:func:`save`) and displays it with its number, caption and
    identifier, anchored at the stem (:func:`figure_html`); ``animation=`` a GIF written
    to :attr:`staging` (``insertion_plots.save_gif``) displays the animation instead of the
    PNG.  It returns nothing, so a cell that ends with it prints no repr.  The files reach
    ``figures_dir`` only at :meth:`commit`, the notebook's last cell."""

    def __init__(self, figures_dir=FIGURES_DIR, shape: str | None = None):
        import tempfile
        import weakref
        self.figures_dir, self.shape = Path(figures_dir or FIGURES_DIR), shape
        self.staging = Path(tempfile.mkdtemp(prefix="admlib-figures-"))
        # a notebook that stops before commit() leaves no staging folder behind
        weakref.finalize(self, shutil.rmtree, self.staging, ignore_errors=True)

    def row(self, key: str) -> Row:
        return figure(key, self.shape)

    def __call__(self, fig, key: str, animation=None) -> None:
        from IPython.display import HTML, display
        row = self.row(key)
        png = save(fig, row.stem, self.staging)[0]
        display(HTML(figure_html(row, png, animation)))

    def commit(self) -> list[Path]:
        """Move the staged files into ``figures_dir`` (the notebook's last cell), and
        return their new paths.  Until then every file is written to a temporary folder
        (:attr:`staging`), so a notebook that fails half-way leaves ``figures_dir`` as it
        was: no partial set of figures."""
        self.figures_dir.mkdir(parents=True, exist_ok=True)
        out = []
        for p in sorted(self.staging.iterdir()):
            out.append(Path(shutil.move(p, self.figures_dir / p.name)))
        self.staging.rmdir()
        return out


_STEMS: set[str] = set()


def _known_stems() -> set[str]:
    if not _STEMS:
        _STEMS.update(r.stem for r in manifest_rows())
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
