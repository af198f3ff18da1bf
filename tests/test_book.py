"""``make book`` (admlib/book.py): every chapter page exists, embeds each of its manifest
figures (alt text: its caption), links to the next chapter and to the contents, holds no
error output and no bare repr or print, loads nothing from a network, and every local link
resolves.  Chapter 1 is rendered by headless Chromium (offline) and its maths typeset.
Built once from the session's smoke chapters (tests/conftest.py)."""
import base64
import os
import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from bs4 import BeautifulSoup

from admlib import book
from admlib import figures as F

REPO = Path(__file__).resolve().parent.parent
CHAPTERS = sorted(p.stem for p in (REPO / "notebooks").glob("[0-9][0-9]-*.ipynb"))
URL = re.compile(r"https?://", re.I)

# one xdist worker runs every test of the executed chapters (the session fixture
# smoke_chapters is computed once per worker)
pytestmark = pytest.mark.xdist_group("chapters")


@pytest.fixture(scope="module")
def site(tmp_path_factory, smoke_chapters):
    out = tmp_path_factory.mktemp("book")
    index = book.build_book(out, smoke=True, log=lambda m: None,
                            executed_from=(smoke_chapters["executed"], smoke_chapters["figures"]))
    return out, index


def _soup(p):
    return BeautifulSoup(Path(p).read_text(encoding="utf-8"), features="html.parser")


def _pages(out):
    return sorted(Path(out).rglob("*.html"))


def _site_pages(out):
    """The site's own pages (not MathJax's test pages, if it shipped any)."""
    return [p for p in _pages(out) if "mathjax" not in p.relative_to(out).parts]


def test_index_lists_every_chapter_in_order(site):
    out, index = site
    text = index.read_text()
    links = re.findall(r'<li><a href="([0-9][0-9]-[^"]+)\.html">', text)
    assert links == CHAPTERS
    for r in F.manifest_rows():
        assert f'href="{r.notebook}.html#{r.stem}"' in text


@pytest.mark.parametrize("k", range(len(CHAPTERS)), ids=CHAPTERS)
def test_chapter_page(site, k):
    out, _ = site
    nb = CHAPTERS[k]
    page = (out / f"{nb}.html").read_text()
    rows = [r for r in F.manifest_rows() if r.notebook == nb]
    assert rows
    for r in rows:
        gif = out / "figures" / f"{r.stem}.gif"
        shown = gif if gif.exists() else out / "figures" / f"{r.stem}.png"
        assert base64.b64encode(shown.read_bytes()).decode() in page, f"{nb} does not embed {r.stem}"
        assert f'id="{r.stem}"' in page
    assert 'href="index.html"' in page
    if k + 1 < len(CHAPTERS):
        assert f'href="{CHAPTERS[k + 1]}.html"' in page
    if k > 0:
        assert f'href="{CHAPTERS[k - 1]}.html"' in page
    assert "Traceback" not in page and 'data-mime-type="application/vnd.jupyter.stderr"' not in page
    assert "injected-parameters" not in page


def test_nothing_comes_from_a_network(site):
    """No page loads a script, a stylesheet or a font from http(s): not as a src or href,
    not from inside an inline script or style (MathJax and its fonts are the site's copy)."""
    out, _ = site
    for p in _site_pages(out):
        s = _soup(p)
        for el in s.find_all("script"):
            assert not URL.match(el.get("src", "")), f"{p.name}: {el.get('src')}"
            assert not URL.search(el.string or ""), f"{p.name}: an inline script names a URL"
        for el in s.find_all("link"):
            assert not URL.match(el.get("href", "")), f"{p.name}: {el.get('href')}"
        for el in s.find_all("style"):
            assert not re.search(r"(url\(|@import)\s*['\"]?https?:", el.string or ""), p.name
    mj = out / "mathjax"
    assert (mj / "MathJax.js").exists() and (mj / "config" / "TeX-AMS-MML_HTMLorMML-full.js").exists()
    assert list((mj / "fonts" / "HTML-CSS" / "STIX-Web" / "woff").glob("*.woff"))


