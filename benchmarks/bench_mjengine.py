"""Benchmark and measurement: the MuJoCo engine's contact settings, step halving and
start-by-start agreement with the quasi-static simulator (docs/theory.md §16.4).

Run: ``.venv/bin/python benchmarks/bench_mjengine.py [--starts 50]
[--part settings|compare|refine|force|all]``.

- **settings**: for rect AR 6 μ 0.3 and rect AR 2 μ 0.3 under the identity, velocity and
  friction A (tool frame), the outcome counts with 95 % Wilson intervals, the median time
  from first contact, the median peak φ, the largest penetration MuJoCo reported and
  the largest depth of the recorded poses by :func:`admlib.geometry.penetration_depth`
  (independent of MuJoCo), for the default settings, the step and the peg's mass halved,
  harder and softer contacts.
- **force**: the peak contact force φ of chapter 9's force-front designs (rect AR 12 μ 0.3,
  ``--force-max`` 10 and 100) on the first 40 validation starts, world frame: the
  quasi-static simulator beside MuJoCo at its default settings, the contact time
  constant at 4 and 8 steps, h/2 and d 0.99.
- **refine**: the committed set's starts that end differently because of MuJoCo's soft
  contacts (``soft_marginal``, ``soft_move``, ``soft_rest``), again at h/2, at h/4 and
  with d 0.99 and 0.999 (each also with MuJoCo's μ × 1.25); those that d 0.999 does not
  bring back are started in MuJoCo at the simulator's rest pose (d 0.999): held there,
  the paths parted before the rest; moved on, MuJoCo's contacts do not hold the pose that
  rigid Coulomb contacts hold.
- **compare**: start by start against :func:`admlib.simulate.simulate` (tool frame) on
  the same starts; lists every start whose outcome differs.

Starts: x_T and θ uniform over the bounds (seeded), the peg's lowest point 0.2 W above
the fixed part's top.
"""
import argparse
import math
import os
import sys
from collections import Counter

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from admlib.geometry import make_task, peg_world, rot2  # noqa: E402
from admlib.simulate import simulate  # noqa: E402
from admlib.simulate.admittances import admittance  # noqa: E402
from admlib.simulate.core import OUTCOMES  # noqa: E402
from admlib.simulate.mjengine import simulate_mujoco  # noqa: E402

SETTINGS = {
    "default": {},
    "dt/2, mass/2": dict(dt=0.005, mass=5e-10),
    "dt/4": dict(dt=0.0025),
    "hard (d 0.99-0.9999, ζ 1)": dict(dmin=0.99, dmax=0.9999, dampratio=1.0),
    "d 0.99": dict(dmin=0.99, dmax=0.99),
    "soft (d 0.5, τ 5h, ζ 1)": dict(dmin=0.5, dmax=0.5, timeconst_steps=5.0, dampratio=1.0),
    "impratio 10 (the first default)": dict(impratio=10.0),
    "impratio 1000": dict(impratio=1000.0),
    "no overlap at reflex vertices": dict(reach=0.0),
    "tolerance 1e-12": dict(tolerance=1e-12),
    "tolerance 1e-8": dict(tolerance=1e-8),
}


def lowered_starts(task, n, rng, gap=0.2):
    """x_T, θ uniform over the bounds; the lowest peg point gap above the fixed part."""
    b = task.bounds
    xT, th = rng.uniform(*b.x_tip, n), rng.uniform(*b.theta, n)
    q = np.stack([xT, np.zeros(n), th], 1)
    q[:, :2] -= np.einsum("kij,j->ki", rot2(th), np.asarray(task.tip))
    q[:, 1] += task.fixed[:, 1].max() + gap - peg_world(task, q)[..., 1].min(-1)
    return q


def wilson(k, n, z=1.96):
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return c - h, c + h


