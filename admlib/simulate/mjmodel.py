"""The MuJoCo model of a task (docs/theory.md §16.4): settings, the convex pieces of
the fixed part, the MJCF text and the nominal twist of each approach frame.  Used by
:mod:`admlib.simulate.mjengine`, which documents the model.

>>> from admlib.geometry import rect_task
>>> xml = build_mjcf(rect_task(6), np.eye(3), 0.3, MjSettings())
>>> xml.count('<geom name="fixed'), 'integrator="discrete"' in xml
(3, True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Task, polygon_area, triangulate
from ..screws import NOMINAL_FRAMES, nominal_twist

__all__ = ["MjSettings", "NOMINAL_FRAMES", "SLOTS", "SLOT_WIDTH", "convex_pieces", "build_mjcf",
           "nominal_twist_body"]

_COLLINEAR = 1e-12      # |cross| below which three vertices count as collinear (W²)
SLOTS = 2              # contacts reported per convex piece (a convex pair has one patch)
SLOT_WIDTH = 8                 # sensor values per slot: found, force (3), dist, linvel (3)


def _installed_mujoco() -> str:
    import mujoco       # imported on use: the rest of admlib does not need it
    return mujoco.__version__


@dataclass(frozen=True)
class MjSettings:
    """MuJoCo model and stopping settings (time in nominal-travel units, lengths in W)."""

    dt: float = 0.01            # step h
    mass: float = 1e-9          # the peg's own mass and rotational inertia (M = mass·I)
    hole_mass: float = 1e12     # the fixed part's mass on its slide (at rest, or the carrier frame)
    chunk: int = 100            # steps per C rollout call between the stopping checks
    timeconst_steps: float = 2.0  # solref[0] = timeconst_steps·dt (if stiffness = 0)
    dampratio: float = 2.5      # solref[1]
    stiffness: float = 0.0      # > 0: solref = (−stiffness, −damping), direct aref = −b·v − k·r
    damping: float = 0.0
    dmin: float = 0.9           # solimp[0]: impedance at zero penetration
    dmax: float = 0.9           # solimp[1]: impedance at ≥ 1e-3 penetration
    tolerance: float = 1e-14    # Newton solver tolerance (1e-12 and looser move outcomes, §16.4)
    impratio: float = 10.0      # friction-to-normal impedance ratio (elliptic cones)
    margin: float = 0.0
    half_z: float = 0.25        # half-thickness of the extruded prisms
    max_time: float = 200.0
    phi_window: float = 0.1     # φ is the normal force averaged over this time
    stall_window: float = 2.0
    stall_drop: float = 1e-4
    rest_speed: float = 1e-3    # |t| (nominal speeds) below which the peg is at rest
    rest_window: float = 0.5
    pivot_slip: float = 1e-2    # contact slip (nominal speeds) below which a stall is a pivot
    oob_theta: float = math.pi / 4
    oob_x: float | None = None  # None: the task's chamfer half-width b
    # the MuJoCo version the settings are for: part of every cache key made from them
    mujoco: str = field(default_factory=_installed_mujoco)


# ----------------------------------------------------------------------------
# Convex decomposition of the fixed part
# ----------------------------------------------------------------------------
def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _clean(poly: list) -> list:
    """Drop vertices collinear with their neighbours (CCW polygon as a list of tuples)."""
    out = list(poly)
    k = 0
    while k < len(out) and len(out) > 3:
        a, b, c = out[k - 1], out[k], out[(k + 1) % len(out)]
        if abs(_cross(a, b, c)) <= _COLLINEAR:
            out.pop(k)
            k = 0
        else:
            k += 1
    return out


def _convex(poly: list) -> bool:
    n = len(poly)
    return all(_cross(poly[k - 1], poly[k], poly[(k + 1) % n]) > -_COLLINEAR for k in range(n))


def _merge(p: list, q: list):
    """p ∪ q if they share an edge (as CCW lists) and the union is convex, else None."""
    for i in range(len(p)):
        a, b = p[i], p[(i + 1) % len(p)]
        for j in range(len(q)):
            if q[j] == b and q[(j + 1) % len(q)] == a:
                # p from b round to a, then q from a round to b (exclusive ends)
                pp = [p[(i + 1 + k) % len(p)] for k in range(len(p))]        # b … a
                qq = [q[(j + 1 + k) % len(q)] for k in range(len(q))]        # a … b
                u = _clean(pp[:-1] + qq[:-1])
                return u if _convex(u) else None
    return None


def convex_pieces(fixed) -> list[np.ndarray]:
    """The fixed part cut into convex CCW polygons whose union is the fixed part:
    ear-clipping triangles (:func:`admlib.geometry.triangulate`) merged across shared
    edges while the union stays convex (Hertel–Mehlhorn), largest merges first.

    >>> from admlib.geometry import rect_task
    >>> len(convex_pieces(rect_task(6).fixed))
    3
    """
    polys = [[tuple(map(float, v)) for v in t] for t in triangulate(fixed)]
    merged = True
    while merged:
        merged = False
        best = None
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                u = _merge(polys[i], polys[j])
                if u is not None:
                    area = abs(polygon_area(np.array(u)))
                    if best is None or area > best[0]:
                        best = (area, i, j, u)
        if best is not None:
            _, i, j, u = best
            polys = [p for k, p in enumerate(polys) if k not in (i, j)] + [u]
            merged = True
    return [np.array(p) for p in polys]


# ----------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------
def _mesh(name: str, poly, hz: float) -> str:
    v = " ".join(f"{x:.17g} {y:.17g} {z:g}" for z in (-hz, hz) for x, y in np.asarray(poly))
    return f'<mesh name="{name}" vertex="{v}"/>'


def build_mjcf(task: Task, A, mu: float, st: MjSettings) -> str:
    """The MJCF text of the task under admittance A at friction μ' (see module doc).

    The fixed part is a body ``hole`` on a slide along world y with mass
    ``Settings.hole_mass``: at rest for the ``tool`` approach, moving up at unit speed
    for ``world`` (the simulation then runs in the carrier's frame, see module doc).
    Sensor block k (one per convex piece) reports, for the two strongest contacts of
    the peg with piece k: found, force (contact frame, normal first), dist, linvel."""
    A = np.asarray(A, float)
    lam, U = np.linalg.eigh(A)
    pieces = convex_pieces(task.fixed)
    hz = st.half_z
    assets = [_mesh("peg", task.peg, hz)] + [_mesh(f"fixed{k}", p, hz) for k, p in enumerate(pieces)]
    solref = (f"{-st.stiffness:.17g} {-st.damping:.17g}" if st.stiffness > 0
              else f"{st.timeconst_steps * st.dt:.17g} {st.dampratio:.17g}")
    contact = (f'solref="{solref}" solimp="{st.dmin:.17g} {st.dmax:.17g} 0.001 0.5 2" '
               f'margin="{st.margin:.17g}" friction="{mu:.17g} 0 0" condim="3"')
    fixed = "".join(f'<geom name="fixed{k}" type="mesh" mesh="fixed{k}" contype="2" conaffinity="1" '
                    f'{contact}/>' for k in range(len(pieces)))
    acts = "".join(
        f'<general name="wrist{k}" site="origin" gear="{u[0]:.17g} {u[1]:.17g} 0 0 0 {u[2]:.17g}" '
        f'gainprm="{1 / l:.17g}" biastype="affine" biasprm="0 0 {-1 / l:.17g}"/>'
        for k, (l, u) in enumerate(zip(lam, U.T)))
    sensors = "".join(f'<contact geom1="peg" geom2="fixed{k}" data="found force dist linvel" '
                      f'reduce="maxforce" num="{SLOTS}"/>' for k in range(len(pieces)))
    m, M = st.mass, st.hole_mass
    return f"""<mujoco model="admlib-{task.shape}">
<compiler angle="radian"/>
<option timestep="{st.dt:.17g}" integrator="discrete" gravity="0 0 0" cone="elliptic"
 solver="Newton" iterations="200" tolerance="{st.tolerance:.17g}" ls_tolerance="1e-6"
 impratio="{st.impratio:.17g}"><flag multiccd="enable" warmstart="enable" refsafe="disable"/></option>
<asset>{"".join(assets)}</asset>
<worldbody>
<body name="hole"><inertial pos="0 0 0" mass="{M:.17g}" diaginertia="{M:.17g} {M:.17g} {M:.17g}"/>
<joint name="hole_y" type="slide" axis="0 1 0" limited="false"/>{fixed}</body>
<body name="peg"><inertial pos="0 0 0" mass="{m:.17g}" diaginertia="{m:.17g} {m:.17g} {m:.17g}"/>
<joint name="x" type="slide" axis="1 0 0" limited="false"/>
<joint name="y" type="slide" axis="0 1 0" limited="false"/>
<joint name="theta" type="hinge" axis="0 0 1" limited="false"/>
<geom name="peg" type="mesh" mesh="peg" contype="1" conaffinity="2" {contact}/>
<site name="origin" pos="0 0 0"/></body></worldbody>
<actuator>{acts}</actuator><sensor>{sensors}</sensor></mujoco>"""


def nominal_twist_body(theta: float, frame: str) -> tuple[float, float, float]:
    """t0_B, the nominal twist in the body frame at the body origin: ``tool`` (the
    thesis, docs/theory.md §1) (0, −1, 0); ``world`` (a Cartesian move straight down,
    t0_W = (0, −1, 0)) R(θ)ᵀ·(0, −1) with ω = 0: :func:`admlib.screws.nominal_twist`.

    >>> nominal_twist_body(0.3, "tool")
    (0.0, -1.0, 0.0)
    >>> [round(v, 6) for v in nominal_twist_body(math.pi / 2, "world")]
    [-1.0, -0.0, 0.0]
    """
    if frame not in NOMINAL_FRAMES:
        raise ValueError(f"nominal_frame must be one of {', '.join(NOMINAL_FRAMES)}, got {frame!r}")
    return tuple(float(v) for v in nominal_twist(float(theta), frame))     # admlib.screws
