"""``python -m admlib simulate``: rollouts of one task under one admittance (issue 10).

    python -m admlib simulate --shape rect --ar 6 --mu 0.3 \\
        [--admittance velocity|friction|rcc|rcc-tuned|identity|RECORD] [--starts N] [--seed S]
        [--engine quasistatic|mujoco] [--nominal-frame tool|world] [--protocol gap|height]
        [--json]
    python -m admlib simulate --task FILE ...

Starts are drawn with ``numpy.random.default_rng(seed)`` by a protocol of
:mod:`admlib.simulate.starts`: ``gap`` (default; x_T and θ uniform over the bounds, the peg's
lowest point 0.2 W above the fixed part) or ``height`` (the tip height uniform over the
bounds as well, the protocol of the first rollouts). The nominal motion is along the peg's
axis (``--nominal-frame tool``, the thesis's t0_B = (0, −1, 0)) or straight down in the
world (``world``). ``--engine mujoco`` rolls the same starts out in MuJoCo
(:mod:`admlib.simulate.mjengine`) instead of the quasi-static simulator.
Prints the outcome rates, insertion times, peak force, bound excursions and timings.
"""
from __future__ import annotations

import json
import time

import numpy as np

from ..geometry import penetration_depth, rot2
from .admittances import KINDS, admittance, selected_record
from .core import OUTCOMES, StartError, simulate

__all__ = ["random_starts", "summary", "task_admittance", "add_commands", "cmd_simulate"]


def random_starts(task, n: int, rng) -> np.ndarray:
    """n starts uniform over the task's bounds on the tip T (x, height above its
    assembled height, θ), non-penetrating and not assembled (rejection sampling).

    >>> from admlib.geometry import rect_task
    >>> q = random_starts(rect_task(6), 5, np.random.default_rng(1))
    >>> q.shape, bool(np.all(q[:, 1] > 0.1))
    ((5, 3), True)
    """
    if n < 1:
        raise StartError(f"starts must be ≥ 1, got {n!r}")
    b = task.bounds
    out, tries = [], 0
    while sum(len(o) for o in out) < n:
        tries += 1
        if tries > 100:
            raise StartError(f"could not draw {n} non-penetrating starts for {task!r}")
        m = 2 * n + 16
        T = np.stack([rng.uniform(*b.x_tip, m), rng.uniform(*b.y_tip, m) + task.tip[1],
                      rng.uniform(*b.theta, m)], 1)
        p = T[:, :2] - np.einsum("kij,j->ki", rot2(T[:, 2]), np.asarray(task.tip))
        q = np.concatenate([p, T[:, 2:]], 1)
        out.append(q[(penetration_depth(task, q) <= 0) & (q[:, 1] > task.y_assembled)])
    return np.concatenate(out)[:n]


def summary(res) -> dict:
    """Rates and statistics of a :class:`admlib.simulate.Rollouts` (the summary-row fields)."""
    n = len(res)
    t = res.insertion_time
    ok = np.isfinite(t)
    asm = res.outcome == 0
    out = {"starts": n, **res.counts()}
    out.update({f"{k}_rate": out[k] / n for k in OUTCOMES})
    out.update({
        "time_median": float(np.median(t[ok])) if ok.any() else None,
        "time_p95": float(np.percentile(t[ok], 95)) if ok.any() else None,
        "force_peak": float(res.phi_max.max()),
        "force_median_peak": float(np.median(res.phi_max)),
        "vm_worst": float(np.nanmax(res.vm_worst)) if np.isfinite(res.vm_worst).any() else None,
        "left_bounds": int(res.left_bounds.sum()),
        "failed_in_bounds": int(np.sum(~asm & ~res.left_bounds)),
        "theta_peak": float(res.theta_max.max()),
        "xtip_peak": float(res.xtip_max.max()),
        "wall_s": res.wall_s,
        "rollouts_per_s": n / res.wall_s if res.wall_s > 0 else None,
    })
    return out


