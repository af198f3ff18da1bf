"""What to build: a selected admittance as numbers, physical units and line dampers
(issue 18; docs/theory.md §1, §9).

A run record's A maps a wrench w = (fx, fy, τ) on the peg, referred to its top-centre in
the body frame, to the twist t − t0 = (vx, vy, ω) it adds (t = t0 + A·w).  This module
turns A into what a designer builds:

- **The compliance centre and principal compliances** (thesis §1.4.4).  Referred to the
  compliance centre c = (−a23/a33, a13/a33), A is decoupled: A_c = K·A·Kᵀ with
  K = [[1, 0, −cy], [0, 1, cx], [0, 0, 1]] is block-diagonal, a 2×2 translational block
  (its eigenvalues are the principal translational compliances, along principal
  directions at angle φ from the body x axis) and a33, the rotational compliance.
- **Task units and physical units.**  Task units: lengths in peg widths W, velocities in
  units of the approach speed v0 (|t0| = 1), forces in a force unit F0.  The motion does
  not depend on A's scale (docs/theory.md §9), so F0 is a design choice: with a11 = 1, a
  lateral force F0 at the top-centre moves it sideways at v0.  For a peg of width W mm,
  an approach at v0 mm/s and a force scale F0 N,
  A_phys = (v0 / F0)·S·A·S with S = diag(1, 1, 1/W): entries in (mm/s)/N,
  (mm/s)/(N·mm) = (rad/s)/N and (rad/s)/(N·mm).  Defaults: :data:`WIDTH_MM`,
  :data:`SPEED_MM_S`, :data:`FORCE_N`.
- **Three line dampers in parallel.**  A line damper resists the velocity of its
  attachment point along its line: it adds the wrench −k·(wᵢ·t)·wᵢ, where
  wᵢ = (ux, uy, px·uy − py·ux) is the planar wrench of a unit force along the line
  through p with direction u.  Three in parallel give A⁻¹ = Σ kᵢ·wᵢ·wᵢᵀ exactly when
  the wᵢ are A-orthogonal (wᵢᵀ·A·wⱼ = 0 for i ≠ j), with kᵢ = 1/(wᵢᵀ·A·wᵢ) > 0.  Those
  bases are the rotations of an orthonormal basis of the space scaled by A_c^½, a
  three-parameter family; :func:`line_dampers` picks the one whose lines pass nearest
  the **wrist envelope**: a circle of radius R (default :data:`ENVELOPE_W` W) centred on
  the peg's top-centre.  Each damper's anchor is the point of its line nearest that
  centre; the design fits when every anchor lies inside the circle.  (The same lines
  with stiffnesses kᵢ realise A⁻¹ as a stiffness for a spring wrist.)

>>> A = np.array([[1.0, 0.0, -0.36], [0.0, 0.32, 0.0], [-0.36, 0.0, 0.2]])
>>> d = line_dampers(A)
>>> bool(np.allclose(realised(d), np.linalg.inv(A), rtol=0, atol=1e-12))
True
>>> [round(float(v), 4) for v in compliance_center(A)]
[-0.0, -1.8]
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .screws import check_admittance, compliance_center

__all__ = ["WIDTH_MM", "SPEED_MM_S", "FORCE_N", "ENVELOPE_W", "Damper", "principal",
           "physical", "line_dampers", "realised", "binding", "rollout_check",
           "design", "report", "plot_design", "sig"]

WIDTH_MM = 10.0       # peg width W, mm
SPEED_MM_S = 10.0     # approach speed v0, mm/s
FORCE_N = 10.0        # force scale F0, N (a lateral force F0 moves the top-centre at a11·v0)
ENVELOPE_W = 1.5      # wrist envelope: radius, in W, of a circle on the peg's top-centre


def sig(x, digits: int = 4):
    """A number, or nested list of numbers, to ``digits`` significant digits.

    >>> sig([[0.10897874667088903, -1.2345678e-9], [3.0, 0.0]])
    [[0.109, -1.235e-09], [3.0, 0.0]]
    """
    if isinstance(x, (list, tuple, np.ndarray)):
        return [sig(v, digits) for v in np.asarray(x, float).tolist()] if np.ndim(x) > 1 \
            else [float(f"{float(v):.{digits}g}") for v in x]
    return float(f"{float(x):.{digits}g}")


def principal(A) -> dict:
    """The compliance centre c (body frame, W), the translational block at c, its
    principal compliances (largest first) with the angle φ (deg, from the body x axis)
    of the first principal direction, and the rotational compliance a33.

    >>> p = principal([[1.0, 0.0, -0.36], [0.0, 0.32, 0.0], [-0.36, 0.0, 0.2]])
    >>> sig(p["center"]), sig(p["translational"]), sig(p["rotational"]), sig(p["angle_deg"])
    ([-0.0, -1.8], [0.352, 0.32], 0.2, 0.0)
    """
    A = check_admittance(A)
    c = compliance_center(A)
    K = np.array([[1.0, 0.0, -c[1]], [0.0, 1.0, c[0]], [0.0, 0.0, 1.0]])
    Ac = K @ A @ K.T
    ev, vec = np.linalg.eigh(Ac[:2, :2])
    ev, vec = ev[::-1], vec[:, ::-1]
    v = vec[:, 0] * (1.0 if vec[0, 0] >= 0 else -1.0)
    angle = math.degrees(math.atan2(v[1], v[0]))
    return {"center": c, "at_center": Ac, "translational": ev, "rotational": float(Ac[2, 2]),
            "angle_deg": angle, "directions": vec}


def physical(A, width_mm: float = WIDTH_MM, speed_mm_s: float = SPEED_MM_S,
             force_n: float = FORCE_N) -> np.ndarray:
    """A in physical units (module docstring): (v0/F0)·S·A·S, S = diag(1, 1, 1/W).

    >>> physical(np.eye(3), 10.0, 20.0, 5.0).diagonal().round(12).tolist()
    [4.0, 4.0, 0.04]
    """
    for name, v in (("width_mm", width_mm), ("speed_mm_s", speed_mm_s), ("force_n", force_n)):
        if not (math.isfinite(v) and v > 0):
            from .errors import AdmlibError
            raise AdmlibError(f"{name} must be a finite number > 0, got {v!r}")
    S = np.diag([1.0, 1.0, 1.0 / width_mm])
    return speed_mm_s / force_n * S @ check_admittance(A) @ S


@dataclass(frozen=True)
class Damper:
    """A line damper: unit direction ``u`` and anchor ``p`` (body frame, W, the point of
    the line nearest the envelope centre), coefficient ``k`` (task units: F0 per v0)."""

    u: tuple
    p: tuple
    k: float

    @property
    def wrench(self) -> np.ndarray:
        """(ux, uy, px·uy − py·ux): the wrench of a unit force along the line."""
        (ux, uy), (px, py) = self.u, self.p
        return np.array([ux, uy, px * uy - py * ux])


def _basis(A, rotvec) -> np.ndarray:
    """Three A-orthogonal wrenches (rows, referred to the top-centre): the rotation
    ``rotvec`` of an orthonormal basis in the coordinates s = A_c^½·Mᵀ·w_c."""
    from scipy.spatial.transform import Rotation
    pr = principal(A)
    c = pr["center"]
    M = np.eye(3)
    M[:2, :2] = pr["directions"]
    D = np.sqrt(np.concatenate([pr["translational"], [pr["rotational"]]]))
    U = Rotation.from_rotvec(rotvec).as_matrix()
    W_c = M @ (U / D[:, None])                        # columns: wrenches at c
    K = np.array([[1.0, 0.0, -c[1]], [0.0, 1.0, c[0]], [0.0, 0.0, 1.0]])
    return (K.T @ W_c).T


def _lines(W, centre) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit directions, anchors (nearest points to ``centre``) and those distances."""
    f = np.linalg.norm(W[:, :2], axis=1)
    u = W[:, :2] / f[:, None]
    m = W[:, 2] / f
    e = np.asarray(centre, float)
    lam = m - (e[0] * u[:, 1] - e[1] * u[:, 0])
    p = e + lam[:, None] * np.stack([u[:, 1], -u[:, 0]], 1)
    return u, p, np.abs(lam)


