"""The chapter notebooks: executed with papermill in smoke mode, each writes the figures
its manifest rows name (issue 6); and each parameter the driver passes takes effect in
the notebook itself (a notebook that ignored one could not pass these)."""
import hashlib
import re
from pathlib import Path

import nbformat
import papermill as pm
import pytest

from admlib import figures as F

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted(p.stem for p in (REPO / "notebooks").glob("[0-9][0-9]-*.ipynb"))
CHAPTERS = {"03-rectangular": "rect", "04-triangular": "tri", "05-stake": "stake"}

# one xdist worker runs every test of the executed chapters (the session fixture
# smoke_chapters is computed once per worker)
pytestmark = pytest.mark.xdist_group("chapters")


@pytest.fixture(scope="module")
def executed(smoke_chapters):
    """All notebooks run once (the session's smoke chapters, tests/conftest.py)."""
    return smoke_chapters


def _markdown(path) -> str:
    """The Markdown the notebook's code cells displayed."""
    nb = nbformat.read(path, as_version=4)
    return "\n".join(o.get("data", {}).get("text/markdown", "") for c in nb.cells
                     if c.cell_type == "code" for o in c.get("outputs", []))


def _execute(nb, tmp_path, **parameters):
    """Run one notebook with papermill directly (not through the driver, whose own checks
    would stop a bad parameter before the notebook saw it)."""
    out = tmp_path / f"{nb}.ipynb"
    pm.execute_notebook(str(REPO / "notebooks" / f"{nb}.ipynb"), str(out), kernel_name="python3",
                        parameters={"figures_dir": str(tmp_path / "figures"), **parameters},
                        cwd=str(REPO), progress_bar=False, log_output=False)
    return out


def _sha(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def test_every_notebook_ran(executed):
    assert sorted(executed["times"]) == NOTEBOOKS
    for nb in NOTEBOOKS:
        assert (executed["executed"] / f"{nb}.ipynb").exists()


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_notebook_writes_its_manifest_figures(executed, nb):
    rows = [r for r in F.manifest_rows() if r.notebook == nb]
    assert rows, f"{nb} has no manifest rows"
    missing = [f"{r.stem}{ext}" for r in rows for ext in (".png", ".pdf")
               if not (executed["figures"] / f"{r.stem}{ext}").exists()]
    assert not missing, f"{nb} did not write {missing}"


def test_no_figure_outside_the_manifest(executed):
    stems = {r.stem for r in F.manifest_rows()}
    extra = {p.stem for p in executed["figures"].iterdir()} - stems
    assert not extra


def test_the_design_chapter_reads_its_smoke_designs(executed):
    """Chapter 9 in smoke mode: the one smoke design and its force-bounded twin, computed
    into the session's cache, and the insertion kind's rollouts beside the others."""
    md = _markdown(executed["executed"] / "09-insertion-design.ipynb")
    assert re.search(r"^1 insertion records \(tool, world frames", md, re.M)
    assert "under 1 bounds (1)" in md
    ins = executed["cache"] / "runs" / "rect" / "insertion"
    assert sorted(p.name for p in ins.glob("*.json")) == [
        "rect-ar06.00-mu0.30-both-fmax1.json", "rect-ar06.00-mu0.30-both.json"]
    assert (executed["cache"] / "rollouts" / "rect" /
            "rect-ar06.00-mu0.30-insertion-world-mujoco.json").exists()


@pytest.mark.parametrize("nb", sorted(CHAPTERS))
def test_a_shape_chapter_reads_the_smoke_set_of_its_shape(executed, nb):
    """smoke and data_dir reached the chapter: it loaded exactly its shape's smoke runs,
    and the cache it read from is the one given (the runs are there, nowhere else)."""
    shape = CHAPTERS[nb]
    n = len(F.smoke_specs(shape))
    assert re.search(rf"^{n} run records of the ", _markdown(executed["executed"] / f"{nb}.ipynb"),
                     re.M)
    runs = [p for p in (executed["cache"] / "runs" / shape).glob("*/*.json")
            if p.parent.name != "insertion"]          # chapter 9's smoke designs are beside them
    assert len(runs) == n


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_data_dir_takes_effect(tmp_path, nb):
    """Pointed at an empty folder (and not allowed to compute or skip), every notebook
    fails, naming that folder: it read its data from data_dir, not from data/."""
    assert "data_dir" in F.notebook_parameters(REPO / "notebooks" / f"{nb}.ipynb")
    empty = tmp_path / "empty-cache"
    empty.mkdir()
    with pytest.raises(pm.PapermillExecutionError) as e:
        _execute(nb, tmp_path, data_dir=str(empty), smoke=False, recompute=False,
                 allow_missing=False)
    assert e.value.ename == "FileNotFoundError"
    assert str(empty) in e.value.evalue
    assert list(empty.iterdir()) == []                    # and wrote nothing there


@pytest.mark.parametrize("nb,other", [("03-rectangular", "tri"), ("03-rectangular", "stake"),
                                      ("04-triangular", "rect"), ("05-stake", "hex")])
def test_a_shape_chapter_refuses_another_shape_and_writes_nothing(tmp_path, nb, other):
    """Issue 18 item 10: a shape chapter's prose is about its own peg, so ``-p shape X``
    for another X stops in the first code cell with one clear line naming the value and
    the chapter to run, and leaves no figure behind (the chapter wrote 24 files before
    failing at its cell 14)."""
    with pytest.raises(pm.PapermillExecutionError) as e:
        _execute(nb, tmp_path, shape=other, data_dir=str(tmp_path / "cache"), smoke=True,
                 allow_missing=False)
    assert e.value.ename == "ValueError"
    assert e.value.evalue.startswith(f"shape={other!r}: {nb} is the {CHAPTERS[nb]} chapter")
    assert not (tmp_path / "figures").exists() and not (tmp_path / "cache").exists()


def test_allow_missing_takes_effect(executed, tmp_path):
    """With no runs and allow_missing the introduction completes: the figures of cached
    runs are placeholders (other bytes than the smoke run's), the geometry figures the
    same bytes."""
    empty = tmp_path / "empty-cache"
    empty.mkdir()
    _execute("01-introduction", tmp_path, data_dir=str(empty), smoke=False, recompute=False,
             allow_missing=True)
    mine, smoke = tmp_path / "figures", executed["figures"]
    data = F.figure("1.3").stem                    # the compliance centre, from a run record
    assert _sha(mine / f"{data}.png") != _sha(smoke / f"{data}.png")
    for key in ("1.2", "1.4", "1.7"):             # geometry only
        stem = F.figure(key).stem
        assert _sha(mine / f"{stem}.png") == _sha(smoke / f"{stem}.png"), stem
