"""The chapter notebooks as a static book (``make book``, ``python -m admlib book``).

The chapters are executed with papermill from the cached runs, exactly as ``make
figures`` does (:func:`admlib.figures.run_notebooks`, the same parameters), but their
figures go to ``build/book/figures/`` so ``figures/`` is left alone.  Each executed
notebook is rendered by nbconvert's HTML exporter (code hidden, the papermill
parameters dropped) with the figures embedded as base64 PNG, and given a navigation bar
(previous chapter · contents · next chapter, relative links that work offline).
``index.html`` lists the chapters and, under each, its figures with their stable
identifiers (the manifest stems, :func:`admlib.figures.figure`), linked to their
anchors.  ``--smoke`` builds from the smoke cache (a few aspect ratios) for tests.
"""
from __future__ import annotations

import html
import shutil
import sys
import time
from pathlib import Path

from . import figures as F
from .paths import BOOK_DIR

__all__ = ["BOOK_DIR", "build_book", "chapter_title", "add_commands"]

_DROP_TAGS = {"parameters", "injected-parameters"}
_STYLE = """<style>
nav.admlib-nav { font: 14px sans-serif; padding: 8px 16px; background: #f3f3f3;
                 border-bottom: 1px solid #ccc; display: flex; gap: 24px; }
nav.admlib-nav.bottom { border-top: 1px solid #ccc; border-bottom: none; }
p.admlib-figure { font: 13px sans-serif; color: #333; margin: 0 0 1.5em 0; }
</style>"""


def chapter_title(nb) -> str:
    """The first Markdown heading of a notebook (its file stem if it has none)."""
    for c in nb.cells:
        if c.cell_type == "markdown":
            for line in c.source.splitlines():
                if line.startswith("#"):
                    return line.lstrip("#").strip()
    return nb.metadata.get("name", "")


def _errors(nb) -> list[str]:
    return [f"{o.get('ename')}: {o.get('evalue')}" for c in nb.cells if c.cell_type == "code"
            for o in c.get("outputs", []) if o.get("output_type") == "error"]


def _nav(chapters, k: int, where: str) -> str:
    link = lambda i, label: (f'<a href="{chapters[i][0]}.html">{label}</a>'  # noqa: E731
                             if 0 <= i < len(chapters) else "")
    prev = link(k - 1, f"← {html.escape(chapters[k - 1][1])}") if k > 0 else ""
    nxt = link(k + 1, f"{html.escape(chapters[k + 1][1])} →") if k + 1 < len(chapters) else ""
    return (f'<nav class="admlib-nav {where}"><span class="prev">{prev}</span>'
            f'<a class="contents" href="index.html">Contents</a>'
            f'<span class="next">{nxt}</span></nav>')


def _render(nb, title: str) -> str:
    from nbconvert import HTMLExporter
    nb.cells = [c for c in nb.cells if not _DROP_TAGS & set(c.get("metadata", {}).get("tags", []))]
    ex = HTMLExporter(template_name="lab")
    ex.exclude_input = True
    ex.exclude_input_prompt = True
    ex.exclude_output_prompt = True
    body, _ = ex.from_notebook_node(nb, resources={"metadata": {"name": title}})
    return body


def _index(chapters, rows_by_nb) -> str:
    items = []
    for stem, title in chapters:
        figs = "".join(
            f'<li><a href="{stem}.html#{r.stem}">Fig {r.number}</a> · {html.escape(r.caption)} · '
            f'<code>{r.stem}</code></li>' for r in rows_by_nb.get(stem, []))
        items.append(f'<li><a href="{stem}.html">{html.escape(title)}</a>'
                     f'<ul class="figures">{figs}</ul></li>')
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>admlib · the chapters"
            f"</title>{_STYLE}</head><body style=\"font-family: sans-serif; max-width: 60em; "
            "margin: 2em auto\">\n<h1>Admittance selection for force-guided assembly: the "
            "chapters</h1>\n<p>The thesis's chapters reproduced by admlib, executed from the "
            "cached runs. A figure is cited by its identifier (the file stem in "
            "<code>figures/</code>, listed in <code>figures/MANIFEST.md</code>).</p>\n"
            f"<ol class=\"chapters\">{''.join(items)}</ol>\n</body></html>\n")


def build_book(out_dir=BOOK_DIR, *, smoke: bool = False, data_dir=None, jobs: int = 2,
               only=None, log=print) -> Path:
    """Execute the chapters and write the site; return the path of ``index.html``.
    A chapter with an error output is a RuntimeError naming it."""
    import nbformat
    out_dir = Path(out_dir)
    executed, figs = out_dir / "notebooks", out_dir / "figures"
    for d in (executed, figs):
        if d.exists():
            shutil.rmtree(d)
    F.run_notebooks(only, data_dir=data_dir, figures_dir=figs, out_dir=executed, smoke=smoke,
                    jobs=jobs, log=log)
    chapters, nbs = [], {}
    for p in sorted(executed.glob("[0-9][0-9]-*.ipynb")):
        nb = nbformat.read(p, as_version=4)
        bad = _errors(nb)
        if bad:
            raise RuntimeError(f"{p.stem} has error output: {bad[0]}")
        nbs[p.stem] = nb
        chapters.append((p.stem, chapter_title(nb) or p.stem))
    for k, (stem, title) in enumerate(chapters):
        page = _render(nbs[stem], title)
        top, bottom = _nav(chapters, k, "top"), _nav(chapters, k, "bottom")
        head_end, body_start = page.index("</head>"), page.index(">", page.index("<body")) + 1
        page = (page[:head_end] + _STYLE + page[head_end:body_start] + top
                + page[body_start:])
        end = page.rindex("</body>")
        page = page[:end] + bottom + page[end:]
        (out_dir / f"{stem}.html").write_text(page, encoding="utf-8")
    rows_by_nb = {}
    for r in F.manifest_rows():
        rows_by_nb.setdefault(r.notebook, []).append(r)
    index = out_dir / "index.html"
    index.write_text(_index(chapters, rows_by_nb), encoding="utf-8")
    return index


def cmd_book(a) -> int:
    t = time.perf_counter()
    try:
        index = build_book(a.out, smoke=a.smoke, data_dir=a.data_dir, jobs=a.jobs, only=a.only,
                           log=lambda m: print(m, file=sys.stderr))
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{index} in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    return 0


def add_commands(sub):
    """Register ``book`` (see admlib.cli)."""
    b = sub.add_parser("book", help="execute the chapters and render them as HTML (make book)")
    b.add_argument("--out", default=str(BOOK_DIR), help="site folder (default build/book)")
    b.add_argument("--smoke", action="store_true",
                   help="from the smoke cache: a few AR values (fast, for tests)")
    b.add_argument("--data-dir", default=None, help="run cache (default data/, or the smoke cache)")
    b.add_argument("--only", default=None, help="chapters to build, e.g. 01,02")
    b.add_argument("--jobs", type=int, default=2, help="notebooks executed at once")
    b.set_defaults(fn=cmd_book)