def line(r):
    n = len(r)
    c = r.counts()
    lo, hi = wilson(c["assembled"], n)
    asm = r.outcome == 0
    tfc = np.nanmedian(r.time_from_contact[asm]) if asm.any() else math.nan
    return (f"assembled {c['assembled']:3d}/{n} [{lo:.2f}, {hi:.2f}]  jammed {c['jammed']:3d}  "
            f"stalled {c['stalled']:3d}  oob {c['out_of_bounds']:3d}  t_contact {tfc:6.2f}  "
            f"φ {np.median(r.phi_max):8.3f}")


def settings_part(a):
    for shape, ar, mu in (("rect", 6, 0.3), ("rect", 2, 0.3)):
        task = make_task(shape, ar, mu)
        q = lowered_starts(task, a.starts, np.random.default_rng(a.seed))
        for kind in ("identity", "velocity", "friction"):
            A = admittance(task, kind)
            print(f"{shape} AR {ar} μ {mu} {kind} (tool), {a.starts} starts", flush=True)
            for name, kw in SETTINGS.items():
                r = simulate_mujoco(task, A, q, **kw)
                print(f"  {name:<33} {line(r)}  pen {r.penetration.max():.4f} W  "
                      f"{r.wall_s / len(q) * 1e3:5.0f} ms/rollout", flush=True)


def compare_part(a):
    for shape, ar, mu, kind in (("rect", 6, 0.3, "identity"), ("rect", 6, 0.3, "velocity"),
                                ("rect", 2, 0.3, "friction"), ("rect", 6, 0.7, "identity")):
        task = make_task(shape, ar, mu)
        A = admittance(task, kind)
        q = lowered_starts(task, a.starts, np.random.default_rng(a.seed))
        rm = simulate_mujoco(task, A, q)
        rq = simulate(task, A, q)
        same = rm.outcome == rq.outcome
        both = (rm.outcome == 0) & (rq.outcome == 0)
        print(f"{shape} AR {ar} μ {mu} {kind} (tool), {len(q)} starts: same outcome {same.sum()}"
              f"/{len(q)}; MuJoCo {rm.counts()}; quasi-static {rq.counts()}")
        if both.any():
            dt = rm.time_from_contact[both] - rq.time_from_contact[both]
            rphi = rm.phi_max[both] / rq.phi_max[both]
            print(f"  both assembled {both.sum()}: time from contact MuJoCo − quasi-static median "
                  f"{np.median(dt):+.3f} (IQR {np.percentile(dt, 25):+.3f} … "
                  f"{np.percentile(dt, 75):+.3f}); peak φ ratio median {np.median(rphi):.3f}")
        for k in np.nonzero(~same)[0]:
            print(f"  start {k} q0 {np.round(q[k], 3).tolist()}: MuJoCo {OUTCOMES[rm.outcome[k]]}"
                  f" ({rm.reason[k] or '-'}, q {np.round(rm.q_final[k], 3).tolist()}, last "
                  f"{rm.states[k][-1]}); quasi-static {OUTCOMES[rq.outcome[k]]} "
                  f"({rq.reason[k] or '-'}, q {np.round(rq.q_final[k], 3).tolist()}, last "
                  f"{rq.states[k][-1]})")
        print("  MuJoCo reasons", dict(Counter(rm.reason)), flush=True)


REFINE = (("h/2", dict(dt=0.005, mass=5e-10)), ("h/4", dict(dt=0.0025, mass=2.5e-10)),
          ("d 0.99", dict(dmin=0.99, dmax=0.99)),
          ("d 0.99 and 1.25·μ", dict(dmin=0.99, dmax=0.99, mu_scale=1.25)),
          ("d 0.999", dict(dmin=0.999, dmax=0.999)),
          ("d 0.999 and 1.25·μ", dict(dmin=0.999, dmax=0.999, mu_scale=1.25)))
HOLD = dict(dmin=0.999, dmax=0.999)     # the rest-pose test's contact rows


