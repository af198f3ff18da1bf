"""The figures package (admlib.figures): reproducible saving, the data each plot draws
(checked against the records it was drawn from), allow-missing mode, the manifest, the
notebooks' sources, the drawing helpers."""
import hashlib
import json
import math
import re
from pathlib import Path

import matplotlib.pyplot as plt
import nbformat
import numpy as np
import pytest

from admlib import figures as F
from admlib.contact import analyse
from admlib.geometry import make_task, rot2, stake_task
from admlib.records import RecordError, dumps, recompute
from admlib.sweep import RunSpec, record_path

REPO = Path(__file__).resolve().parent.parent


def _sha(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def _fake_pairs(shape="rect", ars=(1.0, 2.0, 3.0), kinds=None):
    """(spec, record) pairs of synthetic records (no optimisation), every value distinct:
    enough for the AR plots.  AR index 0 is infeasible."""
    kinds = kinds or (("velocity", True, F.MUS), ("friction", True, (0.3,)),
                      ("velocity", False, F.NO2P_MU[shape]))
    pairs = []
    for obj, tp, mus in kinds:
        for mu in mus:
            for k, ar in enumerate(ars):
                a13, a33 = -0.3 - 0.01 * k - 0.1 * mu, 0.2 + 0.01 * k
                a22 = 0.5 + 0.1 * k + 0.01 * mu
                vm = 0.5 + 0.1 * mu + 0.01 * k + (0.0 if tp else 0.05) + (0.2 if obj == "friction" else 0)
                rec = {"result": {"status": "optimal" if k else "infeasible",
                                  "admittance": [[1, 0.01 * (k + 1), a13], [0.01 * (k + 1), a22, 0.02 + mu],
                                                 [a13, 0.02 + mu, a33]],
                                  "compliance_center": [-0.02 / a33, a13 / a33],
                                  "vm_worst": vm, "vm_lower_bound": 0.4 + 0.01 * k,
                                  "mu_max": 0.8 - 0.1 * k + (0.05 if obj == "friction" else 0),
                                  "min_margin": 0.05,
                                  "dominating": {"state": "E3-V3" if k % 2 else "E7-V4", "q": [0, 1, 0]}},
                       "certification": {"violations": 0}, "states": ["E3-V3", "V4-E2 E6-V4"],
                       "task": make_task(shape, ar, mu).to_json()}
                pairs.append((RunSpec(shape, ar, mu, obj, tp), rec))
    return pairs


def _fake_runs(shape="rect", ars=(1.0, 2.0, 3.0), **kw):
    return F.Runs(shape, _fake_pairs(shape, ars), **kw)


def _records(pairs, objective="velocity", two_point=True, mu=0.3):
    """The records of one kind, sorted by AR: what a plot of that kind must show."""
    sel = sorted((s.ar, r) for s, r in pairs
                 if s.objective == objective and s.two_point == two_point and s.mu == mu)
    return [a for a, _ in sel], [r["result"] for _, r in sel]


def _line(ax, label):
    hits = [ln for ln in ax.lines if ln.get_label() == label]
    assert len(hits) == 1, (label, [ln.get_label() for ln in ax.lines])
    return np.asarray(hits[0].get_xdata(), float), np.asarray(hits[0].get_ydata(), float)


# ---------------------------------------------------------------------------
# Saving
# ---------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------
# What the plots draw, against the records
# ---------------------------------------------------------------------------
def test_vm_plot_draws_each_records_worst_vm_bound_and_infeasible_runs():
    pairs = _fake_pairs()
    fig = F.plot_vm(F.Runs("rect", pairs))
    ax = fig.axes[0]
    for mu in F.MUS:
        ar, res = _records(pairs, mu=mu)
        x, y = _line(ax, f"Vm, μ = {mu:g}")
        assert x.tolist() == ar
        assert y.tolist() == [r["vm_worst"] for r in res]
    ar, res = _records(pairs, mu=0.3)
    x, y = _line(ax, "lower bound LB (any μ)")
    assert x.tolist() == ar and y.tolist() == [r["vm_lower_bound"] for r in res]
    crosses = [list(zip(ln.get_xdata(), ln.get_ydata())) for ln in ax.lines
               if ln.get_label() == "infeasible (least-violating A)"]
    want = []
    for mu in sorted(F.MUS, reverse=True):        # one set of crosses per μ, in drawing order
        ar, res = _records(pairs, mu=mu)
        want.append([(a, r["vm_worst"]) for a, r in zip(ar, res) if r["status"] != "optimal"])
    assert crosses == want and all(want)
    assert "nominal speed" in ax.get_ylabel()
    plt.close(fig)


@pytest.mark.parametrize("plot,labels", [
    (lambda r: F.plot_vm(r), ["Vm, μ = 0.7", "Vm, μ = 0.5", "Vm, μ = 0.3"]),
    (lambda r: F.plot_no2p(r, 0.7), ["no two-point constraints", "all constraints"])])
def test_vm_plots_keep_every_series_visible_where_they_coincide(plot, labels):
    """Figs 3.11 and 3.14 (issue 18): series that lie on one another stay visible. Each
    later series is drawn above the earlier ones with a smaller marker, so the earlier
    ones' markers show around it; LB is a band wider than every line; and the strip above
    draws each optimal run's Vm − LB, so a series on the bound is seen at 0."""
    pairs = _fake_pairs()
    runs = F.Runs("rect", pairs)
    fig = plot(runs)
    ax, gap = fig.axes
    lines = [next(ln for ln in ax.lines if ln.get_label() == lab) for lab in labels]
    for a, b in zip(lines, lines[1:]):
        assert b.get_zorder() > a.get_zorder() and b.get_markersize() < a.get_markersize()
        assert a.get_marker() != b.get_marker()
    lb = next(ln for ln in ax.lines if ln.get_label().startswith("lower bound LB"))
    assert lb.get_zorder() < min(ln.get_zorder() for ln in lines)
    assert lb.get_linewidth() > 3 * max(ln.get_linewidth() for ln in lines)
    for ln in lines:
        x, y = _line(gap, ln.get_label())
        vm, lbv = ln.get_xydata()[:, 1], np.interp(x, *lb.get_xydata().T)
        ok = ~np.isnan(y)
        assert ok.sum() == len(x) - 1                       # AR index 0 is infeasible
        assert np.allclose(y[ok], (vm - lbv)[ok])
    plt.close(fig)


@pytest.mark.parametrize("mu,objective", [(0.3, "velocity"), (0.7, "velocity"), (0.3, "friction")])
def test_admittance_plot_draws_the_records_components(mu, objective):
    pairs = _fake_pairs()
    fig = F.plot_admittance(F.Runs("rect", pairs), mu, objective)
    ar, res = _records(pairs, objective, True, mu)
    for label, (i, j) in (("a12", (0, 1)), ("a13 [1/W]", (0, 2)), ("a23 [1/W]", (1, 2)),
                          ("a33 [1/W²]", (2, 2))):
        x, y = _line(fig.axes[0], label)
        assert x.tolist() == ar
        assert y.tolist() == [r["admittance"][i][j] for r in res], label
    plt.close(fig)


@pytest.mark.parametrize("name,get", [("ycc", lambda r: r["compliance_center"][1]),
                                      ("a22", lambda r: r["admittance"][1][1])])
def test_component_plot_draws_the_records_values(name, get):
    pairs = _fake_pairs()
    fig = F.plot_component(F.Runs("rect", pairs), name, 0.5)
    ar, res = _records(pairs, mu=0.5)
    x, y = _line(fig.axes[0], f"{name}, μ = 0.5")
    assert x.tolist() == ar and y.tolist() == [get(r) for r in res]
    if name == "ycc":
        assert _line(fig.axes[0], "peg tip (y = −L)")[1].tolist() == [-a for a in ar]
    plt.close(fig)


def test_no2p_plot_draws_both_variants():
    pairs = _fake_pairs()
    fig = F.plot_no2p(F.Runs("rect", pairs), 0.7)
    for tp, label in ((True, "all constraints"), (False, "no two-point constraints")):
        ar, res = _records(pairs, "velocity", tp, 0.7)
        x, y = _line(fig.axes[0], label)
        assert x.tolist() == ar and y.tolist() == [r["vm_worst"] for r in res]
    plt.close(fig)


def test_a22_vm_scatter_and_friction_mu_max():
    pairs = _fake_pairs()
    runs = F.Runs("rect", pairs)
    fig = F.plot_a22_vm(runs, 0.3)
    ar, res = _records(pairs, mu=0.3)
    offsets = fig.axes[0].collections[0].get_offsets()
    assert np.array_equal(offsets, [[r["admittance"][1][1], r["vm_worst"]] for r in res])
    plt.close(fig)
    fig = F.plot_friction_admittance(runs)
    lower = fig.axes[1]
    _, fr = _records(pairs, "friction")
    assert _line(lower, "μ_max of the admittance")[1].tolist() == [r["mu_max"] for r in fr]
    assert _line(lower, "μ_max of the velocity A (μ = 0.3)")[1].tolist() == [r["mu_max"] for r in res]
    plt.close(fig)


def test_compliance_centres_are_drawn_where_the_records_put_them():
    pairs = _fake_pairs(ars=(1.0, 2.0, 4.0))
    fig = F.plot_cc_on_pegs(F.Runs("rect", pairs), 0.3, ars=(1, 2, 4))
    ar, res = _records(pairs, mu=0.3)
    dots = [ln for ln in fig.axes[0].lines if ln.get_label() == "compliance centre"]
    got = [(float(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in dots]
    want = [(1.8 * k + r["compliance_center"][0], r["compliance_center"][1])
            for k, r in enumerate(res)]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    hollow = [ln.get_markerfacecolor() == "none" for ln in dots]
    assert hollow == [r["status"] != "optimal" for r in res]
    plt.close(fig)


def test_cross_plot_draws_the_data_it_is_given():
    data = {"velocity, designed at μ = 0.3": (np.array([1.0, 2.0]), np.array([0.5, 0.6])),
            "maximised friction": (np.array([1.0, 2.0]), np.array([0.9, 1.0]))}
    fig = F.plot_cross(_fake_runs(), 0.3, data=data)
    for label, (x, y) in data.items():
        gx, gy = _line(fig.axes[0], label)
        assert gx.tolist() == x.tolist() and gy.tolist() == y.tolist()
    plt.close(fig)


@pytest.fixture(scope="module")
def rect_runs():
    """Committed rect runs at AR 2, 6 and 10 (every μ, objective and variant)."""
    return F.load_runs("rect", select=lambda s: s.ar in (2.0, 6.0, 10.0))


def test_cross_evaluation_recomputes_each_design_at_the_lower_mu(rect_runs):
    fig = F.plot_cross(rect_runs, 0.3)
    ax = fig.axes[0]
    for mu_d in F.MUS:
        x, y = _line(ax, f"velocity, designed at μ = {mu_d:g}")
        assert x.tolist() == [2.0, 6.0, 10.0]
        want = [recompute(rect_runs.record(a, mu_d), 0.3)["vm_worst"] for a in x]
        np.testing.assert_allclose(y, want, rtol=1e-12)
        if mu_d == 0.3:      # at its own μ, the record's value
            assert y.tolist() == [rect_runs.record(a, 0.3)["result"]["vm_worst"] for a in x]
    x, y = _line(ax, "maximised friction")
    assert y.tolist() == [rect_runs.record(a, 0.3, "friction")["result"]["vm_worst"] for a in x]
    plt.close(fig)


def test_velocity_detail_bars_are_the_vertex_discrepancies(rect_runs):
    """The bars are |v − v_i| at the peg vertices, at the dominating configuration; the
    motion drawn is the one the optimiser evaluated (its Vm is the record's worst)."""
    from admlib.configs import ConfigSet
    from admlib.geometry import Task
    from admlib.metric import ideal_twist, velocity_metric
    from admlib.motion import resolve_motion
    fig = F.plot_velocity_detail(rect_runs, ars=(2.0, 10.0), mu=0.3)
    bars = [p.get_height() for p in fig.axes[0].patches]
    want = []
    for ar in (2.0, 10.0):
        rec = rect_runs.record(ar, 0.3)
        task = Task.from_json(rec["task"])
        dom = rec["result"]["dominating"]
        q = np.array(dom["q"], float)
        cs = ConfigSet.from_ids(task, [dom["state"]], q[None], "velocity")
        A = np.array(rec["result"]["admittance"], float)
        t = resolve_motion(A[None], cs.wn, cs.wt, cs.nc, task.t0, task.mu).t[0, 0]
        ti = ideal_twist(task, q)
        assert float(velocity_metric(t, ti, task.peg)) == pytest.approx(rec["result"]["vm_worst"],
                                                                       rel=1e-9)
        d = t - ti                               # vertex velocity difference, world frame
        R = np.array([[math.cos(q[2]), -math.sin(q[2])], [math.sin(q[2]), math.cos(q[2])]])
        want += [float(np.hypot(*(R @ (d[:2] + d[2] * np.array([-p[1], p[0]])))))
                 for p in task.peg]
    np.testing.assert_allclose(bars, want, rtol=1e-9, atol=1e-12)
    plt.close(fig)


def test_dominating_plot_puts_each_run_on_its_state():
    pairs = _fake_pairs()
    fig = F.plot_dominating(F.Runs("rect", pairs))
    ax = fig.axes[0]
    order = [t.get_text() for t in ax.get_yticklabels()]
    assert sorted(order) == ["E3-V3", "E7-V4"]
    for j, mu in enumerate(F.MUS):
        ar, res = _records(pairs, mu=mu)
        x, y = _line(ax, f"μ = {mu:g}")
        assert x.tolist() == ar
        rows = np.round(y - (j - 1) * 0.12).astype(int)
        assert [order[k] for k in rows] == [r["dominating"]["state"] for r in res]
    # the two drawings: the most frequent single-point dominating states
    assert [a.get_title().split(",")[0] for a in fig.axes[1:3]] == [f"(a) {order[0]}",
                                                                    f"(b) {order[1]}"]
    plt.close(fig)


def test_data_plots_carry_axis_labels_units_and_legends():
    r = _fake_runs()
    for fig in (F.plot_vm(r), F.plot_admittance(r, 0.5), F.plot_ycc(r), F.plot_no2p(r, 0.7),
                F.plot_a12_a23(r), F.plot_component(r, "a22", 0.3)):
        ax = fig.axes[0]
        assert ax.get_xlabel() == "aspect ratio L/W"
        assert ax.get_ylabel()
        assert ax.get_legend() is not None and len(ax.get_legend().get_texts()) >= 2
        plt.close(fig)


def test_runs_table_is_sorted_by_ar_and_reads_the_admittance():
    r = _fake_runs(ars=(3.0, 1.0, 2.0))
    T = r.table(0.3)
    assert T["ar"].tolist() == [1.0, 2.0, 3.0]
    assert np.allclose(T["a13"], [-0.34, -0.35, -0.33])   # k follows the given order
    assert np.allclose(T["ycc"], T["a13"] / T["a33"])
    assert r.record(2.1, 0.3) is r.record(2.0, 0.3)


def test_a_failed_record_is_not_a_run_to_draw():
    spec, rec = _fake_pairs()[0]
    failed = {"result": {"status": "failed", "error": "boom"}}
    with pytest.raises(ValueError, match="rect AR 1 μ 0.3 velocity: a failed run"):
        F.Runs("rect", [(spec, failed)])


def test_comparison_table_has_the_theory_rows_and_this_data():
    pairs = _fake_pairs()
    md = F.comparison_markdown(F.Runs("rect", pairs))
    for key in ("plateau, μ 0.3", "dominating states", "discontinuity", "optimality gap", "0.55"):
        assert key in md
    _, res = _records(pairs, mu=0.7)          # the longest peg is the plateau here
    assert f"| worst Vm plateau, μ 0.7 (AR ≥ 10) | 0.75 | {res[-1]['vm_worst']:.3f} (range" in md


# ---------------------------------------------------------------------------
# Missing and corrupt runs
# ---------------------------------------------------------------------------
def test_missing_runs_raise_and_name_them(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"600 of 600 tri runs are missing.*tri AR 0.2 μ 0.3 velocity"):
        F.load_runs("tri", tmp_path)
    runs = F.load_runs("tri", tmp_path, allow_missing=True)
    assert len(runs) == 0 and len(runs.missing) == 600 and runs.allow_missing


def _texts(fig):
    return " ".join(t.get_text() for ax in fig.axes for t in ax.texts)


def test_allow_missing_travels_with_the_data_not_in_a_module_flag(tmp_path):
    tolerant = F.load_runs("tri", tmp_path, allow_missing=True)
    fig = F.plot_vm(tolerant)
    assert "no cached runs yet" in _texts(fig) and "no velocity runs at μ 0.3 for tri" in _texts(fig)
    plt.close(fig)
    # the same kind of call on strict data, after the tolerant one: not a placeholder
    with pytest.raises(F.NoData, match="no velocity runs at μ 0.3 for tri"):
        F.plot_vm(F.Runs("tri", []))
    with pytest.raises(FileNotFoundError):
        F.load_runs("tri", tmp_path)
    md = F.comparison_markdown(tolerant)
    assert md.startswith("*(no cached runs yet")
    with pytest.raises(F.NoData):
        F.comparison_markdown(F.Runs("tri", []))


def test_a_missing_kind_of_run_is_a_placeholder_only_in_allow_missing_mode():
    pairs = _fake_pairs(kinds=(("velocity", True, F.MUS),))      # no friction runs
    with pytest.raises(F.NoData, match="no friction runs"):
        F.plot_friction_admittance(F.Runs("rect", pairs))
    plt.close("all")
    mine = plt.figure()                                            # the caller's own figure
    fig = F.plot_friction_admittance(F.Runs("rect", pairs, allow_missing=True))
    assert "no friction runs at μ 0.3" in _texts(fig)
    assert plt.get_fignums() == [mine.number, fig.number]          # the half-drawn one closed
    plt.close("all")


def test_allow_missing_does_not_swallow_other_errors():
    pairs = _fake_pairs()
    pairs[0][1]["result"]["compliance_center"] = None          # a broken record, not a missing one
    runs = F.Runs("rect", pairs, allow_missing=True)
    with pytest.raises(TypeError):
        F.plot_vm(runs)
    with pytest.raises(KeyError, match="no_such_column"):
        F.plot_component(_fake_runs(allow_missing=True), "no_such_column")
    pairs = _fake_pairs()
    pairs[1][1]["result"]["admittance"] = [[1.0]]               # malformed
    with pytest.raises(IndexError):
        F.plot_admittance(F.Runs("rect", pairs, allow_missing=True))


def test_a_corrupt_record_is_an_error_naming_the_file_even_in_allow_missing_mode(tmp_path):
    spec = F.shape_specs("rect")[0]
    p = record_path(spec, tmp_path)
    p.parent.mkdir(parents=True)
    p.write_text('{"schema": "admlib.run/1", "trunc')
    for kw in ({}, {"allow_missing": True}):
        with pytest.raises(RecordError, match=re.escape(p.name) + ": unreadable run record"):
            F.load_runs("rect", tmp_path, **kw)
    good = next((REPO / "data" / "runs" / "rect" / "velocity").glob("rect-ar00.20-mu0.30-*.json"))
    rec = json.loads(good.read_text())
    rec["result"]["vm_worst"] = "high"                           # schema-invalid
    p.write_text(dumps(rec))
    with pytest.raises(RecordError, match=re.escape(p.name) + ": record result.vm_worst"):
        F.load_runs("rect", tmp_path, allow_missing=True)


def test_a_run_not_cached_is_a_missing_run_through_the_chapter_six_chain(tmp_path):
    with pytest.raises(FileNotFoundError, match="1 of 1 rect runs"):
        F.load_run("rect", 6.0, 0.3, data_dir=tmp_path)
    rec = F.load_run("rect", 6.0, 0.3, data_dir=tmp_path, allow_missing=True)
    assert isinstance(rec, F.MissingRun) and "rect AR 6 μ 0.3 velocity" in str(rec)
    assert str(tmp_path) in str(rec)
    dom = F.dominating_single_state(rec)
    sd = F.surface(rec, dom)
    assert dom is rec and sd is rec
    for fig in (F.plot_surface(sd), F.plot_corners(rec, dom), F.plot_compliance_center(rec),
                F.plot_instant_centres(rec)):
        assert "rect AR 6 μ 0.3 velocity is not cached" in _texts(fig)
        plt.close(fig)
    assert F.surface_summary([sd]).count("\n") == 1              # the header only


# ---------------------------------------------------------------------------
# Surfaces (chapter 6)
# ---------------------------------------------------------------------------
def test_surface_of_a_record_is_the_library_surface_with_the_records_extremals(rect_runs):
    from admlib.surfaces import vm_surface
    rec = rect_runs.record(6.0, 0.3)
    sid = F.dominating_single_state(rec)
    sd = F.surface(rec, sid, n_delta=7, n_theta=5)
    task, A = F.runs.record_task(rec)
    lib = vm_surface(task, A, sid, 7, 5)
    assert np.array_equal(sd["vm"], lib.vm) and np.array_equal(sd["feasible"], lib.feasible)
    vel = [e for e in rec["extremals"] if e["use"] == "velocity" and e["state"] == sid]
    assert vel and sd["state_vm_worst"] == max(e["vm"] for e in vel)
    assert sd["rec_vm_worst"] == rec["result"]["vm_worst"]
    row = F.surface_summary([sd]).splitlines()[-1]
    assert row.startswith(f"| rect | {sid} | {lib.max_feasible():.3f} |")
    plt.close(F.plot_surface(sd))


# ---------------------------------------------------------------------------
# Manifest and notebooks
# ---------------------------------------------------------------------------
def test_smoke_specs_are_few_and_fast():
    s = F.smoke_specs("stake")
    assert len(s) == 6 * len(F.SMOKE_AR)
    assert {x.generations for x in s} == {F.SMOKE_GENERATIONS}


def _required_numbers():
    out = [f"1.{k}" for k in range(2, 8)] + [f"2.{k}" for k in range(1, 8)]
    out += [f"3.{k}" for k in range(1, 18)] + [f"4.{k}" for k in range(1, 17)]
    out += [f"5.{k}" for k in range(1, 17)] + [f"6.{k}" for k in range(1, 13)]
    out += [f"{L}.{k}" for L in "ABC" for k in range(1, 13)] + ["D.2", "D.3", "D.4"]
    out += [f"8.{k}" for k in range(1, 18)] + [f"9.{k}" for k in range(1, 8)]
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
    keys = re.findall(r'^\s*show\(.*?, "([^"]+)"(?:, animation=.*)?\)\s*$', src, re.M)
    shown = [F.figure(k, shape.group(1) if shape else None).stem for k in keys]
    mine = [r.stem for r in F.manifest_rows() if r.notebook == nb.stem]
    assert sorted(shown) == sorted(mine)


def test_run_notebooks_refuses_undeclared_parameters(tmp_path):
    with pytest.raises(ValueError, match="01-introduction.ipynb does not declare the parameters "
                                         "bogus in its parameters cell"):
        F.run_notebooks(["01"], figures_dir=tmp_path, out_dir=tmp_path, allow_missing=True,
                        parameters={"bogus": 1})
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="02-method.ipynb does not declare the parameters shape"):
        F.run_notebooks(["02"], figures_dir=tmp_path, out_dir=tmp_path, allow_missing=True,
                        parameters={"shape": "tri"})


def test_show_writes_figures_only_at_commit(tmp_path, capsys):
    """A chapter's figures reach figures_dir only at ``show.commit()``, its last cell: a
    notebook that fails half-way leaves no partial set (issue 18 item 10).  Each figure is
    shown as HTML with its caption as alt text and at its own size."""
    figs = tmp_path / "figures"
    show = F.Show(figs)
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1])
    assert show(fig, "1.2") is None                       # no repr in the notebook
    html = capsys.readouterr().out
    assert not figs.exists()
    assert sorted(p.name for p in show.staging.iterdir()) == ["fig-1-2-contact-state.pdf",
                                                              "fig-1-2-contact-state.png"]
    png = show.staging / "fig-1-2-contact-state.png"
    assert F.png_size(png) == (450, 300)                  # 3 × 2 in at 150 dpi
    row = F.figure("1.2")
    page = F.figure_html(row, png)
    assert f'alt="Fig 1.2: {row.caption}"' in page and "width: 288px; max-width: 100%" in page
    assert "HTML object" in html or "IPython.core.display.HTML" in html
    staging = show.staging
    moved = show.commit()
    assert sorted(p.name for p in figs.iterdir()) == sorted(p.name for p in moved)
    assert len(moved) == 2 and not staging.exists()


