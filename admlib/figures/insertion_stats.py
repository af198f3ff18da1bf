"""The statistics of the insertion chapter (notebooks/08-insertion.ipynb): binomial
intervals, exact paired tests and the outcome classes that two engines are compared on.
Plain functions on counts and numpy arrays; the rollouts themselves are
:mod:`admlib.figures.insertion_data`.

- **Wilson interval** of a binomial share k/n (Wilson 1927), the closed form
  (p̂ + z²/2n ± z·√(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n).  It stays inside [0, 1] and is
  not empty at k = 0 or k = n, where the normal interval collapses.
- **Exact McNemar test** of a paired comparison on the same starts: of the b + c
  discordant starts (one admittance assembles, the other does not), b went one way; under
  the null hypothesis of equal success each discordant start is a fair coin, so the
  two-sided p-value is min(1, 2·P[X ≤ min(b, c)]) with X ~ Bin(b + c, ½).
- **Outcome classes** (:func:`outcome_class`): the outcome of
  :data:`admlib.simulate.core.OUTCOMES`, a jam split by its cause.  The two engines word
  their jam causes differently (the quasi-static simulator's
  :data:`admlib.simulate.core.JAM_CAUSES`, MuJoCo's stop classes of
  :mod:`admlib.simulate.mjengine`); :data:`CAUSE_OF` maps both onto one vocabulary.

>>> [round(v, 4) for v in wilson(7, 10)]
[0.3968, 0.8922]
>>> wilson(0, 20)[0], round(wilson(0, 20)[1], 4)
(0.0, 0.1611)
>>> round(mcnemar_exact(1, 9), 4)            # 2·(1 + 10)/2¹⁰
0.0215
>>> mcnemar_exact(0, 0)
1.0
"""
from __future__ import annotations

import math

import numpy as np

from ..simulate.core import JAM_CAUSES, OUTCOMES

__all__ = ["Z95", "wilson", "wilson_array", "mcnemar_exact", "paired", "CAUSES", "CAUSE_OF",
           "jam_cause", "outcome_class"]

Z95 = 1.959963984540054          # the standard normal's 97.5 % quantile: 95 % two-sided

# jam causes in one vocabulary: key → words (the last is MuJoCo's only)
CAUSES = {"rest": "at rest on two contacts", "pivot": "pivot on one sticking contact",
          "no_mode": "no consistent mode", "no_progress": "events without progress",
          "one_rest": "at rest on one contact"}
# the engines' reason texts of a jammed path → the cause key
CAUSE_OF = {**{v: k for k, v in JAM_CAUSES.items()},
            "two contacts at rest": "rest", "one contact sticking (pivot)": "pivot",
            "one contact at rest": "one_rest"}


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """(low, high) of the Wilson score interval of the share k/n (95 % by default);
    (nan, nan) for n = 0.  Raises ValueError for k outside [0, n]."""
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"a binomial count needs 0 ≤ k ≤ n, got k={k!r}, n={n!r}")
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def wilson_array(k, n, z: float = Z95) -> np.ndarray:
    """:func:`wilson` of each (k, n): an array (..., 2)."""
    k, n = np.broadcast_arrays(np.asarray(k), np.asarray(n))
    return np.array([wilson(int(a), int(b), z) for a, b in zip(k.ravel(), n.ravel())]
                    ).reshape(*k.shape, 2)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value of b against c discordant pairs:
    min(1, 2·Σ_{i ≤ min(b,c)} C(b+c, i)/2^(b+c)); 1 when there is no discordant pair."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be ≥ 0, got b={b!r}, c={c!r}")
    m = b + c
    if m == 0:
        return 1.0
    tail = sum(math.comb(m, i) for i in range(min(b, c) + 1))
    return min(1.0, 2.0 * tail / 2.0 ** m)


