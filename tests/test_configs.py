"""State IDs and configuration sets (admlib/configs.py; docs/theory.md §4): the contact
data of a ConfigSet against contact geometry computed here independently (rotations
written out, shapely for which side the material is on), and subset / concat."""
import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from admlib.configs import (USES, ConfigSet, Contact, contact_geometry, edge_length, parse_state,
                            single_config, two_point_config)
from admlib.contact import analyse
from admlib.geometry import TaskError, rect_task, stake_task, tri_task

TASKS = [rect_task(6), tri_task(3), stake_task(6)]


def _R(th):
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s], [s, c]])


def _world_peg(task, q):
    return task.peg @ _R(q[2]).T + q[:2]


def _configs(task, n=6, seed=0):
    """(state, q, δ) at random (δ, θ) inside every single-point state's box, and the
    two-point states' velocity extremals."""
    rng = np.random.default_rng(seed)
    an = analyse(task)
    out = []
    for s in an.states:
        if s.kind == "single":
            for d, th in zip(rng.uniform(*s.delta[0], n), rng.uniform(*s.theta, n)):
                out.append((s.id, single_config(task, s.id, d, th), d))
    for sid, q in zip(an.velocity.ids, an.velocity.q):
        if " " in sid:
            out.append((sid, q, None))
    return out


# ---------------------------------------------------------------------------
# State IDs
# ---------------------------------------------------------------------------
def test_state_ids_round_trip():
    t = rect_task(6)
    for sid in analyse(t).ids:
        assert " ".join(c.id for c in parse_state(t, sid)) == sid
    assert parse_state(t, "E6-V4") == (Contact("EV", 5, 3),)


@pytest.mark.parametrize("sid,msg", [
    ("V4E2", "'V4E2' is not of the form Vi-Ej or Ei-Vj"),
    ("V4-V2", "'V4-V2' is not of the form"),
    ("E3-V3 V4-E2 E6-V4", "state ID must have one or two contacts"),
    ("V11-E2", "names fixed vertex 11, but the fixed part has 10 vertices"),
    ("E3-V5", "names peg vertex 5, but the peg has 4 vertices"),
    ("V4-E0", "names peg edge 0, but the peg has 4 edges"),
])
def test_bad_state_ids_are_named(sid, msg):
    with pytest.raises(TaskError, match=msg):
        parse_state(rect_task(6), sid)


def test_edge_length_is_the_edge_the_contact_slides_on():
    t = stake_task(6)
    for c in (Contact("VE", 3, 1), Contact("EV", 4, 2)):
        poly = t.peg if c.kind == "VE" else t.fixed
        k = c.peg if c.kind == "VE" else c.fixed
        assert edge_length(t, c) == pytest.approx(np.linalg.norm(poly[(k + 1) % len(poly)] - poly[k]),
                                                  rel=1e-15)


# ---------------------------------------------------------------------------
# Configurations of a state
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("task", TASKS, ids=lambda t: t.shape)
def test_single_config_puts_the_contact_at_delta(task):
    for sid, q, d in _configs(task):
        if d is None:
            continue
        (c,) = parse_state(task, sid)
        P = _world_peg(task, q)
        if c.kind == "VE":          # the fixed vertex on the peg edge, δ from the edge start
            a, b, p = P[c.peg], P[(c.peg + 1) % len(P)], task.fixed[c.fixed]
        else:                       # the peg vertex on the fixed edge, δ from its start
            a, b, p = task.fixed[c.fixed], task.fixed[(c.fixed + 1) % len(task.fixed)], P[c.peg]
        u = (b - a) / np.linalg.norm(b - a)
        np.testing.assert_allclose(p, a + d * u, atol=1e-12)


def test_configurations_broadcast_over_delta_and_theta():
    t = rect_task(6)
    D, TH = np.meshgrid(np.linspace(0.5, 3, 4), np.linspace(-0.05, 0.05, 3))
    q = single_config(t, "E3-V3", D, TH)
    assert q.shape == (3, 4, 3)
    np.testing.assert_array_equal(q[1, 2], single_config(t, "E3-V3", D[1, 2], TH[1, 2]))


def test_two_point_config_holds_both_contacts():
    t = rect_task(6)
    s = analyse(t).state("V4-E2 E6-V4")
    th = np.linspace(*s.arcs[0], 5)
    q, dl = two_point_config(t, s.id, th)
    assert q.shape == (5, 3) and dl.shape == (5, 2)
    for qk, dk in zip(q, dl):
        P = _world_peg(t, qk)
        np.testing.assert_allclose(t.fixed[3], P[1] + dk[0] * (P[2] - P[1]) / 6.0, atol=1e-12)
        wall = (t.fixed[6] - t.fixed[5]) / np.linalg.norm(t.fixed[6] - t.fixed[5])
        np.testing.assert_allclose(P[3], t.fixed[5] + dk[1] * wall, atol=1e-12)
    # the two hole walls are parallel at θ = 0: no configuration, NaN
    q, dl = two_point_config(t, "E4-V3 E6-V4", np.array([0.0]))
    assert np.isnan(q[0, :2]).all() and np.isnan(dl).all()