def line_dampers(A, radius: float = ENVELOPE_W, centre=(0.0, 0.0), starts: int = 8,
                 seed: int = 0) -> list[Damper]:
    """Three line dampers in parallel realising A⁻¹ exactly (module docstring), chosen
    among the family to fit the envelope (every anchor within ``radius`` of ``centre``)
    and to be well spread: the condition number of the three unit-force line wrenches
    is minimised, plus a penalty on any anchor outside the envelope (Nelder–Mead from
    ``starts`` rotations drawn with ``numpy.random.default_rng(seed)``)."""
    from scipy.optimize import minimize
    A = check_admittance(A)

    def cost(r):
        W = _basis(A, r)
        f = np.linalg.norm(W[:, :2], axis=1)
        if np.min(f) < 1e-9:
            return 1e12
        W = W / f[:, None]
        out = max(0.0, float(_lines(W, centre)[2].max()) - radius) / radius
        return float(np.linalg.cond(W)) + 1e3 * out

    rng = np.random.default_rng(seed)
    best = min((minimize(cost, r0, method="Nelder-Mead",
                         options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 1500})
                for r0 in rng.normal(size=(starts, 3))), key=lambda res: res.fun)
    W = _basis(A, best.x)
    u, p, _ = _lines(W, centre)
    out = []
    for ui, pi in zip(u, p):
        w = np.array([ui[0], ui[1], pi[0] * ui[1] - pi[1] * ui[0]])
        out.append(Damper(tuple(ui.tolist()), tuple(pi.tolist()), float(1.0 / (w @ A @ w))))
    return out


