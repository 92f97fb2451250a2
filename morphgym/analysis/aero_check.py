"""Accuracy of a fast aerodynamic model along random-action episodes (issue criterion).

A policy moves the wings at every control step. :func:`random_episodes` flies
episodes with a new uniformly random command in every morph variable at
every control step (through the actuators), and :func:`episode_errors`
compares, at every visited state, a fast model's aerodynamic force and moment
with the exact lattice's at that same state (the exact quadratic basis of the
state's own shape, equal to :meth:`VortexLattice.solve` to round-off),
relative to the episode's peak.
"""

from __future__ import annotations

import numpy as np

from morphgym.aero.basis import basis_loads, direct_basis


def random_episodes(aircraft, n_episodes=20, duration=10.0, dt_ctrl=0.02, seed=0,
                    mesh="coarse", airspeed=90.0, dt=0.01, table=None):  # fmt: skip
    """States of random-action episodes: a list of (steps + 1, ny) arrays and the
    number of envelope exits.

    Each episode starts at the wings-level trim at ``airspeed`` and draws every
    morph command uniformly within its limits at every ``dt_ctrl`` step (throttle at
    trim), RK4 at ``dt`` with the tabulated aero
    (:class:`~morphgym.dynamics.control_step.TableStepper`). A state that leaves the
    validity envelope restarts from trim (as an environment's autoreset), so each
    episode has ``duration / dt_ctrl`` steps.
    """
    from morphgym.analysis.trim import trim
    from morphgym.dynamics.control_step import TableStepper
    from morphgym.sim import Simulator

    sim = Simulator(aircraft, integrator="rk4", dt=dt, mesh=mesh)
    stepper = TableStepper(sim, table, mesh=mesh)
    tr = trim(aircraft, airspeed, sim=sim)
    y0 = tr.state.vector()
    thr = float(tr.state.throttle)
    lo, hi = aircraft.q_lower, aircraft.q_upper
    n_sub = int(round(dt_ctrl / dt))
    if abs(n_sub * dt - dt_ctrl) > 1e-12 * dt_ctrl:
        raise ValueError(f"dt_ctrl={dt_ctrl!r}: must be a whole number of RK4 steps dt={dt!r}")
    rng = np.random.default_rng(seed)
    out = []
    exits = 0
    n_steps = int(round(duration / dt_ctrl))
    for _ in range(n_episodes):
        y = y0.copy()
        Y = [y.copy()]
        for _ in range(n_steps):
            qc = rng.uniform(lo, hi)
            code, _ = stepper.step(y, qc, thr, n_sub)
            if code != 0:
                exits += 1
                y = y0.copy()
            Y.append(y.copy())
        out.append(np.array(Y))
    return out, exits


def episode_errors(fast_basis, vlm, Y, rho=1.225, wind_b=None):
    """Max over an episode's states Y (steps, ny) of |F_fast - F_exact| / max |F_exact|
    and the same for M (vector norms); fast_basis(q) -> (QF, QM, Jp, cA, Mp).

    Returns (err_F, err_M, peak_F N, peak_M N m).
    """
    n = vlm.aircraft.n_morph
    F = np.empty((Y.shape[0], 2, 3))
    M = np.empty((Y.shape[0], 2, 3))
    for k, y in enumerate(Y):
        q = y[13 : 13 + n].copy()
        p = y[13 + n : 13 + 2 * n]
        u = y[7:10] if wind_b is None else y[7:10] - wind_b
        x = np.concatenate((u, y[10:13], p))
        F[k, 0], M[k, 0] = basis_loads(*_with_x(direct_basis(vlm, q, rho), x))
        F[k, 1], M[k, 1] = basis_loads(*_with_x(fast_basis(q), x))
    pF = np.linalg.norm(F[:, 0], axis=1).max()
    pM = np.linalg.norm(M[:, 0], axis=1).max()
    eF = np.linalg.norm(F[:, 1] - F[:, 0], axis=1).max() / pF
    eM = np.linalg.norm(M[:, 1] - M[:, 0], axis=1).max() / pM
    return float(eF), float(eM), float(pF), float(pM)


def _with_x(b, x):
    QF, QM, Jp, cA, Mp = b
    return QF, QM, x, Jp, cA, Mp