@pytest.mark.parametrize("nb", CHAPTERS)
def test_no_repr_or_print_on_a_page(site, nb):
    """Every output of a chapter is a figure, a table or prose: no Python repr
    (``Row(number=…)``, a tuple) and no stray print (``600 runs``)."""
    out, _ = site
    s = _soup(out / f"{nb}.html")
    assert "Row(" not in s.get_text()
    plain = s.select('[data-mime-type="text/plain"], [data-mime-type="application/vnd.jupyter.stdout"]')
    assert not plain, f"{nb}: {plain[0].get_text()[:80]!r}"


@pytest.mark.parametrize("nb", CHAPTERS)
def test_alt_text_is_the_caption_and_size_is_the_figures(site, nb):
    """Each figure's image has its caption as alt text, no forced width attribute, and is
    shown at the figure's size (96 px per inch of the 150-dpi PNG) within the page width."""
    out, _ = site
    s = _soup(out / f"{nb}.html")
    for r in [r for r in F.manifest_rows() if r.notebook == nb]:
        fig = s.find(id=r.stem)
        assert fig is not None and fig.name == "figure", r.stem
        img = fig.find("img")
        assert img["alt"] == f"Fig {r.number}: {r.caption}"
        assert img.get("width") is None
        w = F.png_size(out / "figures" / f"{r.stem}.png")[0]
        assert f"width: {round(w * 96 / 150)}px" in img["style"] and "max-width: 100%" in img["style"]
        assert img.find_parent("a")["href"].startswith(f"figures/{r.stem}.")
    for img in s.find_all("img"):
        assert img.get("alt") and "No description" not in img["alt"]


def test_chapter_8_embeds_its_animations(site):
    out, _ = site
    page = (out / "08-insertion.html").read_text()
    for key in ("8.9", "8.10", "8.11"):
        stem = F.figure(key).stem
        gif = out / "figures" / f"{stem}.gif"
        assert gif.read_bytes()[:6] == b"GIF89a"
        assert base64.b64encode(gif.read_bytes()).decode() in page
        assert f'href="figures/{stem}.gif"' in page


def test_every_local_link_resolves(site):
    """Every relative href and src of every page (the chapters, the rendered docs, the
    index) names a file of the site, and its #fragment an id on that page."""
    out, _ = site
    assert (out / "docs" / "theory.html").exists()
    assert 'href="docs/theory.html"' in (out / "01-introduction.html").read_text()
    checked = 0
    for p in _site_pages(out):
        s = _soup(p)
        for el, attr in [(e, a) for a in ("href", "src") for e in s.find_all(attrs={a: True})]:
            v = el[attr]
            u = urlsplit(v)
            if u.scheme or v.startswith("data:"):
                assert u.scheme in ("", "data", "mailto"), f"{p.name}: {v}"
                continue
            target = (p.parent / unquote(u.path)).resolve() if u.path else p
            assert target.is_file(), f"{p.relative_to(out)} links {v}: no such file"
            if u.fragment and target.suffix == ".html":
                assert _soup(target).find(id=u.fragment), f"{p.name} links {v}: no such anchor"
            checked += 1
    assert checked > 200


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_chapter_1_maths_is_typeset_offline(site, tmp_path):
    """Headless Chromium, with every network request sent to a dead proxy, renders
    chapter 1; after MathJax has run, the visible text holds no TeX delimiter."""
    exe = _chromium()
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI: chromium is not installed (.ci/run installs it)")
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    out, _ = site
    page = out / "01-introduction.html"
    dom = subprocess.run(
        [exe, "--headless", "--disable-gpu", "--no-sandbox", "--virtual-time-budget=10000",
         "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
         f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=180, check=True).stdout
    s = BeautifulSoup(dom, features="html.parser")
    tex = s.select('script[type^="math/tex"]')            # MathJax keeps each source here
    assert len(tex) >= 5 and len(s.select("span.MathJax")) == len(tex), "maths not typeset"
    assert not s.select(".MathJax_Error, .merror")
    for el in s.find_all(["script", "style", "noscript"]):
        el.decompose()
    text = s.get_text()
    for delim in ("$", "\\(", "\\["):
        assert delim not in text, f"raw TeX left: {text[max(0, text.find(delim) - 60):][:120]!r}"
