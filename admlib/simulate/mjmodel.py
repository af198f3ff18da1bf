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

__all__ = ["MjSettings", "NOMINAL_FRAMES", "SLOTS", "SLOT_WIDTH", "convex_pieces", "collision_pieces",
           "reflex_vertices", "build_mjcf",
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
    impratio: float = 100.0     # friction-to-normal impedance ratio (elliptic cones); 10 creeps (§16.4)
    margin: float = 0.0
    reach: float = 0.5          # W: the collision pieces' overlap past a reflex vertex (collision_pieces)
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



def _hull(pts: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull
    return pts[ConvexHull(pts).vertices]


def _ccw(poly) -> np.ndarray:
    P = np.asarray(poly, float)
    return P if polygon_area(P) > 0 else P[::-1]


def reflex_vertices(fixed) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The fixed part's reflex vertices (interior angle above 180°, the hole's convex
    corners: a slot's bottom corners, a taper's ends) as (previous vertex, vertex, next
    vertex) of the CCW outline."""
    P = _ccw(fixed)
    n = len(P)
    return [(P[i - 1], P[i], P[(i + 1) % n]) for i in range(n)
            if _cross(P[i - 1], P[i], P[(i + 1) % n]) < -_COLLINEAR]


def collision_pieces(fixed, reach: float = 0.5) -> list[np.ndarray]:
    """The convex collision geometry of the fixed part: :func:`convex_pieces`, with the
    seams taken away from its reflex vertices.

    A seam of the partition ends at a reflex vertex v (where the hole's wall meets its
    taper, say).  A peg vertex sliding round v penetrates the piece beyond the seam, and
    MuJoCo's convex collision then pushes it out along the seam's normal, which no
    surface of the fixed part has: the peg wedges on a face that is not there
    (docs/theory.md §16.4).  So at each reflex vertex the piece holding each incident
    edge is extended along that edge's line past v, by up to ``reach`` W (halved until
    the extended piece stays inside the fixed part), and any other piece meeting v is
    cut back from it while the union stays the fixed part.  Near v the peg then meets
    only the two surfaces' own lines; the pieces overlap there, and their union is
    still the fixed part (``tests/test_mjengine.py``).

    >>> from admlib.geometry import make_task
    >>> len(collision_pieces(make_task("stake", 6, 0.3).fixed))
    5
    """
    from shapely.geometry import Polygon
    from shapely.ops import unary_union
    F = Polygon(_ccw(fixed))
    pieces = [_ccw(p) for p in convex_pieces(fixed)]
    if reach <= 0:
        return pieces
    tol = 1e-12 * max(1.0, F.area)

    def holder(a, b):
        m, nrm = (a + b) / 2, np.array([b[1] - a[1], a[0] - b[0]])
        inside = m + 1e-7 * nrm / np.linalg.norm(nrm)
        if not F.contains(_pt(inside)):
            inside = m - 1e-7 * nrm / np.linalg.norm(nrm)
        for j, p in enumerate(pieces):
            if Polygon(p).exterior.distance(_pt(m)) < 1e-9 and Polygon(p).contains(_pt(inside)):
                return j
        return None

    for a, v, c in reflex_vertices(fixed):
        ext = []
        for e0 in (a, c):
            j = holder(e0, v)
            if j is None:
                continue
            u = (v - e0) / np.linalg.norm(v - e0)
            r = reach
            while r > 1e-3 * reach:
                h = _hull(np.vstack([pieces[j], v + r * u]))
                if Polygon(h).difference(F).area <= tol:
                    pieces[j] = _ccw(h)
                    break
                r /= 2
            ext.append((j, r))
        keep = {j for j, _ in ext}
        if len(keep) < 2:
            continue
        cut = min(r for _, r in ext) / 4
        bis = (a - v) / np.linalg.norm(a - v) + (c - v) / np.linalg.norm(c - v)
        out = -bis / np.linalg.norm(bis)                 # from v into the fixed part
        for j, p in enumerate(pieces):
            if j in keep or not np.any(np.all(np.abs(p - v) < 1e-12, 1)):
                continue
            far = Polygon(p).intersection(_halfplane(v + cut * out, out, F))
            trial = pieces[:j] + ([_ccw(np.asarray(far.exterior.coords)[:-1])]
                                  if far.area > 0 else []) + pieces[j + 1:]
            if unary_union([Polygon(q) for q in trial]).symmetric_difference(F).area <= tol:
                pieces[j] = trial[j]
    return [np.asarray(p) for p in pieces]


def _pt(x):
    from shapely.geometry import Point
    return Point(float(x[0]), float(x[1]))


def _halfplane(o, n, F):
    """The half-plane {x: (x − o)·n ≥ 0} clipped to a box round F, as a polygon."""
    from shapely.geometry import Polygon
    x0, y0, x1, y1 = F.bounds
    L = 4 * max(x1 - x0, y1 - y0, 1.0)
    t = np.array([-n[1], n[0]])
    return Polygon([o - L * t, o + L * t, o + L * t + L * n, o - L * t + L * n])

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
    pieces = collision_pieces(task.fixed, st.reach)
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
