"""Knot segments of the compiled RK4 path (morphgym.dynamics.fast.FastPath).

The interpolated lattice basis is checked against the exact basis built at the same
shape (aero/basis.direct_basis), not against itself: its error must be small and fall
as the cube of the knot spacing (quadratic interpolation).
"""

from __future__ import annotations

import numpy as np
import pytest

import morphgym
from morphgym.aero.basis import direct_basis
from morphgym.dynamics.fast import segment_pos
from morphgym.sim import Simulator


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


def _fast(ac, seg_len):
    sim = Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01, fast_aero="exact")
    fp = sim.fast
    fp.seg_len = seg_len
    return sim, fp


def _worst_error(ac, seg_len):
    """Max relative QF/QM error of the interpolated basis along one segment."""
    sim, fp = _fast(ac, seg_len)
    q0 = ac.q_reference.copy()
    q0[:2] = 0.45
    u = np.array([-1.0, 0.0, 0.3, 0.0])  # gull_left down, a ruddervon with it
    fp.cover(q0, u)
    assert len(fp._knots) == 3
    worst = 0.0
    for s in (0.13, 0.37, 0.61, 0.88):
        q = q0 + s * 2.0 * seg_len * u
        got = fp._interpolated(fp._on_segment(q))
        QF, QM, Jp, cA, Mp = direct_basis(sim.vlm, q, fp.rho)
        for a, b in ((got[0], QF), (got[1], QM), (got[2], Jp), (got[4], Mp)):
            worst = max(worst, np.abs(a - b).max() / np.abs(b).max())
    return worst


def test_interpolation_error_is_third_order(ac):
    e1 = _worst_error(ac, 0.05)
    e2 = _worst_error(ac, 0.025)
    assert e1 < 1e-3, e1  # measured 3.4e-5 at the default spacing
    assert 5.0 < e1 / e2 < 12.0, (e1, e2)  # measured 7.9; 2^3 = 8 for a third-order error


def test_segment_continues_from_far_knot_and_rebuilds_off_path(ac):
    sim, fp = _fast(ac, 0.05)
    q0 = ac.q_reference.copy()
    u = np.array([-1.0, 0.0, 0.0, 0.0])
    fp.cover(q0, u)
    assert fp.n_basis_builds == 3
    far = fp._knots[-1][0].copy()
    fp.cover(q0 + 0.04 * u, u)  # still on the segment: nothing built
    assert fp.n_basis_builds == 3
    fp.cover(far + 0.01 * u, u)  # past it along the path: two new knots ahead of the far one
    assert fp.n_basis_builds == 5
    assert np.array_equal(fp._knots[0][0], far)
    q_off = far + 0.02 * u + np.array([0.0, 0.01, 0.0, 0.0])  # the path turned
    fp.cover(q_off, np.array([0.0, 1.0, 0.0, 0.0]))
    assert fp._on_segment(q_off) == 0.0
    assert np.array_equal(fp._knots[0][0], q_off)


def test_segment_at_a_morph_limit_falls_back_to_the_exact_basis(ac):
    sim, fp = _fast(ac, 0.05)
    hi = fp.act[3]
    q = ac.q_reference.copy()
    q[0] = hi[0]
    fp.cover(q, np.array([1.0, 0.0, 0.0, 0.0]))  # moving into the stop: no room ahead
    assert len(fp._knots) == 1 and np.array_equal(fp._knots[0][0], q)
    got = fp._interpolated(fp._on_segment(q))
    QF, *_ = direct_basis(sim.vlm, q, fp.rho)
    assert np.array_equal(got[0], QF)


def test_segment_pos():
    kq = np.array([[0.0, 0.0], [0.5, 0.25], [1.0, 0.5]])
    assert segment_pos(np.array([0.5, 0.25]), kq, 1e-9) == 0.5
    assert segment_pos(np.array([0.5, 0.26]), kq, 1e-3) == -1.0  # off the line
    assert segment_pos(np.array([1.2, 0.6]), kq, 1e-3) == -1.0  # beyond the end
    assert segment_pos(np.array([1e-5, 0.0]), kq[:1], 1e-4) == 0.0  # single knot
    assert segment_pos(np.array([2e-4, 0.0]), kq[:1], 1e-4) == -1.0
