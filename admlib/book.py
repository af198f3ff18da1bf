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

The site reads offline: nothing is loaded from a network.

- The maths is typeset in the browser by MathJax 2.7 from a local copy
  (``build/book/mathjax/``, copied from the registry package ``jupyter-server-mathjax``,
  with its STIX-Web fonts); require.js and mermaid, which no page uses, are not loaded.
- ``docs/*.md`` are rendered into ``build/book/docs/`` with the same exporter, and the
  chapters' relative links (``../docs/theory.md``) point at those pages; any other file
  of the repository a page links to is copied into the site at the same relative place.
- Each figure (:class:`admlib.figures.Show`) opens at full size when clicked.
"""
from __future__ import annotations

import html
import os
import shutil
import sys
import time
from importlib.util import find_spec
from pathlib import Path
from urllib.parse import unquote, urlsplit

from . import figures as F
from .paths import BOOK_DIR, REPO

__all__ = ["BOOK_DIR", "build_book", "chapter_title", "copy_mathjax", "add_commands"]

_DROP_TAGS = {"parameters", "injected-parameters"}
_STYLE = """<style>
nav.admlib-nav { font: 14px sans-serif; padding: 8px 16px; background: #f3f3f3;
                 border-bottom: 1px solid #ccc; display: flex; gap: 24px; }
nav.admlib-nav.bottom { border-top: 1px solid #ccc; border-bottom: none; }
figure.admlib-figure { margin: 0.5em 0 1.5em 0; }
figure.admlib-figure img { max-width: 100%; height: auto; }
figure.admlib-figure figcaption { font: 13px sans-serif; color: #333; margin-top: 4px; }
</style>"""
MATHJAX = "mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe"
# nbconvert's lab template, without the scripts that would come from a CDN: require.js and
# mermaid are dropped (no output needs them), MathJax comes from the site's own copy and
# uses the STIX-Web web fonts that copy ships (as Jupyter's own server extension does).
_TEMPLATE = r"""{%- extends 'index.html.j2' -%}
{%- block html_head_js_requirejs -%}{%- endblock html_head_js_requirejs -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
{%- block html_head_js_mathjax -%}
<script type="text/x-mathjax-config">
MathJax.Hub.Config({
  tex2jax: {inlineMath: [['$', '$'], ['\\(', '\\)']], displayMath: [['$$', '$$'], ['\\[', '\\]']],
            processEscapes: true, processEnvironments: true},
  TeX: {equationNumbers: {autoNumber: "AMS", useLabelIds: true}},
  "HTML-CSS": {availableFonts: [], imageFont: null, preferredFont: null, webFont: "STIX-Web",
               linebreaks: {automatic: true}},
  displayAlign: "center", messageStyle: "none", showMathMenu: false
});
</script>
<script src="{{ resources.mathjax_url }}"></script>
{%- endblock html_head_js_mathjax -%}
"""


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


def copy_mathjax(out_dir) -> Path:
    """Copy MathJax 2.7 (the static files of the ``jupyter-server-mathjax`` package) into
    ``out_dir/mathjax``; return that folder.  Found without importing the package (which
    would import the Jupyter server)."""
    spec = find_spec("jupyter_server_mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the package jupyter-server-mathjax is not installed "
                                "(environment.txt): the book needs its MathJax copy")
    src = Path(list(spec.submodule_search_locations)[0]) / "static"
    dst = Path(out_dir) / "mathjax"
    shutil.copytree(src, dst, dirs_exist_ok=True)
    return dst


def _nav(chapters, k: int, where: str, root: str = "") -> str:
    link = lambda i, label: (f'<a href="{chapters[i][0]}.html">{label}</a>'  # noqa: E731
                             if 0 <= i < len(chapters) else "")
    prev = link(k - 1, f"← {html.escape(chapters[k - 1][1])}") if k > 0 else ""
    nxt = link(k + 1, f"{html.escape(chapters[k + 1][1])} →") if k + 1 < len(chapters) else ""
    return (f'<nav class="admlib-nav {where}"><span class="prev">{prev}</span>'
            f'<a class="contents" href="{root}index.html">Contents</a>'
            f'<span class="next">{nxt}</span></nav>')


def _render(nb, title: str, root: str = "") -> str:
    """One page: the notebook through the template above; ``root`` is the relative path
    from the page's folder to the site's top (``""`` or ``"../"``)."""
    from nbconvert import HTMLExporter
    nb.cells = [c for c in nb.cells if not _DROP_TAGS & set(c.get("metadata", {}).get("tags", []))]
    ex = HTMLExporter(template_name="lab", raw_template=_TEMPLATE)
    ex.mathjax_url = root + MATHJAX
    ex.exclude_input = True
    ex.exclude_input_prompt = True
    ex.exclude_output_prompt = True
    body, _ = ex.from_notebook_node(nb, resources={"metadata": {"name": title}})
    return body


def _target(href: str, src_dir: Path, out_dir: Path, page_dir: Path) -> str:
    """The site's link for a relative link written in a source under ``src_dir``
    (``notebooks/`` or ``docs/``), for a page in ``page_dir``: a doc page for
    ``docs/*.md``, a chapter page for ``notebooks/*.ipynb``, otherwise the file copied
    into the site at its place in the repository.  A link to nothing is a ValueError."""
    parts = urlsplit(href)
    path = (src_dir / unquote(parts.path)).resolve()
    frag = f"#{parts.fragment}" if parts.fragment else ""
    if not path.is_relative_to(REPO) or not path.exists():
        raise ValueError(f"{href!r} (from {src_dir.relative_to(REPO)}/) is not a file of the "
                         "repository")
    rel = path.relative_to(REPO)
    if rel.parts[0] == "docs" and path.suffix == ".md":
        site = out_dir / "docs" / f"{path.stem}.html"
    elif rel.parts[0] == "notebooks" and path.suffix == ".ipynb":
        site = out_dir / f"{path.stem}.html"
    else:
        site = out_dir / rel
        site.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            shutil.copytree(path, site, dirs_exist_ok=True)
        else:
            shutil.copyfile(path, site)
    return Path(os.path.relpath(site, page_dir)).as_posix() + frag


def _localise(page: str, src_dir: Path, out_dir: Path, page_dir: Path) -> str:
    """Rewrite the page's relative links (written against ``src_dir``) to the site
    (:func:`_target`), and make every figure a link to its file at full size."""
    from bs4 import BeautifulSoup
    soup = BeautifulSoup(page, features="html.parser")
    for tag, attr in (("a", "href"), ("img", "src")):
        for el in soup.find_all(tag):
            v = el.get(attr)
            if not v or v.startswith(("#", "data:")) or urlsplit(v).scheme:
                continue
            el[attr] = _target(v, src_dir, out_dir, page_dir)
    for fig in soup.select("figure.admlib-figure"):
        img = fig.find("img")
        if img is None or img.find_parent("a") is not None:
            continue
        ext = "gif" if img["src"].startswith("data:image/gif") else "png"
        a = soup.new_tag("a", href=f"figures/{fig['id']}.{ext}",
                         title="open the figure at full size")
        img.wrap(a)
    return str(soup)


def _page(nb, title, nav_top, nav_bottom, *, src_dir, out_dir, page_dir, root="") -> str:
    page = _localise(_render(nb, title, root), src_dir, out_dir, page_dir)
    head_end, body_start = page.index("</head>"), page.index(">", page.index("<body")) + 1
    page = page[:head_end] + _STYLE + page[head_end:body_start] + nav_top + page[body_start:]
    end = page.rindex("</body>")
    return page[:end] + nav_bottom + page[end:]


def _docs(out_dir: Path) -> list[tuple[str, str]]:
    """Render ``docs/*.md`` into ``out_dir/docs/``; return [(file stem, title)]."""
    import nbformat
    out, pages = out_dir / "docs", []
    out.mkdir(parents=True, exist_ok=True)
    for md in sorted((REPO / "docs").glob("*.md")):
        nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(md.read_text())])
        title = chapter_title(nb) or md.stem
        page = _page(nb, title, _nav([], 0, "top", "../"), _nav([], 0, "bottom", "../"),
                     src_dir=md.parent, out_dir=out_dir, page_dir=out, root="../")
        (out / f"{md.stem}.html").write_text(page, encoding="utf-8")
        pages.append((md.stem, title))
    return pages


def _index(chapters, rows_by_nb, docs) -> str:
    items = []
    for stem, title in chapters:
        figs = "".join(
            f'<li><a href="{stem}.html#{r.stem}">Fig {r.number}</a> · {html.escape(r.caption)} · '
            f'<code>{r.stem}</code></li>' for r in rows_by_nb.get(stem, []))
        items.append(f'<li><a href="{stem}.html">{html.escape(title)}</a>'
                     f'<ul class="figures">{figs}</ul></li>')
    refs = "".join(f'<li><a href="docs/{s}.html">{html.escape(t)}</a> '
                   f'(<code>docs/{s}.md</code>)</li>' for s, t in docs)
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>admlib · the chapters"
            f"</title>{_STYLE}</head><body style=\"font-family: sans-serif; max-width: 60em; "
            "margin: 2em auto\">\n<h1>Admittance selection for force-guided assembly: the "
            "chapters</h1>\n<p>The thesis's chapters reproduced by admlib, executed from the "
            "cached runs. A figure is cited by its identifier (the file stem in "
            "<code>figures/</code>, listed in <code>figures/MANIFEST.md</code>).</p>\n"
            f"<ol class=\"chapters\">{''.join(items)}</ol>\n<h2>Reference</h2>\n"
            f"<ul class=\"docs\">{refs}</ul>\n</body></html>\n")


def build_book(out_dir=BOOK_DIR, *, smoke: bool = False, data_dir=None, jobs: int = 2,
               only=None, log=print, executed_from=None) -> Path:
    """Execute the chapters and write the site; return the path of ``index.html``.
    A chapter with an error output is a RuntimeError naming it.  ``executed_from``: a
    (notebooks folder, figures folder) pair of chapters already executed by
    :func:`admlib.figures.run_notebooks`, copied instead of executing them again (the
    test suite runs the smoke chapters once for the notebook and the book tests)."""
    import nbformat
    out_dir = Path(out_dir)
    executed, figs = out_dir / "notebooks", out_dir / "figures"
    for d in (executed, figs, out_dir / "docs"):
        if d.exists():
            shutil.rmtree(d)
    if executed_from is None:
        F.run_notebooks(only, data_dir=data_dir, figures_dir=figs, out_dir=executed,
                        smoke=smoke, jobs=jobs, log=log)
    else:
        shutil.copytree(executed_from[0], executed)
        shutil.copytree(executed_from[1], figs)
    copy_mathjax(out_dir)
    chapters, nbs = [], {}
    for p in sorted(executed.glob("[0-9][0-9]-*.ipynb")):
        nb = nbformat.read(p, as_version=4)
        bad = _errors(nb)
        if bad:
            raise RuntimeError(f"{p.stem} has error output: {bad[0]}")
        nbs[p.stem] = nb
        chapters.append((p.stem, chapter_title(nb) or p.stem))
    docs = _docs(out_dir)
    for k, (stem, title) in enumerate(chapters):
        page = _page(nbs[stem], title, _nav(chapters, k, "top"), _nav(chapters, k, "bottom"),
                     src_dir=REPO / "notebooks", out_dir=out_dir, page_dir=out_dir)
        (out_dir / f"{stem}.html").write_text(page, encoding="utf-8")
    rows_by_nb = {}
    for r in F.manifest_rows():
        rows_by_nb.setdefault(r.notebook, []).append(r)
    index = out_dir / "index.html"
    index.write_text(_index(chapters, rows_by_nb, docs), encoding="utf-8")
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