def task_admittance(task, kind: str) -> np.ndarray:
    """:func:`admittance` of a kind or record path, refusing a cached record whose task is
    not this one (another AR, clearance, chamfer or bounds: docs/run-record.md)."""
    from pathlib import Path
    from ..records import RecordError, same_geometry
    if kind in ("velocity", "friction"):
        path, rec = selected_record(task, kind)
        if not same_geometry(rec["task"], task.to_json()):
            raise RecordError(f"the cached {kind} record {path} is for another task than "
                              f"this {task.shape} AR {task.aspect_ratio:g} (its polygons or "
                              "bounds differ); optimise this task and pass its record with "
                              "--admittance RECORD")
    elif kind not in KINDS and not Path(kind).exists():
        raise RecordError(f"--admittance must be one of {', '.join(KINDS)} or a run record "
                          f"path, got {kind!r}")
    return admittance(task, kind)


def cmd_simulate(a) -> int:
    from ..task_args import task_from_args
    task = task_from_args(a)
    a.shape, a.ar, a.mu = task.shape, task.aspect_ratio, task.mu
    A = task_admittance(task, a.admittance)
    t0 = time.perf_counter()
    from .starts import draw_starts
    q = draw_starts(task, a.starts, np.random.default_rng(a.seed), a.protocol)
    t1 = time.perf_counter()
    if a.engine == "mujoco":
        from .mjengine import simulate_mujoco
        res = simulate_mujoco(task, A, q, nominal_frame=a.nominal_frame)
    else:
        res = simulate(task, A, q, nominal_frame=a.nominal_frame)
    s = summary(res)
    s.update({"shape": a.shape, "aspect_ratio": a.ar, "mu": a.mu, "admittance": a.admittance,
              "seed": a.seed, "engine": a.engine, "nominal_frame": a.nominal_frame,
              "protocol": a.protocol, "admittance_matrix": A.tolist(), "draw_s": t1 - t0})
    if a.json:
        print(json.dumps(s))
        return 0
    print(f"{a.shape} AR {a.ar:g} μ {a.mu:g}, admittance {a.admittance}: {s['starts']} starts "
          f"(seed {a.seed}, {a.protocol} protocol), {a.engine} engine, {a.nominal_frame}-frame "
          "approach")
    for k in OUTCOMES:
        print(f"  {k:<14}{s[k]:>7}  {100 * s[k + '_rate']:6.2f} %")
    fmt = lambda v: "—" if v is None else f"{v:.3f}"
    print(f"  insertion time   median {fmt(s['time_median'])}, 95th percentile {fmt(s['time_p95'])}")
    print(f"  peak φ           {s['force_peak']:.3f} (median over paths {s['force_median_peak']:.3f})")
    print(f"  worst Vm         {fmt(s['vm_worst'])}")
    print(f"  left the bounds  {s['left_bounds']} paths; failed inside them {s['failed_in_bounds']}; "
          f"peak |θ| {s['theta_peak']:.4f} rad, peak |x_T| {s['xtip_peak']:.3f}")
    print(f"  time             {s['wall_s']:.2f} s ({s['rollouts_per_s']:.0f} rollouts/s), "
          f"starts drawn in {s['draw_s']:.2f} s")
    return 0


def add_commands(sub):
    """Register ``simulate`` on an argparse subparsers object (see admlib.cli)."""
    p = sub.add_parser("simulate", help="insertion rollouts of one task under one admittance")
    from ..task_args import add_task_arguments
    add_task_arguments(p, "friction μ of the task")     # --task FILE or --shape/--ar, --mu
    p.add_argument("--admittance", default="velocity",
                   help=f"{'|'.join(KINDS)} or the path of a run record (default velocity)")
    p.add_argument("--starts", type=int, default=1000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--engine", choices=("quasistatic", "mujoco"), default="quasistatic",
                   help="the quasi-static simulator (default) or MuJoCo")
    p.add_argument("--nominal-frame", choices=("tool", "world"), default="tool",
                   help="approach along the peg's axis (tool, the thesis's t0) or straight "
                        "down in the world")
    p.add_argument("--protocol", choices=("gap", "height"), default="gap",
                   help="start protocol (admlib.simulate.starts; default gap: 0.2 W above "
                        "the fixed part)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(fn=cmd_simulate)