def _rest_poses(task, A, q0, settings):
    """The simulator's final poses from starts q0 (re-simulated with the file's
    ``settings``), each lifted clear of the fixed part (by the least power-of-two multiple
    of 1e-8 W that clears it, plus 1e-7 W)."""
    from admlib.geometry import penetration_depth
    st = {k: v for k, v in settings.items() if k != "record"}
    qf = simulate(task, A, q0, **st).q_final.copy()
    for k in range(len(qf)):
        lift = 0.0
        while penetration_depth(task, (qf[k] + [0.0, lift, 0.0])[None])[0] > 1e-9:
            lift = max(1e-8, 2 * lift)
        qf[k, 1] += lift + 1e-7
    return qf


def refine_part(a):
    """The committed rollout set's differing starts of the soft-contact classes
    (:func:`admlib.figures.insertion_stats.why_differ`: ``soft_marginal``, ``soft_move``,
    ``soft_rest``),
    rolled out again in MuJoCo at h/2 and h/4 (the peg's mass scaled with h) and with
    harder contact rows (impedance d 0.99 and 0.999), and those with μ raised by a quarter
    in MuJoCo (does more friction hold a marginal rest?): how many then end as the
    quasi-static simulator does.  A difference that is MuJoCo's compliance shrinks with the
    step (the rows' time constant is 2h) or with d.  The starts that d 0.999 does not bring
    back: MuJoCo (d 0.999) started at the simulator's rest pose, holds it or moves on."""
    from admlib.figures import insertion_data as idata
    from admlib.figures.insertion_stats import why_differ
    mc = idata.load()
    tot = {}
    for key in sorted(mc.docs):
        shape, ar, mu, kind, frame, engine = key
        if engine != "mujoco" or not mc.has(shape, ar, mu, kind, frame):
            continue
        m, c = mc.cols(*key[:4], frame, "mujoco"), mc.cols(*key[:4], frame)
        task = mc.specs[(*key[:5], "quasistatic")].task()
        A = np.array(mc.doc(*key[:4], frame)["admittance"]["matrix"])
        tmax = mc.doc(*key[:4], frame, "mujoco")["settings"]["max_time"]
        n = len(m["outcome"])
        for cls in ("soft_marginal", "soft_move", "soft_rest"):
            J = [j for j in np.nonzero(m["outcome"][:n] != c["outcome"][:n])[0]
                 if why_differ(task, A, mu, frame, c, m, j, tmax) == cls]
            if not J:
                continue
            q = mc.starts(shape, ar, mu)[J]
            same, res = [], {}
            for nm, kw in REFINE:
                kw = dict(kw)
                mu_run = mu * kw.pop("mu_scale", 1.0)
                res[nm] = simulate_mujoco(task, A, q, mu=mu_run, nominal_frame=frame, **kw).outcome
                same.append(int(np.sum(res[nm] == c["outcome"][J])))
            # the starts that d 0.999 does not bring back, started at the simulator's rest
            # pose: does MuJoCo hold it (at rest), or move on from it?
            left = np.nonzero(res["d 0.999"] != c["outcome"][J])[0]
            held = creep = 0
            if cls != "soft_rest" and len(left):
                qr = _rest_poses(task, A, q[left], mc.doc(*key[:4], frame)["settings"])
                r = simulate_mujoco(task, A, qr, mu=mu,
                                    nominal_frame=frame, any_pose=True, **HOLD)
                held = int(np.sum(r.outcome == OUTCOMES.index("jammed")))
                creep = _creeps(task, A, mu, frame, qr[r.outcome != OUTCOMES.index("jammed")])
            t = tot.setdefault(cls, np.zeros(4 + len(REFINE), int))
            t += [len(J), *same, len(left), held, creep]
            print(f"{shape} AR {ar:g} μ {mu:g} {kind} {frame} {cls}: {len(J)} starts; as the "
                  "simulator " + ", ".join(f"at {nm} {k}" for (nm, _), k in zip(REFINE, same))
                  + f"; not at d 0.999: {len(left)}, of which MuJoCo holds the simulator's rest "
                  f"pose at d 0.999: {held}, creeps from it: {creep}", flush=True)
    for cls, (n, *same, left, held, creep) in tot.items():
        print(f"{cls}: {n} starts; as the simulator " + ", ".join(
            f"at {nm} {k} ({k / n:.0%})" for (nm, _), k in zip(REFINE, same))
            + f"; not at d 0.999: {left}, of which MuJoCo started at the simulator's rest pose "
            f"(d 0.999) holds it: {held}, moves on from it: {left - held} (creeping, as "
            f"defined in _creeps: {creep})")


