"""The command line end to end (admlib/cli.py): task files, states, optimize, evaluate,
simulate --task, and the errors a user meets (exit status 2, one line, nothing written)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from admlib.cli import main
from admlib.geometry import Bounds, Task, TaskError, custom_task, make_task, rect_task
from admlib.records import check_task, read_record, read_task, validator

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _strict(text):
    """json.loads that refuses NaN and ±Infinity."""
    def bad(c):
        raise ValueError(f"non-strict JSON constant {c}")
    return json.loads(text, parse_constant=bad)


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# ---------------------------------------------------------------------------
# task: the task file of a thesis shape
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("shape,ar,mu", [("rect", 6, 0.3), ("tri", 3, 0.5), ("stake", 6, 0.7)])
def test_task_writes_a_valid_task_file(capsys, tmp_path, shape, ar, mu):
    rc, out, err = _run(capsys, "task", "--shape", shape, "--ar", ar, "--mu", mu)
    assert rc == 0 and err == ""
    doc = _strict(out)
    assert validator("task").is_valid(doc)
    assert check_task(doc) is doc
    assert doc == make_task(shape, ar, mu).to_json()
    f = tmp_path / "task.json"
    f.write_text(out)
    t = read_task(f)
    assert isinstance(t, Task) and t.mu == mu and t.shape == shape
    np.testing.assert_array_equal(t.peg, make_task(shape, ar).peg)


def test_task_file_round_trips_a_custom_part(capsys, tmp_path):
    f = tmp_path / "hex.json"
    f.write_text((EXAMPLES / "hexagon.json").read_text())
    rc, out, _ = _run(capsys, "task", "--task", f, "--mu", 0.5)
    assert rc == 0
    doc = _strict(out)
    assert doc["mu"] == 0.5 and doc["shape"] == "hexagon" and len(doc["peg"]) == 6


# ---------------------------------------------------------------------------
# states
# ---------------------------------------------------------------------------
TRI3 = ["V4-E2", "V6-E3", "E3-V3", "E4-V3", "E5-V3", "E6-V3", "V4-E2 E5-V3", "V6-E3 E4-V3"]


def test_states_table(capsys):
    rc, out, _ = _run(capsys, "states", "--shape", "tri", "--ar", 3)
    assert rc == 0
    for sid in TRI3:
        assert sid in out
    assert out.strip().splitlines()[-1].endswith("velocity extremals")


def test_states_json_from_shape_and_from_task_file_agree(capsys, tmp_path):
    rc, out, _ = _run(capsys, "states", "--shape", "rect", "--ar", 6, "--json")
    assert rc == 0
    data = json.loads(out)
    assert [d["id"] for d in data] == ["V4-E2", "V7-E4", "E3-V3", "E4-V3", "E6-V4", "E7-V4",
                                       "V4-E2 E6-V4", "V7-E4 E4-V3"]
    for d in data:
        assert set(d) == {"id", "kind", "delta", "theta", "extremals"}
        assert len(d["delta"]) == (1 if d["kind"] == "single" else 2)
        assert all(e["use"] in ("constraint", "velocity") and len(e["q"]) == 3
                   for e in d["extremals"])
    f = tmp_path / "rect6.json"
    f.write_text(json.dumps(rect_task(6).to_json()))
    rc, out2, _ = _run(capsys, "states", "--task", f, "--json")
    assert rc == 0 and json.loads(out2) == data


def test_states_of_the_examples(capsys):
    rc, out, _ = _run(capsys, "states", "--task", EXAMPLES / "pentagon.json", "--json")
    assert rc == 0
    ids = [d["id"] for d in json.loads(out)]
    rec = read_record(EXAMPLES / "pentagon.record.json")
    assert ids == rec["states"]


def test_states_bad_input(capsys):
    rc, _, err = _run(capsys, "states", "--shape", "rect", "--ar", -1)
    assert rc == 2 and "aspect_ratio must be > 0" in err
    with pytest.raises(SystemExit) as e:
        main(["states", "--shape", "hexagon", "--ar", "3"])
    assert e.value.code == 2


@pytest.mark.parametrize("argv,msg", [
    (["states"], "a task needs --shape and --ar, or --task FILE"),
    (["states", "--shape", "rect"], "a task needs --shape and --ar"),
    (["states", "--shape", "rect", "--ar", "6", "--task", "x.json"], "not both"),
])
def test_task_arguments_name_one_task(capsys, argv, msg):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2 and out == "" and msg in err


# ---------------------------------------------------------------------------
# bad task files: one clear error naming the field or vertex, exit 2, nothing written
# ---------------------------------------------------------------------------
def _hexagon():
    return json.loads((EXAMPLES / "hexagon.json").read_text())


def _with(**kw):
    d = _hexagon()
    for k, v in kw.items():
        if v is None:
            del d[k]
        else:
            d[k] = v
    return d


_H = _hexagon()
BAD_TASKS = {
    "non-convex peg": (_with(peg=[[0.5, 0], [-0.5, 0], [-0.5, -3], [0, -1], [0.5, -3]]),
                       "peg is not strictly convex at vertex V4 [0.0, -1.0]"),
    "clockwise peg": (_with(peg=_H["peg"][::-1]), "peg must be counter-clockwise"),
    "self-intersecting hole": (
        _with(fixed=_H["fixed"][:4] + [_H["fixed"][5], _H["fixed"][4]] + _H["fixed"][6:]),
        "fixed part is self-intersecting: edge E"),
    "missing field": (_with(peg=None), "task peg is missing"),
    "wrong type": (_with(mu="0.3"), "task mu must be of type number, got string '0.3'"),
    "wrong type in a vertex": (_with(peg=[[0.5, 0], [-0.5, "0"], [0, -3]]),
                               "task peg[1][1] must be of type number"),
    "peg wider than its hole": (
        _with(peg=[[0.6, 0], [-0.6, 0], [-0.6, -2.5], [-0.2, -3], [0.2, -3], [0.6, -2.5]]),
        "peg does not fit the hole at the assembled pose q = (0, 0, 0): vertex V1 [0.6, 0.0]"),
    "bounds outside the chamfer": (
        _with(bounds={"x_tip": 2.6, "y_tip": 24.5, "theta": 0.05}),
        "bounds.x_tip [-2.6, 2.6] reach outside the chamfer: the hole's mouth spans x in "
        "[-2.5, 2.5]"),
    "not JSON": ("{peg: [", "unreadable task file"),
}


@pytest.mark.parametrize("kind", list(BAD_TASKS))
@pytest.mark.parametrize("command", ["task", "states", "optimize", "evaluate", "simulate"])
def test_bad_task_file(capsys, tmp_path, kind, command):
    doc, msg = BAD_TASKS[kind]
    f = tmp_path / "bad.json"
    f.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    out_file = tmp_path / "R.json"
    argv = {"task": ["task", "--task", f],
            "states": ["states", "--task", f],
            "optimize": ["optimize", "--task", f, "--out", out_file],
            "evaluate": ["evaluate", EXAMPLES / "hexagon.record.json", "--task", f, "--json"],
            "simulate": ["simulate", "--task", f, "--starts", 3, "--admittance", "identity"],
            }[command]
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    assert out == ""
    assert not out_file.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {f}: ")
    assert msg in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


def test_peg_wider_than_hole_and_bounds_outside_chamfer_are_rejected_by_the_api():
    with pytest.raises(TaskError, match=r"peg does not fit the hole .* vertex V\d"):
        custom_task([[0.6, 0], [-0.6, 0], [-0.6, -6], [0.6, -6]], rect_task(6).fixed)
    with pytest.raises(TaskError, match=r"bounds\.x_tip \[-2\.6, 2\.6\] reach outside the chamfer"):
        rect_task(6, bounds=Bounds(x_tip=2.6))
    with pytest.raises(TaskError, match=r"bounds\.x_tip \[-1, 2\.6\]"):
        rect_task(6).replace(bounds=Bounds(x_tip=(-1.0, 2.6)))
    # inside the mouth, and the tri peg that touches its conformable notch, are fine
    assert rect_task(6, bounds=Bounds(x_tip=2.4)).bounds.x_tip == (-2.4, 2.4)
    assert make_task("tri", 3).clearance == 0.0


# ---------------------------------------------------------------------------
# optimize and evaluate end to end
# ---------------------------------------------------------------------------
def test_optimize_task_file_writes_an_optimal_record(capsys, tmp_path):
    out_file = tmp_path / "R.json"
    rc, out, err = _run(capsys, "optimize", "--task", EXAMPLES / "hexagon.json", "--out", out_file)
    assert rc == 0 and err == f"wrote {out_file}\n"
    assert out.startswith("hexagon AR 3 μ 0.3 velocity: optimal, vm_worst ")
    assert "compliance centre" in out and "three line dampers" in out
    rec = read_record(out_file)
    assert rec["result"]["status"] == "optimal"
    from admlib.run import summary
    assert out.endswith("what the record has shown:\n" + summary(rec) + "\n")
    assert "certified for μ ≤ 0.3" in out and "over the certificate's" in out
    assert rec["task"] == _hexagon()
    committed = read_record(EXAMPLES / "hexagon.record.json")
    assert rec["result"]["vm_worst"] == pytest.approx(committed["result"]["vm_worst"], abs=1e-9)
    assert rec["states"] == committed["states"]


@pytest.mark.parametrize("extra,objective,two_point", [
    ([], "velocity", True),
    (["--objective", "friction"], "friction", True),
    (["--no-two-point"], "velocity", False),
])
def test_optimize_out(capsys, tmp_path, extra, objective, two_point):
    out_file = tmp_path / "R.json"
    rc, out, err = _run(capsys, "optimize", "--shape", "rect", "--ar", 2, "--generations", 3,
                        "--out", out_file, *extra)
    assert rc == 0 and err == f"wrote {out_file}\n"
    rec = read_record(out_file)
    assert rec["objective"] == objective
    assert rec["options"]["two_point"] is two_point
    assert out.startswith(f"rect AR 2 μ 0.3 {objective}: {rec['result']['status']}, vm_worst ")
    n2 = sum(" " in e["state"] for e in rec["extremals"] if e["use"] == "constraint")
    assert (n2 > 0) is two_point


def test_optimize_prints_a_summary_or_with_json_the_record(capsys):
    """Item 5: without --out the summary (A to 4 digits, the compliance centre, the line
    dampers), not 30 KB of JSON; --json prints the record."""
    rc, out, _ = _run(capsys, "optimize", "--shape", "tri", "--ar", 1, "--generations", 2)
    assert rc == 0 and len(out) < 3000
    assert "A (task units" in out and "compliance centre" in out and "N·s/mm" in out
    assert not any(len(tok) > 12 for tok in out.replace(",", " ").replace(")", " ").split()
                   if tok.lstrip("-").replace(".", "").isdigit())
    rc, out, _ = _run(capsys, "optimize", "--shape", "tri", "--ar", 1, "--generations", 2,
                      "--json")
    assert rc == 0
    rec = _strict(out)
    assert rec["task"] == make_task("tri", 1).to_json()


def test_evaluate_text_mode(capsys):
    f = EXAMPLES / "hexagon.record.json"
    rec = read_record(f)
    rc, out, err = _run(capsys, "evaluate", f, "--brief")
    assert rc == 0 and err == ""
    r = rec["result"]
    line = (f"μ = 0.3: vm_worst = {r['vm_worst']:.6f}, min_margin = {r['min_margin']:.6f}"
            " (force-guided; certified for μ ≤ 0.3)\n")
    assert out == line
    rc, out, err = _run(capsys, "evaluate", f)
    assert rc == 0 and out.startswith(line) and "three line dampers" in out
    # above the μ its certificate covers the line says so
    rc, out, err = _run(capsys, "evaluate", f, "--mu", 0.5, "--brief")
    assert rc == 0 and "NOT certified at μ = 0.5 (certified for μ ≤ 0.3)" in out


def test_evaluate_json_above_design_mu_is_strict(capsys):
    f = EXAMPLES / "hexagon.record.json"
    rc, out, err = _run(capsys, "evaluate", f, "--mu", 1.0, "--json")
    assert rc == 0
    assert "above the design friction 0.3" in err
    d = _strict(out)
    assert d["mu"] == 1.0 and d["min_margin"] is None and d["min_margin_kind"] == "invalid"
    assert d["force_guided"] is False and math.isfinite(d["vm_worst"])
    rc, out, _ = _run(capsys, "evaluate", f, "--mu", 1.0)
    assert "min_margin = −∞" in out and "NOT force-guided" in out


def test_evaluate_on_another_task_file(capsys, tmp_path):
    f = tmp_path / "hex-mu.json"
    f.write_text(json.dumps({**_hexagon(), "mu": 0.6}))
    rc, out, _ = _run(capsys, "evaluate", EXAMPLES / "hexagon.record.json", "--task", f, "--json")
    assert rc == 0
    d = _strict(out)
    rc, out2, _ = _run(capsys, "evaluate", EXAMPLES / "hexagon.record.json", "--mu", 0.6, "--json")
    d2 = _strict(out2)
    assert d["mu"] == 0.6 and d["vm_worst"] == d2["vm_worst"]
    assert d["min_margin"] == d2["min_margin"]


def test_evaluate_corrupt_record(capsys, tmp_path):
    f = tmp_path / "R.json"
    f.write_text("{")
    rc, out, err = _run(capsys, "evaluate", f)
    assert rc == 2 and out == "" and "unreadable run record" in err


# ---------------------------------------------------------------------------
# simulate --task, sweep --variant
# ---------------------------------------------------------------------------
def test_simulate_task_file(capsys):
    rc, out, _ = _run(capsys, "simulate", "--task", EXAMPLES / "hexagon.json", "--starts", 4,
                      "--admittance", EXAMPLES / "hexagon.record.json", "--json")
    assert rc == 0
    s = _strict(out)
    assert s["shape"] == "hexagon" and s["aspect_ratio"] == 3.0 and s["starts"] == 4
    A = read_record(EXAMPLES / "hexagon.record.json")["result"]["admittance"]
    np.testing.assert_allclose(s["admittance_matrix"], A)


def test_sweep_variant_typo_exits_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["sweep", "--shape", "rect", "--ar", "1", "--mu", "0.3", "--variant", "no2p",
              "--data-dir", str(tmp_path)])
    assert e.value.code == 2
    assert "variant must be one of default, no-two-point, got 'no2p'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------
# examples/: the task files, their records and the notebook
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["hexagon", "pentagon"])
def test_example_task_files_and_records(name):
    import importlib.util
    spec = importlib.util.spec_from_file_location("make_tasks", EXAMPLES / "make_tasks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from admlib.records import dumps
    built = getattr(mod, name)()
    assert (EXAMPLES / f"{name}.json").read_text() == dumps(check_task(built.to_json()))
    task = read_task(EXAMPLES / f"{name}.json")
    assert task.shape == name and task.shape not in ("rect", "tri", "stake")
    rec = read_record(EXAMPLES / f"{name}.record.json")
    assert rec["task"] == task.to_json()
    assert rec["result"]["status"] == "optimal"
    assert rec["result"]["vm_worst"] <= rec["result"]["vm_lower_bound"] * (1 + 1e-4)
    from admlib.records import recompute
    r = recompute(rec)
    assert r["vm_worst"] == pytest.approx(rec["result"]["vm_worst"], rel=1e-9)
    assert r["min_margin"] >= task.margin_min


def test_pentagon_is_asymmetric():
    t = read_task(EXAMPLES / "pentagon.json")
    assert len(t.peg) == 5 and not np.allclose(np.sort(t.peg[:, 0]), np.sort(-t.peg[:, 0]))
    lo, hi = t.bounds.x_tip
    assert lo != -hi
    from admlib.geometry import mouth
    m = mouth(t.fixed)
    assert m[0] <= lo < hi <= m[1]
    mirrored = {(-x, y) for x, y in t.fixed.tolist()}
    assert mirrored != {(x, y) for x, y in t.fixed.tolist()}


def test_own_part_notebook_is_clean_and_runs(tmp_path):
    import nbformat
    import papermill as pm
    src = EXAMPLES / "own-part.ipynb"
    nb = nbformat.read(src, as_version=4)
    assert set(nb.metadata) >= {"kernelspec", "language_info"}
    for c in nb.cells:
        if c.cell_type == "code":
            assert c.outputs == [] and c.execution_count is None
    out = tmp_path / "out.ipynb"
    pm.execute_notebook(str(src), str(out), cwd=str(EXAMPLES), progress_bar=False,
                        parameters={"task_file": "pentagon.json",
                                    "record_file": "pentagon.record.json"})
    ran = nbformat.read(out, as_version=4)
    text = "".join(o.get("text", "") for c in ran.cells if c.cell_type == "code"
                   for o in c.outputs)
    images = sum("image/png" in o.get("data", {}) for c in ran.cells if c.cell_type == "code"
                 for o in c.outputs)
    assert "Task(shape='pentagon'" in text and "13 states" in text
    assert images == 4 and "dampers" in text.lower()
    assert not any(o.output_type == "error" for c in ran.cells if c.cell_type == "code"
                   for o in c.outputs)


# ---------------------------------------------------------------------------
# issue 18: the traps a new user met
# ---------------------------------------------------------------------------
def _env():
    import os
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def test_optimize_with_stderr_on_a_terminal(tmp_path):
    """Item 1: with stderr a terminal the progress bar (a tqdm bar without a total) is
    shown; ``if bar:`` on it raised TypeError."""
    import os
    import subprocess
    import sys
    import threading
    master, slave = os.openpty()
    out_file = tmp_path / "x.json"
    chunks = []

    def drain():
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    p = subprocess.run([sys.executable, "-m", "admlib", "optimize", "--shape", "rect", "--ar",
                        "2", "--generations", "2", "--out", str(out_file)],
                       stdout=subprocess.PIPE, stderr=slave, env=_env(), timeout=1200)
    os.close(slave)
    reader.join(5)
    os.close(master)
    tty = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0, tty
    assert "TypeError" not in tty and "Traceback" not in tty
    assert read_record(out_file)["result"]["status"] in ("optimal", "infeasible")


def _rect6_record():
    return sorted((ROOT / "data" / "runs" / "rect" / "velocity").glob("rect-ar06.00-mu0.30-*"))[0]


def test_evaluate_on_another_geometry_analyses_its_own_extremals(capsys, tmp_path):
    """Item 2: the rect AR 6 record on an AR 4 task file.  The record's own extremals,
    moved onto AR 4, gave min_margin −∞; the AR 4 task's own extremals give the numbers
    the optimiser's evaluation gives (vm_worst 0.6046, min_margin 0.1202)."""
    from admlib.records import evaluate_on_task
    f = tmp_path / "ar4.json"
    f.write_text(json.dumps(rect_task(4).to_json()))
    rc, out, err = _run(capsys, "evaluate", _rect6_record(), "--task", f, "--json")
    assert rc == 0
    assert f"{f} is another task than the record's" in err
    d = _strict(out)
    assert d["extremals"] == "task" and d["force_guided"] is True
    assert d["vm_worst"] == pytest.approx(0.6046, abs=5e-5)
    assert d["min_margin"] == pytest.approx(0.1202, abs=5e-5)
    # the same numbers as run.optimize's own evaluation of that A on AR 4's extremals
    from admlib.run import _entries
    from admlib.contact import analyse
    A = np.array(read_record(_rect6_record())["result"]["admittance"])
    an = analyse(rect_task(4))
    vm = max(e["vm"] for e in _entries(rect_task(4), A, an.velocity, True))
    mm = min(e["margin"] for e in _entries(rect_task(4), A, an.constraint, False))
    assert d["vm_worst"] == pytest.approx(vm, rel=1e-12)
    assert d["min_margin"] == pytest.approx(mm, rel=1e-12)
    assert evaluate_on_task(A, rect_task(4))["vm_worst"] == d["vm_worst"]


