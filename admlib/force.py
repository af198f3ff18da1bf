"""Bounded contact force (thesis ch. 7, future work; docs/theory.md §17.5–§17.6).

φ, the magnitude of a held contact's normal force in t = t0 + A·W·φ, is measured with
A normalised to a11 = 1 (docs/theory.md §9): one force unit is the lateral force that
makes the wrist move sideways at the approach speed.  :func:`force_newtons` converts it
for a wrist of given lateral damping (N·s/mm) and approach speed (mm/s).

- :func:`held_force_margin`: the bound φ ≤ φ_max at a single held contact as a margin
  linear in A, w_n·A·w + (w_n·t0)/φ_max ≥ 0;
- :func:`contact_forces` / :func:`force_margin`: φ of one or two contacts from the one
  contact solver (:func:`admlib.motion.resolve_motion` for one nominal twist,
  :func:`admlib.motion.resolve_coulomb` for one per configuration), and 1 − φ/φ_max.

>>> import numpy as np
>>> from admlib.motion import contact_wrenches
>>> wn, wt = contact_wrenches([[0.0, -1.0]], [[0.0, 1.0]])          # a floor under the tip
>>> A = np.diag([1.0, 0.5, 1.0])[None]
>>> contact_forces(A, wn, wt, [1], [0.0, -1.0, 0.0], 0.0)[0, :, 0].tolist()   # φ = 1/a22
[2.0]
>>> float(held_force_margin(A, wn, wt, [0.0, -1.0, 0.0], 0.0, phi_max=4.0)[0, 0])
0.25
"""
from __future__ import annotations

import numpy as np

from .mechanics import contact_products, denominator, friction_sign
from .motion import resolve_coulomb, resolve_motion
from .tolerances import TIE
from .uniqueness import broadcast_contacts

__all__ = ["held_force_margin", "contact_forces", "force_margin", "force_newtons",
           "physical_admittance"]


def _check_bound(phi_max):
    phi_max = float(phi_max)
    if not (np.isfinite(phi_max) and phi_max > 0):
        raise ValueError(f"force bound phi_max must be a finite number > 0, got {phi_max!r}")
    return phi_max


def held_force_margin(A, wn, wt, t0_B, mu, *, phi_max: float) -> np.ndarray:
    """The force bound at single held contacts, linear in A (docs/theory.md §17.5).

    ``wn``, ``wt`` (K, 3) (or (K, 1, 3)); ``t0_B`` (3,) or (K, 3); ``mu`` per
    configuration.  With n0 = w_n·t0 < 0, the friction sign s = −sign(w_t·t0) and
    w = w_n + μ'·s·w_t, the held force is φ = −n0 / (w_n·A·w), so for a positive
    denominator φ ≤ φ_max ⟺ g = w_n·A·w + n0/φ_max ≥ 0.  A non-positive denominator (no
    valid held motion) gives g < 0 too.  At a tie (|w_t·t0| ≤ tolerances.TIE, as in
    :mod:`admlib.motion`) the smaller g of the two signs; an unloaded contact (n0 ≥ 0,
    φ = 0) gives +inf.  Units: those of A with a11 = 1.  Returns (C, K)."""
    phi_max = _check_bound(phi_max)
    A, wn, wt, _, t0, mu = broadcast_contacts(A, wn, wt, 1, t0_B, mu)
    w1, v1, m = wn[:, :1], wt[:, :1], mu[:, 0]
    n0 = np.einsum("ka,ka->k", w1[:, 0], t0)
    d0 = np.einsum("ka,ka->k", v1[:, 0], t0)
    P = contact_products(A, w1, v1)                          # admlib.mechanics: G, H (C, K)
    G, H = P.G[0][0], P.H[0][0]
    s, tie = friction_sign(d0, m, TIE)
    g = denominator(G, H, m * s) + n0 / phi_max              # w_n·A·(w_n + μ's·w_t) + n0/φ_max
    g = np.where(tie, np.minimum(g, denominator(G, H, -m * s) + n0 / phi_max), g)
    return np.where(n0 >= 0, np.inf, g)


def contact_forces(A, wn, wt, nc, t0_B, mu) -> np.ndarray:
    """φ (C, K, 2) of every configuration by the one contact solver of
    :mod:`admlib.motion` (docs/theory.md §5, §5.1): :func:`resolve_motion` for a single
    nominal twist (3,), :func:`resolve_coulomb` for one per configuration (K, 3).  NaN
    where the motion is not valid (none or several consistent modes)."""
    t0 = np.asarray(t0_B, float)
    if t0.ndim == 1:
        m = resolve_motion(A, wn, wt, nc, t0, mu)
    else:
        m = resolve_coulomb(A, wn, wt, nc, t0, mu)
    return np.where(m.valid[..., None], m.phi, np.nan)


def force_margin(A, wn, wt, nc, t0_B, mu, *, phi_max: float) -> np.ndarray:
    """1 − max_i φ_i / φ_max (C, K), −inf where the motion is not valid: positive when
    every contact force is within the bound (docs/theory.md §17.5)."""
    phi_max = _check_bound(phi_max)
    phi = contact_forces(A, wn, wt, nc, t0_B, mu)
    peak = np.max(phi, -1)
    return np.where(np.isfinite(peak), 1.0 - peak / phi_max, -np.inf)


def force_newtons(phi, A, *, damping: float, speed: float) -> np.ndarray:
    """φ in newtons for a wrist of lateral damping ``damping`` (N·s/mm: the lateral
    force per mm/s of lateral velocity, the inverse of the physical a11) at the approach
    speed ``speed`` (mm/s): F = φ·a11·damping·speed, with a11 that of the admittance
    φ was computed with (1 for a record's A; docs/theory.md §17.6).

    >>> float(force_newtons(2.0, np.eye(3), damping=0.5, speed=10.0))
    10.0
    """
    damping, speed = float(damping), float(speed)
    for name, v in (("damping", damping), ("speed", speed)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    A = np.asarray(A, float)
    return np.asarray(phi, float) * A[..., 0, 0] * damping * speed


def physical_admittance(A, *, damping: float, speed: float, width_mm: float) -> np.ndarray:
    """The admittance in physical units (docs/theory.md §17.6): with the force unit
    f_u = a11·damping·speed (N) and the peg width W = ``width_mm``,
    A_phys = (speed/f_u)·D·A·D, D = diag(1, 1, 1/W): a11 in mm/(s·N), a13 in
    1/(s·N), a33 in rad/(s·N·mm).

    >>> physical_admittance(np.eye(3), damping=0.5, speed=10.0, width_mm=10.0).diagonal().round(12).tolist()
    [2.0, 2.0, 0.02]
    """
    A = np.asarray(A, float)
    fu = force_newtons(1.0, A, damping=damping, speed=speed)
    W = float(width_mm)
    if not (np.isfinite(W) and W > 0):
        raise ValueError(f"width_mm must be a finite number > 0, got {W!r}")
    D = np.diag([1.0, 1.0, 1.0 / W])
    return (speed / fu)[..., None, None] * (D @ A @ D)