def test_show_abandoned_before_commit_leaves_no_staging_folder():
    """A chapter that stops before its last cell leaves no temporary folder behind."""
    import gc
    show = F.Show()
    fig, ax = plt.subplots(figsize=(3, 2))
    show(fig, "1.2")
    staging = show.staging
    assert any(staging.iterdir())
    del show
    gc.collect()
    assert not staging.exists()


def test_figure_keys_resolve_to_one_manifest_row():
    assert F.figure("2.1").stem == "fig-2-1-flowchart"
    assert F.figure("vm", "stake").stem == "fig-5-11-vm-stake"
    assert F.figure("velocity-detail", "rect").number == "3.13"
    with pytest.raises(KeyError, match="no figure 'velocity-detail' in chapter 4"):
        F.figure("velocity-detail", "tri")
    with pytest.raises(KeyError, match="no figure '9.9'"):
        F.figure("9.9")


# ---------------------------------------------------------------------------
# Drawing helpers (admlib.figures.drawing)
# ---------------------------------------------------------------------------
def test_drawing_helpers_draw_the_parts_where_they_are():
    import matplotlib
    task = stake_task(6)
    an = analyse(task)
    ax = F.draw_task(task)
    assert np.array_equal(ax.patches[0].get_xy()[:-1], task.fixed)       # closed polygons
    assert np.array_equal(ax.patches[1].get_xy()[:-1], task.peg)           # assembled: q = 0
    labels = {t.get_text() for t in ax.texts}
    assert {f"V{k + 1}" for k in range(len(task.fixed))} <= labels
    assert {f"E{k + 1}" for k in range(len(task.peg))} <= labels
    s = an.state("V4-E1 E6-V3")
    q = an.velocity.q[an.velocity.ids.index(s.id)]
    ax = F.draw_configuration(task, s.id, q)
    peg = task.peg @ rot2(q[2]).T + q[:2]
    np.testing.assert_allclose(ax.patches[1].get_xy()[:-1], peg, atol=1e-12)
    dots = np.array([[ln.get_xdata()[0], ln.get_ydata()[0]] for ln in ax.lines])
    # the two contact points: fixed vertex V4 (on the peg edge) and peg vertex V3 (on E6)
    np.testing.assert_allclose(dots[0], task.fixed[3], atol=1e-9)
    np.testing.assert_allclose(dots[1], peg[2], atol=1e-9)
    ax = F.draw_extremals(task, an.state("E3-V3"), an.constraint)
    assert isinstance(ax, matplotlib.axes.Axes)
    assert len(ax.patches) == 1 + an.constraint.ids.count("E3-V3")
    assert ax.get_aspect() == 1.0
    plt.close("all")


