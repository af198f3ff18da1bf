"""Execute every chapter notebook with papermill in smoke mode and check that each writes
the figures its manifest rows name (issue 6)."""
import time
from pathlib import Path

import pytest

from admlib import figures as F

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted(p.stem for p in (REPO / "notebooks").glob("[0-9][0-9]-*.ipynb"))


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """All notebooks run once: the smoke runs computed into a temporary cache (two worker
    processes), then the notebooks executed two at a time."""
    root = tmp_path_factory.mktemp("notebooks")
    cache, figs, out = root / "cache", root / "figures", root / "executed"
    t = time.perf_counter()
    times = F.run_notebooks(data_dir=cache, figures_dir=figs, out_dir=out, smoke=True, jobs=2,
                            log=lambda m: None)
    return {"figures": figs, "executed": out, "times": times, "total": time.perf_counter() - t}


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