def realised(dampers) -> np.ndarray:
    """Σ kᵢ·wᵢ·wᵢᵀ: the damping matrix (the inverse admittance) the dampers give."""
    return sum(d.k * np.outer(d.wrench, d.wrench) for d in dampers)


def binding(rec: dict, certify_grid: bool = True) -> list[dict]:
    """Why a record is infeasible, one entry per contact state and source, worst first:
    its constraint (and certification) extremals without a valid motion or below the
    margin m_min (``source`` "extremal") and, with ``certify_grid``, the violators of the
    certificate over the record's constraint states (``source`` "certification",
    docs/theory.md §6, §8).  Each: ``state``, ``source``, ``count``, the worst ``margin``
    (None: no valid contact mode) and its ``q`` (body-frame top-centre pose, W and rad)."""
    mmin = rec["task"]["margin_min"]
    found = [(e["state"], "extremal", e["margin"], e["q"]) for e in rec["extremals"]
             if e["use"] != "velocity" and (e["margin"] is None or e["margin"] < mmin)]
    if certify_grid and rec["certification"]["violations"]:
        from .contact import analyse
        from .geometry import Task
        from .selection.certify import certify
        task = Task.from_json(rec["task"])
        states = [s for s in analyse(task).states if s.id in rec["constraint_states"]]
        cert = certify(task, np.array(rec["result"]["admittance"], float), states)
        pts = cert.points
        for k in cert.bad:
            m = float(cert.margin[k])
            found.append((pts.states[pts.state[k]], "certification",
                          m if math.isfinite(m) else None, pts.q[k].tolist()))
    key = lambda m: -math.inf if m is None else m
    out = {}
    for state, source, m, q in found:
        b = out.setdefault((state, source), {"state": state, "source": source, "count": 0,
                                             "margin": m, "q": q})
        b["count"] += 1
        if key(m) < key(b["margin"]):
            b["margin"], b["q"] = m, q
    return sorted(out.values(), key=lambda b: (key(b["margin"]), -b["count"]))


def rollout_check(task, A, starts: int = 24, seed: int = 1) -> dict:
    """Insertions (:func:`admlib.simulate.simulate`) of ``A``, the identity and an RCC
    (:func:`admlib.simulate.admittances.rcc_admittance`) from the same ``starts`` random
    starts (``numpy.random.default_rng(seed)``), the three in one batch
    (:func:`admlib.simulate.simulate_many`): {kind: outcome counts and ``left_bounds``}."""
    from .simulate import random_starts, simulate_many
    from .simulate.admittances import rcc_admittance
    from .simulate.core import OUTCOMES
    q = random_starts(task, starts, np.random.default_rng(seed))
    kinds = (("design", A), ("identity", np.eye(3)), ("rcc", rcc_admittance(task)))
    every = simulate_many(task, [np.asarray(M, float) for _, M in kinds], q)
    out = {}
    for (kind, _), r in zip(kinds, every):
        res = r["tool"]
        c = res.counts()
        out[kind] = {**{k: int(c[k]) for k in OUTCOMES},
                     "left_bounds": int(res.left_bounds.sum()), "starts": int(len(q))}
    return out


