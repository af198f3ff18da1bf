"""MuJoCo as a second engine (admlib.simulate.mjengine; docs/theory.md §16.4)."""
import math

import numpy as np
import pytest
from shapely.geometry import Polygon
from shapely.ops import unary_union

from admlib.geometry import make_task, peg_world, rect_task, tip_world
from admlib.screws import AdmittanceError
from admlib.simulate.admittances import admittance
from admlib.simulate.core import StartError
from admlib.simulate.mjengine import (convex_pieces, free_twist, nominal_twist_body,
                                      simulate_mujoco)
from admlib.simulate.mjmodel import MjSettings, build_mjcf, collision_pieces, reflex_vertices

pytest.importorskip("mujoco")


def _start(task, x_tip, theta, gap=0.2):
    """A start with the tip at x_tip and the peg's lowest point gap above the fixed part."""
    q = np.array([0.0, 0.0, theta])
    q[:2] = [x_tip, 0.0] - (tip_world(task, q) - q[:2])
    q[1] += task.fixed[:, 1].max() + gap - peg_world(task, q)[:, 1].min()
    return q


@pytest.mark.parametrize("shape,ar", [("rect", 2), ("rect", 6), ("tri", 6), ("tri", 2),
                                      ("stake", 6), ("stake", 2), ("stake", 12)])
def test_convex_pieces_union_is_the_fixed_part(shape, ar):
    fixed = make_task(shape, ar).fixed
    pieces = convex_pieces(fixed)
    F = Polygon(fixed)
    for p in pieces:
        P = Polygon(p)
        assert P.is_valid and P.exterior.is_ccw
        assert P.convex_hull.area == pytest.approx(P.area, rel=1e-12)        # convex
    U = unary_union([Polygon(p) for p in pieces])
    assert U.area == pytest.approx(F.area, rel=1e-12)
    assert U.symmetric_difference(F).area < 1e-12 * F.area
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(F.area, rel=1e-12)  # no overlap


@pytest.mark.parametrize("shape,ar", [("rect", 6), ("tri", 6), ("stake", 2), ("stake", 6), ("stake", 12)])
def test_collision_pieces_cover_the_fixed_part_and_leave_no_seam_at_a_reflex_vertex(shape, ar):
    """Union the fixed part; at each reflex vertex only the two incident edges' pieces
    meet it, each extended along its edge's line past the vertex."""
    fixed = make_task(shape, ar).fixed
    pieces = collision_pieces(fixed)
    F = Polygon(fixed)
    for p in pieces:
        P = Polygon(p)
        assert P.is_valid and P.convex_hull.area == pytest.approx(P.area, rel=1e-12)
        assert P.difference(F).area < 1e-12 * F.area                         # inside
    assert unary_union([Polygon(p) for p in pieces]).symmetric_difference(F).area < 1e-12 * F.area
    rv = reflex_vertices(fixed)
    assert rv
    for a, v, c in rv:
        near = [Polygon(p) for p in pieces if Polygon(p).distance(Polygon([v, v + 1e-3, v - [1e-3, -1e-3]])) < 1e-3]
        assert len(near) == 2
        for e0 in (a, c):
            u = (v - e0) / np.linalg.norm(v - e0)
            past = v + 0.05 * u                 # on the edge's line, beyond the vertex
            assert any(P.exterior.distance(_pt(past)) < 1e-12 for P in near)


def _pt(x):
    from shapely.geometry import Point
    return Point(*map(float, x))


