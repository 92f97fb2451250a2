"""Stress tests of the compiled RK4 path (morphgym.dynamics.fast) in RL-like use.

tests/validation/test_fast_path.py checks the paper's smooth gull ramp and the
aero-off equality; tests/unit/test_fast_segment.py checks the knot segment in
isolation. Here the compiled path runs the way an RL agent drives it: random
piecewise-constant commands in all four morph variables at once, changed every
0.1 s, with full-range reversals and commands at and beyond the hard stops, from
the 90 m/s trim, and through ``sim.step`` as well as ``sim.run``. References:
the exact RK4 path (``fast=False``: the same steps and command holding, full lattice
solves, so the difference is the fast path's aerodynamics alone) and RK-Merson at
rtol 1e-8 run as one ``sim.run`` per constant-command piece (see ``_rkm_chain``).

Numbers in the comments were measured on this machine (coarse mesh, dt 0.01 s) at
commit de18a41, where this file began with four strict xfails recording measured
shortcomings (knot cost in RL-like use, a projection error on diagonals, results
that depended on the Simulator's history, a lattice spike spread over a segment);
each was fixed and its marker removed. Run with ``pytest -s`` to print the numbers.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import morphgym
from morphgym.analysis.trim import trim
from morphgym.sim import Simulator

DT = 0.01  # RK4 step, s
CMD_DT = 0.1  # the agent changes its commands this often, s
T_RL = 3.0
SEED = 6
RAD2DEG = 180.0 / np.pi


@pytest.fixture(scope="module")
def ac():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def tr(ac):
    return trim(ac, 90.0, sim=Simulator(ac, integrator="rk4", dt=DT, mesh="coarse"))


def _sim(ac, **kw):
    kw.setdefault("integrator", "rk4")
    kw.setdefault("dt", DT)
    kw.setdefault("fast_aero", "exact")  # the knot path (the table: test_aero_table.py)
    return Simulator(ac, mesh="coarse", **kw)


def rl_table(ac, q_trim, seed=SEED, t_end=T_RL):
    """Commands (rad) of every 0.1 s piece, (pieces, 4): uniform around trim (gulls
    +-0.25 rad, ruddervons +-0.04 rad) for all four variables at once, plus full-range
    gull reversals through and beyond the stops, one ruddervon at each stop (the other
    0.1 rad beyond it), and gull_left just beyond its upper stop for 0.3 s, where the
    shape sits exactly on the stop while the other three keep moving."""
    sim = _sim(ac)
    lo, hi = sim.actuators.lower, sim.actuators.upper
    rng = np.random.default_rng(seed)
    n = int(round(t_end / CMD_DT))
    amp = np.array([0.25, 0.25, 0.04, 0.04])
    C = q_trim + amp * rng.uniform(-1.0, 1.0, size=(n, 4))
    C[5, 0], C[6, 0], C[7, 0] = hi[0], lo[0], hi[0] + 0.1
    C[12, 1], C[13, 1] = hi[1] + 0.05, lo[1]
    C[18, 2] = hi[2]
    C[19, 3] = lo[3] - 0.1
    C[25:28, 0] = hi[0] + 1e-3
    return C


def held_commands(names, table, dt_out, piece=CMD_DT):
    """Callable t -> commands, piecewise constant on the dt_out grid (as the RK4 paths
    hold them), row i of table over [i piece, (i + 1) piece)."""

    def cmd(t):
        th = np.floor(t / dt_out + 1e-9) * dt_out
        i = min(int(np.floor(th / piece + 1e-9)), len(table) - 1)
        return dict(zip(names, table[i].tolist(), strict=True))

    return cmd


_KEYS = ("t", "q", "p", "pdot", "q_cmd", "euler", "omega_b", "M_aero_b", "M4")


def _rkm_chain(ac, state, table, dt_out=0.02, piece=CMD_DT, rtol=1e-8):
    """RK-Merson reference, one run per constant-command piece, continuing from
    sim.final_state. One run with a t -> commands callable puts each jump at an
    output time into the last stage of the step landing there (stage c = 1 reads the
    new command), and a landing step is never force-accepted at h_min: with a
    1.57 rad gull jump (seed 0 of this table at t = 0.6 s) that run ends in "step
    size underflow" at rtol 1e-8. Outputs at a piece boundary are taken from the
    next piece (under the new command, as the fast path reports them)."""
    sim = Simulator(ac, integrator="rkm", rtol=rtol, mesh="coarse")
    names = ac.morph_names
    parts = []
    st = state
    for row in table:
        h = sim.run(st, dict(zip(names, row.tolist(), strict=True)), t_end=piece, dt_out=dt_out)
        assert h.status == "ok", h.status
        parts.append(h)
        st = sim.final_state
    out = {}
    for k in _KEYS:
        arrs = [np.asarray(getattr(h, k)) for h in parts]
        out[k] = np.concatenate([a[:-1] for a in arrs[:-1]] + [arrs[-1]])
    return out


@pytest.fixture(scope="module")
def rl(ac, tr):
    table = rl_table(ac, tr.state.q)
    names = ac.morph_names
    out = {"table": table, "fast": {}, "exact": {}}
    for dt_out in (0.02, 0.05):
        cmd = held_commands(names, table, dt_out)
        sf = _sim(ac)
        out["fast"][dt_out] = (sf, sf.run(tr.state, cmd, t_end=T_RL, dt_out=dt_out))
        sx = _sim(ac, fast=False)
        out["exact"][dt_out] = (sx, sx.run(tr.state, cmd, t_end=T_RL, dt_out=dt_out))
    out["rkm"] = _rkm_chain(ac, tr.state, table)
    return out


def _rel(a, b):
    """Max error of each column relative to that column's peak in the reference b."""
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)


