"""The compiled RK4 path (morphgym.dynamics.fast) against the exact RK-Merson path.

The fast path freezes the lattice shape over each RK4 step (at the predicted mid-step
shape) and uses the exact quadratic load basis; docs/design.md section 9 allows it with its
error measured on a paper manoeuvre below 1% in the aero moments. Commands are held
over each 0.02 s control step in both runs so that only the aero freeze differs.
"""

from __future__ import annotations

import numpy as np
import pytest

import morphgym
from morphgym.aero.basis import basis_loads, direct_basis
from morphgym.analysis.trim import trim
from morphgym.paper import ramp
from morphgym.sim import Simulator

DT_OUT = 0.02


@pytest.fixture(scope="module")
def runs():
    ac = morphgym.load_aircraft("gull_wing")
    out = {}
    for label, kw in (
        ("fast", dict(integrator="rk4", dt=0.01)),
        ("exact", dict(integrator="rkm", rtol=1e-8)),
    ):
        sim = Simulator(ac, mesh="coarse", **kw)
        tr = trim(ac, 90.0, sim=sim)
        g0 = tr.commands["gull_left"]

        def cmd(t, g0=g0):
            t_held = np.floor(t / DT_OUT + 1e-9) * DT_OUT
            return {"gull_left": ramp(t_held, 0.5, 0.1, g0, 0.0)}

        out[label] = sim.run(tr.state, cmd, t_end=2.5, dt_out=DT_OUT)
    return out


def test_fast_path_aero_moments_within_1pct(runs):
    a, b = runs["fast"], runs["exact"]
    assert a.status == b.status == "ok"
    err = np.abs(a.M_aero_b - b.M_aero_b).max(axis=0) / np.abs(b.M_aero_b).max(axis=0)
    assert np.all(err < 1e-2), err  # measured 2.1e-4
    assert np.degrees(np.abs(a.euler - b.euler).max()) < 0.05  # measured ~0.004 deg


def test_fast_path_morphing_terms_match(runs):
    """M4 and pdot at every output, including those where a new command starts: the
    fast path reports an output under the command in force from that time on."""
    a, b = runs["fast"], runs["exact"]
    err = np.abs(a.M4 - b.M4).max(axis=0) / np.abs(b.M4).max(axis=0)
    assert np.all(err < 1e-3), err  # measured 2.2e-5
    assert np.abs(a.pdot - b.pdot).max() < 1e-3 * np.abs(b.pdot).max()
    assert np.array_equal(a.q_cmd, b.q_cmd)


def identified_basis(vlm, q, rho):
    """The Kutta-Joukowski quadratic forms identified by polarisation from ordinary
    lattice solves: F(x) = x^T Q x, so with a base point b (non-zero airspeed),
    Q_aa = (F(b + e_a) + F(b - e_a) - 2 F(b)) / 2 and
    Q_ac = (F(b + e_a + e_c) - F(b + e_a) - F(b + e_c) + F(b)) / 2; the parasite
    drag (not quadratic) is removed with the direct basis' own parasite maps."""
    n = vlm.aircraft.n_morph
    K = 6 + n
    _, _, Jp, cA, Mp = direct_basis(vlm, q, rho)
    zq = np.zeros((3, K, K))

    def kj(x):
        L = vlm.solve(x[:3], x[3:6], q, x[6:], rho=rho)
        Fp, Mpar = basis_loads(zq, zq, x, Jp, cA, Mp)
        return np.concatenate((L.F_b - Fp, L.M_b - Mpar))

    b = np.zeros(K)
    b[0] = 50.0
    e = np.eye(K)
    f0 = kj(b)
    fp = [kj(b + e[a]) for a in range(K)]
    fm = [kj(b - e[a]) for a in range(K)]
    Q = np.zeros((6, K, K))
    for a in range(K):
        Q[:, a, a] = 0.5 * (fp[a] + fm[a] - 2.0 * f0)
        for c in range(a + 1, K):
            Q[:, a, c] = Q[:, c, a] = 0.5 * (kj(b + e[a] + e[c]) - fp[a] - fp[c] + f0)
    return Q[:3], Q[3:]


def test_direct_basis_equals_identified_basis():
    """Two independent constructions of the load basis agree (influence matrices vs
    polarisation of ordinary lattice solves)."""
    ac = morphgym.load_aircraft("gull_wing")
    vlm = morphgym.VortexLattice(ac, mesh="coarse", wake="body")
    q = ac.q_reference.copy()
    q[0] = 0.1
    q[3] = -0.05
    QF, QM, *_ = direct_basis(vlm, q, 1.225)
    QFi, QMi = identified_basis(vlm, q, 1.225)
    assert np.abs(QF - QFi).max() < 1e-9 * np.abs(QFi).max()
    assert np.abs(QM - QMi).max() < 1e-9 * np.abs(QMi).max()