def test_evaluate_on_a_longer_peg_uses_that_pegs_configurations(capsys, tmp_path):
    """Item 2, AR 12: 102 of the AR 6 record's 138 configurations penetrate the AR 12 part
    (shapely), so judging them there was meaningless; ``evaluate --task`` judges the AR 12
    task's own extremals, the configurations :func:`admlib.contact.analyse` gives it."""
    from admlib.contact import analyse
    from admlib.geometry import overlap_area
    from admlib.records import evaluate_on_task
    rec = read_record(_rect6_record())
    t12 = rect_task(12)
    q_rec = np.array([e["q"] for e in rec["extremals"]])
    assert np.sum(overlap_area(t12, q_rec) > 1e-9) == 102 and len(q_rec) == 138
    f = tmp_path / "ar12.json"
    f.write_text(json.dumps(t12.to_json()))
    rc, out, _ = _run(capsys, "evaluate", _rect6_record(), "--task", f, "--json")
    assert rc == 0
    d = _strict(out)
    r = evaluate_on_task(np.array(rec["result"]["admittance"]), t12)
    an = analyse(t12)
    q_own = np.array([e["q"] for e in r["extremals"]])
    np.testing.assert_array_equal(q_own, np.concatenate([an.velocity.q, an.constraint.q]))
    assert np.sum(overlap_area(t12, q_own) > 1e-9) < len(q_own) // 4
    assert d["extremals"] == "task" and d["vm_worst"] == r["vm_worst"]
    assert d["min_margin"] == r["min_margin"]


