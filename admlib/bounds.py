"""Misalignment bounds on the peg's tip (docs/theory.md §3; thesis §3.1).

Lengths in peg widths W, angles in rad.  The bounds are in the world frame: the tip's x,
its height above its assembled height, and the peg's rotation θ.

>>> DEFAULT_BOUNDS.x_tip
(-1.87, 1.87)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import TaskError

__all__ = ["Bounds", "DEFAULT_BOUNDS", "THETA_BOUND", "X_TIP_BOUND", "Y_TIP_BOUND", "finite"]

THETA_BOUND = math.pi / 36          # 5 degrees (thesis §3.1)
X_TIP_BOUND = 1.87                  # tip lateral misalignment (thesis §3.1)
Y_TIP_BOUND = 24.5                  # tip height above its assembled height


def finite(name: str, value) -> float:
    """A finite float, or a TaskError naming the value.

    >>> finite("mu", "x")
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: mu must be a number, got 'x'
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TaskError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise TaskError(f"{name} must be finite, got {value!r}")
    return v


def _interval(name: str, value, symmetric: bool) -> tuple[float, float]:
    """An interval from a pair (lo, hi), or a scalar: ±v when symmetric, else [0, v]."""
    if np.ndim(value) == 0:
        v = finite(name, value)
        lo, hi = (-v, v) if symmetric else (0.0, v)
    else:
        vals = list(value)
        if len(vals) != 2:
            raise TaskError(f"{name} must be a scalar or a (lo, hi) pair, got {value!r}")
        lo, hi = finite(f"{name}[0]", vals[0]), finite(f"{name}[1]", vals[1])
    if lo > hi:
        raise TaskError(f"{name} bounds are inverted: lo={lo!r} > hi={hi!r}")
    if lo == hi:
        raise TaskError(f"{name} bounds are empty: lo = hi = {lo!r}")
    return (lo, hi)


@dataclass(frozen=True)
class Bounds:
    """Robot misalignment bounds on the peg's tip point T (docs/theory.md §3).

    ``x_tip``: world x of T; ``y_tip``: height of T above its assembled height;
    ``theta``: peg rotation (rad).  Each is a (lo, hi) pair.  A scalar means ±v for
    x and θ and [0, v] for y.

    >>> Bounds().theta == (-math.pi / 36, math.pi / 36)
    True
    >>> Bounds(theta=(0.1, -0.1))
    Traceback (most recent call last):
    ...
    admlib.geometry.TaskError: theta bounds are inverted: lo=0.1 > hi=-0.1
    """

    x_tip: tuple[float, float] = (-X_TIP_BOUND, X_TIP_BOUND)
    y_tip: tuple[float, float] = (0.0, Y_TIP_BOUND)
    theta: tuple[float, float] = (-THETA_BOUND, THETA_BOUND)

    def __post_init__(self):
        object.__setattr__(self, "x_tip", _interval("x_tip", self.x_tip, True))
        object.__setattr__(self, "y_tip", _interval("y_tip", self.y_tip, False))
        object.__setattr__(self, "theta", _interval("theta", self.theta, True))
        if max(abs(t) for t in self.theta) >= math.pi / 2:
            raise TaskError(f"theta bounds must lie within ±π/2, got {self.theta!r}")

    def to_json(self) -> dict:
        """Scalars where the interval has the default form (±v, or [0, v] for y)."""
        def enc(iv, symmetric):
            lo, hi = iv
            if (symmetric and lo == -hi) or (not symmetric and lo == 0.0):
                return hi
            return [lo, hi]
        return {"x_tip": enc(self.x_tip, True), "y_tip": enc(self.y_tip, False),
                "theta": enc(self.theta, True)}

    @classmethod
    def from_json(cls, d: dict) -> "Bounds":
        return cls(x_tip=d["x_tip"], y_tip=d["y_tip"], theta=d["theta"])


DEFAULT_BOUNDS = Bounds()