def _angle_deg(a, b):
    return RAD2DEG * np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))).max()


def _state(h, k):
    return np.concatenate(
        (h.R_e[k], h.quat_eb[k], h.V_b[k], h.omega_b[k], h.q[k], h.p[k], [h.thrust[k]])
    )


# ------------------------------------------------------------------ 1. RL-like commands


def test_rl_scenario_hits_stops_and_actuators_are_exact(ac, rl):
    """The scenario does what it claims (all four variables move, the stops are hit,
    gull_left sits exactly on its upper stop for a while), and the actuators, which
    the fast path integrates without approximation, agree with the exact path."""
    sim, a = rl["fast"][0.02]
    _, b = rl["exact"][0.02]
    lo, hi = sim.actuators.lower, sim.actuators.upper
    assert a.status == b.status == "ok", (a.status, b.status)
    assert len(a.t) == len(b.t) == 151
    assert np.all(a.q >= lo) and np.all(a.q <= hi)
    print("\nrange of q (rad):", np.ptp(a.q, axis=0))
    assert np.all(np.ptp(a.q, axis=0) > 0.15)  # measured 1.20, 1.25, 0.38, 0.38 rad
    on_stop = np.flatnonzero(a.q[:, 0] == hi[0])
    print("outputs with gull_left exactly on its upper stop:", a.t[on_stop])
    assert on_stop.size >= 4  # measured 6 (t = 2.70 ... 2.80 s)
    assert np.all(a.p[on_stop, 0] == 0.0)
    assert np.array_equal(a.q[:, 0] == hi[0], b.q[:, 0] == hi[0])
    assert np.abs(a.q - b.q).max() < 1e-12  # measured 2e-15 rad
    assert np.abs(a.p - b.p).max() < 1e-11  # measured 7e-15 rad/s
    assert np.array_equal(a.q_cmd, b.q_cmd)


