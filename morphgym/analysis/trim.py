"""Trim: steady level, climbing or turning flight, solved with scipy root finding.

The trim state has constant body-axis velocity and rates (zero rates in
wings-level flight; omega_b = Omega (-sin theta, sin phi cos theta, cos phi
cos theta) in a steady turn at Omega), zero morph rates and accelerations; the
actuators sit at their commands and the thrust at its commanded value.
Residuals are the body-frame accelerations Vdot_b (m/s^2) and omegadot_b
(rad/s^2) from the full morphing equations of motion (docs/design.md section 6).

A steady turn (``turn_rate_deg_s`` not 0) is coordinated (sideslip 0) and adds
three lateral unknowns to the three below: the bank angle, an antisymmetric gull
(gull_left = gull + d_gull, gull_right = gull - d_gull: the roll control of this
aircraft, which has no ailerons) and an antisymmetric ruddervon (yaw). In a
turn ``free="alpha"`` is the natural choice: at a fixed pitch the gull alone
must supply the load factor 1 / cos(bank), which even the flat wing cannot at
steep banks (then there is no trim, and a ValueError says so).

Free variables (``free``):

- ``"gull"`` (default): symmetric gull, symmetric ruddervon and throttle at a
  fixed pitch attitude ``pitch_deg`` (the paper's trim: gull, ruddervon and
  thrust for level flight at 90 m/s).
- ``"alpha"``: angle of attack, symmetric ruddervon and throttle at a fixed
  symmetric gull ``gull_deg`` (e.g. the flat wing of the antisymmetric turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from morphgym.dynamics.eom import euler_to_quat

FREE = ("gull", "alpha")


@dataclass
class TrimResult:
    """A trim point.

    Attributes:
        state: the trimmed :class:`~morphgym.sim.State` (q_cmd and throttle set).
        commands: {morph variable: rad, "throttle": [0, 1]} holding the trim.
        residual: (6,) Vdot_b (m/s^2) and omegadot_b (rad/s^2) at the solution.
        alpha_deg, pitch_deg, gamma_deg, airspeed, turn_rate_deg_s: the flight
            condition (deg, deg, deg, m/s, deg/s).
        unknowns: the solved free variables (angles in deg).
    """

    state: object
    commands: dict
    residual: np.ndarray
    alpha_deg: float
    pitch_deg: float
    gamma_deg: float
    airspeed: float
    unknowns: dict
    free: str
    c_ref: float = 1.0  # m, scales the angular residuals
    turn_rate_deg_s: float = 0.0

    @property
    def relative_residual(self) -> float:
        """max(|Vdot| / g, |omegadot| c / g): accelerations relative to gravity."""
        return float(
            max(
                np.max(np.abs(self.residual[:3])) / 9.80665,
                np.max(np.abs(self.residual[3:])) * self.c_ref / 9.80665,
            )
        )


class _NoPath(Exception):
    """The climb angle cannot be flown at this bank and pitch (|sin gamma| > reach)."""


def _path_ratio(gam, A, B):
    r = math.sin(gam) / math.hypot(A, B)
    if abs(r) > 1.0:
        raise _NoPath
    return r


def _idx(ac, name):
    if name not in ac.morph_names:
        raise ValueError(f"trim: the aircraft has no morph variable {name!r}")
    return ac.morph_names.index(name)


def trim(
    aircraft,
    airspeed: float = 90.0,
    free: str = "gull",
    pitch_deg: float = 0.0,
    gull_deg: float = 0.0,
    gamma_deg: float = 0.0,
    turn_rate_deg_s: float = 0.0,
    mesh="paper",
    wake="body",
    rho: float = 1.225,
    sim=None,
    tol: float = 1e-8,
):
    """Trim ``aircraft`` for steady wings-level flight at ``airspeed`` (m/s).

    Args:
        free: "gull" (gull, ruddervon, throttle at fixed ``pitch_deg``) or
            "alpha" (alpha, ruddervon, throttle at fixed symmetric ``gull_deg``).
        gamma_deg: flight-path (climb) angle, deg.
        turn_rate_deg_s: heading rate of a steady coordinated turn, deg/s
            (positive: to the right); 0 is wings-level flight. |rate| <= 30 deg/s.
        sim: a :class:`~morphgym.sim.Simulator` to take the equations from (its
            lattice options win); default one with ``mesh``/``wake``/``rho``.

    Raises:
        ValueError: bad arguments, or no trim within the morph and throttle
            limits (the message gives the unconstrained solution).
    """
    from morphgym.sim import Simulator, State

    if free not in FREE:
        raise ValueError(f"free={free!r}; allowed: {', '.join(FREE)}")
    for nm, v in (
        ("airspeed", airspeed),
        ("pitch_deg", pitch_deg),
        ("gull_deg", gull_deg),
        ("gamma_deg", gamma_deg),
        ("turn_rate_deg_s", turn_rate_deg_s),
    ):
        if not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{nm}={v!r}: must be a finite number")
    if not 10.0 <= airspeed <= 250.0:
        raise ValueError(f"airspeed={airspeed!r} m/s outside the allowed range [10, 250] m/s")
    if abs(gamma_deg) > 30.0:
        raise ValueError(f"gamma_deg={gamma_deg!r} outside the allowed range [-30, 30] deg")
    if abs(turn_rate_deg_s) > 30.0:
        raise ValueError(
            f"turn_rate_deg_s={turn_rate_deg_s!r} outside the allowed range [-30, 30] deg/s"
        )
    Om = math.radians(turn_rate_deg_s)
    turning = Om != 0.0
    ac = aircraft
    if sim is None:
        sim = Simulator(ac, mesh=mesh, wake=wake, rho=rho)
    eom = sim.eom
    if np.any(np.asarray(sim.config.wind_e, float) != 0.0):
        # V_b is over ground: in wind the airspeed would not be the one asked for, and
        # a turn in a steady wind is not steady
        raise ValueError(
            f"trim: the simulator has wind_e={tuple(sim.config.wind_e)} m/s; trim is for "
            "still air (wind_e = (0, 0, 0))"
        )
    iL, iR = _idx(ac, "gull_left"), _idx(ac, "gull_right")
    jL, jR = _idx(ac, "ruddervon_left"), _idx(ac, "ruddervon_right")
    tmax = ac.propulsion.thrust_max
    if not tmax > 0:
        raise ValueError(f"aircraft {ac.name!r} has no thrust (propulsion.thrust_max = 0)")
    gam = math.radians(gamma_deg)
    c_ref = ac.reference.c  # angular residuals scaled to a linear acceleration at c_ref

    def build(x):
        phi, dg, dr_a = (x[3], x[4], x[5]) if turning else (0.0, 0.0, 0.0)
        if free == "gull":
            g, dr, u = x[:3]
            theta = math.radians(pitch_deg)
            if turning:  # level-path condition: cos a sin th - sin a cos phi cos th = sin gam
                A, B = math.sin(theta), math.cos(phi) * math.cos(theta)
                alpha = math.atan2(A, B) - math.asin(_path_ratio(gam, A, B))
            else:
                alpha = theta - gam
        else:
            a, dr, u = x[:3]
            g = math.radians(gull_deg)
            alpha = a
            if turning:
                A, B = math.cos(alpha), math.sin(alpha) * math.cos(phi)
                theta = math.atan2(B, A) + math.asin(_path_ratio(gam, A, B))
            else:
                theta = alpha + gam
        q = ac.q_reference.copy()
        q[iL], q[iR] = g + dg, g - dg
        q[jL], q[jR] = dr + dr_a, dr - dr_a
        # built directly: iterates may leave the morph limits (checked after the solve)
        V_b = airspeed * np.array([math.cos(alpha), 0.0, math.sin(alpha)])
        w_b = Om * np.array(
            [-math.sin(theta), math.sin(phi) * math.cos(theta), math.cos(phi) * math.cos(theta)]
        )
        st = State(0.0, np.zeros(3), euler_to_quat(phi, theta, 0.0), V_b, w_b, q,
                   np.zeros(ac.n_morph), u * tmax, q.copy(), u)  # fmt: skip
        return st, alpha, theta

    def resid(x):
        try:
            st, _, _ = build(x)
        except _NoPath:  # this iterate's bank and pitch cannot fly the climb angle
            return np.full(6 if turning else 3, 1e3)
        ydot = eom.evaluate(0.0, st.vector(), st.q_cmd, st.throttle)
        L = eom.layout
        lon = np.concatenate((ydot[L.V][[0, 2]] / 9.80665, [ydot[L.w][1] * c_ref / 9.80665]))
        if not turning:
            return lon
        lat = np.array([ydot[L.V][1] / 9.80665, ydot[L.w][0] * c_ref / 9.80665,
                        ydot[L.w][2] * c_ref / 9.80665])  # fmt: skip
        return np.concatenate((lon, lat))

    x0 = (
        np.array([math.radians(30.0), 0.0, 0.3])
        if free == "gull"
        else np.array([math.radians(pitch_deg), 0.0, 0.3])
    )
    if turning:  # bank of a coordinated turn, tan phi = V Omega / g; no asymmetry yet
        x0 = np.concatenate((x0, [math.atan(airspeed * Om / 9.80665), 0.0, 0.0]))
    # finite-difference Jacobians perturb the shape by ~1e-8 rad: the lattice must see it
    geom_tol, eom.cfg.geom_tol = eom.cfg.geom_tol, 0.0
    try:
        sol = root(resid, x0, method="hybr", options={"xtol": 1e-12})
        x = sol.x
        try:
            st, alpha, theta = build(x)
        except _NoPath:
            raise ValueError(
                f"no trim at {airspeed} m/s (free={free!r}): no attitude flies a "
                f"{gamma_deg} deg climb in a {turn_rate_deg_s} deg/s turn at this bank and "
                f"pitch; try free='alpha' or a smaller climb angle"
            ) from None
        ydot = eom.evaluate(0.0, st.vector(), st.q_cmd, st.throttle)
    finally:
        eom.cfg.geom_tol = geom_tol
    L = eom.layout
    res6 = np.concatenate((ydot[L.V], ydot[L.w]))
    unknowns = (
        {"gull_deg": math.degrees(x[0])} if free == "gull" else {"alpha_deg": math.degrees(x[0])}
    )
    unknowns.update({"ruddervon_deg": math.degrees(x[1]), "throttle": float(x[2])})
    if turning:
        unknowns.update(
            bank_deg=math.degrees(x[3]),
            d_gull_deg=math.degrees(x[4]),
            d_ruddervon_deg=math.degrees(x[5]),
        )
    rel = max(np.max(np.abs(res6[:3])) / 9.80665, np.max(np.abs(res6[3:])) * c_ref / 9.80665)
    problems = []
    if not np.isfinite(rel) or rel > tol:
        problems.append(f"root finding did not converge ({sol.message.strip()})")
    if not 0.0 <= x[2] <= 1.0:
        problems.append(f"throttle {x[2]:.4f} outside [0, 1]")
    for k in (iL, iR, jL, jR):
        v = ac.morph_vars[k]
        if not v.lower <= st.q[k] <= v.upper:
            problems.append(
                f"{v.name} = {math.degrees(st.q[k]):.2f} deg outside its limits "
                f"[{math.degrees(v.lower):.1f}, {math.degrees(v.upper):.1f}] deg"
            )
    if abs(math.degrees(alpha)) > 20.0:
        problems.append(f"alpha {math.degrees(alpha):.2f} deg outside +-20 deg")
    if turning and abs(math.degrees(x[3])) > 80.0:
        problems.append(f"bank {math.degrees(x[3]):.2f} deg beyond +-80 deg")
    if problems:
        raise ValueError(
            f"no trim at {airspeed} m/s (free={free!r}): "
            + "; ".join(problems)
            + f"; unconstrained solution {unknowns}"
        )
    commands = {n: float(st.q[i]) for i, n in enumerate(ac.morph_names)}
    commands["throttle"] = float(x[2])
    return TrimResult(
        st,
        commands,
        res6,
        math.degrees(alpha),
        math.degrees(theta),
        gamma_deg,
        float(airspeed),
        unknowns,
        free,
        c_ref,
        float(turn_rate_deg_s),
    )