def test_no_contact_normal_at_a_taper_corner_is_a_seam_normal():
    """The stake AR 6 peg tip at the hole's wall-to-taper corner (MuJoCo's stopping pose
    of a start that jammed on the partition's seam): every contact normal MuJoCo finds
    is a surface's normal.  The exact partition (``reach=0``) gives the seam's, which
    pushes the peg up and out (0.80, 0.59)."""
    import mujoco
    task = make_task("stake", 6, 0.3)
    q = [-0.60735, 2.87292, 0.194843]
    # the surfaces' normals: the fixed part's edges, and the peg's edges at the pose
    # (an edge of the peg nearly flush with a wall has its own normal)
    surf = []
    for P in (np.asarray(task.fixed, float), peg_world(task, np.array([q]))[0]):
        surf += [(e[::-1] * [1, -1]) / np.linalg.norm(e)
                 for e in (P[(k + 1) % len(P)] - P[k] for k in range(len(P)))]

    def normals(reach):
        m = mujoco.MjModel.from_xml_string(build_mjcf(task, np.eye(3), 0.3, MjSettings(reach=reach)))
        d = mujoco.MjData(m)
        d.qpos[:] = [0.0, *q]
        mujoco.mj_forward(m, d)
        return [c.frame[:2] for c in d.contact[:d.ncon]]

    def is_surface(n):
        return min(min(np.linalg.norm(n - s), np.linalg.norm(n + s)) for s in surf) < 1e-6

    assert all(is_surface(n) for n in normals(0.5))
    assert not all(is_surface(n) for n in normals(0.0))


def test_convex_pieces_of_a_nonconvex_l():
    L = [[0, 0], [0, 2], [1, 2], [1, 1], [2, 1], [2, 0]]          # clockwise, like a fixed part
    pieces = convex_pieces(L)
    assert len(pieces) == 2
    U = unary_union([Polygon(p) for p in pieces])
    assert U.symmetric_difference(Polygon(L)).area < 1e-12


def _friction_A():
    task = rect_task(2, 0.3)
    return admittance(task, "friction")


@pytest.mark.parametrize("which", ["diag", "friction"])
@pytest.mark.parametrize("frame", ["tool", "world"])
def test_free_space_twist_is_t0_plus_A_w(which, frame):
    task = rect_task(2, 0.3)
    A = np.diag([1.0, 0.5, 0.25]) if which == "diag" else _friction_A()
    if which == "friction":
        ev = np.linalg.eigvalsh(A)
        assert ev[0] < 1e-5 and ev[-1] / ev[0] > 1e5              # the near-singular case
    w = np.array([0.2, 0.4, -0.8]) if which == "diag" else np.array([1e-3, 2e-3, 5e-3])
    q = np.array([0.3, 9.0, 0.04])
    t = free_twist(task, A, w, q, nominal_frame=frame)
    want = np.array(nominal_twist_body(q[2] + 0.0, frame)) + A @ w
    # world: t0_B follows θ, which moves by h·ω per step; compare at the pose of the step
    if frame == "world":
        th_prev = q[2] + 4 * 0.01 * t[2]
        want = np.array(nominal_twist_body(th_prev, frame)) + A @ w
    assert np.linalg.norm(t - want) <= 0.01 * np.linalg.norm(want)


def test_world_frame_falls_straight_down_tool_frame_along_the_axis():
    task = rect_task(6, 0.3)
    q0 = np.array([0.4, 12.0, 0.08])
    rw = simulate_mujoco(task, np.eye(3), [q0], nominal_frame="world", max_time=2.0)
    rt = simulate_mujoco(task, np.eye(3), [q0], nominal_frame="tool", max_time=2.0)
    assert rw.outcomes == rt.outcomes == ["step_limit"] and np.isnan(rw.first_contact[0])
    assert np.allclose(rw.q_final[0], q0 + [0.0, -2.0, 0.0], atol=1e-9)
    d = 2.0 * np.array([math.sin(q0[2]), -math.cos(q0[2]), 0.0])       # R(θ)·(0, −1)·2
    assert np.allclose(rt.q_final[0], q0 + d, atol=1e-9)