@pytest.mark.parametrize("dt_out", [0.02, 0.05])
def test_rl_fast_vs_exact_rk4(rl, dt_out):
    """Same RK4 steps and command holding: the only difference is the lattice shape
    frozen at mid-step and the knot interpolation. Measured (dt_out 0.02 / 0.05):
    M_aero_b 6.8e-4, 4.8e-4, 7.5e-4 / 6.8e-4, 4.9e-4, 7.2e-4 of each component's
    peak (peaks 247, 311, 405 N m); attitude 0.067 deg; omega 2.9e-3 rad/s; M4 2.2e-8.
    (At commit de18a41, before the knot rules of FastPath._new_segment: up to
    1.1e-3. On the paper's smooth gull ramp test_fast_path.py measures 2.1e-4.)"""
    _, a = rl["fast"][dt_out]
    _, b = rl["exact"][dt_out]
    e_m = _rel(a.M_aero_b, b.M_aero_b)
    e_4 = _rel(a.M4, b.M4)
    e_att = _angle_deg(a.euler, b.euler)
    e_w = np.abs(a.omega_b - b.omega_b).max()
    print(f"\ndt_out {dt_out}: M_aero {e_m}, M4 {e_4}, euler {e_att:.4f} deg, omega {e_w:.2e}")
    assert np.all(e_m < 4e-3), e_m
    assert np.all(e_4 < 1e-7), e_4
    assert e_att < 0.25, e_att
    assert e_w < 1.2e-2, e_w


def test_rl_fast_vs_rk_merson(rl):
    """Against RK-Merson rtol 1e-8 (adaptive, exact lattice). Measured: M_aero_b
    6.6e-4, 4.9e-4, 7.3e-4 of peak; attitude 0.123 deg (exact RK4 alone: 0.056 deg,
    M_aero 4.8e-4, 1.8e-4, 3.2e-4); M4 1.1e-5, 1.1e-5, 3.0e-5; q 1.6e-5 rad (RK4
    truncation of the actuators, the same on both RK4 paths)."""
    _, a = rl["fast"][0.02]
    m = rl["rkm"]
    assert np.abs(a.t - m["t"]).max() < 1e-9
    assert np.array_equal(a.q_cmd, m["q_cmd"])
    e_m = _rel(a.M_aero_b, m["M_aero_b"])
    e_4 = _rel(a.M4, m["M4"])
    e_att = _angle_deg(a.euler, m["euler"])
    e_q = np.abs(a.q - m["q"]).max()
    print(f"\nvs RKM: M_aero {e_m}, M4 {e_4}, euler {e_att:.4f} deg, q {e_q:.2e}")
    assert np.all(e_m < 4e-3), e_m
    assert np.all(e_4 < 1.5e-4), e_4
    assert e_att < 0.5, e_att
    assert e_q < 6e-5, e_q


def test_rl_basis_builds_are_bounded(rl):
    """No runaway: a step asks for at most one new knot segment (three bases), so the
    builds can never exceed 3 per step (+1, the exact basis the first output builds).
    Measured: 296 builds in 300 steps at dt_out 0.02 and 0.05 (at commit de18a41,
    before knots were judged by the predicted coming shapes: 839, most of them on
    segments that the 4-D paths left within one step)."""
    for dt_out in (0.02, 0.05):
        sim, h = rl["fast"][dt_out]
        builds = sim.fast.n_basis_builds
        print(f"\ndt_out {dt_out}: {builds} builds, {h.n_steps} steps")
        assert h.n_steps == 300
        assert 0 < builds <= 3 * h.n_steps + 1, builds


def test_rl_knots_cost_less_than_one_basis_per_step(rl):
    """The knot segment pays off only if it needs fewer lattice bases than building the
    exact mid-step basis once per step (which would also make no interpolation
    error). In RL-like use it once needed 2.8 per step (knots laid ahead on paths that
    then turned), and the compiled path was then slower than fast=False on the same
    run (0.77 s against 0.62 s, 3 s simulated). Knots are now laid only where the
    predicted coming shapes show they will serve as many steps as they cost."""
    sim, h = rl["fast"][0.02]
    _, hx = rl["exact"][0.02]
    print(f"\nwall: fast {h.wall_s:.3f} s, fast=False {hx.wall_s:.3f} s")
    assert sim.fast.n_basis_builds < h.n_steps