def design(rec: dict, *, task=None, width_mm: float = WIDTH_MM,
           speed_mm_s: float = SPEED_MM_S, force_n: float = FORCE_N,
           radius: float = ENVELOPE_W, rollouts: int = 24, seed: int = 1,
           certify_grid: bool = True) -> dict:
    """Everything :func:`report` prints about a run record's A, as a JSON-ready dict
    (numbers rounded to 4 significant digits, except ``realised_error``).  ``task``: run
    the rollout check on this task instead of the record's (then the record's binding
    configurations, which belong to its own task, are not listed); ``rollouts``: starts
    of the quick check (0: none)."""
    from .geometry import Task
    A = check_admittance(np.array(rec["result"]["admittance"], float))
    own = task is None
    task = Task.from_json(rec["task"]) if own else task
    pr = principal(A)
    v_f, W = speed_mm_s / force_n, width_mm
    if not (math.isfinite(radius) and radius > 0):
        from .errors import AdmlibError
        raise AdmlibError(f"envelope radius must be a finite number > 0, got {radius!r}")
    dampers = line_dampers(A, radius)
    inv = np.linalg.inv(A)
    err = float(np.abs(realised(dampers) - inv).max() / np.abs(inv).max())
    dist = max(math.hypot(*d.p) for d in dampers)
    r = rec["result"]
    out = {
        "task": f"{task.shape} AR {task.aspect_ratio:g} μ {task.mu:g}",
        "objective": rec["objective"], "status": r["status"],
        "vm_worst": sig(r["vm_worst"]), "vm_lower_bound": sig(r["vm_lower_bound"]),
        "min_margin": None if r["min_margin"] is None else sig(r["min_margin"]),
        "units": {"width_mm": width_mm, "speed_mm_s": speed_mm_s, "force_n": force_n},
        "admittance": sig(A), "admittance_physical": sig(physical(A, W, speed_mm_s, force_n)),
        "center_w": sig(pr["center"]), "center_mm": sig(pr["center"] * W),
        "angle_deg": sig(pr["angle_deg"]),
        "translational": sig(pr["translational"]),
        "translational_mm_s_per_n": sig(pr["translational"] * v_f),
        "rotational": sig(pr["rotational"]),
        "rotational_rad_s_per_n_mm": sig(pr["rotational"] * v_f / W ** 2),
        "dampers": [{"u": sig(d.u), "anchor_w": sig(d.p), "anchor_mm": sig(np.array(d.p) * W),
                     "k": sig(d.k), "c_n_s_per_mm": sig(d.k / v_f)} for d in dampers],
        "realised_error": err,
        "envelope": {"radius_w": radius, "fits": bool(dist <= radius * (1 + 1e-9)),
                     "farthest_anchor_w": sig(dist)},
        "rollouts": rollout_check(task, A, rollouts, seed) if rollouts else None,
        "binding": ([{**b, "q": sig(b["q"]), "margin": None if b["margin"] is None
                      else sig(b["margin"])} for b in binding(rec, certify_grid)]
                    if r["status"] != "optimal" and own else []),
    }
    out["warnings"] = _warnings(out)
    return out


def _warnings(d: dict) -> list[str]:
    """The lines a designer must not miss: a design outside the envelope, a design that
    jams or leaves the bounds in the rollout check, an infeasible record."""
    out = []
    if not d["envelope"]["fits"]:
        out.append(f"the dampers' lines do not all pass within the envelope: the farthest "
                   f"anchor is {d['envelope']['farthest_anchor_w']:g} W from the top-centre "
                   f"(radius {d['envelope']['radius_w']:g} W)")
    ro = d["rollouts"]
    if ro:
        me, n = ro["design"], ro["design"]["starts"]
        failed = n - me["assembled"]
        if failed:
            kinds = ", ".join(f"{me[k]} {k.replace('_', ' ')}" for k in me
                              if k not in ("assembled", "left_bounds", "starts") and me[k])
            out.append(f"the design did not assemble {failed} of {n} starts ({kinds})")
        if me["left_bounds"]:
            out.append(f"the design left the bounds on {me['left_bounds']} of {n} starts")
    if d["status"] != "optimal":
        out.append(f"the record is {d['status']}: see the binding configurations")
    return out


