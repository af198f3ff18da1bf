"""One mechanics (issue 18, items 17 and "One mechanics"): each formula has one home and
the former copies call it.

Two kinds of check.  Structural (an AST scan of admlib): every home function is defined
once, the callers that used to carry a copy call the home, and the rotation behind the
nominal twist and the pose formula appears in none of them.  Behavioural: the callers give
the home's numbers to the last bit on random inputs — a second copy of a formula rounds
differently (configs' own pose formula did on 46,004 of 93,000 poses, force's own w·A·w′
products on 234,159 of 10⁶ margins), so these tests fail on one.
"""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import admlib
from admlib.configs import parse_state, single_config, two_point_config
from admlib.contact import analyse
from admlib.force import held_force_margin
from admlib.geometry import make_task
from admlib.mechanics import contact_products, denominator, friction_sign
from admlib.motion import contact_wrenches
from admlib.pair_geometry import pair_params, single_pose, two_point_pose
from admlib.screws import nominal_twist
from admlib.simulate.mjmodel import nominal_twist_body
from admlib.simulate.stepper import Stepper
from admlib.tolerances import TIE
from admlib.uniqueness import nominal_twists

ROOT = Path(admlib.__file__).parent
# formula → its one home (module path relative to admlib/)
HOMES = {"contact_products": "mechanics.py", "held_solution": "mechanics.py",
         "held_one": "mechanics.py", "held_two": "mechanics.py", "cramer": "mechanics.py",
         "pair_params": "pair_geometry.py", "single_pose": "pair_geometry.py",
         "two_point_pose": "pair_geometry.py", "penetration_depth": "penetration.py",
         "point_in_polygon": "penetration.py", "nominal_twist": "screws.py"}
# (module, function) that once carried a copy → the home function it must call
CALLERS = {("configs.py", "single_config"): "single_pose",
           ("configs.py", "two_point_config"): "two_point_pose",
           ("force.py", "held_force_margin"): "contact_products",
           ("uniqueness.py", "nominal_twists"): "nominal_twist",
           ("simulate/stepper.py", "nominal"): "nominal_twist",
           ("simulate/mjmodel.py", "nominal_twist_body"): "nominal_twist"}
TRIG = {"cos", "sin", "rot2"}


def _trees():
    return {str(p.relative_to(ROOT)): ast.parse(p.read_text()) for p in ROOT.rglob("*.py")}


def _functions(tree):
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def _called(node) -> set:
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Call):
            f = n.func
            out.add(f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None))
    return out


def test_every_formula_is_defined_once_in_its_home():
    """A function of a home's name elsewhere is allowed only as a wrapper that calls the
    home (``Stepper.held_solution``)."""
    defs = {}
    for mod, tree in _trees().items():
        for f in _functions(tree):
            if f.name in HOMES and (mod == HOMES[f.name] or f.name not in _called(f)):
                defs.setdefault(f.name, []).append(mod)
    assert defs == {name: [home] for name, home in HOMES.items()}


@pytest.mark.parametrize("where,home", sorted(CALLERS.items()), ids=lambda x: str(x))
def test_former_copies_call_the_home_and_hold_no_rotation(where, home):
    mod, name = where
    (fn,) = [f for f in _functions(_trees()[mod]) if f.name == name]
    calls = _called(fn)
    assert home in calls, f"{mod}:{name} no longer calls {home}"
    assert not calls & TRIG, f"{mod}:{name} computes a rotation itself ({calls & TRIG})"


def test_config_poses_are_the_pair_geometry_poses_to_the_bit():
    rng = np.random.default_rng(18)
    for shape in ("rect", "tri", "stake"):
        task = make_task(shape, 6)
        for s in analyse(task).states:
            p = pair_params(task, parse_state(task, s.id))
            if s.kind == "single":
                d, th = rng.uniform(*s.delta[0], 50), rng.uniform(*s.theta, 50)
                assert single_config(task, s.id, d, th).tobytes() == \
                    single_pose(p, np.zeros(50, int), d, th).tobytes(), s.id
            else:
                th = rng.uniform(*s.theta, 50)
                q, dl = two_point_config(task, s.id, th)
                q2, dl2 = two_point_pose(p, 0, 1, th)
                assert q.tobytes() == q2.tobytes() and dl.tobytes() == dl2.tobytes(), s.id


def test_held_force_margin_is_built_from_the_mechanics_products():
    rng = np.random.default_rng(3)
    L = np.tril(rng.normal(size=(8, 3, 3)))
    A = L @ np.swapaxes(L, 1, 2) + 0.1 * np.eye(3)
    K = 3000
    a = rng.uniform(0, 2 * np.pi, K)
    wn, wt = contact_wrenches(rng.uniform(-1, 1, (K, 2)), np.stack([np.cos(a), np.sin(a)], 1))
    t0 = nominal_twists(rng.uniform(-0.4, 0.4, (K, 3)), "world")
    t0[:300] = [1e-12, -1.0, 0.0]                                  # ties of the sliding
    mu = rng.uniform(0, 0.8, K)
    P = contact_products(A, wn[:, None], wt[:, None])
    n0, d0 = (wn * t0).sum(1), (wt * t0).sum(1)
    s, tie = friction_sign(d0, mu, TIE)
    g = denominator(P.G[0][0], P.H[0][0], mu * s) + n0 / 2.0
    g = np.where(tie, np.minimum(g, denominator(P.G[0][0], P.H[0][0], -mu * s) + n0 / 2.0), g)
    want = np.where(n0 >= 0, np.inf, g)
    assert held_force_margin(A, wn, wt, t0, mu, phi_max=2.0).tobytes() == want.tobytes()


@pytest.mark.parametrize("frame", ["tool", "world"])
def test_every_nominal_twist_is_the_screws_one_to_the_bit(frame):
    rng = np.random.default_rng(5)
    q = rng.uniform(-0.8, 0.8, (500, 3))
    want = nominal_twist(q[:, 2], frame)
    assert nominal_twists(q, frame).tobytes() == want.tobytes()
    for shape in ("rect", "tri", "stake"):
        st = Stepper(make_task(shape, 6), np.eye(3), 0.3, frame)
        assert st.nominal(q).tobytes() == want.tobytes()
    assert np.array([nominal_twist_body(t, frame) for t in q[:, 2]]).tobytes() == want.tobytes()


def test_the_simulator_builds_no_twist_itself():
    """The held twists t0 + A·Σ(φ w_n + ψ w_t) come from admlib.mechanics (held_solution,
    twist_forces): the stepper multiplies no matrix itself."""
    tree = _trees()["simulate/stepper.py"]
    matmul = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.MatMult)]
    assert not matmul and "einsum" not in _called(tree), matmul
