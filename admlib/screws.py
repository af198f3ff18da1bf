"""Planar screws: twists, wrenches, their transforms, and the admittance (docs/theory.md §1, §9).

Twists t = (vx, vy, ω) and wrenches w = (fx, fy, τ) are body-frame 3-vectors referred
to a body point (by default the body origin, the peg's top-centre).  The pairing w·t is
power.  Every function works on stacks of vectors (leading axes broadcast).

Thesis: §1.4.1–§1.4.4 (control law, admittance, compliance centre, eqs. 1.2–1.7).

>>> w = wrench([0.0, 1.0], [2.0, 0.0])   # unit force up, applied 2 to the right
>>> w.tolist()
[0.0, 1.0, 2.0]
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "AdmittanceError", "wrench", "point_velocity", "twist_at", "wrench_at", "twist_to_world",
    "twist_to_body", "admittance_from_params", "params_from_admittance", "compliance_center",
    "is_positive_definite", "check_admittance", "N_PARAMS", "NOMINAL_FRAMES", "nominal_twist",
]

N_PARAMS = 5
NOMINAL_FRAMES = ("tool", "world")      # the approach frames of the nominal twist t0


class AdmittanceError(ValueError):
    """An admittance that is not symmetric positive definite, or badly shaped."""


def _perp(p):
    """(−py, px): ω × p for unit ω."""
    p = np.asarray(p, float)
    return np.stack([-p[..., 1], p[..., 0]], -1)


def _cat(xy, z):
    """Stack a (..., 2) part and a (...) part into (..., 3), broadcasting."""
    shape = np.broadcast_shapes(xy.shape[:-1], np.shape(z))
    out = np.empty(shape + (3,))
    out[..., :2] = xy
    out[..., 2] = z
    return out


def wrench(force, point):
    """Wrench of a force acting at a body point: (fx, fy, rx·fy − ry·fx).

    >>> wrench([1.0, 0.0], [0.0, -1.0]).tolist()
    [1.0, 0.0, 1.0]
    """
    f = np.asarray(force, float)
    r = np.asarray(point, float)
    tau = r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]
    return _cat(f, tau)


def point_velocity(t, p):
    """Velocity of body point p under twist t (same frame): v + ω × p.

    >>> point_velocity([0.0, 0.0, 1.0], [1.0, 0.0]).tolist()
    [0.0, 1.0]
    """
    t = np.asarray(t, float)
    return t[..., :2] + t[..., 2:3] * _perp(p)


def twist_at(t, p):
    """The same rigid motion referred to body point p instead of the origin.

    >>> twist_at([0.0, 0.0, 1.0], [0.0, -2.0]).tolist()
    [2.0, 0.0, 1.0]
    """
    t = np.asarray(t, float)
    return _cat(point_velocity(t, p), t[..., 2])


def wrench_at(w, p):
    """The same wrench referred to body point p: torque τ − p × f.

    Power is invariant: wrench_at(w, p) · twist_at(t, p) == w · t.

    >>> wrench_at([0.0, 1.0, 2.0], [2.0, 0.0]).tolist()
    [0.0, 1.0, 0.0]
    """
    w = np.asarray(w, float)
    p = np.asarray(p, float)
    tau = w[..., 2] - (p[..., 0] * w[..., 1] - p[..., 1] * w[..., 0])
    return _cat(w[..., :2], tau)


def twist_to_world(t, theta):
    """Rotate a body twist's linear part into the world frame (same reference point)."""
    t = np.asarray(t, float)
    theta = np.asarray(theta, float)
    c, s = np.cos(theta), np.sin(theta)
    vx = c * t[..., 0] - s * t[..., 1]
    vy = s * t[..., 0] + c * t[..., 1]
    return np.stack(np.broadcast_arrays(vx, vy, t[..., 2]), -1)


def twist_to_body(t, theta):
    """Inverse of :func:`twist_to_world`."""
    return twist_to_world(t, -np.asarray(theta, float))


