"""admlib.figures.insertion_stats: the chapter-8 statistics against references this
repository did not write (scipy's Wilson interval and binomial test), and the paired
and engine tables on synthetic rollout files whose answers are known by construction."""
import math
from dataclasses import asdict

import numpy as np
import pytest
from scipy.stats import binomtest

from admlib.figures import insertion_stats as S
from admlib.figures.insertion_data import MonteCarlo
from admlib.simulate.core import JAM_CAUSES, OUTCOMES, Settings
from admlib.simulate.montecarlo import RolloutSpec, spec_starts
from admlib.simulate.rollfile import COLUMNS, digest, starts_digest


@pytest.mark.parametrize("k,n", [(0, 1), (0, 20), (1, 20), (7, 10), (168, 300), (280, 300),
                                 (200, 200), (999, 1000), (3, 1000)])
def test_wilson_is_scipys_wilson_interval(k, n):
    lo, hi = S.wilson(k, n)
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_closed_form_at_zero_successes():
    """k = 0: the interval is [0, z²/(n + z²)], where the normal one collapses to a point."""
    z = S.Z95
    lo, hi = S.wilson(0, 50)
    assert lo == pytest.approx(0.0, abs=1e-15) and hi == pytest.approx(z * z / (50 + z * z), rel=1e-12)
    assert all(math.isnan(v) for v in S.wilson(0, 0))
    with pytest.raises(ValueError, match="k=5, n=3"):
        S.wilson(5, 3)


@pytest.mark.parametrize("b,c", [(0, 0), (0, 1), (1, 9), (5, 5), (12, 3), (0, 30), (40, 61)])
def test_mcnemar_is_the_exact_two_sided_binomial_test(b, c):
    ref = 1.0 if b + c == 0 else binomtest(b, b + c, 0.5, alternative="two-sided").pvalue
    assert S.mcnemar_exact(b, c) == pytest.approx(ref, rel=1e-12)
    assert S.mcnemar_exact(b, c) == S.mcnemar_exact(c, b)


def test_paired_counts_the_discordant_starts():
    a = np.array([1, 1, 0, 0, 1, 0], bool)
    b = np.array([1, 0, 1, 1, 1, 0], bool)
    r = S.paired(a, b)
    assert (r["both"], r["only_a"], r["only_b"], r["neither"], r["n"]) == (2, 1, 2, 1, 6)
    assert r["p"] == pytest.approx(binomtest(1, 3).pvalue)
    with pytest.raises(ValueError, match="same starts"):
        S.paired(a, b[:5])


def test_outcome_classes_map_both_engines_jam_words():
    for key, words in JAM_CAUSES.items():
        assert S.jam_cause(words) == key
    assert S.outcome_class(1, "one contact sticking (pivot)") == S.outcome_class(1, JAM_CAUSES["pivot"])
    assert S.outcome_class(3, "") == "out_of_bounds"
    with pytest.raises(ValueError, match="unknown jam reason 'wedged'"):
        S.jam_cause("wedged")


# ---------------------------------------------------------------------------
# Tables on synthetic files (the starts real, the outcomes set by hand)
# ---------------------------------------------------------------------------
def _doc(spec, outcome, reason, ambiguous=None, branch=None):
    n = len(outcome)
    q = spec_starts(spec)
    texts = sorted(set(reason))
    br = branch or ["slide"] * n
    P = {k: [0.0] * n for k, kind in COLUMNS.items() if kind.startswith("float")}
    P.update(outcome=[int(o) for o in outcome], left_bounds=[False] * n, events=[1] * n,
             ambiguous=[int(a) for a in (ambiguous if ambiguous is not None else [0] * n)],
             last_state=[0] * n, branch=[sorted(set(br)).index(b) for b in br],
             reason=[texts.index(r) for r in reason])
    P["time"] = [1.5] * n
    P["first_contact"] = [0.5] * n
    P["phi_max"] = [float(j % 7) for j in range(n)]
    return {"task": {"shape": spec.shape, "aspect_ratio": spec.ar, "mu": spec.mu,
                     "bounds": spec.task().bounds.to_json()},
            "admittance": {"kind": spec.admittance, "source": spec.admittance,
                           "matrix": np.eye(3).tolist()},
            "starts": {"n": n, "seed": spec.seed, "protocol": spec.protocol, "gap": spec.gap,
                       "digest": starts_digest(q)},
            "simulator": {"engine": spec.engine, "version": 2, "nominal_frame": spec.frame},
            "settings": asdict(Settings(nominal_frame=spec.frame)), "outcomes": list(OUTCOMES),
            "counts": {o: P["outcome"].count(j) for j, o in enumerate(OUTCOMES)},
            "tables": {"last_state": ["free"], "branch": sorted(set(br)), "reason": texts},
            "paths": P, "checksum": digest(P), "provenance": {"elapsed_s": 1.0}}