def paired(ok_a, ok_b) -> dict:
    """The 2×2 table of two boolean outcomes on the same starts: ``both``, ``only_a``,
    ``only_b``, ``neither``, ``n`` and the exact McNemar ``p`` of only_a against only_b."""
    a, b = np.asarray(ok_a, bool), np.asarray(ok_b, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need the same starts, got {a.shape} and {b.shape}")
    oa, ob = int(np.sum(a & ~b)), int(np.sum(~a & b))
    return {"n": int(a.size), "both": int(np.sum(a & b)), "only_a": oa, "only_b": ob,
            "neither": int(np.sum(~a & ~b)), "p": mcnemar_exact(oa, ob)}


def jam_cause(reason: str) -> str:
    """The cause key (:data:`CAUSES`) of a jammed path's reason text, in either engine's
    words; ValueError for a text neither engine writes."""
    try:
        return CAUSE_OF[reason]
    except KeyError:
        raise ValueError(f"unknown jam reason {reason!r}; known: {', '.join(CAUSE_OF)}") from None


def outcome_class(outcome: int, reason: str) -> str:
    """``assembled``, ``stalled``, … or ``jammed: <cause>`` (:data:`CAUSES`'s words).

    >>> outcome_class(1, "two contacts at rest"), outcome_class(0, "")
    ('jammed: at rest on two contacts', 'assembled')
    """
    name = OUTCOMES[int(outcome)]
    return f"jammed: {CAUSES[jam_cause(reason)]}" if name == "jammed" else name


# ----------------------------------------------------------------------------
# The chapter's tables, from a MonteCarlo (admlib.figures.insertion_data)
# ----------------------------------------------------------------------------
def _q(x, p):
    return float(np.percentile(x, p)) if len(x) else None


def cell_stats(c: dict) -> dict:
    """Statistics of one rollout file's columns (:func:`admlib.simulate.rollfile.columns`):
    ``n``, ``assembled``, its share ``rate`` and 95 % Wilson ``ci``; the time from the
    first contact to assembly (median, p95; assembled paths that touched), and the
    per-path peak contact force φ (median, p95; every path)."""
    n = len(c["outcome"])
    asm = c["outcome"] == 0
    tfc = (c["time"] - c["first_contact"])[asm & np.isfinite(c["first_contact"])]
    k = int(asm.sum())
    return {"n": n, "assembled": k, "rate": k / n if n else math.nan, "ci": wilson(k, n),
            "tfc_median": _q(tfc, 50), "tfc_p95": _q(tfc, 95),
            "phi_median": _q(c["phi_max"], 50), "phi_p95": _q(c["phi_max"], 95)}


def task_table(mc) -> list[dict]:
    """:func:`cell_stats` of every file: a row per task, kind, frame and engine."""
    return [{"task": k[:3], "kind": k[3], "frame": k[4], "engine": k[5],
             **cell_stats(mc.cols(*k[:4], frame=k[4], engine=k[5]))}
            for k in sorted(mc.docs, key=lambda k: (mc.tasks().index(k[:3]), mc.kinds.index(k[3]),
                                                     mc.frames.index(k[4]), mc.engines.index(k[5])))]


def paired_table(mc, ref="velocity") -> list[dict]:
    """Per task, frame, engine and kind other than ``ref``: the paired comparison of
    assembled-or-not on the same starts (:func:`paired`, a = ``ref``)."""
    out = []
    for t in mc.tasks():
        for e in mc.engines:
            for f in mc.frames:
                if not mc.has(*t, ref, f, e):
                    continue
                a = mc.cols(*t, ref, f, e)["outcome"] == 0
                for k in mc.kinds:
                    if k != ref and mc.has(*t, k, f, e):
                        b = mc.cols(*t, k, f, e)["outcome"] == 0
                        out.append({"task": t, "frame": f, "engine": e, "ref": ref, "kind": k,
                                    **paired(a, b)})
    return out


def classes(c: dict) -> np.ndarray:
    """:func:`outcome_class` of every path of a file's columns."""
    return np.array([outcome_class(o, r) for o, r in zip(c["outcome"], c["reason_text"])], object)


def _qs_words(c, j) -> str:
    """The quasi-static side of a disagreement: its outcome class, final branch, and
    whether the path met an ambiguous event (the pessimistic branch taken)."""
    w = outcome_class(c["outcome"][j], c["reason_text"][j])
    br = c["branch_text"][j]
    return w + (f" ({br})" if br else "") + (", ambiguous" if c["ambiguous"][j] else "")


# why the engines end a shared start differently (:func:`why_differ`): key → words
WHY = {"pessimistic": "an ambiguous event: the rigid Coulomb problem admitted rest and a "
                      "motion; the simulator took rest (the pessimistic branch), MuJoCo moved on",
       "soft_marginal": "rest was the rigid problem's only answer, but only just: at the "
                        "simulator's rest pose the contacts need more than 90 % of μ to hold "
                        "the peg (they cannot at 0.9·μ); MuJoCo's regularised sticking gave way",
       "soft_move": "rest was the rigid problem's only answer (no ambiguous event), with more "
                    "than 10 % of μ to spare; MuJoCo, whose contacts penetrate and whose "
                    "friction is regularised, moved on (docs/theory.md §16.4 measures which: "
                    "harder contact rows, a path parted before the rest, or friction creep)",
       "soft_rest": "MuJoCo came to rest on two contacts where rigid contacts cannot hold the "
                    "peg (the wrist's push outside their friction cones at its pose)",
       "chamfer45": "both fail flush on the 45° chamfer: one at rest at |θ| = 45°, the other "
                    "just past it (out of bounds)",
       "time_limit": "both on a slow path that MuJoCo's time limit stops (step limit) before "
                     "the simulator's stop",
       "other": "none of the above"}
CHAMFER = 0.01        # rad: |θ| this close to 45° is flush on the chamfer
REST_TOUCH = 0.02     # W: a pair this close (beyond MuJoCo's depth) touches at MuJoCo's pose
QS_TOUCH = 3e-4       # W: a pair this close touches at the simulator's pose (files keep ~6 digits)
MARGINAL = 0.9        # a rest that rigid contacts cannot hold at this share of μ is marginal


def rigid_rest_margin(task, A, q, mu, frame, touch):
    """The signed distance (sine) of the wrist's push −A⁻¹t0 from the wrench cone of every
    pair of the rigid model touching at pose q (|gap| ≤ ``touch`` W) at friction μ':
    ≤ 0 where rigid contacts can hold the peg at rest (:func:`admlib.uniqueness.cone_distance`),
    +inf with no touching pair."""
    from ..motion import contact_wrenches
    from ..screws import nominal_twist
    from ..simulate.pairs import task_pairs
    from ..uniqueness import cone_distance
    pr = task_pairs(task)
    q = np.asarray(q, float)
    g, lam = pr.gaps(q[None])
    on = np.nonzero((np.abs(g[0]) <= touch) & (lam[0] >= -touch) & (lam[0] <= pr.length + touch))[0]
    if not len(on):
        return math.inf
    pts, nrm = pr.contact_frames(np.repeat(q[None], len(on), 0), on)
    wn, wt = contact_wrenches(pts, nrm)
    E = np.concatenate([wn + mu * wt, wn - mu * wt])[None]          # (1, 2n, 3)
    if len(on) == 1:
        E = np.concatenate([E, E], 1)           # one contact: its edges repeated, as §17.2
    F = np.linalg.solve(np.asarray(A, float), nominal_twist(q[None, 2], frame, task.t0)[0])
    x = -F / max(np.linalg.norm(F), 1e-300)
    return float(cone_distance(x[None, None], E)[0, 0])


def why_differ(task, A, mu, frame, c, m, j, mj_max_time=math.inf) -> str:
    """The :data:`WHY` key of shared start j, which ends differently in the quasi-static
    columns c and the MuJoCo columns m (:func:`admlib.simulate.rollfile.columns`);
    ``mj_max_time``: MuJoCo's time limit (its file's ``max_time``)."""
    oq, om = int(c["outcome"][j]), int(m["outcome"][j])
    jam, oob = OUTCOMES.index("jammed"), OUTCOMES.index("out_of_bounds")
    if {oq, om} == {jam, oob} and min(abs(c["theta_final"][j]), abs(m["theta_final"][j])) \
            > math.pi / 4 - CHAMFER:
        return "chamfer45"
    if om == OUTCOMES.index("step_limit") and c["time"][j] >= mj_max_time:
        return "time_limit"
    qs_rest = oq == jam and c["branch_text"][j] == "rest"
    if qs_rest and om != jam:
        if c["ambiguous"][j] > 0:
            return "pessimistic"
        q = [c["x_final"][j], c["y_final"][j], c["theta_final"][j]]
        if (rigid_rest_margin(task, A, q, mu, frame, QS_TOUCH) <= 0
                < rigid_rest_margin(task, A, q, MARGINAL * mu, frame, QS_TOUCH)):
            return "soft_marginal"
        return "soft_move"
    if om == jam and m["reason_text"][j] == "two contacts at rest":
        pen = m["penetration"][j] if "penetration" in m else 0.0
        qm = [m["x_final"][j], m["y_final"][j], m["theta_final"][j]]
        if rigid_rest_margin(task, A, qm, mu, frame, REST_TOUCH + pen) > 0:
            return "soft_rest"
    return "other"


def agreement(mc, shape, ar, mu, kind, frame) -> dict | None:
    """The two engines on the starts they share (the MuJoCo file's n, the first of the
    quasi-static file's): ``n``, ``differ_assembled`` (one assembles, the other not),
    ``differ_outcome`` (another outcome of :data:`OUTCOMES`) and ``differ_class``
    (another :func:`outcome_class`: a jam's cause counts), as counts, and
    ``causes``: {(quasi-static words, MuJoCo words): count} over the starts whose
    outcome differs, ``why``: {:data:`WHY` key: count} over them (:func:`why_differ`),
    and ``soft_move_penetration``: MuJoCo's largest depth (W) on each ``soft_move`` and
    ``soft_marginal`` start.  None if either file is missing."""
    if not (mc.has(shape, ar, mu, kind, frame) and mc.has(shape, ar, mu, kind, frame, "mujoco")):
        return None
    mc.reproducible(shape, ar, mu)               # the shared starts: checked by digest
    m = mc.cols(shape, ar, mu, kind, frame, "mujoco")
    c = mc.cols(shape, ar, mu, kind, frame)
    n = min(len(m["outcome"]), len(c["outcome"]))
    oq, om = c["outcome"][:n], m["outcome"][:n]
    causes: dict = {}
    why = {k: 0 for k in WHY}
    d = mc.doc(shape, ar, mu, kind, frame)
    task, A = mc.specs[(shape, ar, mu, kind, frame, "quasistatic")].task(), d["admittance"]["matrix"]
    tmax = mc.doc(shape, ar, mu, kind, frame, "mujoco")["settings"].get("max_time", math.inf)
    pen = []
    for j in np.nonzero(oq != om)[0]:
        key = (_qs_words(c, j), outcome_class(om[j], m["reason_text"][j]))
        causes[key] = causes.get(key, 0) + 1
        w = why_differ(task, A, mu, frame, c, m, j, tmax)
        why[w] += 1
        if w in ("soft_move", "soft_marginal") and "penetration" in m:
            pen.append(m["penetration"][j])
    cq, cm = classes(c)[:n], classes(m)[:n]
    return {"task": (shape, ar, mu), "kind": kind, "frame": frame, "n": n,
            "differ_assembled": int(np.sum((oq == 0) != (om == 0))),
            "differ_outcome": int(np.sum(oq != om)), "differ_class": int(np.sum(cq != cm)),
            "ambiguous_differ": int(np.sum((oq != om) & (c["ambiguous"][:n] > 0))),
            "causes": dict(sorted(causes.items(), key=lambda kv: (-kv[1], kv[0]))),
            "why": {k: v for k, v in why.items() if v},
            "soft_move_penetration": pen}


def agreement_table(mc) -> list[dict]:
    """:func:`agreement` of every task, kind and frame that both engines ran."""
    out = []
    for t in mc.tasks():
        for k in mc.kinds:
            for f in mc.frames:
                a = agreement(mc, *t, k, f)
                if a is not None:
                    out.append(a)
    return out


def jam_table(mc) -> list[dict]:
    """Per kind, frame and engine, summed over the tasks: paths, jammed paths by cause
    (:data:`CAUSES`), the other failures by outcome, and the paths with an ambiguous
    event (quasi-static only: MuJoCo's contact problem has one answer)."""
    out = []
    for e in mc.engines:
        for f in mc.frames:
            for k in mc.kinds:
                cs = [mc.cols(*t, k, f, e) for t in mc.tasks() if mc.has(*t, k, f, e)]
                if not cs:
                    continue
                row = {"kind": k, "frame": f, "engine": e, "n": sum(len(c["outcome"]) for c in cs),
                       **{x: 0 for x in CAUSES}, **{o: 0 for o in OUTCOMES}, "ambiguous": 0}
                for c in cs:
                    for o, r in zip(c["outcome"], c["reason_text"]):
                        row[OUTCOMES[o]] += 1
                        if OUTCOMES[o] == "jammed":
                            row[jam_cause(r)] += 1
                    row["ambiguous"] += int(np.sum(c["ambiguous"] > 0))
                out.append(row)
    return out
