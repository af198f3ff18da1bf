"""Plotting helpers of admlib.figures: reproducible saving, labels, the manifest, notebooks."""
import hashlib
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import nbformat
import numpy as np
import pytest

from admlib import figures as F
from admlib.sweep import RunSpec

REPO = Path(__file__).resolve().parent.parent


def _sha(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def _fake_runs(shape="rect", ars=(1.0, 2.0, 3.0)):
    """A Runs over synthetic records (no optimisation): enough for the AR plots."""
    pairs = []
    for obj, tp, mus in (("velocity", True, F.MUS), ("friction", True, (0.3,)),
                         ("velocity", False, F.NO2P_MU[shape])):
        for mu in mus:
            for k, ar in enumerate(ars):
                a13, a33 = -0.3 - 0.01 * k, 0.2 + 0.01 * k
                rec = {"result": {"status": "optimal" if k else "infeasible",
                                  "admittance": [[1, 0.01, a13], [0.01, 0.5, 0.02], [a13, 0.02, a33]],
                                  "compliance_center": [-0.02 / a33, a13 / a33],
                                  "vm_worst": 0.5 + 0.1 * mu + 0.01 * k, "vm_lower_bound": 0.5,
                                  "mu_max": 0.8, "min_margin": 0.05,
                                  "dominating": {"state": "E3-V3" if k % 2 else "E7-V4", "q": [0, 1, 0]}},
                       "certification": {"violations": 0}, "states": ["E3-V3", "V4-E2 E6-V4"]}
                pairs.append((RunSpec(shape, ar, mu, obj, tp), rec))
    return F.Runs(shape, pairs)


def test_save_twice_is_byte_identical(tmp_path):
    stems = []
    for run in (1, 2):
        fig, ax = plt.subplots()
        ax.plot([0, 1, 2], [0, 1, 4], label="a")
        ax.set_xlabel("aspect ratio L/W")
        ax.legend()
        stems.append([_sha(p) for p in F.save(fig, "fig-3-11-vm-rect", tmp_path / str(run))])
    assert stems[0] == stems[1]
    pdf = (tmp_path / "1" / "fig-3-11-vm-rect.pdf").read_bytes()
    assert b"CreationDate" not in pdf and b"Producer" not in pdf and b"matplotlib" not in pdf.lower()
    png = (tmp_path / "1" / "fig-3-11-vm-rect.png").read_bytes()
    assert b"Software" not in png and b"matplotlib" not in png.lower()


def test_real_plot_saved_twice_is_byte_identical(tmp_path):
    h = [[_sha(p) for p in F.save(F.plot_vm(_fake_runs()), "fig-3-11-vm-rect", tmp_path / str(k))]
         for k in (1, 2)]
    assert h[0] == h[1]


def test_save_rejects_a_stem_outside_the_manifest(tmp_path):
    fig, _ = plt.subplots()
    with pytest.raises(ValueError, match="not in the manifest"):
        F.save(fig, "fig-9-9-nothing", tmp_path)
    plt.close(fig)


@pytest.mark.parametrize("make", [
    lambda r: F.plot_vm(r), lambda r: F.plot_admittance(r, 0.5), lambda r: F.plot_ycc(r),
    lambda r: F.plot_no2p(r, 0.7), lambda r: F.plot_a12_a23(r), lambda r: F.plot_component(r, "a22", 0.3),
    lambda r: F.plot_admittance(r, 0.3, "friction"), lambda r: F.plot_cross(r, 0.3, data={
        "velocity, designed at μ = 0.3": (np.array([1.0, 2.0]), np.array([0.5, 0.6])),
        "maximised friction": (np.array([1.0, 2.0]), np.array([0.9, 1.0]))})])
def test_data_plots_carry_axis_labels_units_and_legends(make):
    fig = make(_fake_runs())
    ax = fig.axes[0]
    assert ax.get_xlabel() == "aspect ratio L/W"
    assert ax.get_ylabel()
    assert ax.get_legend() is not None and len(ax.get_legend().get_texts()) >= 2
    plt.close(fig)


def test_vm_plot_shows_the_lower_bound_and_marks_infeasible_runs():
    fig = F.plot_vm(_fake_runs())
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "lower bound LB (any μ)" in labels
    assert any("infeasible" in t for t in labels)
    assert "nominal speed" in fig.axes[0].get_ylabel()
    plt.close(fig)


def test_runs_table_is_sorted_by_ar_and_reads_the_admittance():
    r = _fake_runs(ars=(3.0, 1.0, 2.0))
    T = r.table(0.3)
    assert T["ar"].tolist() == [1.0, 2.0, 3.0]
    assert np.allclose(T["a13"], [-0.31, -0.32, -0.30])   # k follows the given order
    assert np.allclose(T["ycc"], T["a13"] / T["a33"])
    assert r.record(2.1, 0.3) is r.record(2.0, 0.3)


def test_comparison_table_has_the_theory_rows():
    md = F.comparison_markdown(_fake_runs())
    for key in ("plateau, μ 0.3", "dominating states", "discontinuity", "optimality gap", "0.55"):
        assert key in md


def test_missing_runs_raise_and_name_them(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"600 of 600 tri runs are missing.*tri AR 0.2 μ 0.3 velocity"):
        F.load_runs("tri", tmp_path)
    assert len(F.load_runs("tri", tmp_path, allow_missing=True)) == 0


def test_smoke_specs_are_few_and_fast():
    s = F.smoke_specs("stake")
    assert len(s) == 6 * len(F.SMOKE_AR)
    assert {x.generations for x in s} == {F.SMOKE_GENERATIONS}


def _required_numbers():
    out = [f"1.{k}" for k in range(2, 8)] + [f"2.{k}" for k in range(1, 8)]
    out += [f"3.{k}" for k in range(1, 18)] + [f"4.{k}" for k in range(1, 17)]
    out += [f"5.{k}" for k in range(1, 17)] + [f"6.{k}" for k in range(1, 13)]
    out += [f"{L}.{k}" for L in "ABC" for k in range(1, 13)] + ["D.2", "D.3", "D.4"]
    out += [f"8.{k}" for k in range(1, 15)]
    return out


def test_manifest_covers_every_thesis_figure_once():
    rows = F.manifest_rows()
    nums = [r.number for r in rows]
    assert sorted(nums) == sorted(_required_numbers())
    stems = [r.stem for r in rows]
    assert len(set(stems)) == len(stems)
    for r in rows:
        assert r.stem.startswith(f"fig-{r.number.replace('.', '-')}-"), r


def test_committed_manifest_is_current():
    assert (REPO / "figures" / "MANIFEST.md").read_text() == F.manifest_markdown()


@pytest.mark.parametrize("nb", sorted((REPO / "notebooks").glob("[0-9][0-9]-*.ipynb")), ids=lambda p: p.stem)
def test_source_notebooks_are_clean_and_parameterised(nb):
    d = nbformat.read(nb, as_version=4)
    nbformat.validate(d)
    assert d.metadata["kernelspec"]["name"] == "python3"
    assert d.metadata["language_info"]["name"] == "python"
    code = [c for c in d.cells if c.cell_type == "code"]
    assert "parameters" in code[0].metadata.get("tags", [])
    for name in ("data_dir", "figures_dir", "smoke"):
        assert re.search(rf"^{name} = ", code[0].source, re.M), name
    if nb.stem in F.NOTEBOOK.values():
        assert re.search(r"^shape = ", code[0].source, re.M)
    for c in code:
        assert not c.get("outputs") and c.get("execution_count") is None, "committed with outputs"
        for m in re.finditer(r"^\s*def \w+\(.*?(?=^\S|\Z)", c.source, re.M | re.S):
            assert m.group(0).count("\n") <= 4, "notebooks hold no long functions"
    # every figure the notebook shows is a manifest row of that notebook, and vice versa:
    # one show(fig, key) per figure, the key a manifest number or the shape chapter's slug
    src = "\n".join(c.source for c in code)
    assert "F.save(" not in src and "lambda" not in src and '"fig-' not in src
    shape = re.search(r'^shape = "(\w+)"', code[0].source, re.M)
    keys = re.findall(r'^\s*show\(.*, "([^"]+)"\)\s*$', src, re.M)
    shown = [F.figure(k, shape.group(1) if shape else None).stem for k in keys]
    mine = [r.stem for r in F.manifest_rows() if r.notebook == nb.stem]
    assert sorted(shown) == sorted(mine)


def test_run_notebooks_refuses_undeclared_parameters(tmp_path):
    with pytest.raises(ValueError, match="01-introduction.ipynb does not declare the parameters "
                                         "bogus in its parameters cell"):
        F.run_notebooks(["01"], figures_dir=tmp_path, out_dir=tmp_path, allow_missing=True,
                        parameters={"bogus": 1})
    assert list(tmp_path.iterdir()) == []


def test_figure_keys_resolve_to_one_manifest_row():
    assert F.figure("2.1").stem == "fig-2-1-flowchart"
    assert F.figure("vm", "stake").stem == "fig-5-11-vm-stake"
    assert F.figure("velocity-detail", "rect").number == "3.13"
    with pytest.raises(KeyError, match="no figure 'velocity-detail' in chapter 4"):
        F.figure("velocity-detail", "tri")
    with pytest.raises(KeyError, match="no figure '9.9'"):
        F.figure("9.9")