def test_segment_continues_from_far_knot_on_a_diagonal(ac):
    """tests/unit/test_fast_segment.py checks the continuation from the far knot along
    one morph variable; along the diagonal of both gulls (symmetric gull motion) the
    next segment must likewise start at the far knot and cost two bases. (It once
    projected with s = (q - qk).u / t for u of unit infinity norm, |u|_2^2 = 2 times too
    large, and started afresh: three bases.)"""
    fp = _sim(ac).fast
    q0 = ac.q_reference.copy()
    u = np.array([-1.0, -1.0, 0.0, 0.0])
    fp.cover(q0, u)
    assert fp.n_basis_builds == 3
    far = fp._knots[-1][0].copy()
    fp.cover(far + 0.01 * u, u)
    assert np.array_equal(fp._knots[0][0], far)
    assert fp.n_basis_builds == 5


def test_straight_paths_and_reversals_reuse_knots(ac, tr):
    """Where the path is a straight line (a step from rest with the same actuator in
    every moving variable) one knot segment serves several steps, also through
    reversals of the motion, and the result matches the exact path. Measured:
    symmetric gulls -0.3, +0.1, 0 rad (two reversals) 22 builds in 60 steps (7 new
    segments, see the diagonal test above), M_aero_b pitch 1.5e-4 of peak; gull_left
    alone -0.3, 0, -0.05 rad: 12 builds (4 segments continued from the far knot, 1
    new at the reversal), 3.5e-4 of the roll peak."""
    q0 = tr.state.q
    names = ac.morph_names
    for label, idx, bound, tol in (
        ("both gulls", [0, 1], 30, 6e-4),
        ("gull_left", [0], 20, 1.5e-3),
    ):
        table = np.tile(q0, (6, 1))
        table[0, idx] = q0[idx] - 0.3
        table[1, idx] = q0[idx] + (0.1 if len(idx) == 2 else 0.0)
        table[2:, idx] = q0[idx] - (0.0 if len(idx) == 2 else 0.05)
        cmd = held_commands(names, table, 0.02)
        sf = _sim(ac)
        a = sf.run(tr.state, cmd, t_end=0.6, dt_out=0.02)
        b = _sim(ac, fast=False).run(tr.state, cmd, t_end=0.6, dt_out=0.02)
        builds = sf.fast.n_basis_builds
        # symmetric motion: roll and yaw moments stay ~0, judge the pitch moment only
        cols = [1] if len(idx) == 2 else [0, 1, 2]
        e = _rel(a.M_aero_b[:, cols], b.M_aero_b[:, cols])
        print(f"\n{label}: {builds} builds in {a.n_steps} steps, M_aero {e}")
        assert a.status == b.status == "ok"
        assert builds <= bound, builds
        assert np.all(e < tol), e
        assert _angle_deg(a.euler, b.euler) < 4e-3  # measured 2.2e-4 / 8.9e-4 deg


# ------------------------------------------------------------------ 2. sim.step vs sim.run


def _steps(ac, tr, table, dt_out):
    sim = _sim(ac)
    cmd = held_commands(ac.morph_names, table, dt_out)
    st = tr.state
    for k in range(int(round(T_RL / dt_out))):
        st = sim.step(st, cmd(k * dt_out), dt_out)
    return sim, st


def test_step_sequence_matches_run_and_is_deterministic(ac, tr, rl):
    """An RL env calls sim.step from sim.final_state once per control step (0.05 s).
    The same sequence on a fresh Simulator gives the same bits, and so does one sim.run
    of the same held commands, recorded or not. (At commit de18a41 they differed by up
    to 1.2e-6 m after 3 s: each step's t_end - t0 rounded differently, and recording
    the first output laid an exact knot that moved all later ones.)"""
    dt_out = 0.05
    table = rl["table"]
    s1, st1 = _steps(ac, tr, table, dt_out)
    s2, st2 = _steps(ac, tr, table, dt_out)
    y1 = st1.vector()
    assert np.array_equal(y1, st2.vector())
    assert s1.fast.n_basis_builds == s2.fast.n_basis_builds
    assert abs(st1.t - T_RL) < 1e-12
    sr = _sim(ac)
    sr.run(tr.state, held_commands(ac.morph_names, table, dt_out), t_end=T_RL, dt_out=dt_out,
           record=False)  # fmt: skip
    y_norec = sr.final_state.vector()
    y_rec = rl["fast"][dt_out][0].final_state.vector()  # the fixture's sim.run (record=True)
    assert np.array_equal(y1, y_norec)
    assert np.array_equal(y1, y_rec)