def _spec(kind, engine="quasistatic", n=10, frame="tool"):
    return RolloutSpec("rect", 6.0, 0.3, kind, n, 1, frame, engine)


@pytest.fixture()
def mc():
    """Velocity assembles the first 6 of 10 starts, friction all but start 0; MuJoCo
    (the first 5 starts) agrees with the velocity file but for start 1, a rest jam."""
    rest = JAM_CAUSES["rest"]
    vel = [0] * 6 + [1] * 4
    fri = [1] + [0] * 9
    mjv = [0, 1, 0, 0, 0]
    pairs = [(_spec("velocity"), _doc(_spec("velocity"), vel, [""] * 6 + [rest] * 4,
                                      ambiguous=[0, 1] + [0] * 8)),
             (_spec("friction"), _doc(_spec("friction"), fri, [rest] + [""] * 9)),
             (_spec("velocity", "mujoco", 5), _doc(_spec("velocity", "mujoco", 5), mjv,
                                                   ["", "two contacts at rest", "", "", ""]))]
    return MonteCarlo(pairs, "/nonexistent")


def test_paired_table_counts_starts_one_admittance_alone_assembles(mc):
    (r,) = [r for r in S.paired_table(mc) if r["engine"] == "quasistatic"]
    assert (r["kind"], r["only_a"], r["only_b"], r["both"], r["neither"]) == ("friction", 1, 4, 5, 0)
    assert r["p"] == pytest.approx(binomtest(1, 5).pvalue)


def test_agreement_compares_the_shared_starts_and_names_the_cause(mc):
    (g,) = S.agreement_table(mc)
    assert (g["n"], g["differ_outcome"], g["differ_assembled"], g["ambiguous_differ"]) == (5, 1, 1, 1)
    assert g["differ_class"] == 1
    assert g["causes"] == {("assembled (slide), ambiguous", "jammed: at rest on two contacts"): 1}


def test_agreement_refuses_files_that_do_not_share_their_starts(mc):
    spec = RolloutSpec("rect", 6.0, 0.3, "velocity", 5, 2, "tool", "mujoco")   # another seed
    d = _doc(spec, [0] * 5, [""] * 5)
    mc2 = MonteCarlo([(_spec("velocity"), mc.doc("rect", 6.0, 0.3, "velocity")), (spec, d)], "/x")
    with pytest.raises(ValueError, match="are not those of the task's other files"):
        S.agreement_table(mc2)


def test_files_that_pair_but_that_the_protocol_does_not_redraw():
    """Two files with the same count and digest, not the current protocol's: they pair
    row by row (the tables work), but no start can be redrawn (paths raise, or a
    non-strict set's path figures say so)."""
    from admlib.figures import insertion_paths as P2
    from admlib.figures import insertion_report as R
    docs = []
    for kind in ("velocity", "friction"):
        d = _doc(_spec(kind, n=4), [0, 1, 0, 0], ["", JAM_CAUSES["rest"], "", ""])
        d["starts"]["digest"] = "0123456789abcdef"          # an older protocol's starts
        docs.append((_spec(kind, n=4), d))
    mc = MonteCarlo(docs, "/x")
    assert mc.reproducible("rect", 6.0, 0.3) is False
    assert S.paired_table(mc)[0]["both"] == 3
    with pytest.raises(ValueError, match="not those the current start protocol draws"):
        mc.starts("rect", 6.0, 0.3)
    assert "redraws the starts of 0 of 1 tasks" in R.setting_markdown(mc)
    assert P2.drawable(mc, ("rect", 6.0, 0.3))                     # strict: let starts() raise
    lax = MonteCarlo(docs, "/x", strict=False)
    assert not P2.drawable(lax, ("rect", 6.0, 0.3))
    fig = P2.plot_paths(lax, "rect")
    assert "not those the current protocol draws" in fig.axes[0].texts[0].get_text()


def test_jam_table_splits_jams_by_cause_in_both_engines(mc):
    J = {(r["kind"], r["engine"]): r for r in S.jam_table(mc)}
    v = J[("velocity", "quasistatic")]
    assert (v["n"], v["jammed"], v["rest"], v["pivot"], v["ambiguous"]) == (10, 4, 4, 0, 1)
    m = J[("velocity", "mujoco")]
    assert (m["n"], m["jammed"], m["rest"]) == (5, 1, 1)


def test_task_table_has_wilson_intervals_and_times_from_contact(mc):
    T = {(r["kind"], r["engine"]): r for r in S.task_table(mc)}
    r = T[("velocity", "quasistatic")]
    assert (r["n"], r["assembled"], r["tfc_median"]) == (10, 6, 1.0)
    assert r["ci"] == S.wilson(6, 10)
    assert r["phi_p95"] == pytest.approx(np.percentile([j % 7 for j in range(10)], 95))