@pytest.mark.parametrize("argv,msg", [
    (["optimize", "--shape", "rect", "--ar", "1e6"],
     "aspect_ratio 1e+06 is too long for the bounds"),
    (["states", "--shape", "stake", "--ar", "23"], "the peg length must be < 22.55 W"),
    (["optimize", "--shape", "rect", "--ar", "3", "--out", "{tmp}/no/dir/x.json"],
     "--out {tmp}/no/dir/x.json: folder {tmp}/no/dir does not exist"),
])
def test_nonsense_is_rejected(capsys, tmp_path, argv, msg):
    """Item 7: a peg too long for its bounds to start above the hole, and an --out in a
    folder that does not exist (no folder is created)."""
    rc, out, err = _run(capsys, *[x.format(tmp=tmp_path) for x in argv])
    assert rc == 2 and out == "" and err.startswith("error: ") and err.count("\n") == 1
    assert msg.format(tmp=tmp_path) in err
    assert list(tmp_path.iterdir()) == []


def test_a_lid_over_the_mouth_is_rejected(capsys, tmp_path):
    """Item 7: a plate across the chamfer, below the rims, above the assembled peg."""
    d = _hexagon()
    f_ = d["fixed"]
    d["fixed"] = f_[:3] + [[-1.5, 1.0], [1.0, 1.0], [1.0, 0.9], [-1.4, 0.9]] + f_[3:]
    f = tmp_path / "lid.json"
    f.write_text(json.dumps(d))
    rc, out, err = _run(capsys, "states", "--task", f)
    assert rc == 2 and out == ""
    assert "fixed part closes the hole's mouth: material at (" in err
    with pytest.raises(TaskError, match="closes the hole's mouth"):
        custom_task(_H["peg"], d["fixed"])
    assert custom_task(_H["peg"], _H["fixed"]).length == 3.0