# ---------------------------------------------------------------------------
# ConfigSet.from_ids against independent contact geometry
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("task", TASKS, ids=lambda t: t.shape)
def test_from_ids_contact_data_against_independent_geometry(task):
    rows = _configs(task)
    ids, q = [r[0] for r in rows], np.array([r[1] for r in rows])
    cs = ConfigSet.from_ids(task, ids, q, "velocity")
    fixed = Polygon(task.fixed)
    assert cs.ids == ids and cs.uses == ["velocity"] * len(ids)
    for k, (sid, qk, d) in enumerate(rows):
        contacts = parse_state(task, sid)
        assert cs.nc[k] == len(contacts)
        R = _R(qk[2])
        peg = Polygon(_world_peg(task, qk))
        for slot, c in enumerate(contacts):
            r, n = cs.points[k, slot], cs.normals[k, slot]
            pw, nw = R @ r + qk[:2], R @ n                 # back in the world
            assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
            if c.kind == "VE":
                np.testing.assert_allclose(pw, task.fixed[c.fixed], atol=1e-9)
                e = task.peg[(c.peg + 1) % len(task.peg)] - task.peg[c.peg]
                assert abs(n @ e) < 1e-12                   # normal to the peg edge
                assert peg.contains(Point(pw + 1e-3 * nw))  # pushing into the peg
            else:
                np.testing.assert_allclose(r, task.peg[c.peg], atol=0)
                e = task.fixed[(c.fixed + 1) % len(task.fixed)] - task.fixed[c.fixed]
                assert abs(nw @ e) < 1e-12                  # normal to the fixed edge
                assert not fixed.contains(Point(pw + 1e-3 * nw))   # out of the material
                assert fixed.contains(Point(pw - 1e-3 * nw))       # against it
            # the wrenches: unit force n at r, torque r × n; the tangent n turned +90°
            np.testing.assert_allclose(cs.wn[k, slot], [n[0], n[1], r[0] * n[1] - r[1] * n[0]],
                                       atol=1e-15)
            np.testing.assert_allclose(cs.tangents[k, slot], [-n[1], n[0]], atol=0)
        if d is not None:
            assert cs.delta[k, 0] == pytest.approx(d, abs=1e-12)
            assert cs.delta[k, 1] == 0.0
        else:
            _, dl = two_point_config(task, sid, qk[2])
            np.testing.assert_allclose(cs.delta[k], dl, atol=1e-9)


def test_from_ids_round_trips_through_a_record():
    """A record stores (state, q) only; rebuilding gives the same contact data."""
    t = rect_task(6)
    an = analyse(t)
    cs = an.velocity
    back = ConfigSet.from_ids(t, cs.ids, cs.q.tolist(), cs.uses)
    for f in ("q", "delta", "nc", "points", "normals", "tangents", "wn", "wt"):
        np.testing.assert_array_equal(getattr(back, f), getattr(cs, f), err_msg=f)
    single = contact_geometry(t, parse_state(t, "E3-V3")[0], cs.q[cs.ids.index("E3-V3")])
    assert np.array_equal(single[0], back.points[cs.ids.index("E3-V3"), 0])


def test_from_ids_rejects_bad_input():
    t = rect_task(6)
    q = single_config(t, "E3-V3", 1.0, 0.0)
    with pytest.raises(ValueError, match="2 state IDs for 1 configurations"):
        ConfigSet.from_ids(t, ["E3-V3", "E3-V3"], q[None])
    with pytest.raises(ValueError, match="use must be one of .* got 'both'"):
        ConfigSet.from_ids(t, ["E3-V3"], q[None], "both")
    with pytest.raises(TaskError, match="names peg vertex 7"):
        ConfigSet.from_ids(t, ["E3-V7"], q[None])


# ---------------------------------------------------------------------------
# subset, with_use, concat
# ---------------------------------------------------------------------------
def test_subset_keeps_rows_and_state_names():
    t = rect_task(6)
    cs = analyse(t).constraint
    rows = np.array([len(cs) - 1, 0, 5])
    sub = cs.subset(rows)
    assert len(sub) == 3 and sub.states == cs.states
    assert sub.ids == [cs.ids[k] for k in rows] and sub.uses == [cs.uses[k] for k in rows]
    for f in ("q", "delta", "nc", "points", "normals", "wn", "wt"):
        np.testing.assert_array_equal(getattr(sub, f), getattr(cs, f)[rows], err_msg=f)
    mask = cs.nc == 2
    assert set(cs.subset(np.nonzero(mask)[0]).ids) == {s for s in cs.states if " " in s}


def test_with_use_changes_only_the_use():
    cs = analyse(rect_task(6)).velocity
    cert = cs.with_use("certification")
    assert cert.uses == ["certification"] * len(cs) and cert.ids == cs.ids
    np.testing.assert_array_equal(cert.wn, cs.wn)
    assert USES[cert.use[0]] == "certification"


def test_concat_merges_state_tables_and_keeps_every_row():
    t = rect_task(6)
    an = analyse(t)
    a, b = an.velocity, an.constraint.subset(np.arange(10))
    c = ConfigSet.concat([a, None, b])
    assert len(c) == len(a) + len(b)
    assert c.ids == a.ids + b.ids and c.uses == a.uses + b.uses
    assert list(c.states) == list(dict.fromkeys(list(a.states) + list(b.states)))
    for f in ("q", "delta", "nc", "points", "normals", "tangents", "wn", "wt"):
        np.testing.assert_array_equal(getattr(c, f), np.concatenate([getattr(a, f), getattr(b, f)]))
    # rebuilding the concatenation from its IDs gives the same contact data
    back = ConfigSet.from_ids(t, c.ids, c.q, c.uses)
    np.testing.assert_array_equal(back.wn, c.wn)
    with pytest.raises(ValueError, match="concat needs at least one ConfigSet"):
        ConfigSet.concat([None])