def test_report_states_the_tables_numbers_and_no_tracker(mc):
    from admlib.figures import insertion_report as R
    p = R.paired_markdown(mc)
    assert f"| rect AR 6 μ 0.3 | tool | 1 / 4 ({binomtest(1, 5).pvalue:.2g}) |" in p
    assert "significantly fewer (p < 0.05) on 0, significantly more on 0, and neither on 1" in p
    a = R.agreement_markdown(mc)
    assert "Of 1 task × admittance × frame cells (5 shared starts), 0 meet the criterion" in a
    assert ("| rect AR 6 μ 0.3 | velocity-selected | tool | 1/5 = 20.0 % | 20.0 % | 1 × "
            "quasi-static assembled (slide), ambiguous / MuJoCo jammed: at rest on two contacts |") in a
    s = R.success_markdown(mc, "tool")
    lo, hi = S.wilson(6, 10)
    assert f"6/10 = 60.0 % [{100 * lo:.1f} %, {100 * hi:.1f} %]" in s
    j = R.jam_markdown(mc)
    assert "| quasi-static | tool | velocity-selected | 10 | 4 |" in j
    text = p + a + s + j + R.verdict_markdown(mc)
    assert "issue" not in text.lower()


def test_a_jam_with_another_cause_differs_in_class_not_in_outcome():
    """Both engines jam start 0, the quasi-static one at rest on two contacts, MuJoCo on a
    sticking pivot: the outcome agrees, the outcome class does not."""
    rest = JAM_CAUSES["rest"]
    qs = _doc(_spec("velocity", n=4), [1, 0, 0, 0], [rest, "", "", ""])
    mj = _doc(_spec("velocity", "mujoco", 4), [1, 0, 0, 0],
              ["one contact sticking (pivot)", "", "", ""])
    mc = MonteCarlo([(_spec("velocity", n=4), qs), (_spec("velocity", "mujoco", 4), mj)], "/x")
    (g,) = S.agreement_table(mc)
    assert (g["differ_outcome"], g["differ_assembled"], g["differ_class"]) == (0, 0, 1)


def test_every_jam_without_progress_is_listed_with_its_state():
    from admlib.figures import insertion_report as R
    stuck = JAM_CAUSES["no_progress"]
    d = _doc(_spec("friction", n=4), [0, 1, 0, 1], ["", stuck, "", JAM_CAUSES["rest"]])
    mc = MonteCarlo([(_spec("friction", n=4), d)], "/x")
    (x,) = R.no_progress(mc)
    assert (x["kind"], x["frame"], x["start"], x["last_state"]) == ("friction", "tool", 1, "free")
    md = R.jam_markdown(mc)
    assert "Every jam by events without progress (1): rect AR 6 μ 0.3 friction-selected tool start 1" in md


def test_chapter_figures_draw_the_tables_numbers(mc):
    """Fig 8.16's cell is the agreement table's share; fig 8.15's bars are the paired
    table's discordant counts (velocity-only to the left); fig 8.17 stacks to 100 %."""
    from admlib.figures import insertion_plots as P
    from admlib.figures.base import plt
    fig = P.plot_agreement(mc)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "20" in texts and texts.count("not run") == 1           # friction: no MuJoCo file
    plt.close(fig)
    fig = P.plot_paired(mc)
    widths = sorted(p.get_width() for p in fig.axes[0].patches)
    assert widths == [-1.0, 4.0]
    plt.close(fig)
    fig = P.plot_outcomes(mc)
    tops = {}
    for p in fig.axes[0].patches:
        x = round(p.get_x() + p.get_width() / 2)
        tops[x] = max(tops.get(x, 0), p.get_y() + p.get_height())
    assert tops and all(v == pytest.approx(100.0) for v in tops.values())
    plt.close(fig)


def _lp_rest(task, A, q, mu, frame, touch):
    """Rest by scipy's LP: non-negative multiples of the cone edges w_n ± μ'·w_t of every
    pair within ``touch`` sum to −A⁻¹t0 (an enumeration this module does not use)."""
    from scipy.optimize import linprog

    from admlib.motion import contact_wrenches
    from admlib.screws import nominal_twist
    from admlib.simulate.pairs import task_pairs
    pr = task_pairs(task)
    g, lam = pr.gaps(np.asarray(q, float)[None])
    on = np.nonzero((np.abs(g[0]) <= touch) & (lam[0] >= -touch) & (lam[0] <= pr.length + touch))[0]
    pts, nrm = pr.contact_frames(np.repeat(np.asarray(q, float)[None], len(on), 0), on)
    wn, wt = contact_wrenches(pts, nrm)
    E = np.concatenate([wn + mu * wt, wn - mu * wt]).T
    b = -np.linalg.solve(A, nominal_twist(np.array([q[2]]), frame, task.t0)[0])
    res = linprog(np.zeros(E.shape[1]), A_eq=E, b_eq=b, bounds=[(0, None)] * E.shape[1],
                  method="highs")
    return res.status == 0