CREEP_TIME = 0.5      # nominal-travel units of MuJoCo from the simulator's rest pose
CREEP_MOVE = 1e-3     # W: a move this large in CREEP_TIME is not rest (MuJoCo's rest_speed)


def _creeps(task, A, mu, frame, qr) -> int:
    """How many of the rest poses qr MuJoCo (d 0.999) leaves by *creep*: within
    CREEP_TIME it moves more than CREEP_MOVE (tip displacement), and at the pose it
    reaches rigid Coulomb contacts still hold the peg at rest
    (:func:`admlib.figures.insertion_stats.rigid_rest_margin` ≤ 0 within 0.02 W plus
    MuJoCo's depth).  The rigid model would not move there: MuJoCo's friction, whose
    rows have no position term, slips under the sustained load (its soft constraints
    trade slip for force; MuJoCo documentation, Computation, soft contact model)."""
    from admlib.figures.insertion_stats import REST_TOUCH, rigid_rest_margin
    from admlib.geometry import tip_world
    if not len(qr):
        return 0
    r = simulate_mujoco(task, A, qr, mu=mu, nominal_frame=frame, any_pose=True,
                        max_time=CREEP_TIME, **HOLD)
    move = np.hypot(*(tip_world(task, r.q_final) - tip_world(task, qr)).T)
    return int(sum(m > CREEP_MOVE and rigid_rest_margin(task, A, qf, mu, frame,
                                                         REST_TOUCH + p) <= 0
                   for m, qf, p in zip(move, r.q_final, r.penetration)))


FORCE_SETTINGS = (("default", {}), ("time constant 4 steps", dict(timeconst_steps=4.0)),
                  ("time constant 8 steps", dict(timeconst_steps=8.0)),
                  ("h/2", dict(dt=0.005, mass=5e-10)), ("d 0.99", dict(dmin=0.99, dmax=0.99)))


def force_part(a):
    """Peak φ of the bounded insertion designs in both engines (docs/theory.md §17.9)."""
    import json
    from admlib.geometry import Task
    from admlib.paths import DATA_DIR
    from admlib.selection.closure import validation_starts
    for fm in (10, 100):
        p = DATA_DIR / "runs" / "rect" / "insertion" / f"rect-ar12.00-mu0.30-both-fmax{fm}.json"
        if not p.exists():
            print(f"{p}: missing (insertion-runs --shape rect --ar 12 --mu 0.3 --force-max {fm})")
            continue
        r = json.loads(p.read_text())
        task, A = Task.from_json(r["task"]), np.array(r["result"]["admittance"])
        q = validation_starts(task, 40, 1)
        qs = simulate(task, A, q, nominal_frame="world")
        print(f"force bound {fm}: chosen {r['result']['chosen']}, eigenvalues of A "
              f"{np.round(np.linalg.eigvalsh(A), 6).tolist()}; quasi-static peak φ "
              f"{qs.phi_max.max():.3g}, median {np.median(qs.phi_max):.3g}", flush=True)
        for nm, kw in FORCE_SETTINGS:
            m = simulate_mujoco(task, A, q, nominal_frame="world", **kw)
            print(f"  MuJoCo {nm}: assembled {int(np.sum(m.outcome == 0))}/{len(q)}, peak φ "
                  f"{m.phi_max.max():.3g}, median {np.median(m.phi_max):.3g}, depth "
                  f"{m.penetration.max():.3g} W", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--starts", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--part", choices=("settings", "compare", "refine", "force", "all"),
                    default="all")
    a = ap.parse_args()
    if a.part in ("force", "all"):
        force_part(a)
    if a.part in ("refine", "all"):
        refine_part(a)
    if a.part in ("compare", "all"):
        compare_part(a)
    if a.part in ("settings", "all"):
        settings_part(a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