def test_fast_path_deterministic():
    ac = morphgym.load_aircraft("gull_wing")
    hs = []
    for _ in range(2):
        sim = Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01)
        tr = trim(ac, 90.0, sim=sim)
        hs.append(sim.run(tr.state, {"gull_left": 0.2}, t_end=0.5, dt_out=0.05))
    assert np.array_equal(hs[0].quat_eb, hs[1].quat_eb)
    assert np.array_equal(hs[0].M4, hs[1].M4)


def _free_cmd(t):
    """Asymmetric gull and ruddervon commands, held over each 0.02 s output interval."""
    th = np.floor(t / DT_OUT + 1e-9) * DT_OUT
    return {
        "gull_left": ramp(th, 0.05, 0.1, 0.5, 0.1),
        "gull_right": ramp(th, 0.2, 0.15, 0.5, 0.3),
        "ruddervon_left": ramp(th, 0.1, 0.1, 0.0, 0.2),
    }


@pytest.mark.parametrize("model", ["full", "inertia_only", "rigid"])
def test_fast_path_equals_exact_rk4_without_aero(model):
    """With the aerodynamics off the compiled path makes no approximation: it must be the
    exact RK4 path (same steps, commands held the same way) to the difference of their
    mass derivatives, for every EOM variant, with gravity, thrust and the morphing terms
    in play: the compiled path's are analytic, the exact path's central differences
    (delta 1e-4 rad: truncation ~1e-9 relative in dr/dq, ~1e-7 in the Hessians, plus
    round-off eps / delta^2 ~ 2e-8). Measured after 0.6 s, relative to each quantity's
    scale: 6.3e-9 (full), 4.5e-9 (inertia_only), 7e-16 (rigid)."""
    ac = morphgym.load_aircraft("gull_wing")
    state = morphgym.State.flight(
        ac, 40.0, alpha_deg=3.0, euler_deg=(10.0, 5.0, 0.0), omega_b=(0.3, -0.2, 0.1),
        morph={"gull_left": 0.5, "gull_right": 0.5}, thrust=80.0, throttle=0.4,
    )  # fmt: skip
    hs = {}
    for fast in (True, False):
        sim = Simulator(ac, aero=False, model=model, integrator="rk4", dt=0.005, fast=fast)
        hs[fast] = sim.run(state, _free_cmd, t_end=0.6, dt_out=DT_OUT)
    a, b = hs[True], hs[False]
    assert a.status == b.status == "ok"
    assert len(a.t) == len(b.t) == 31
    for k in ("quat_eb", "V_b", "omega_b", "R_e", "q", "p", "pdot", "M1", "M4", "F3", "r_cm"):
        x, y = getattr(a, k), getattr(b, k)
        scale = max(np.abs(y).max(), 1e-3)
        assert np.abs(x - y).max() <= 1e-7 * scale, (k, np.abs(x - y).max(), scale)
    assert np.abs(a.J - b.J).max() < 1e-12 * np.abs(b.J).max()
    if model == "full":
        assert np.abs(a.M4).max() > 1.0  # the morphing terms are really exercised


@pytest.mark.parametrize("frac", [0.5, 0.7])
def test_fast_path_checks_the_envelope_after_every_step(frac):
    """Antisymmetric ruddervons yaw the aircraft past the 20 deg sideslip limit in the
    middle of a 0.07 s output interval (not a multiple of dt, so that a stop cannot fall
    on an output time): the compiled path must stop at the same RK4 step as the exact
    RK4 path (which checks after every step) and record that state last."""
    DT_OUT = 0.07
    ac = morphgym.load_aircraft("gull_wing")
    hs = {}
    for fast in (True, False):
        sim = Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01, fast=fast)
        tr = trim(ac, 90.0, sim=sim)
        lo, hi = sim.actuators.lower, sim.actuators.upper
        cmd = {"ruddervon_left": frac * hi[2], "ruddervon_right": frac * lo[3]}
        hs[fast] = sim.run(tr.state, cmd, t_end=5.0, dt_out=DT_OUT)
    a, b = hs[True], hs[False]
    assert a.status.startswith("stopped: left envelope: beta")
    assert b.status.startswith("stopped: left envelope: beta")
    assert a.n_steps == b.n_steps
    assert len(a.t) == len(b.t)
    assert abs(a.t[-1] - b.t[-1]) < 1e-9
    assert round(a.t[-1] / DT_OUT) != a.t[-1] / DT_OUT  # the stop is inside an interval
    assert abs(np.degrees(a.beta[-1])) > 20.0
    assert not np.any(np.isnan(a.M_aero_b))