def test_ctrl_c_is_one_line_and_leaves_no_file(tmp_path):
    """Item 8: SIGINT during an optimisation (rect AR 4.6 μ 0.7 takes about a minute)."""
    import signal
    import subprocess
    import sys
    import time
    out_file = tmp_path / "x.json"
    p = subprocess.Popen([sys.executable, "-m", "admlib", "optimize", "--shape", "rect",
                          "--ar", "4.6", "--mu", "0.7", "--out", str(out_file)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(6)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=900)      # a signal waits for a running kernel compile
    assert (p.returncode, out, err) == (130, "", "interrupted\n")
    assert list(tmp_path.iterdir()) == []


def test_help_imports_no_heavy_module():
    """Item 9: ``--help`` loads only the command table (no numpy, scipy, matplotlib,
    figures or book); ``python -X importtime -m admlib --help`` measures it."""
    import subprocess
    import sys
    code = ("import sys, contextlib, io\n"
            "from admlib.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "print('\\n'.join(sorted(sys.modules)))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=_env(), timeout=120)
    assert p.returncode == 0, p.stderr
    mods = set(p.stdout.split())
    assert "admlib.cli" in mods
    heavy = {m for m in mods if m.split(".")[0] in ("matplotlib", "scipy", "numpy", "numba",
                                                    "deap", "shapely", "jsonschema", "tqdm")
             or m in ("admlib.figures", "admlib.book", "admlib.simulate", "admlib.sweep")}
    assert heavy == set()


@pytest.mark.parametrize("edit,msg", [
    (lambda d: d.update(aspect_ratio=4.0), "aspect_ratio 4 does not match the peg"),
    (lambda d: d.update(clearance=0.3), "clearance 0.3 does not match the fixed part: its "
                                        "hole is 1.1 W wide (clearance 0.1)"),
    (lambda d: d.update(chamfer_half_width=3.0), "chamfer_half_width 3 does not match"),
    (lambda d: d.update(peg=rect_task(4).peg.tolist()), "peg is not the rect peg of its "
                                                         "aspect_ratio (vertex V3"),
    (lambda d: d.update(fixed=rect_task(6, clearance=0.3, chamfer_half_width=3).fixed.tolist()),
     "fixed part is not the rect part of its aspect_ratio, clearance and chamfer_half_width"),
])
@pytest.mark.parametrize("command", ["states", "simulate"])
def test_task_file_parameters_and_polygons_agree(capsys, tmp_path, edit, msg, command):
    """Item 4: a thesis shape's polygons are built from its parameters, so an edited field
    that no longer matches them is an error naming the field (never a record of another
    AR applied to the polygon)."""
    d = rect_task(6).to_json()
    edit(d)
    f = tmp_path / "edited.json"
    f.write_text(json.dumps(d))
    argv = ["states", "--task", f] if command == "states" else [
        "simulate", "--task", f, "--starts", 3, "--admittance", "velocity"]
    rc, out, err = _run(capsys, *argv)
    assert (rc, out) == (2, "") and err.count("\n") == 1
    assert err.startswith(f"error: {f}: ") and msg in err


def test_simulate_refuses_a_cached_record_of_another_task(capsys, tmp_path):
    """Item 4: a consistent rect AR 6 file with another clearance has no cached record;
    the thesis AR 6 record is not applied to it."""
    f = tmp_path / "c02.json"
    f.write_text(json.dumps(rect_task(6, clearance=0.2).to_json()))
    rc, out, err = _run(capsys, "simulate", "--task", f, "--starts", 3)
    assert (rc, out) == (2, "")
    assert "is for another task than this rect AR 6" in err and err.count("\n") == 1
    rc, out, _ = _run(capsys, "simulate", "--task", f, "--starts", 3, "--admittance", "rcc",
                      "--json")
    assert rc == 0 and _strict(out)["starts"] == 3
