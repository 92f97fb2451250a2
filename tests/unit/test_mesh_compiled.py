"""The compiled mesh construction equals the former numpy construction bit for bit.

``_reference_planform_mesh`` is the numpy implementation that
``morphgym.geometry.mesh.planform_mesh`` used before its panel loop moved into
the numba kernel ``trapezoid_panels``; it is kept here as the reference.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import replace

import numpy as np
import pytest

import morphgym
from morphgym import Aircraft
from morphgym.geometry.camber import camber_slope
from morphgym.geometry.mesh import (
    build_panels,
    oriented_sections,
    planform_mesh,
    section_chord_vectors,
)
from morphgym.geometry.spacing import chord_stations, uniform

KEYS = ("A", "B", "C", "M", "normal", "corners", "area")


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


_CHORD_DIR_B = np.array([-1.0, 0.0, 0.0])


def _reference_oriented_sections(planform):
    secs = list(planform.sections)
    n_span = tuple(planform.n_span)
    n = np.cross(_CHORD_DIR_B, np.asarray(secs[-1].le_b) - np.asarray(secs[0].le_b))
    if n[2] > 1e-9 * np.linalg.norm(n):
        secs = secs[::-1]
        n_span = n_span[::-1]
    return secs, n_span


def _reference_chord_vectors(secs):
    le = np.array([s.le_b for s in secs])
    out = np.empty_like(le)
    for k, s in enumerate(secs):
        lo, hi = max(k - 1, 0), min(k + 1, len(secs) - 1)
        n_up = _unit(np.cross(_CHORD_DIR_B, le[hi] - le[lo]))
        t = np.radians(s.twist_deg)
        out[k] = s.chord * (np.cos(t) * _CHORD_DIR_B - np.sin(t) * n_up)
    return out


def _reference_planform_mesh(planform, chord_scale=1.0, span_scale=1.0):
    secs, n_span = _reference_oriented_sections(planform)
    assert (secs, n_span) == oriented_sections(planform)
    le = np.array([s.le_b for s in secs])
    cv = _reference_chord_vectors(secs)
    np.testing.assert_array_equal(cv, section_chord_vectors(secs))
    if planform.chord_spacing == "nonuniform":
        h_max = min(0.5, planform.h_max / chord_scale)
        h_min = min(planform.h_min / chord_scale, h_max)
        xs = chord_stations("nonuniform", 0, h_min, h_max)
    else:
        nc = max(1, int(round(planform.n_chord * chord_scale)))
        xs = chord_stations(planform.chord_spacing, nc, 0.0, 0.0)
    x0, x1 = xs[:-1], xs[1:]
    xq = x0 + 0.25 * (x1 - x0)
    xc = x0 + 0.75 * (x1 - x0)
    slope = camber_slope(planform.camber, xc)
    out = {k: [] for k in KEYS}
    for t in range(len(secs) - 1):
        ns = max(1, int(round(n_span[t] * span_scale)))
        eta = uniform(ns)
        e0, e1 = eta[:-1], eta[1:]
        em = 0.5 * (e0 + e1)

        def point(xi, et, t=t):
            xi = xi[..., None]
            et = et[..., None]
            p0 = le[t] + xi * cv[t]
            p1 = le[t + 1] + xi * cv[t + 1]
            return (1.0 - et) * p0 + et * p1

        X0, X1 = x0[:, None], x1[:, None]
        A = point(xq[:, None], e0[None, :])
        B = point(xq[:, None], e1[None, :])
        C = point(xc[:, None], em[None, :])
        c_loc = point(X1, em[None, :]) - point(X0, em[None, :])
        n_flat = _unit(np.cross(c_loc, B - A))
        c_hat = _unit(c_loc)
        normal = _unit(n_flat - slope[:, None, None] * c_hat)
        p00 = point(X0, e0[None, :])
        p01 = point(X0, e1[None, :])
        p11 = point(X1, e1[None, :])
        p10 = point(X1, e0[None, :])
        corners = np.stack((p00, p01, p11, p10), axis=2)
        area = 0.5 * np.linalg.norm(np.cross(p11 - p00, p01 - p10), axis=-1)
        out["A"].append(A.reshape(-1, 3))
        out["B"].append(B.reshape(-1, 3))
        out["C"].append(C.reshape(-1, 3))
        out["M"].append((0.5 * (A + B)).reshape(-1, 3))
        out["normal"].append(normal.reshape(-1, 3))
        out["corners"].append(corners.reshape(-1, 4, 3))
        out["area"].append(area.reshape(-1))
    return {k: np.concatenate(v) for k, v in out.items()}


def _assert_same(pf, cs=1.0, ss=1.0):
    got = planform_mesh(pf, cs, ss)
    ref = _reference_planform_mesh(pf, cs, ss)
    for k in KEYS:
        assert got[k].shape == ref[k].shape, (pf.name, k)
        # bit for bit: the lattice's vortex runs are found by exact equality of end points
        np.testing.assert_array_equal(got[k], ref[k], err_msg=f"{pf.name} {k}")


@pytest.mark.parametrize("mesh", [(1.0, 1.0), (0.75, 0.75), (2.0, 2.0), (1.3, 0.6), (4.0, 4.0)])
def test_gull_wing_planforms_equal_the_numpy_construction(mesh):
    """Every planform of the gull wing (multi-trapezoid, twisted, cambered,
    nonuniform and uniform chord spacing, vertical fin) at several refinements."""
    ac = morphgym.load_aircraft("gull_wing")
    for pf in ac.planforms:
        _assert_same(pf, *mesh)


def test_gull_wing_presets_equal_the_numpy_construction():
    """The per-planform TOML presets (coarse) go through the same kernel."""
    ac = morphgym.load_aircraft("gull_wing")
    ps = build_panels(ac, "coarse")
    parts = []
    for pf in ac.planforms:
        for pattern, fields in ac.mesh_presets["coarse"].items():
            if fnmatch.fnmatch(pf.name, pattern):
                pf = replace(pf, **fields)
                break
        parts.append(_reference_planform_mesh(pf))
    for k in KEYS:
        np.testing.assert_array_equal(getattr(ps, k), np.concatenate([p[k] for p in parts]))


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"sweep_le_deg": 30.0, "dihedral_deg": 8.0, "tip_chord": 0.4, "n_chord": 5},
        {"camber": "4412", "chord_spacing": "cosine", "n_chord": 7, "twist_tip_deg": -4.0},
        {"chord_spacing": "nonuniform", "h_min": 0.05, "h_max": 0.2, "sweep_le_deg": -20.0},
    ],
)
def test_simple_wings_equal_the_numpy_construction(kw):
    ac = Aircraft.simple_wing(span=6.0, n_span=7, **kw)
    pfs = list(ac.planforms)
    # sections given tip first: the lattice normal must still point up (-z_b)
    pfs.append(replace(pfs[0], sections=pfs[0].sections[::-1]))
    for pf in pfs:
        _assert_same(pf)
        _assert_same(pf, 1.7, 2.3)


def test_rectangle_closed_form():
    """AR 8 rectangle, 20 x 6 per semispan: every panel 0.2 m x 1/6 m, bound legs on the
    quarter-chord line of their panel, control points at the 3/4 chord, normals -z_b."""
    span, chord, ns, nc = 8.0, 1.0, 20, 6
    ps = build_panels(
        Aircraft.simple_wing(span=span, root_chord=chord, tip_chord=chord, n_span=ns, n_chord=nc)
    )
    assert ps.n == 2 * ns * nc
    dy, dx = span / 2 / ns, chord / nc
    np.testing.assert_allclose(ps.area, dy * dx, rtol=1e-13)
    np.testing.assert_allclose(ps.normal, np.tile([0.0, 0.0, -1.0], (ps.n, 1)), atol=1e-15)
    np.testing.assert_allclose(np.abs(ps.B[:, 1] - ps.A[:, 1]), dy, rtol=1e-12)
    # chordwise strip index from the leading-edge corner: x_LE = -i dx
    i = np.rint(-ps.corners[:, 0, 0] / dx)
    np.testing.assert_allclose(ps.A[:, 0], -(i + 0.25) * dx, atol=1e-14)
    np.testing.assert_allclose(ps.C[:, 0], -(i + 0.75) * dx, atol=1e-14)
    np.testing.assert_allclose(ps.C[:, 1], 0.5 * (ps.A[:, 1] + ps.B[:, 1]), atol=1e-14)
    np.testing.assert_allclose(ps.M, 0.5 * (ps.A + ps.B), atol=0)
    y = np.sort(np.unique(np.round(np.concatenate([ps.A[:, 1], ps.B[:, 1]]), 12)))
    np.testing.assert_allclose(y, np.linspace(-span / 2, span / 2, 2 * ns + 1), atol=1e-12)
    assert np.all(np.abs(ps.A[:, 2]) == 0.0)


def test_dihedral_wing_closed_form():
    """With dihedral G the panels lie in planes tilted by G: z = -|y| tan G, normal
    (0, +-sin G, -cos G), total area b c (the span is measured along the surface)."""
    g = math.radians(10.0)
    ac = Aircraft.simple_wing(span=6.0, dihedral_deg=10.0, n_span=5, n_chord=3)
    ps = build_panels(ac)
    np.testing.assert_allclose(ps.C[:, 2], -np.abs(ps.C[:, 1]) * math.tan(g), atol=1e-13)
    np.testing.assert_allclose(np.abs(ps.normal[:, 1]), math.sin(g), atol=1e-13)
    np.testing.assert_allclose(ps.normal[:, 2], -math.cos(g), atol=1e-13)
    assert ps.area.sum() == pytest.approx(6.0 * 1.0, rel=1e-12)