def test_same_call_same_bits_on_fresh_and_used_simulator(ac, tr):
    """sim.py (Simulator.run) says the segment is reset "so that the same call gives
    the same bits on a fresh or a used Simulator". A used Simulator whose last run
    ended held at gull_left 0.35 rad and a fresh one, given the same call (at rest at
    gull_left 0.40 rad, commanded to 0.7 rad). (Before the fix the used one laid its
    knots from the old held shape, on the line of motion: final states 5.7e-6 apart.)"""
    q_held = tr.state.q.copy()
    q_held[0] = 0.35
    q_start = tr.state.q.copy()
    q_start[0] = 0.40
    s_held = replace(tr.state.copy(), q=q_held, q_cmd=q_held.copy())
    s_start = replace(tr.state.copy(), q=q_start, q_cmd=q_start.copy())
    fresh = _sim(ac)
    fresh.run(s_start, {"gull_left": 0.7}, t_end=0.2, dt_out=0.02, record=False)
    used = _sim(ac)
    used.run(s_held, None, t_end=0.04, dt_out=0.02, record=False)
    used.run(s_start, {"gull_left": 0.7}, t_end=0.2, dt_out=0.02, record=False)
    assert np.array_equal(fresh.final_state.vector(), used.final_state.vector())


# ------------------------------------------------------------------ 3. hard stops, edge cases


def test_shape_held_on_a_stop_while_others_move(ac, tr):
    """gull_left starts exactly on its upper stop, commanded 0.2 rad beyond it (the
    command is clipped): it must stay bit-exactly on the stop with zero rate on both
    paths while gull_right reverses and the ruddervons step. Measured: M_aero_b
    3.6e-4, 2.9e-3, 1.4e-3 of peak (peaks 62, 39, 39 N m), attitude 1.1e-3 deg, 108
    builds in 60 steps."""
    sim = _sim(ac)
    hi = sim.actuators.upper
    q = tr.state.q.copy()
    q[0] = hi[0]
    st = replace(tr.state.copy(), q=q, q_cmd=q.copy())
    table = np.tile(tr.state.q, (6, 1))
    table[:, 0] = hi[0] + 0.2
    table[0, 1] = q[1] - 0.3
    table[1, 1] = q[1] + 0.1
    table[2, 2] = 0.05
    table[3, 3] = -0.05
    cmd = held_commands(ac.morph_names, table, 0.02)
    a = sim.run(st, cmd, t_end=0.6, dt_out=0.02)
    b = _sim(ac, fast=False).run(st, cmd, t_end=0.6, dt_out=0.02)
    assert a.status == b.status == "ok"
    assert np.all(a.q[:, 0] == hi[0]) and np.all(a.p[:, 0] == 0.0)
    assert np.all(b.q[:, 0] == hi[0]) and np.all(b.p[:, 0] == 0.0)
    e = _rel(a.M_aero_b, b.M_aero_b)
    print(f"\non the stop: M_aero {e}, peaks {np.abs(b.M_aero_b).max(axis=0)}, "
          f"builds {sim.fast.n_basis_builds}")  # fmt: skip
    assert np.all(e < 1e-2), e
    assert _angle_deg(a.euler, b.euler) < 5e-3


