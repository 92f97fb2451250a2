"""Hinge moments of scripts/actuator_sizing.py against independent estimates.

The sizing script takes each hinge moment from the lattice's per-planform force and
moment about O, moved to the posed hinge line of the joint tree. The checks here rebuild
the same moments another way:

- the root hinge of the flat wing: the outboard lift (pressure jump x area x normal of
  every panel outboard of the hinge) times its spanwise centroid arm from the hinge line
  (strip sum; within 1%, measured 0.3%: the difference is the chordwise and side
  components of the panel forces and the camber's tilt of the normals);
- the mid hinge of a gulled wing (30 deg): the outer segment's normal force times its
  perpendicular distance from the posed mid hinge line (within 1%, measured 0.3%);
- the gull variable's generalized force: the virtual work of the panel forces over the
  joint tree's exact point Jacobian, sum of F_i . dx_i/dq (to rounding), and the
  kinetic-energy inertia of the variable against the hinge inertias (to rounding).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import morphgym
from morphgym import FlowCondition, VortexLattice, wind_tunnel
from morphgym.aero.tunnel import body_velocity
from morphgym.geometry.kinematics import point_jacobian

ROOT = Path(__file__).resolve().parents[2]
V = 90.0
ALPHA_DEG = 3.0


@pytest.fixture(scope="module")
def sizing():
    spec = importlib.util.spec_from_file_location(
        "actuator_sizing", ROOT / "scripts" / "actuator_sizing.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


def shape(ac, gull_deg):
    q = np.zeros(ac.n_morph)
    for name in ("gull_left", "gull_right"):
        q[ac.morph_names.index(name)] = math.radians(gull_deg)
    return q


def solve(ac, q):
    """Wind-tunnel loads and the posed panels (corners, normals) of the same solve."""
    res = wind_tunnel(
        ac, FlowCondition(airspeed=V, alpha_deg=ALPHA_DEG), morph=q, wake="body", mesh="paper"
    )
    ps = ac.panels("paper")
    posed = ac.panel_points(q, mesh="paper")
    return res, ps, posed


def normal_forces(res, ps, posed):
    """(N, 3) pressure-jump forces dp * area * n, and (N, 3) panel centres (corner means)."""
    return (res.dp * ps.area)[:, None] * posed["normal"], res.corners.mean(axis=1)


def on(ps, ac, names):
    idx = [ps.planform_names.index(n) for n in names]
    return np.isin(ps.planform, idx)


def test_root_hinge_equals_outboard_lift_times_arm(sizing, ac):
    q = shape(ac, 0.0)
    res, ps, posed = solve(ac, q)
    hinges, _ = sizing.posed_hinges(ac, q)
    body_of = {pf.name: ac.body_index(pf.joint) for pf in ac.planforms}
    m_root = sizing.hinge_moment(hinges["inner_left"], res.planforms, body_of)

    F, X = normal_forces(res, ps, posed)
    out = on(ps, ac, ("wing_inner_left", "wing_outer_left"))
    lift = -F[out, 2]  # body z is down
    y_h = hinges["inner_left"].point[1]
    arm = np.abs(X[out, 1] - y_h)
    L_out = lift.sum()
    y_bar = (lift * arm).sum() / L_out
    estimate = L_out * y_bar
    assert L_out > 100.0 and 0.3 < y_bar < 0.6  # a real load, centroid mid-semispan
    assert m_root > 0.0  # lift raises the left wing: the joint's positive sense (+x_b)
    assert abs(m_root / estimate - 1.0) < 0.01, (m_root, estimate, L_out, y_bar)


def test_mid_hinge_equals_normal_force_times_distance(sizing, ac):
    q = shape(ac, 30.0)
    res, ps, posed = solve(ac, q)
    hinges, _ = sizing.posed_hinges(ac, q)
    body_of = {pf.name: ac.body_index(pf.joint) for pf in ac.planforms}
    h = hinges["outer_left"]
    m_mid = sizing.hinge_moment(h, res.planforms, body_of)

    F, X = normal_forces(res, ps, posed)
    out = on(ps, ac, ("wing_outer_left",))
    r = X[out] - h.point
    r_perp = r - np.outer(r @ h.axis, h.axis)  # from the hinge line, in its normal plane
    estimate = float(h.axis @ np.cross(r_perp, F[out]).sum(axis=0))
    normal = np.linalg.norm(F[out].sum(axis=0))
    dist = np.linalg.norm(r_perp, axis=1).mean()
    assert abs(estimate) > 0.5 * normal * dist  # the normal force is across the lever arm
    assert abs(m_mid / estimate - 1.0) < 0.01, (m_mid, estimate)


@pytest.mark.parametrize("gull_deg", [-35.0, 20.0])
def test_generalized_force_is_the_virtual_work_of_the_panel_forces(sizing, ac, gull_deg):
    q = shape(ac, gull_deg)
    q[ac.morph_names.index("gull_right")] = math.radians(0.5 * gull_deg)  # asymmetric
    vlm = VortexLattice(ac, mesh="paper", wake="body")
    loads = vlm.solve(body_velocity(V, math.radians(ALPHA_DEG), 0.0), np.zeros(3), q)
    planforms = {
        name: {"F_b": loads.F_planform[k], "M_b": loads.M_planform[k]}
        for k, name in enumerate(vlm.panels.planform_names)
    }
    hinges, tree = sizing.posed_hinges(ac, q)
    body_of = {pf.name: ac.body_index(pf.joint) for pf in ac.planforms}
    J = point_jacobian(vlm.M, vlm.panels.body, tree.Om, tree.c)  # (N, 3, n_morph)
    parts = sizing.posed_parts(ac, tree)
    for v, var in enumerate(ac.morph_names):
        work = float(np.einsum("ij,ij->", loads.F_panel, J[:, :, v]))
        Q = sum(
            h.gain * sizing.hinge_moment(h, planforms, body_of)
            for h in hinges.values()
            if h.variable == var
        )
        assert Q == pytest.approx(work, rel=1e-9, abs=1e-9), var
        inertia = sum(
            h.gain * sizing.inertia_about_hinge(h, parts, tree, v)
            for h in hinges.values()
            if h.variable == var
        )
        assert inertia == pytest.approx(sizing.generalized_inertia(parts, tree, v), rel=1e-12)
        assert inertia > 0.0