# ---------------------------------------------------------------------------
# The chapters' findings, computed (issue 18 item 15)
# ---------------------------------------------------------------------------
def _rising_runs(vm_of_ar, two_point_from=4.0):
    """Synthetic velocity runs, AR 2–6, every μ on the bound LB = Vm(AR), a two-point
    state dominating from ``two_point_from``; a33 jumps (×10, ÷10) on the long pegs."""
    ars = (2.0, 3.0, 4.0, 5.0, 6.0)
    pairs = []
    for spec, rec in _fake_pairs(ars=ars):
        r = rec["result"]
        if (spec.objective, spec.two_point) != ("velocity", True):
            pairs.append((spec, rec))
            continue
        r["status"] = "optimal"
        r["vm_worst"] = r["vm_lower_bound"] = vm_of_ar(spec.ar)
        r["admittance"][2][2] = 0.2 * (10.0 if spec.ar in (5.0,) else 1.0)
        r["dominating"]["state"] = "V4-E2 E6-V4" if spec.ar >= two_point_from else "E3-V3"
        pairs.append((spec, rec))
    return F.Runs("rect", pairs)


def test_vm_findings_state_the_rise_with_the_datas_numbers():
    runs = _rising_runs(lambda a: {2.0: 0.5, 3.0: 0.45, 4.0: 0.44, 5.0: 0.5, 6.0: 0.6}[a])
    md = F.vm_markdown(runs)
    assert "- μ 0.3: lowest 0.440 at AR 4, then up to 0.600 at AR 6; over these 3 aspect ratios" in md
    assert "a two-point state dominates at 3 (V4-E2 E6-V4) and Vm equals LB at 3." in md
    flat = F.vm_markdown(_rising_runs(lambda a: 0.5 - 0.01 * a))
    assert "lowest" not in flat and "does not rise again" in flat


def test_component_findings_count_the_jumps_where_vm_rises():
    runs = _rising_runs(lambda a: {2.0: 0.5, 3.0: 0.45, 4.0: 0.44, 5.0: 0.5, 6.0: 0.6}[a])
    # rise from AR 4 (below AR 10, so the long-peg window AR ≥ 10 is used: too few runs)
    assert "fewer than two runs" in F.components_markdown(runs)


def test_comparison_merges_equal_plateaus_and_says_why():
    runs = _rising_runs(lambda a: 0.5 + 0.01 * a)
    md = F.comparison_markdown(runs)
    assert md.count("worst Vm") == 1 and "at every μ: the lower bound LB, which does not depend on μ" in md