def report(d: dict) -> list[str]:
    """The text lines of :func:`design`'s dict."""
    u = d["units"]
    W = u["width_mm"]
    mm = "—" if d["min_margin"] is None else f"{d['min_margin']:g}"
    lines = [f"{d['task']} {d['objective']}: {d['status']}, vm_worst {d['vm_worst']:g} "
             f"(lower bound {d['vm_lower_bound']:g}), min_margin {mm}",
             "A (task units: lengths in W, velocities in v0, forces in F0; a11 = 1):"]
    lines += ["  [" + "  ".join(f"{v:>10.4g}" for v in row) + " ]" for row in d["admittance"]]
    lines.append(f"physical units: peg width W = {W:g} mm, approach speed v0 = "
                 f"{u['speed_mm_s']:g} mm/s, force scale F0 = {u['force_n']:g} N")
    lines += ["A in (mm/s)/N, (mm/s)/(N·mm), (rad/s)/(N·mm):"]
    lines += ["  [" + "  ".join(f"{v:>10.4g}" for v in row) + " ]"
              for row in d["admittance_physical"]]
    (cx, cy), (mx, my) = d["center_w"], d["center_mm"]
    t, tp = d["translational"], d["translational_mm_s_per_n"]
    lines.append(f"compliance centre ({cx:g}, {cy:g}) W = ({mx:g}, {my:g}) mm from the "
                 "peg's top-centre (body frame, y up the peg axis)")
    lines.append(f"principal compliances there: translational {t[0]:g} at {d['angle_deg']:g}° "
                 f"and {t[1]:g} at {d['angle_deg'] + 90:g}° (v0/F0) = {tp[0]:g} and {tp[1]:g} "
                 f"(mm/s)/N; rotational {d['rotational']:g} (v0/(F0·W²)) = "
                 f"{d['rotational_rad_s_per_n_mm']:g} (rad/s)/(N·mm)")
    lines.append(f"three line dampers in parallel, A⁻¹ = Σ kᵢ·wᵢ·wᵢᵀ (realised to "
                 f"{d['realised_error']:.1e} of A⁻¹):")
    for i, x in enumerate(d["dampers"], 1):
        (ux, uy), (ax, ay), (bx, by) = x["u"], x["anchor_w"], x["anchor_mm"]
        lines.append(f"  {i}: along ({ux:g}, {uy:g}) through ({ax:g}, {ay:g}) W = "
                     f"({bx:g}, {by:g}) mm, k = {x['k']:g} F0/v0 = {x['c_n_s_per_mm']:g} N·s/mm")
    e = d["envelope"]
    lines.append(f"wrist envelope: a circle of radius {e['radius_w']:g} W ({e['radius_w'] * W:g}"
                 f" mm) on the top-centre; {'fits' if e['fits'] else 'does NOT fit'} (farthest "
                 f"anchor {e['farthest_anchor_w']:g} W)")
    if d["rollouts"]:
        lines.append(f"rollout check ({d['rollouts']['design']['starts']} random starts):")
        for kind, c in d["rollouts"].items():
            rest = ", ".join(f"{c[k]} {k.replace('_', ' ')}" for k in c
                             if k not in ("assembled", "starts", "left_bounds") and c[k])
            lines.append(f"  {kind:<9}{c['assembled']} assembled" + (f", {rest}" if rest else "")
                         + f"; left the bounds {c['left_bounds']}")
    for b in d["binding"]:
        m = "−∞ (no valid contact mode)" if b["margin"] is None else f"{b['margin']:g}"
        q = ", ".join(f"{v:g}" for v in b["q"])
        lines.append(f"binding: {b['state']}, {b['count']} {b['source']} configurations "
                     f"below the margin; worst {m} at q = ({q})")
    lines += [f"warning: {w}" for w in d["warnings"]]
    return lines


def plot_design(rec: dict, d: dict, path) -> None:
    """The peg in its hole (assembled) with the envelope, the compliance centre and the
    three damper lines, saved as a PNG without metadata (byte-stable)."""
    from matplotlib.figure import Figure
    from .geometry import Task
    task = Task.from_json(rec["task"])
    fig = Figure(figsize=(5, 6))
    ax = fig.add_subplot()
    ax.fill(*task.fixed.T, color="0.85", ec="0.4", lw=0.8, label="fixed part")
    ax.fill(*task.peg.T, color="#9ecae1", ec="#08519c", lw=1.0, label="peg")
    R = d["envelope"]["radius_w"]
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(R * np.cos(t), R * np.sin(t), "--", color="0.3", lw=0.8, label="wrist envelope")
    span = max(R * 3, task.length + 2)
    for i, x in enumerate(d["dampers"], 1):
        u, p = np.array(x["u"]), np.array(x["anchor_w"])
        ax.plot(*np.stack([p - span * u, p + span * u]).T, color=f"C{i}", lw=0.6, alpha=0.6)
        ax.plot(*np.stack([p - 0.4 * R * u, p + 0.4 * R * u]).T, color=f"C{i}", lw=4,
                solid_capstyle="butt", label=f"damper {i}: k = {x['k']:g}")
        ax.plot(*p, "o", color=f"C{i}", ms=4)
    ax.plot(*d["center_w"], "k+", ms=12, mew=2, label="compliance centre")
    ax.set_aspect("equal")
    ax.set_xlim(-span / 2 - 1, span / 2 + 1)
    ax.set_ylim(-task.length - 1.5, R * 2 + 0.5)
    ax.set_xlabel("x (W)")
    ax.set_ylabel("y (W)")
    ax.set_title(f"{d['task']} {d['objective']}: line dampers", fontsize=9)
    ax.legend(fontsize=6, loc="lower right")
    fig.savefig(path, format="png", dpi=120, metadata={"Software": None})