def test_overshoot_into_a_stop_every_step_an_output(ac, tr):
    """Commanded 2 mrad inside the upper stop from trim, gull_left overshoots (zeta 0.7)
    into it: post_step clamps it there and zeroes its rate in the compiled kernel as in
    Simulator._post_step; then a reversal. dt_out = dt, so every step is an output
    and the moving kernel runs one step per call. Measured: q equal to 3e-16, on the
    stop at the same single output (t = 0.17 s) on both paths; M_aero_b error 0.093
    N m, i.e. 1.8e-3, 1.3e-2, 9.5e-3 of each component's peak (peaks 23.1, 7.2, 9.6
    N m: the moments are small here, so the bound is absolute), up to 0.07 N m of it
    from the interpolated basis at the same state while the shape settles 2 mrad
    from the stop; 31 builds in 80 steps."""
    sim = _sim(ac)
    hi = sim.actuators.upper
    table = np.tile(tr.state.q, (8, 1))
    table[:, 0] = hi[0] - 0.002
    table[:, 2] = 0.02
    table[4:, 0] = hi[0] - 0.3
    cmd = held_commands(ac.morph_names, table, 0.01)
    a = sim.run(tr.state, cmd, t_end=0.8, dt_out=0.01)
    b = _sim(ac, fast=False).run(tr.state, cmd, t_end=0.8, dt_out=0.01)
    assert a.status == b.status == "ok"
    hits_a = np.flatnonzero(a.q[:, 0] == hi[0])
    hits_b = np.flatnonzero(b.q[:, 0] == hi[0])
    print(f"\nstop hit at t = {a.t[hits_a]} / {b.t[hits_b]}, builds {sim.fast.n_basis_builds}")
    assert hits_a.size >= 1 and np.array_equal(hits_a, hits_b)
    assert np.all(a.p[hits_a, 0] <= 0.0)
    assert np.abs(a.q - b.q).max() < 1e-12
    err = np.abs(a.M_aero_b - b.M_aero_b).max()
    print(f"M_aero_b error {err:.3f} N m, relative {_rel(a.M_aero_b, b.M_aero_b)}, "
          f"peaks {np.abs(b.M_aero_b).max(axis=0)}")  # fmt: skip
    assert err < 0.4, err  # N m; measured 0.093
    assert _angle_deg(a.euler, b.euler) < 0.035  # measured 8.3e-3 deg


def test_gull_to_lower_stop(ac, tr):
    """gull_left from trim (31.6 deg) all the way to its lower stop (commanded beyond
    it), where the lattice basis bends fastest (interpolation error of the basis 7e-3
    at the stop vs 4e-5 elsewhere on a gull segment). Measured: M_aero_b 2.3e-4,
    5.5e-3, 3.4e-3 of peak (peaks 106, 25, 39 N m; absolute 0.14 N m), 28 builds."""
    sim = _sim(ac)
    lo = sim.actuators.lower
    table = np.tile(tr.state.q, (10, 1))
    table[:, 0] = lo[0] - 0.05
    cmd = held_commands(ac.morph_names, table, 0.02)
    a = sim.run(tr.state, cmd, t_end=1.0, dt_out=0.02)
    b = _sim(ac, fast=False).run(tr.state, cmd, t_end=1.0, dt_out=0.02)
    assert a.status == b.status == "ok"
    assert np.sum(a.q[:, 0] == lo[0]) >= 20  # measured 42 outputs on the stop
    e = _rel(a.M_aero_b, b.M_aero_b)
    print(f"\nto the lower stop: M_aero {e}, builds {sim.fast.n_basis_builds}")
    assert np.all(e < 1e-2), e  # the design limit; measured max 5.5e-3


def test_interpolation_across_a_lattice_spike(ac, tr):
    """gull_left to its lower stop with both ruddervons at -0.2 rad. The exact lattice
    loads have a narrow spike near gull_left -0.7225 rad, ruddervons -0.19 rad (lift
    -571 N against -460 N 0.005 rad either side, pitch moment 297 against 370 N m).
    A knot of the fast path lands on it, and the quadratic interpolation carries it
    over the segment: at t = 0.14 s (gull_left -0.696 rad, 0.026 rad from the spike)
    the fast path's M_aero_b differs from the exact lattice at the same state by
    (12.0, -44.9, 32.6) N m, 12.6% of the pitch peak (357 N m); omega then departs
    from the exact path by 0.037 rad/s within one output. That was before segments
    were halved where the middle knot departs from the mean of the ends (FastPath
    curv_tol). Compared here state by state, before the run leaves the envelope
    (alpha 20 deg at t = 0.27 s)."""
    table = np.tile(tr.state.q, (10, 1))
    sim = _sim(ac)
    table[:, 0] = sim.actuators.lower[0] - 0.05
    table[:, 2:] = -0.2
    cmd = held_commands(ac.morph_names, table, 0.02)
    a = sim.run(tr.state, cmd, t_end=0.24, dt_out=0.02)
    exact = _sim(ac, fast=False)
    thr = tr.state.throttle
    M = np.array(
        [
            exact.eom.evaluate(a.t[k], _state(a, k), a.q_cmd[k], thr, diagnostics=True)[1][
                "M_aero_b"
            ]
            for k in range(len(a.t))
        ]
    )
    e = _rel(a.M_aero_b, M)
    print(f"\nacross the spike, same states: M_aero {e}")
    assert np.all(e < 1e-2), e


