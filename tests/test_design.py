"""What to build (admlib/design.py; issue 18 items 5–6): the compliance centre and
principal compliances, physical units, the three line dampers that realise A⁻¹, the
rollout check's warnings, the binding configurations of an infeasible record, and the
``design`` command."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from admlib.cli import main
from admlib.design import (_warnings, binding, line_dampers, physical, principal, realised)
from admlib.records import read_record
from admlib.screws import admittance_from_params, twist_at, wrench

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "data" / "runs"


def _record(shape, ar, mu=0.3, objective="velocity"):
    return read_record(sorted((RUNS / shape / objective).glob(
        f"{shape}-ar{ar:05.2f}-mu{mu:.2f}-*.json"))[0])


RECORDS = [("rect", 6.0, True), ("rect", 18.0, True), ("tri", 3.0, True),
           ("stake", 6.0, True), ("stake", 15.0, False)]


@pytest.mark.parametrize("shape,ar,fits", RECORDS)
def test_three_line_dampers_realise_the_inverse_admittance(shape, ar, fits):
    """Σ kᵢ·wᵢ·wᵢᵀ = A⁻¹ to 1e-12, each wᵢ the wrench of a unit force along a line
    (fx, fy, p×f), kᵢ > 0, the lines inside the default envelope where the family allows
    (the stake AR 15 A, whose compliance centre is 9.6 W down, needs lines 3.08 W out:
    then the design says so)."""
    rec = _record(shape, ar)
    A = np.array(rec["result"]["admittance"])
    d = line_dampers(A)
    inv = np.linalg.inv(A)
    assert np.abs(realised(d) - inv).max() <= 1e-12 * np.abs(inv).max()
    for x in d:
        assert x.k > 0 and np.hypot(*x.u) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(x.wrench, wrench(x.u, x.p), rtol=0, atol=1e-15)
        # the anchor is the point of the line nearest the top-centre
        assert np.dot(x.p, x.u) == pytest.approx(0.0, abs=1e-12)
    far = max(np.hypot(*x.p) for x in d)
    assert bool(far <= 1.5 + 1e-9) is fits
    if not fits:
        from admlib.design import design
        dd = design(rec, rollouts=0)
        assert dd["envelope"]["fits"] is False
        assert any("do not all pass within the envelope" in w for w in dd["warnings"])
    # the dampers resist each twist with the wrench −A⁻¹·t: so t = A·w, the control law
    t = np.array([0.3, -1.0, 0.2])
    w = -sum(x.k * np.dot(x.wrench, t) * x.wrench for x in d)
    np.testing.assert_allclose(A @ -w, t, rtol=0, atol=1e-12)


def test_dampers_of_random_admittances_and_a_small_envelope():
    rng = np.random.default_rng(3)
    for p in rng.normal(size=(5, 5)):
        A = admittance_from_params(p)
        d = line_dampers(A, radius=0.5)
        inv = np.linalg.inv(A)
        assert np.abs(realised(d) - inv).max() <= 1e-12 * np.abs(inv).max()


def test_principal_compliances_at_the_compliance_centre():
    """At the centre a force causes no rotation and a moment no translation (a force
    through the centre only translates the peg), and the translational block's
    eigenvalues are the principal compliances."""
    A = admittance_from_params([0.3, -0.2, -0.5, 0.1, -1.0])
    pr = principal(A)
    c = pr["center"]
    Ac = pr["at_center"]
    np.testing.assert_allclose(Ac[:2, 2], 0.0, atol=1e-14)
    for f in ([1.0, 0.0], [0.0, 1.0], [0.6, -0.8]):
        t = A @ wrench(f, c)                        # a force through the centre
        assert t[2] == pytest.approx(0.0, abs=1e-14)
    t = A @ np.array([0.0, 0.0, 1.0])               # a pure moment: the centre stays put
    np.testing.assert_allclose(twist_at(t, c)[:2], 0.0, atol=1e-14)
    np.testing.assert_allclose(sorted(pr["translational"]), np.linalg.eigvalsh(Ac[:2, :2]))
    assert pr["rotational"] == pytest.approx(A[2, 2])


def test_physical_units_keep_the_power():
    """Twist and wrench in physical units (mm/s, rad/s; N, N·mm) from task units: the
    power w·t scales by F0·v0 and t = A_phys·w holds."""
    A = admittance_from_params([0.3, -0.2, -0.5, 0.1, -1.0])
    W, v0, F0 = 12.0, 25.0, 40.0
    w = np.array([0.4, -1.0, 0.3])                   # F0, F0, F0·W
    t = A @ w                                         # v0, v0, v0/W
    w_p = w * [F0, F0, F0 * W]
    t_p = t * [v0, v0, v0 / W]
    np.testing.assert_allclose(physical(A, W, v0, F0) @ w_p, t_p, rtol=1e-13)
    assert w_p @ t_p == pytest.approx(F0 * v0 * (w @ t), rel=1e-13)


def test_warnings_name_a_jam_leaving_the_bounds_and_an_envelope_miss():
    d = {"envelope": {"fits": False, "farthest_anchor_w": 2.3, "radius_w": 1.5},
         "status": "optimal",
         "rollouts": {"design": {"assembled": 20, "jammed": 3, "stalled": 1,
                                 "out_of_bounds": 0, "step_limit": 0, "left_bounds": 2,
                                 "starts": 24}}}
    w = _warnings(d)
    assert any("farthest anchor is 2.3 W" in x for x in w)
    assert "the design did not assemble 4 of 24 starts (3 jammed, 1 stalled)" in w
    assert "the design left the bounds on 2 of 24 starts" in w
    d["rollouts"]["design"].update(assembled=24, jammed=0, stalled=0, left_bounds=0)
    d["envelope"]["fits"] = True
    assert _warnings(d) == []


def test_binding_configurations_of_an_infeasible_record():
    """Item 6: the tri AR 0.4 μ 0.7 record (invalid motions and 821 certification
    violations) names its binding states and configurations."""
    rec = read_record(RUNS / "tri" / "velocity" / "tri-ar00.40-mu0.70-5daac38a8b5fcde0.json")
    assert rec["result"]["status"] == "infeasible"
    b = binding(rec)
    n_bad = sum(e["use"] != "velocity" and (e["margin"] is None or e["margin"] < 0.01)
                for e in rec["extremals"])
    assert sum(x["count"] for x in b if x["source"] == "extremal") == n_bad > 0
    assert sum(x["count"] for x in b if x["source"] == "certification") == \
        rec["certification"]["violations"]
    assert {x["state"] for x in b} <= set(rec["constraint_states"])
    assert b[0]["margin"] is None and len(b[0]["q"]) == 3


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_design_command_prints_what_to_build_and_draws_it(capsys, tmp_path):
    f = sorted((RUNS / "rect" / "velocity").glob("rect-ar06.00-mu0.30-*.json"))[0]
    png = tmp_path / "d.png"
    rc, out, err = _run(capsys, "design", f, "--rollouts", 4, "--plot", png, "--width-mm", 20)
    assert rc == 0 and err == ""
    assert "A (task units" in out and "compliance centre (-0, -1.799) W = (-0, -35.99) mm" in out
    assert "peg width W = 20 mm" in out and "three line dampers" in out
    assert "rollout check (4 random starts)" in out and "  rcc " in out
    assert "0.10897874667088903" not in out and "0.09591944089555691" not in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    first = hashlib.sha256(png.read_bytes()).hexdigest()
    rc, out2, _ = _run(capsys, "design", f, "--rollouts", 0, "--plot", png, "--width-mm", 20,
                       "--json")
    d = json.loads(out2)
    assert rc == 0 and hashlib.sha256(png.read_bytes()).hexdigest() == first
    assert d["center_mm"] == [-0.0, -35.99] and d["realised_error"] < 1e-12
    assert d["rollouts"] is None and len(d["dampers"]) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.png"]


def test_design_command_bad_input(capsys, tmp_path):
    f = sorted((RUNS / "rect" / "velocity").glob("rect-ar06.00-mu0.30-*.json"))[0]
    rc, out, err = _run(capsys, "design", f, "--width-mm", -1, "--rollouts", 0)
    assert (rc, out) == (2, "") and err == "error: width_mm must be a finite number > 0, got -1.0\n"
    rc, out, err = _run(capsys, "design", f, "--plot", tmp_path / "no" / "d.png")
    assert rc == 2 and "--plot" in err and "does not exist" in err
    assert list(tmp_path.iterdir()) == []
