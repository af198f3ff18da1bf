"""The quasi-static insertion simulator (issues 10, 16; docs/theory.md §1, §3–§5.1).

A batch of starts advances together under the control law t = t0 + A·W·φ, with the
nominal twist t0 in a named frame (``Settings.nominal_frame``): ``tool``, the thesis's
t0 = (0, −1, 0) in the body frame (a move along the peg's own axis), or ``world``, a
Cartesian move straight down, t0_B = (R(θ)ᵀ·(0, −1), 0), recomputed as θ changes.

- **Free flight** (no held contact): the peg moves by the exact planar exponential of
  t0 (ω0 = 0: θ is kept, so in the ``world`` frame a tilted peg falls straight down).
  First contact is located by root-finding on the gaps of every vertex-edge and
  edge-vertex pair along that exact path, so no step ends in penetration.
- **In contact**: the held motion under Coulomb friction (:mod:`admlib.simulate.stepper`),
  on a branch fixed over a step: sliding (the friction signs fixed, docs/theory.md §5)
  or sticking (a pivot about one contact; two sticking contacts leave the peg at rest,
  ``motion.MODE_JAM``, docs/theory.md §5.1).  The pose is advanced by a fourth-order
  commutator-free Lie-group method (products of exact planar exponentials of the stage
  twists), then put back on the held contacts by a translation along their normals
  (the drift removed is O(dt⁵) per step).
- **Events**, each located by root-finding on a scalar along the step: a new pair
  touching (a new contact or a two-point state), a held contact's φ reaching 0 or
  becoming unbounded, its slip stopping (sliding) or its friction reaching the cone's
  edge (sticking), its contact point reaching an end of its edge, the peg entering the
  assembled region, and leaving the region it can come back from.
- At an event the next held set and branch are chosen among the pairs then touching
  (:func:`admlib.simulate.branches.resolve`): pessimistically where the Coulomb problem
  has several answers (rest, then a pivot, then the smallest sliding set), counted in
  ``ambiguous``.

Outcomes: ``assembled`` (y ≤ y_s, docs/theory.md §3); ``jammed``, with its cause in
``reason`` (:data:`JAM_CAUSES`): at rest on two sticking contacts, a pivot on one
sticking contact that no longer moves (zero motion, or no progress of √e while
sticking), no consistent branch, or events without progress (a defect of the event
logic: 20 zero-length events in a row); ``stalled`` (√e fell by less than
``stall_drop`` over ``stall_window`` time units while sliding); ``out_of_bounds`` (|θ|
beyond ``oob_theta`` = 45°: tilted past the chamfer's own angle, the peg meets the
chamfer face-on; or the tip beyond the chamfer's outer edge, ``oob_x`` = b, where it
lands on the flat top, which does not steer it back; paths that merely leave the
certified bounds carry on, and are counted by ``left_bounds``); ``step_limit``.  Every
path records the state, branch and pose it stopped in.

A vertex can pass a corner of the other part within one step and be out again at its
end; the gap of every pair, whose line it must then have crossed inside the edge, is
therefore an event function too (with the clearance, continuous, of every vertex from
the other part).  Penetrations below 1e-9 count as touching (docs/theory.md §4).

>>> import numpy as np
>>> from admlib.geometry import tri_task
>>> from admlib.simulate.admittances import rcc_admittance
>>> task = tri_task(3, 0.3)
>>> r = simulate(task, rcc_admittance(task), [[1.2, 12.0, 0.02]])
>>> r.outcomes, r.states[0][0], r.branch_final
(['assembled'], 'free', ['slide'])
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..geometry import Task, bound_violation, penetration_depth
from ..screws import AdmittanceError, check_admittance
from .stepper import FRAMES

__all__ = ["OUTCOMES", "JAM_CAUSES", "SIM_VERSION", "Settings", "Rollouts", "simulate", "simulate_many",
           "simulate_pairs",
           "check_law", "check_starts", "StartError"]

OUTCOMES = ("assembled", "jammed", "stalled", "out_of_bounds", "step_limit")
ASSEMBLED, JAMMED, STALLED, OUT_OF_BOUNDS, STEP_LIMIT = range(5)
# the causes of ``jammed`` (the ``reason`` of a jammed path); the last is a defect
JAM_CAUSES = {"rest": "at rest on two sticking contacts",
              "pivot": "pivot on one sticking contact",
              "no_mode": "no consistent mode",
              "no_progress": "events without progress"}
# bumped whenever the physics or the event logic changes: the rollout cache is keyed by it
SIM_VERSION = 4      # 4: margins rising through 0 within the trial motion, pivots on the cone edge (issue 16)


class StartError(ValueError):
    """A start outside the misalignment bounds, assembled, or penetrating the fixed part."""


@dataclass(frozen=True)
class Settings:
    """Integration and stopping settings (time in nominal-speed units).

    ``nominal_frame``: the frame of the nominal motion t0, ``tool`` (the thesis's, along
    the peg's axis) or ``world`` (straight down in the world)."""

    nominal_frame: str = "tool"
    dt: float = 0.05
    free_step: float = 1.0
    max_steps: int = 20000
    stall_window: float = 2.0
    stall_drop: float = 1e-4
    oob_theta: float = math.pi / 4      # past the 45° chamfer the drive no longer aims in
    oob_x: float | None = None          # None: the task's chamfer half-width b
    project: bool = True
    record: bool = False


@dataclass
class Rollouts:
    """Per-path results of :func:`simulate` (arrays over the N starts).

    ``outcome`` (N,) indices into :data:`OUTCOMES`; ``states``: the states visited, in
    order ('free' between contacts); ``time``: simulated time at the stop;
    ``insertion_time``: that time for assembled paths, else NaN; ``path_length``: arc
    length of the tip T; ``phi_max`` (N,) and ``phi_pairs`` (N, P): the largest φ met
    (per pair, ``pair_ids``); ``vm_worst``: the largest Vm(t, t_i) in contact (NaN if
    never in contact); ``theta_max``, ``xtip_max``: largest |θ| and |x_T|;
    ``left_bounds``: the path left the certified misalignment bounds; ``first_contact``:
    the time of the first contact (NaN if none; 0 for a start on a contact);
    ``q_first``: the pose at the first contact (NaN rows if none);
    ``contact_time``: the time spent holding a contact; ``final_rms``: √e at the stop;
    ``q_final``: the pose at the stop; ``branch_final``: the branch it stopped on
    (free, slide, pivot, rest); ``steps``; ``events``; ``ambiguous``: events where the
    Coulomb problem had several consistent answers (the pessimistic one taken);
    ``reason``: why a path stopped, for ``jammed`` a :data:`JAM_CAUSES` text; ``paths``: per path a dict of arrays ``time``,
    ``q`` (after projection), ``q_raw`` (before it) and ``state`` when recorded.
    """

    starts: np.ndarray
    outcome: np.ndarray
    states: list
    time: np.ndarray
    path_length: np.ndarray
    phi_max: np.ndarray
    phi_pairs: np.ndarray
    pair_ids: tuple
    vm_worst: np.ndarray
    theta_max: np.ndarray
    xtip_max: np.ndarray
    left_bounds: np.ndarray
    first_contact: np.ndarray
    contact_time: np.ndarray
    final_rms: np.ndarray
    q_final: np.ndarray
    steps: np.ndarray
    events: np.ndarray
    ambiguous: np.ndarray
    reason: list
    paths: list | None = None
    wall_s: float = 0.0
    q_first: np.ndarray | None = None
    branch_final: list | None = None

    @property
    def outcomes(self) -> list[str]:
        return [OUTCOMES[k] for k in self.outcome]

    @property
    def insertion_time(self) -> np.ndarray:
        return np.where(self.outcome == ASSEMBLED, self.time, np.nan)

    @property
    def time_from_contact(self) -> np.ndarray:
        """Insertion time less the free fall to the first contact (NaN unless assembled
        after touching: a path that falls in without contact has no contact phase)."""
        return self.insertion_time - self.first_contact

    def __len__(self):
        return len(self.outcome)

    @classmethod
    def concat(cls, parts) -> "Rollouts":
        """The rollouts of several start sets of one task, A and frame as one, in order
        (``wall_s`` summed; ``paths`` kept only if every part recorded them)."""
        parts = list(parts)
        kw = {}
        for f in fields(cls):
            v = [getattr(p, f.name) for p in parts]
            if f.name == "pair_ids":
                kw[f.name] = v[0]
            elif f.name == "wall_s":
                kw[f.name] = float(sum(v))
            elif any(x is None for x in v):
                kw[f.name] = None
            elif isinstance(v[0], list):
                kw[f.name] = [y for x in v for y in x]
            else:
                kw[f.name] = np.concatenate([np.asarray(x) for x in v])
        return cls(**kw)

    def counts(self) -> dict:
        return {name: int(np.sum(self.outcome == k)) for k, name in enumerate(OUTCOMES)}

    def jam_causes(self) -> dict:
        """{cause key of :data:`JAM_CAUSES`: jammed paths with that cause}."""
        r = np.array(self.reason, object)
        jam = self.outcome == JAMMED
        return {k: int(np.sum(jam & (r == v))) for k, v in JAM_CAUSES.items()}

    def phi_by_contact(self, k: int) -> dict:
        """{pair ID: largest φ} of path k over the pairs it held."""
        row = self.phi_pairs[k]
        return {self.pair_ids[j]: float(row[j]) for j in np.nonzero(row > 0)[0]}


def check_starts(task: Task, starts) -> np.ndarray:
    """Starts as an (N, 3) array, or :class:`StartError` naming the first bad one: each
    must be finite, inside the misalignment bounds, not assembled (docs/theory.md §3) and
    not penetrating the fixed part (depth ≤ 1e-9, docs/theory.md §4).

    >>> from admlib.geometry import rect_task
    >>> check_starts(rect_task(6), [[0.0, 8.0, 0.0], [0.3, 1.0, 0.0]])
    Traceback (most recent call last):
    ...
    admlib.simulate.core.StartError: start 1 q = [0.3, 1.0, 0.0] penetrates the fixed part (depth 0.25)
    """
    q = np.array(starts, dtype=float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != 3 or len(q) == 0:
        raise StartError(f"starts must be an (N, 3) array of (x, y, θ), got shape {q.shape}")
    bad = ~np.isfinite(q).all(1)
    if bad.any():
        k = int(np.argmax(bad))
        raise StartError(f"start {k} q = {q[k].tolist()} is not finite")
    bv = bound_violation(task, q)
    if np.any(bv > 0):
        k = int(np.argmax(bv > 0))
        what = ("is assembled (y ≤ y_s)" if q[k, 1] <= task.y_assembled
                else f"is outside the misalignment bounds (by {bv[k]:.3g})")
        raise StartError(f"start {k} q = {q[k].tolist()} {what}")
    dep = penetration_depth(task, q)
    if np.any(dep > 1e-9):
        k = int(np.argmax(dep > 1e-9))
        raise StartError(f"start {k} q = {q[k].tolist()} penetrates the fixed part "
                         f"(depth {dep[k]:.3g})")
    return q




def check_law(task: Task, A, mu):
    """The control law's inputs checked for either engine: A one SPD 3×3 matrix (body
    frame, body origin) and μ' finite and ≥ 0 (``None``: the task's design μ). Returns
    ``(A, mu)``; a bad value raises naming it."""
    try:
        A = check_admittance(np.array(A, float))
    except AdmittanceError as e:
        raise AdmittanceError(f"admittance {np.array(A).tolist()!r}: {e}") from None
    if A.shape != (3, 3):
        raise AdmittanceError(f"admittance must be one 3×3 matrix, got shape {A.shape}")
    mu = task.mu if mu is None else float(mu)
    if not (math.isfinite(mu) and mu >= 0):
        raise ValueError(f"friction mu must be a finite number ≥ 0, got {mu!r}")
    return A, mu


def simulate(task: Task, A, starts, *, mu: float | None = None,
             settings: Settings | None = None, **kw) -> Rollouts:
    """Simulate insertions from every start under admittance A at friction μ'
    (default: the task's design friction).  ``kw`` overrides :class:`Settings` fields,
    among them ``nominal_frame`` (``tool`` or ``world``).

    Raises :class:`StartError` for a bad start, :class:`admlib.screws.AdmittanceError`
    for an A that is not symmetric positive definite and ValueError for a bad μ' or
    frame (each naming the value)."""
    import time as _time

    from .batch import Batch
    from .stepper import Stepper
    wall = _time.perf_counter()
    st = settings or Settings()
    if kw:
        st = Settings(**{**st.__dict__, **kw})
    if st.nominal_frame not in FRAMES:
        raise ValueError(f"nominal_frame must be one of {', '.join(FRAMES)}, got {st.nominal_frame!r}")
    A, mu = check_law(task, A, mu)
    q = check_starts(task, starts)
    sim = Stepper(task, A, mu, st.nominal_frame, st.oob_theta, st.oob_x, st.project)
    b = Batch(task, sim, q, st, {n: k for k, n in enumerate(OUTCOMES)}, JAM_CAUSES).run()
    return _rollouts(task, sim, b, q, slice(None), st.record, _time.perf_counter() - wall)


def _rollouts(task, sim, b, q, sl, record, wall_s) -> Rollouts:
    """The :class:`Rollouts` of the rows ``sl`` of a finished batch b (starts q)."""
    from ..metric import rms_misalignment
    rows = np.arange(len(b.outcome))[sl]
    paths = None
    if record:
        paths = [{k: np.array(v) if k != "state" else list(v) for k, v in b.paths[k].items()}
                 for k in rows]
    return Rollouts(starts=q[rows], outcome=b.outcome[rows], states=[b.states[k] for k in rows],
                    time=b.time[rows], path_length=b.plen[rows], phi_max=b.phip[rows].max(1),
                    phi_pairs=b.phip[rows], pair_ids=sim.pr.ids, vm_worst=b.vmw[rows],
                    theta_max=b.thmax[rows], xtip_max=b.xtmax[rows], left_bounds=b.left[rows],
                    first_contact=b.first[rows], q_first=b.q_first[rows],
                    contact_time=b.tcon[rows], final_rms=rms_misalignment(task, b.q[rows]),
                    q_final=b.q[rows].copy(), steps=b.steps[rows], events=b.nev[rows],
                    ambiguous=b.namb[rows], reason=[b.reason[k] for k in rows],
                    branch_final=[b.branch(k) for k in rows], paths=paths, wall_s=wall_s)


def simulate_many(task: Task, admittances, starts, *, frames=("tool",), mu: float | None = None,
                  settings: Settings | None = None, **kw) -> list[dict]:
    """:func:`simulate` of every admittance in every frame from the same starts, in one
    batch: [{frame: Rollouts} per admittance].  Each path is the one :func:`simulate`
    gives alone, to rounding: the rows of a batch are independent, but NumPy's matrix
    products round with the batch's size (as :func:`simulate`'s own paths differ in the
    last bits with the starts batched beside them); ``tests/test_simulate.py`` checks the
    outcomes equal and the numbers to 1e-9.  One batch of many paths costs far less than
    many small ones, whose time goes into NumPy's per-call overhead
    (``benchmarks/bench_insertion.py``).
    ``kw`` overrides :class:`Settings` fields except ``nominal_frame``; ``wall_s`` of each
    is the whole batch's."""
    st = settings or Settings()
    if "nominal_frame" in kw:
        raise ValueError("simulate_many takes frames=, not nominal_frame")
    if kw:
        st = Settings(**{**st.__dict__, **kw})
    frames = tuple(frames)                    # checked by simulate_pairs
    admittances = list(admittances)
    if not admittances:
        raise ValueError("simulate_many needs at least one admittance")
    pairs = [(A, f) for A in admittances for f in frames]
    res = simulate_pairs(task, pairs, starts, mu=mu, settings=st)
    return [dict(zip(frames, res[i * len(frames):(i + 1) * len(frames)]))
            for i in range(len(admittances))]


def simulate_pairs(task: Task, pairs, starts, *, mu: float | None = None,
                   settings: Settings | None = None) -> list:
    """:func:`simulate` of every (A, frame) of ``pairs`` from the same starts, in one
    batch (:func:`simulate_many`): a Rollouts per pair; ``wall_s`` of each is the whole
    batch's."""
    import time as _time

    from .batch import Batch
    from .stepper import Stepper
    wall = _time.perf_counter()
    st = settings or Settings()
    pairs = list(pairs)
    if not pairs:
        raise ValueError("simulate_pairs needs at least one (admittance, frame)")
    bad = [f for _, f in pairs if f not in FRAMES]
    if bad:
        raise ValueError(f"frames must be of {', '.join(FRAMES)}, got {bad}")
    checked = [check_law(task, A, mu) for A, _ in pairs]
    mu = checked[0][1]
    q = check_starts(task, starts)
    As = np.array([A for A, _ in checked])
    sim = Stepper(task, As, mu, tuple(f for _, f in pairs), st.oob_theta, st.oob_x, st.project)
    N, C = len(q), len(pairs)
    qq = np.tile(q, (C, 1))
    b = Batch(task, sim, qq, st, {n: k for k, n in enumerate(OUTCOMES)}, JAM_CAUSES,
              g=np.repeat(np.arange(C), N)).run()
    wall_s = _time.perf_counter() - wall
    return [_rollouts(task, sim, b, qq, slice(c * N, (c + 1) * N), st.record, wall_s)
            for c in range(C)]