def nominal_twist(theta, frame: str, t0=(0.0, -1.0, 0.0)) -> np.ndarray:
    """The nominal twist t0_B (..., 3), body frame at the body origin, of poses at angle
    ``theta`` (...) for an approach ``frame`` (docs/theory.md §1, §17.1), written once for
    the analysis (:func:`admlib.uniqueness.nominal_twists`), the simulator
    (``Stepper.nominal``) and the MuJoCo model (``nominal_twist_body``).

    ``tool``: the robot drives the peg along its own axis, t0_B = ``t0`` at every θ.
    ``world``: ``t0``'s linear part is taken in world axes, t0_W = ``t0`` (for the default,
    straight down at unit speed without turning), so t0_B = (R(θ)ᵀ·(v0x, v0y), ω0).

    >>> nominal_twist([0.0, np.pi / 2], "world").round(12).tolist()
    [[0.0, -1.0, 0.0], [-1.0, -0.0, 0.0]]
    >>> nominal_twist(0.3, "tool").tolist()
    [0.0, -1.0, 0.0]
    >>> nominal_twist(0.0, "robot")
    Traceback (most recent call last):
    ...
    ValueError: nominal frame must be one of ('tool', 'world'), got 'robot'
    """
    if frame not in NOMINAL_FRAMES:
        raise ValueError(f"nominal frame must be one of {NOMINAL_FRAMES}, got {frame!r}")
    theta = np.asarray(theta, float)
    v = np.asarray(t0, float)
    if frame == "tool":
        return np.broadcast_to(v, theta.shape + (3,)).copy()
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[0] + s * v[1], -s * v[0] + c * v[1], np.full(theta.shape, v[2])], -1)


# ----------------------------------------------------------------------------
# The admittance (docs/theory.md §9)
# ----------------------------------------------------------------------------
def admittance_from_params(p):
    """A = L·Lᵀ with L lower triangular, L11 = 1, and log-diagonals.

    ``p = (l21, log l22, l31, l32, log l33)``, shape (..., 5) → A (..., 3, 3),
    symmetric positive definite with a11 = 1 for every finite p.

    >>> admittance_from_params([0, 0, 0, 0, 0]).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    p = np.asarray(p, float)
    if p.shape[-1] != N_PARAMS:
        raise AdmittanceError(f"admittance parameters must have 5 entries, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise AdmittanceError(f"admittance parameters must be finite, got {p!r}")
    L = np.zeros(p.shape[:-1] + (3, 3))
    L[..., 0, 0] = 1.0
    L[..., 1, 0] = p[..., 0]
    L[..., 1, 1] = np.exp(p[..., 1])
    L[..., 2, 0] = p[..., 2]
    L[..., 2, 1] = p[..., 3]
    L[..., 2, 2] = np.exp(p[..., 4])
    return L @ np.swapaxes(L, -1, -2)


def params_from_admittance(A):
    """The five Cholesky parameters of A / a11 (inverse of :func:`admittance_from_params`).

    >>> A = admittance_from_params([0.3, -0.2, -0.5, 0.1, -1.0])
    >>> np.round(params_from_admittance(2.5 * A), 12).tolist()
    [0.3, -0.2, -0.5, 0.1, -1.0]
    """
    A = check_admittance(A)
    A = A / A[..., :1, :1]
    L = np.linalg.cholesky(A)
    return np.stack([L[..., 1, 0], np.log(L[..., 1, 1]), L[..., 2, 0], L[..., 2, 1],
                     np.log(L[..., 2, 2])], -1)


def is_positive_definite(A, tol: float = 0.0):
    """Whether each A is symmetric (to 1e-9 relative) and positive definite.

    >>> bool(is_positive_definite(np.diag([1.0, 2.0, 3.0]))), bool(is_positive_definite(-np.eye(3)))
    (True, False)
    """
    A = np.asarray(A, float)
    scale = np.maximum(np.abs(A).max(axis=(-1, -2)), 1e-300)
    sym = np.abs(A - np.swapaxes(A, -1, -2)).max(axis=(-1, -2)) <= 1e-9 * scale
    ev = np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))
    return sym & (ev[..., 0] > tol * scale)


def check_admittance(A):
    """Return A as an array, or raise :class:`AdmittanceError` naming the fault.

    >>> check_admittance([[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    Traceback (most recent call last):
    ...
    admlib.screws.AdmittanceError: admittance is not positive definite: smallest eigenvalue -1
    """
    A = np.asarray(A, float)
    if A.shape[-2:] != (3, 3):
        raise AdmittanceError(f"admittance must be 3×3, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise AdmittanceError("admittance has non-finite entries")
    if not np.all(np.abs(A - np.swapaxes(A, -1, -2)) <= 1e-9 * np.abs(A).max()):
        raise AdmittanceError("admittance is not symmetric")
    ev = np.linalg.eigvalsh(A)[..., 0]
    if np.any(ev <= 0):
        raise AdmittanceError(
            f"admittance is not positive definite: smallest eigenvalue {float(np.min(ev)):.6g}")
    return A


def compliance_center(A):
    """Compliance centre (xcc, ycc) = (−a23/a33, a13/a33) in the body frame (thesis §1.4.4).

    >>> compliance_center([[1.0, 0.0, -0.36], [0.0, 0.32, 0.0], [-0.36, 0.0, 0.2]]).round(6).tolist()
    [-0.0, -1.8]
    """
    A = np.asarray(A, float)
    a33 = A[..., 2, 2]
    return np.stack([-A[..., 1, 2] / a33, A[..., 0, 2] / a33], -1)