@pytest.mark.parametrize("shape", ["rect", "tri", "stake"])
def test_one_short_rollout_per_shape_assembles(shape):
    task = make_task(shape, 2, 0.3)
    q = _start(task, 0.6, 0.03)
    r = simulate_mujoco(task, np.eye(3), [q])
    assert r.outcomes == ["assembled"]
    assert r.q_final[0, 1] <= task.y_assembled
    assert 0 < r.first_contact[0] < r.time[0]
    assert r.phi_max[0] > 0 and r.states[0][0] == "free" and len(r.states[0]) > 1
    assert r.penetration[0] < 0.02


def test_bad_inputs_name_the_value():
    task = rect_task(6, 0.3)
    q = _start(task, 0.0, 0.0)
    with pytest.raises(ValueError, match="nominal_frame.*'robot'"):
        simulate_mujoco(task, np.eye(3), [q], nominal_frame="robot")
    with pytest.raises(AdmittanceError):
        simulate_mujoco(task, -np.eye(3), [q])
    with pytest.raises(StartError, match="penetrates"):
        simulate_mujoco(task, np.eye(3), [[0.3, 1.0, 0.0]])
    with pytest.raises(ValueError, match="dt must be"):
        simulate_mujoco(task, np.eye(3), [q], dt=0.0)


def test_any_pose_starts_from_a_pose_outside_the_bounds_but_not_inside_the_part():
    """A diagnosis from another engine's pose: outside the misalignment bounds it is no
    valid start, but ``any_pose`` rolls it out; a penetrating pose is refused either way."""
    task = rect_task(6, 0.3)
    q = _start(task, 0.0, math.radians(30.0))          # beyond the ±5° bounds
    with pytest.raises(StartError, match="outside the misalignment bounds"):
        simulate_mujoco(task, np.eye(3), [q])
    r = simulate_mujoco(task, np.eye(3), [q], any_pose=True, max_time=2.0)
    assert r.steps[0] > 0 and np.isfinite(r.q_final).all()
    with pytest.raises(StartError, match="penetrates"):
        simulate_mujoco(task, np.eye(3), [[0.3, 1.0, 0.0]], any_pose=True)


def test_friction_A_on_rect_ar2_wedges_at_two_contacts():
    """The friction-selected A (eigenvalues 6e-6 … 1) tips the peg into both chamfers,
    where it comes to rest held by two contacts (docs/theory.md §16.4)."""
    task = rect_task(2, 0.3)
    q = _start(task, 1.585, 0.05)
    r = simulate_mujoco(task, _friction_A(), [q])
    assert r.outcomes == ["jammed"] and r.reason == ["two contacts at rest"]
    assert r.states[0][-1] == "fixed0 fixed1"
    assert 0.3 < abs(r.q_final[0, 2]) < math.pi / 4


def test_a_start_does_not_depend_on_its_batch_and_reruns_are_identical():
    task = rect_task(2, 0.3)
    q = np.array([_start(task, x, th) for x, th in ((0.9, 0.04), (-1.2, -0.05), (0.1, 0.0))])
    r1 = simulate_mujoco(task, np.eye(3), q, max_time=3.0)
    r2 = simulate_mujoco(task, np.eye(3), q, max_time=3.0)
    r3 = simulate_mujoco(task, np.eye(3), q[[2, 0]], max_time=3.0)
    for k in ("outcome", "time", "phi_max", "q_final", "first_contact", "path_length"):
        assert np.array_equal(getattr(r1, k), getattr(r2, k), equal_nan=True), k
        assert np.array_equal(getattr(r1, k)[[2, 0]], getattr(r3, k), equal_nan=True), k


def test_settings_carry_the_mujoco_version():
    import mujoco
    from dataclasses import asdict

    from admlib.simulate.mjmodel import MjSettings
    assert asdict(MjSettings())["mujoco"] == mujoco.__version__ == "4.0.0"
    task = rect_task(6, 0.3)
    with pytest.raises(ValueError, match="for mujoco '3.9.9'"):
        simulate_mujoco(task, np.eye(3), [_start(task, 0.0, 0.0)], mujoco="3.9.9")
