"""The papermill driver: ``python -m admlib figures [--recompute] [--smoke] [--only NB]``
executes ``notebooks/*.ipynb`` into ``build/notebooks/``; the notebooks write the
figures.

Every parameter the driver passes must be declared in the notebook's ``parameters``
cell: papermill would otherwise add it silently and the notebook would ignore it.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from ..paths import BUILD_DIR, DATA_DIR, FIGURES_DIR, NOTEBOOKS_DIR, REPO, SMOKE_CACHE
from .base import SHAPES
from .manifest import manifest_markdown
from .runs import load_runs, shape_specs

__all__ = ["notebooks", "notebook_parameters", "run_notebooks", "add_commands"]


def notebooks(only=None) -> list[Path]:
    """The chapter notebooks, or those whose name is or starts with one of ``only`` (a
    list, or a comma-separated string)."""
    nbs = sorted(NOTEBOOKS_DIR.glob("[0-9][0-9]-*.ipynb"))
    if only:
        keys = [o.strip() for o in (only.split(",") if isinstance(only, str) else only)]
        nbs = [p for p in nbs if any(p.stem == k or p.stem.startswith(k) for k in keys)]
        if not nbs:
            raise ValueError(f"no notebook matches {only!r} in {NOTEBOOKS_DIR}")
    return nbs


def notebook_parameters(nb: Path) -> set:
    """Names assigned in the notebook's ``parameters`` cell (empty if it has none)."""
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


def _check_cached(data_dir):
    """Fail fast, before any kernel starts: every run of the thesis set has a file."""
    from ..sweep import record_path
    d = data_dir or DATA_DIR
    for s in SHAPES:
        specs = shape_specs(s)
        gone = [x for x in specs if not record_path(x, d).exists()]
        if gone:
            raise FileNotFoundError(
                f"{len(gone)} of {len(specs)} {s} runs are missing from {d}/runs, e.g. "
                f"{'; '.join(x.label() for x in gone[:5])}. Run `make runs` (or `make figures "
                "RECOMPUTE=1`), or pass --smoke or --allow-missing.")


def run_notebooks(names=None, *, data_dir=None, figures_dir=FIGURES_DIR, out_dir=None,
                  smoke=False, recompute=False, allow_missing=False, jobs=2, log=print,
                  parameters=None) -> dict:
    """Execute the chapter notebooks with papermill; return {notebook: seconds}.

    Every notebook gets ``data_dir``, ``figures_dir``, ``smoke``, ``recompute`` and
    ``allow_missing`` (and ``parameters``, extra ones); a parameter its parameters cell
    does not declare is a ValueError naming the notebook and the parameter, before any
    kernel starts.  Notebooks run ``jobs`` at a time (each in its own kernel)."""
    import papermill as pm
    from concurrent.futures import ThreadPoolExecutor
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
    out_dir = Path(out_dir or (BUILD_DIR / "notebooks"))
    out_dir.mkdir(parents=True, exist_ok=True)
    if smoke or recompute:                # compute the missing runs once, up front, in parallel
        for s in SHAPES:
            load_runs(s, data_dir, smoke=smoke, recompute=recompute, allow_missing=allow_missing)
    elif not allow_missing:
        _check_cached(data_dir)

    def one(nb):
        t = time.perf_counter()
        pm.execute_notebook(str(nb), str(out_dir / nb.name), kernel_name="python3",
                            parameters=want, cwd=str(REPO), progress_bar=False, log_output=False)
        dt = time.perf_counter() - t
        log(f"{nb.stem}: {dt:.1f} s")
        return nb.stem, dt

    # longest first, so the two kernels finish together
    long = ("03", "04", "05", "07")
    order = sorted(nbs, key=lambda p: (not any(k in p.stem for k in long), p.stem))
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
    from papermill.exceptions import PapermillExecutionError
    t = time.perf_counter()
    try:
        res = run_notebooks(a.only, data_dir=a.data_dir, figures_dir=a.figures_dir, smoke=a.smoke,
                            recompute=a.recompute, allow_missing=a.allow_missing, jobs=a.jobs,
                            log=lambda m: print(m, file=sys.stderr))
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except PapermillExecutionError as exc:
        print(f"error: a notebook failed: {exc.ename}: {exc.evalue}", file=sys.stderr)
        return 1
    print(f"{len(res)} notebooks in {time.perf_counter() - t:.1f} s → {a.figures_dir}",
          file=sys.stderr)
    return 0


def add_commands(sub):
    """Register ``figures`` (see admlib.cli)."""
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
