"""Trim and linearisation of the gull-wing aircraft (paper: level trim at 90 m/s).

Trim (morphgym/analysis/trim.py) solves for the symmetric gull (or alpha),
ruddervon and throttle of steady level flight; the checks here go beyond its
own residual: the force balance (lift = weight, thrust = drag) from the
loads, a 5 s held trim in the nonlinear simulator, and the linearisation
(morphgym/analysis/linearize.py) against the nonlinear response to a small
perturbation, including the second-order convergence of the difference.

Default lattice ("paper" mesh, wake "body") throughout: trim and linearise
take well under a second each. Run with ``pytest -s`` for the numbers and
the mode table.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import morphgym
from morphgym.analysis.linearize import linearize
from morphgym.analysis.trim import trim
from morphgym.dynamics.eom import G0
from morphgym.sim import Simulator


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def sim(ac):
    return Simulator(ac, rtol=1e-8)


@pytest.fixture(scope="module")
def tr90(ac, sim):
    return trim(ac, 90.0, sim=sim)


@pytest.fixture(scope="module")
def lin(ac, tr90, sim):
    return linearize(ac, tr90, sim=sim)


def test_trim_90_default(ac):
    """trim(ac, 90.0) (the paper's trim: gull, ruddervon, throttle at 0 deg pitch).

    Expected: symmetric gull in [25, 35] deg (the design trims near 30 deg), throttle
    in (0, 1), relative residual (max |Vdot|/g, |omegadot| c/g) < 1e-8, wings level
    and symmetric (lateral residuals < 1e-10), q_cmd = q and the commands dict holding
    the trim.
    """
    tr = trim(ac, 90.0)
    g = tr.unknowns["gull_deg"]
    u = tr.unknowns["throttle"]
    print(
        f"\ntrim 90 m/s: gull {g:.4f} deg, ruddervon {tr.unknowns['ruddervon_deg']:.4f} deg, "
        f"throttle {u:.5f}, alpha {tr.alpha_deg:.4f} deg, relative residual "
        f"{tr.relative_residual:.2e}"
    )
    assert 25.0 <= g <= 35.0
    assert 0.0 < u < 1.0
    assert tr.relative_residual < 1e-8
    assert np.abs(tr.residual[[1, 3, 5]]).max() < 1e-10  # v, p, r accelerations
    names = ac.morph_names
    q = tr.state.q
    assert q[names.index("gull_left")] == pytest.approx(math.radians(g), abs=1e-12)
    assert q[names.index("gull_left")] == q[names.index("gull_right")]
    assert q[names.index("ruddervon_left")] == q[names.index("ruddervon_right")]
    assert np.array_equal(tr.state.q_cmd, q) and np.abs(tr.state.p).max() == 0.0
    assert tr.state.throttle == pytest.approx(u) and tr.commands["throttle"] == pytest.approx(u)
    assert tr.state.thrust == pytest.approx(u * ac.propulsion.thrust_max, rel=1e-12)
    assert np.linalg.norm(tr.state.V_b) == pytest.approx(90.0, rel=1e-12)
    for i, n in enumerate(names):
        assert tr.commands[n] == q[i]


def test_trim_force_balance(ac, sim, tr90):
    """Steady level flight at 0 deg pitch and alpha: body axes = earth axes, so the loads
    must balance the weight and the drag directly (Newton, independent of trim's own
    residual): F_aero_z = -m g, T + F_aero_x = 0, F_aero_y = 0 and the aerodynamic +
    thrust moment about O (= the CM: O is the reference-shape CM and the trim gull is
    symmetric but not 30 deg, so the gravity moment d x m g is included) zero.
    Tolerance 1e-7 relative to the weight (1e-7 * m g N, 1e-7 * m g c N m)."""
    st = tr90.state
    assert tr90.alpha_deg == 0.0 and tr90.pitch_deg == 0.0
    _, dg = sim.eom.evaluate(0.0, st.vector(), st.q_cmd, st.throttle, diagnostics=True)
    m = ac.mass_properties().mass
    W = m * G0
    F = dg["F_aero_b"] + dg["F_thrust_b"]
    d = dg["r_cm"]
    M = dg["M_aero_b"] + np.cross(np.asarray(ac.propulsion.point_b), dg["F_thrust_b"])
    M_total = M + np.cross(d, np.array([0.0, 0.0, W]))
    print(
        f"\nforce balance: lift {-dg['F_aero_b'][2]:.4f} N vs weight {W:.4f} N; thrust "
        f"{dg['F_thrust_b'][0]:.4f} N vs drag {-dg['F_aero_b'][0]:.4f} N; |M about O| "
        f"{np.abs(M_total).max():.1e} N m; d_z {d[2]:.2e} m"
    )
    assert abs(F[2] + W) <= 1e-7 * W
    assert abs(F[0]) <= 1e-7 * W and abs(F[1]) <= 1e-7 * W
    assert np.abs(M_total).max() <= 1e-7 * W * ac.reference.c
    assert dg["F_thrust_b"][0] > 10.0  # there is drag to balance


def test_trim_alpha_free_flat_wing(ac, sim):
    """trim(ac, 90, free="alpha", gull_deg=0): the flat wing trims by angle of attack,
    ruddervon and throttle. Expected: converged (relative residual < 1e-8), gull 0 on
    both sides, |alpha| < 5 deg, throttle in (0, 1), pitch = alpha (level)."""
    tr = trim(ac, 90.0, free="alpha", gull_deg=0.0, sim=sim)
    print(
        f"\nflat-wing trim: alpha {tr.alpha_deg:.4f} deg, ruddervon "
        f"{tr.unknowns['ruddervon_deg']:.4f} deg, throttle {tr.unknowns['throttle']:.5f}, "
        f"relative residual {tr.relative_residual:.1e}"
    )
    assert tr.relative_residual < 1e-8
    names = ac.morph_names
    assert tr.state.q[names.index("gull_left")] == 0.0
    assert tr.state.q[names.index("gull_right")] == 0.0
    assert abs(tr.alpha_deg) < 5.0 and tr.alpha_deg == tr.unknowns["alpha_deg"]
    assert tr.pitch_deg == pytest.approx(tr.alpha_deg, abs=1e-12)
    assert 0.0 < tr.unknowns["throttle"] < 1.0


def test_no_trim_at_12_m_s(ac, sim):
    """12 m/s is far below the minimum speed (CL ~ 56x the 90 m/s value): trim must raise
    ValueError, and the message must mention the limits."""
    with pytest.raises(ValueError, match="limits"):
        trim(ac, 12.0, sim=sim)


def test_no_trim_message_names_the_airspeed(ac, sim):
    """The documented message (trim docstring, "Raises"): names the airspeed and gives the
    unconstrained solution."""
    # (?s): the root finder's own reason, quoted in the message, may span lines
    with pytest.raises(ValueError, match=r"(?s)no trim at 12\.0 m/s.*unconstrained solution"):
        trim(ac, 12.0, sim=sim)


def test_held_trim_stays_put(ac, sim, tr90):
    """sim.run(tr.state, None, t_end=5): a trim point is an equilibrium of the nonlinear
    simulator (aero, gravity, thrust on, rtol 1e-8). Tolerance: Euler angles within 1e-6
    rad of the trim attitude and airspeed within 1e-6 m/s of 90 m/s over the 5 s; the
    run ends "ok"."""
    h = sim.run(tr90.state, None, t_end=5.0, dt_out=0.1)
    assert h.status == "ok", h.reason
    datt = np.abs(h.euler - h.euler[0]).max()
    dV = np.abs(h.airspeed - 90.0).max()
    print(f"\nheld trim 5 s: attitude drift {datt:.1e} rad, speed drift {dV:.1e} m/s")
    assert datt <= 1e-6
    assert dV <= 1e-6
    assert np.abs(h.omega_b).max() <= 1e-6


@pytest.fixture(scope="module")
def turns(ac, sim):
    """Steady coordinated turns at +-6 deg/s, 90 m/s, 30 deg gull, alpha free."""
    return {r: trim(ac, 90.0, free="alpha", gull_deg=30.0, turn_rate_deg_s=r, sim=sim)
            for r in (6.0, -6.0)}  # fmt: skip


def test_steady_turn_trim(turns):
    """The turn trim solves all six equations (residual 1e-8 relative; measured 2.8e-15),
    mirrors exactly between left and right turns, and its bank obeys the closed form of
    a coordinated level turn, tan(phi) = V Omega / g (to 1%; measured 0.12%: the exact
    relation has the small alpha and the thrust's lift component in it). Measured at
    6 deg/s: bank 43.83 deg, alpha 1.09 deg, d_gull 0.22 deg, d_ruddervon 0.087 deg."""
    right, left = turns[6.0], turns[-6.0]
    for tr in (right, left):
        assert tr.relative_residual < 1e-8
        assert tr.turn_rate_deg_s in (6.0, -6.0)
    for k in ("alpha_deg", "ruddervon_deg", "throttle"):
        assert right.unknowns[k] == pytest.approx(left.unknowns[k], abs=1e-9)
    for k in ("bank_deg", "d_gull_deg", "d_ruddervon_deg"):
        assert right.unknowns[k] == pytest.approx(-left.unknowns[k], abs=1e-9)
    phi = math.radians(right.unknowns["bank_deg"])
    assert math.tan(phi) == pytest.approx(90.0 * math.radians(6.0) / G0, rel=1e-2)
    assert right.unknowns["bank_deg"] > 0.0  # a right turn banks right
    assert abs(right.unknowns["d_gull_deg"]) > 0.0  # the roll trim needs an asymmetric gull


def test_held_turn_trim_keeps_turning(sim, turns):
    """The nonlinear simulator from the turn trim with its commands held (RK-Merson,
    rtol 1e-8, 10 s): bank, pitch and body rates constant, heading advancing at exactly
    6 deg/s, altitude constant. Measured: bank drift 2.3e-10 deg, pitch 5.7e-11 deg,
    body rates 7e-13 rad/s, heading change 60.000000 deg, altitude 9.7e-11 m."""
    tr = turns[6.0]
    h = sim.run(tr.state, tr.commands, t_end=10.0, dt_out=0.1)
    assert h.status == "ok", h.reason
    e = np.degrees(h.euler)
    heading = np.degrees(np.unwrap(h.euler[:, 2]))
    print(
        f"\nturn 10 s: bank {e[0, 0]:.4f} -> {e[-1, 0]:.4f} deg, heading change "
        f"{heading[-1] - heading[0]:.6f} deg, altitude change {h.R_e[-1, 2]:.1e} m"
    )
    assert np.abs(e[:, 0] - tr.unknowns["bank_deg"]).max() < 1e-5
    assert np.abs(e[:, 1] - tr.pitch_deg).max() < 1e-5
    assert heading[-1] - heading[0] == pytest.approx(60.0, abs=1e-4)
    assert np.abs(h.R_e[:, 2]).max() < 1e-4
    assert np.abs(h.omega_b - h.omega_b[0]).max() < 1e-7


def test_turn_trim_bad_input_and_no_trim(ac, sim):
    with pytest.raises(ValueError, match="turn_rate_deg_s"):
        trim(ac, 90.0, turn_rate_deg_s=45.0, sim=sim)
    with pytest.raises(ValueError, match="turn_rate_deg_s"):
        trim(ac, 90.0, turn_rate_deg_s=float("nan"), sim=sim)
    # at a fixed 0 deg pitch the gull alone must give the 1/cos(bank) load factor; even the
    # flat wing cannot at 10 deg/s (bank 58 deg): no trim, and the message says so
    with pytest.raises(ValueError, match="no trim at 90"):
        trim(ac, 90.0, turn_rate_deg_s=10.0, sim=sim)
    # a steep climbing turn at fixed pitch: iterates with no attitude for the climb angle
    # must not end in "math domain error"
    with pytest.raises(ValueError, match="no trim at 90"):
        trim(ac, 90.0, turn_rate_deg_s=30.0, gamma_deg=25.0, sim=sim)


def test_trim_refuses_wind(ac):
    """V_b is over ground: a trim in wind would fly another airspeed (and a turn in wind
    is not steady), so trim asks for still air, naming wind_e."""
    windy = Simulator(ac, mesh="coarse", wind_e=(10.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="wind_e"):
        trim(ac, 90.0, sim=windy)


def test_linearize_modes(ac, lin):
    """linearize at the 90 m/s trim: A, B finite, the rigid-body eigenvalues finite,
    the classic modes identified (short_period, dutch_roll, and here phugoid, roll,
    spiral), all stable (Re < 0 for every mode), and A block triangular (actuator and
    thrust states do not feel the body states). Mode table printed."""
    assert np.all(np.isfinite(lin.A)) and np.all(np.isfinite(lin.B))
    assert np.all(np.isfinite(lin.eigenvalues))
    assert {"short_period", "dutch_roll"} <= set(lin.modes)
    print("\nmodes at the 90 m/s trim:")
    for name, md in lin.modes.items():
        print(
            f"  {name:13s} lambda = {md.eigenvalue.real:+.5f} {md.eigenvalue.imag:+.5f}j  "
            f"wn = {md.frequency_rad_s:.4f} rad/s  zeta = {md.damping:.4f}  "
            f"T = {md.time_constant_s:.4g} s"
        )
        assert md.eigenvalue.real < 0.0, name
    print(f"  eigenvalues of the 9x9 rigid-body block: {np.round(lin.eigenvalues, 5)}")
    sp, dr = lin.modes["short_period"], lin.modes["dutch_roll"]
    assert 1.0 < sp.frequency_rad_s < 30.0 and 0.05 < sp.damping < 1.0
    assert 1.0 < dr.frequency_rad_s < 40.0 and 0.0 < dr.damping < 1.0
    assert np.abs(lin.A[12:, :12]).max() == 0.0


def _perturbed(sim, lin, tr, dw, t_end=2.0, dt_out=0.02):
    """Nonlinear and linear response to w (body z velocity) + dw at the trim.

    Returns (alpha_nl - alpha0, alpha_lin - alpha0, q_nl, q_lin, dalpha0)."""
    st = tr.state.copy()
    st.V_b = st.V_b + np.array([0.0, 0.0, dw])
    h = sim.run(st, None, t_end=t_end, dt_out=dt_out)
    assert h.status == "ok", h.reason
    dx0 = np.zeros(lin.A.shape[0])
    dx0[lin.state_names.index("w")] = dw
    X = np.array([scipy.linalg.expm(lin.A * t) @ dx0 for t in h.t])
    iu, iw, iq = (lin.state_names.index(k) for k in ("u", "w", "q"))
    V0 = tr.state.V_b
    a0 = math.atan2(V0[2], V0[0])
    a_lin = np.arctan2(V0[2] + X[:, iw], V0[0] + X[:, iu]) - a0
    return h.alpha - a0, a_lin, h.omega_b[:, 1], X[:, iq], math.atan2(V0[2] + dw, V0[0]) - a0


def test_small_perturbation_follows_linear_model(sim, tr90, lin):
    """w + 0.1 m/s at the trim, 2 s: the nonlinear alpha and pitch-rate histories follow
    expm(A t) dx0 within 2% of the perturbation size (|alpha_nl - alpha_lin| <= 0.02
    dalpha0, dalpha0 = 0.064 deg; |q_nl - q_lin| <= 0.02 max|q_lin|). The difference is
    second order in the perturbation: halving it (0.05 m/s) divides it by 4 (ratio
    within [3.5, 4.5]), which shows A is the derivative of the nonlinear model and not
    merely close to it."""
    da1, dl1, q1, ql1, a01 = _perturbed(sim, lin, tr90, 0.1)
    ea1 = np.abs(da1 - dl1).max()
    eq1 = np.abs(q1 - ql1).max()
    print(
        f"\nperturbation w + 0.1 m/s: alpha error {ea1 / abs(a01):.2e} of dalpha0 "
        f"({math.degrees(a01):.4f} deg), pitch-rate error {eq1 / np.abs(ql1).max():.2e} of "
        f"max |q| ({np.abs(ql1).max():.2e} rad/s)"
    )
    assert np.abs(ql1).max() > 1e-3  # the short period is excited
    assert ea1 <= 0.02 * abs(a01)
    assert eq1 <= 0.02 * np.abs(ql1).max()
    da2, dl2, q2, ql2, _ = _perturbed(sim, lin, tr90, 0.05)
    ra = ea1 / np.abs(da2 - dl2).max()
    rq = eq1 / np.abs(q2 - ql2).max()
    print(f"error ratio 0.1 / 0.05 m/s: alpha {ra:.3f}, pitch rate {rq:.3f} (2nd order: 4)")
    assert 3.5 <= ra <= 4.5 and 3.5 <= rq <= 4.5