@pytest.mark.parametrize("model", ["rigid", "inertia_only"])
def test_model_variants_with_aero_vs_exact_rk4(ac, tr, rl, model):
    """The existing equality test runs the EOM variants with aero off; with aero on
    their compiled right-hand sides must track the exact path as the full model does.
    First 1 s of the RL-like commands. Measured: M_aero_b 4.6e-4, 1.1e-3, 9.4e-4
    (rigid), 4.5e-4, 1.1e-3, 9.3e-4 (inertia_only) of peak; attitude 7.4e-3 / 7.5e-3
    deg; q to 8e-16; 264 builds in 100 steps."""
    cmd = held_commands(ac.morph_names, rl["table"], 0.02)
    sf = _sim(ac, model=model)
    a = sf.run(tr.state, cmd, t_end=1.0, dt_out=0.02)
    b = _sim(ac, model=model, fast=False).run(tr.state, cmd, t_end=1.0, dt_out=0.02)
    assert a.status == b.status == "ok"
    e = _rel(a.M_aero_b, b.M_aero_b)
    print(f"\n{model}: M_aero {e}, euler {_angle_deg(a.euler, b.euler):.2e} deg")
    assert np.all(e < 4e-3), e
    assert _angle_deg(a.euler, b.euler) < 0.03
    assert np.abs(a.q - b.q).max() < 1e-12
    assert np.abs(a.J - b.J).max() < 1e-10 * np.abs(b.J).max()
    if model == "rigid":
        assert np.all(a.J == a.J[0])


def test_aero_off_rl_commands_with_stops_equal_exact(ac):
    """Aero off the compiled path makes no approximation: with the RL-like commands
    (hard stops hit, the settled-actuator snap, clipping) it must equal the exact RK4
    path to round-off. Measured relative to each quantity's scale after 3 s: omega
    7.7e-9, M4 1.8e-8 (the central-difference Hessians, as in test_fast_path.py), q
    2.5e-15; gull_left on its upper stop at the same outputs on both paths."""
    state = morphgym.State.flight(
        ac, 40.0, alpha_deg=3.0, euler_deg=(10.0, 5.0, 0.0), omega_b=(0.3, -0.2, 0.1),
        thrust=80.0, throttle=0.4,
    )  # fmt: skip
    cmd = held_commands(ac.morph_names, rl_table(ac, state.q), 0.02)
    hs = {}
    for fast in (True, False):
        sim = Simulator(ac, aero=False, integrator="rk4", dt=DT, fast=fast)
        hs[fast] = sim.run(state, cmd, t_end=T_RL, dt_out=0.02)
    a, b = hs[True], hs[False]
    assert a.status == b.status == "ok"
    for k in ("quat_eb", "V_b", "omega_b", "q", "p", "pdot", "M4", "F3", "r_cm"):
        x, y = getattr(a, k), getattr(b, k)
        scale = max(np.abs(y).max(), 1e-3)
        err = np.abs(x - y).max() / scale
        print(f"\naero off, {k}: {err:.1e}", end="")
        assert err <= 1e-7, (k, err)
    hi = Simulator(ac, aero=False).actuators.upper
    hits = a.q[:, 0] == hi[0]
    print(f"\naero off: gull_left on its upper stop at {hits.sum()} outputs")
    assert hits.sum() >= 4 and np.array_equal(hits, b.q[:, 0] == hi[0])