@pytest.mark.parametrize("frame", ["tool", "world"])
def test_rigid_rest_margin_agrees_with_an_lp_on_random_poses(frame):
    """The sign of rigid_rest_margin against scipy's LP on 300 poses of the rect AR 2 peg
    lowered onto the fixed part (every pair within 0.05 W counts), under random SPD
    admittances, at μ' 1: both answers occur."""
    from admlib.geometry import make_task
    task = make_task("rect", 2, 0.3)
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for _ in range(300):
        th = rng.uniform(-0.6, 0.6)
        x = rng.uniform(-1.2, 1.2)
        # a pose touching both chamfer lines: lowered until the peg meets the fixed part
        from admlib.geometry import penetration_depth
        lo, hi = 0.0, 6.0
        for _ in range(60):
            y = (lo + hi) / 2
            (lo, hi) = (y, hi) if penetration_depth(task, np.array([[x, y, th]]))[0] > 0 else (lo, y)
        q = np.array([x, hi, th])
        M = rng.normal(size=(3, 3))
        A = M @ M.T + 0.05 * np.eye(3)
        m = S.rigid_rest_margin(task, A, q, 1.0, frame, 0.05)
        if not math.isfinite(m) or abs(m) < 1e-6:
            continue
        rest = _lp_rest(task, A, q, 1.0, frame, 0.05)
        assert (m <= 0) == rest, (q, m)
        seen[rest] += 1
    assert seen[True] >= 5 and seen[False] >= 50, seen


def _cols(**kw):
    base = {"outcome": [0], "branch_text": [""], "ambiguous": [0], "reason_text": [""],
            "theta_final": [0.0], "time": [5.0], "x_final": [0.0], "y_final": [0.0]}
    base.update(kw)
    return {k: np.array(v, object if k.endswith("_text") else float) for k, v in base.items()}


def test_why_differ_names_each_class_from_the_two_files():
    from admlib.geometry import make_task
    from admlib.simulate.admittances import admittance
    jam, oob, step = (OUTCOMES.index(k) for k in ("jammed", "out_of_bounds", "step_limit"))
    task = make_task("rect", 2, 0.3)
    A = admittance(task, "friction")
    rest = dict(outcome=[jam], branch_text=["rest"], reason_text=[JAM_CAUSES["rest"]])
    why = lambda c, m: S.why_differ(task, A, 0.3, "tool", _cols(**c), _cols(**m), 0, 200.0)  # noqa: E731
    assert why({**rest, "theta_final": [math.pi / 4]},
               {"outcome": [oob], "theta_final": [math.pi / 4 + 0.002]}) == "chamfer45"
    assert why({**rest, "ambiguous": [2]}, {"outcome": [0]}) == "pessimistic"
    assert why(rest, {"outcome": [0], "penetration": [0.2]}) == "soft_move"
    assert why({"outcome": [oob], "time": [210.0]}, {"outcome": [step], "time": [200.0]}) == "time_limit"
    # a marginal rest (a simulator rest pose of the committed set: velocity A, rect AR 2
    # μ 0.3, world frame, start 162): rigid contacts hold it at μ but not at 0.9·μ
    vel = admittance(task, "velocity")
    q = [0.275219, 1.37905, -0.166854]
    assert S.rigid_rest_margin(task, vel, q, 0.3, "world", S.QS_TOUCH) <= 0
    assert S.rigid_rest_margin(task, vel, q, 0.27, "world", S.QS_TOUCH) > 0
    marg = dict(rest, x_final=[q[0]], y_final=[q[1]], theta_final=[q[2]])
    assert S.why_differ(task, vel, 0.3, "world", _cols(**marg), _cols(outcome=[0]), 0) \
        == "soft_marginal"
    # MuJoCo at rest on two contacts at rect AR 2's chamfers, where rigid contacts cannot
    # hold the peg under this A (a stopping pose of the committed set), and at a pose
    # where they can (the simulator's own rest there)
    mj_rest = dict(outcome=[jam], reason_text=["two contacts at rest"], penetration=[0.01])
    assert why({"outcome": [0]}, {**mj_rest, "x_final": [0.499], "y_final": [1.576],
                                  "theta_final": [-0.289]}) == "soft_rest"
    assert S.rigid_rest_margin(task, A, [0.499, 1.576, -0.289], 0.3, "tool", 0.03) > 0
    assert why({"outcome": [OUTCOMES.index("stalled")]}, {**mj_rest, "x_final": [0.0]}) == "other"
