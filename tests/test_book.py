"""``make book`` (admlib/book.py): every chapter page exists, embeds each of its manifest
figures, links to the next chapter and to the contents, and holds no error output.
Built once in smoke mode from the smoke cache (build/smoke-cache)."""
import base64
import re
from pathlib import Path

import pytest

from admlib import book
from admlib import figures as F

REPO = Path(__file__).resolve().parent.parent
CHAPTERS = sorted(p.stem for p in (REPO / "notebooks").glob("[0-9][0-9]-*.ipynb"))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("book")
    index = book.build_book(out, smoke=True, log=lambda m: None)
    return out, index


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
        png = (out / "figures" / f"{r.stem}.png").read_bytes()
        assert base64.b64encode(png).decode() in page, f"{nb} does not embed {r.stem}"
        assert f'id="{r.stem}"' in page
    assert 'href="index.html"' in page
    if k + 1 < len(CHAPTERS):
        assert f'href="{CHAPTERS[k + 1]}.html"' in page
    if k > 0:
        assert f'href="{CHAPTERS[k - 1]}.html"' in page
    assert "Traceback" not in page and 'data-mime-type="application/vnd.jupyter.stderr"' not in page
    assert "injected-parameters" not in page
