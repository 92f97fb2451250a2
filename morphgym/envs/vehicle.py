"""The env's aircraft: loading it from the ``aircraft`` keyword, its variants (scaled
mass and inertia, rate-limited actuators), its morphing lever arms, its trims, an
episode's start state, and the wind of a Simulator. The levers and trims are cached per
aircraft (``key``: the bundled name, or the id of an Aircraft object) and mesh, as they
cost a lattice solve or a trim."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from morphgym.aero.tunnel import body_velocity
from morphgym.dynamics.eom import air_data, euler_to_quat, quat_to_dcm
from morphgym.envs.actions import MORPH

TRIM_SPEED_STEP = 1.0  # m/s: trims are computed (and cached) on this airspeed grid

_TRIMS: dict = {}  # (aircraft key, mesh, airspeed, trim gull) -> TrimResult
_TRIM_SIMS: dict = {}  # (aircraft key, mesh) -> Simulator used for trimming
_LEVERS: dict = {}  # (aircraft key, mesh) -> (n,) m per rad


def load_env_aircraft(aircraft, mesh, rate_limits: dict | None):
    """(Aircraft, cache key) for the env's ``aircraft`` keyword (a bundled name or an
    Aircraft), with the ``rate_limits`` (morph name -> rad/s) if any; ValueError naming
    the keyword when it is unknown, lacks a morph variable of MORPH or a thrust, or when
    ``mesh`` is not one of its presets."""
    from morphgym.aircraft import Aircraft, load_aircraft

    if isinstance(aircraft, str):
        try:
            ac = load_aircraft(aircraft)
        except Exception as e:
            raise ValueError(f"aircraft={aircraft!r}: {e}") from None
        key = ("name", aircraft)
    elif isinstance(aircraft, Aircraft):
        ac = aircraft
        key = ("id", id(aircraft))
    else:
        raise ValueError(f"aircraft={aircraft!r}: expected a bundled name or an Aircraft")
    missing = [m for m in MORPH if m not in ac.morph_names]
    if missing:
        raise ValueError(f"aircraft={aircraft!r}: has no morph variable(s) {missing}")
    if rate_limits is not None:
        # the same geometry, trims and tables: only the actuators' |qdot| cap changes
        ac = rate_limited_aircraft(ac, rate_limits)
    presets = tuple(ac.mesh_presets) + ("paper", "fine", "converged")
    if isinstance(mesh, str) and mesh not in presets:
        raise ValueError(f"mesh={mesh!r}; allowed: {', '.join(sorted(set(presets)))}")
    if not float(ac.propulsion.thrust_max) > 0:
        raise ValueError(f"aircraft={aircraft!r}: has no thrust (thrust_max = 0)")
    return ac, key


def _with(ac, morph_vars=None, masses=None):
    """The aircraft with its morph variables or its mass parts replaced."""
    from morphgym.aircraft import Aircraft

    mv = ac.morph_vars if morph_vars is None else morph_vars
    parts = ac.masses if masses is None else masses
    return Aircraft(
        ac.name, ac.reference, mv, ac.joints, ac.planforms, parts, ac.propulsion,
        ac.moment_ref_b, ac.mesh_presets,
    )  # fmt: skip


def scaled_aircraft(ac, mass_scale: float, inertia_scale: float):
    """The aircraft with every part's mass scaled by mass_scale (CM unchanged) and every
    part's inertia about its own CM by mass_scale * inertia_scale."""
    parts = tuple(
        replace(
            m,
            mass=m.mass * mass_scale,
            inertia_b=tuple(
                tuple(x * mass_scale * inertia_scale for x in row) for row in m.inertia_b
            ),
        )
        for m in ac.masses
    )
    return _with(ac, masses=parts)


def rate_limited_aircraft(ac, limits: dict):
    """The aircraft with the morph variables of ``limits`` given those rate limits."""
    mv = tuple(
        replace(v, rate_limit=limits[v.name]) if v.name in limits else v for v in ac.morph_vars
    )
    return _with(ac, morph_vars=mv)


def morph_levers(ac, key, mesh) -> np.ndarray:
    """Per morph variable, the largest speed (m/s) of a panel corner per rad/s of its rate,
    over the reference, flat and both extreme shapes (finite differences of the pose)."""
    k = (key, mesh)
    if k in _LEVERS:
        return _LEVERS[k]
    from morphgym.geometry.kinematics import transform_points

    ps = ac.panels(mesh)
    X0 = ps.corners.reshape(-1, 3)
    body = np.repeat(ps.body, 4)
    tree = ac.joint_tree()
    n = ac.n_morph

    def pose(q):
        tree.pose(q)
        X = np.empty_like(X0)
        transform_points(X0, body, tree.R, tree.t, X)
        return X

    lever = np.zeros(n)
    h = 1e-6
    shapes = [ac.q_reference, np.zeros(n), ac.q_lower, ac.q_upper]
    for q0 in shapes:
        base = np.clip(q0, ac.q_lower + h, ac.q_upper - h)
        X = pose(base)
        for i in range(n):
            qq = base.copy()
            qq[i] += h
            d = np.linalg.norm(pose(qq) - X, axis=1).max() / h
            lever[i] = max(lever[i], d)
    _LEVERS[k] = lever
    return lever


def trim_speed(V: float) -> float:
    """The airspeed (m/s) on the trims' grid nearest to V."""
    return float(round(V / TRIM_SPEED_STEP) * TRIM_SPEED_STEP)


def env_trim(ac, key, mesh, airspeed: float, gull_deg, airspeed_range):
    """The level trim at ``airspeed`` (m/s, on the grid) on ``mesh``: of the symmetric
    gull, ruddervon and throttle at zero pitch (``gull_deg`` None), or at that symmetric
    gull with alpha free; cached. ValueError naming ``airspeed_range`` if none exists."""
    tkey = (key, mesh, airspeed, gull_deg)
    tr = _TRIMS.get(tkey)
    if tr is not None:  # every reset after the first at this airspeed
        return tr
    from morphgym.analysis.trim import trim

    skey = (key, mesh)
    if skey not in _TRIM_SIMS:
        from morphgym.sim import Simulator

        _TRIM_SIMS[skey] = Simulator(ac, mesh=mesh)
    kw = {} if gull_deg is None else {"free": "alpha", "gull_deg": gull_deg}
    try:
        tr = _TRIMS[tkey] = trim(ac, airspeed, sim=_TRIM_SIMS[skey], **kw)
    except ValueError as e:
        raise ValueError(f"airspeed_range={airspeed_range}: {e}") from None
    return tr


# uniform half-widths of the start perturbations at perturbation_scale = 1
PERTURB = {"airspeed": 1.0, "alpha_deg": 0.5, "beta_deg": 0.5, "roll_deg": 2.0,
           "pitch_deg": 1.0, "rate": 0.02}  # fmt: skip


def start_state(tr, h, psi0, pert, wind_e, trim_angles: dict):
    """An episode's first state vector (layout of morphgym.dynamics.eom.Layout): trim
    tr at altitude h (m) and heading psi0 (rad), with the perturbations pert (8 draws in
    [-1, 1] times ``perturbation_scale``, half-widths PERTURB) and the wind wind_e (NED,
    m/s). ``trim_angles``: a cache of each trim's (alpha, roll, pitch). Returns (y,
    q_cmd, throttle): the trim's commands, the actuators at rest on them."""
    s0 = tr.state
    P = PERTURB
    key = id(tr)  # trims are cached per airspeed: their angles with them
    if key not in trim_angles:
        trim_angles[key] = (math.atan2(s0.V_b[2], s0.V_b[0]), *s0.euler[:2])
    alpha0, phi0, th0 = trim_angles[key]
    V = tr.airspeed + P["airspeed"] * pert[0]
    alpha = alpha0 + math.radians(P["alpha_deg"] * pert[1])
    beta = math.radians(P["beta_deg"] * pert[2])
    phi = phi0 + math.radians(P["roll_deg"] * pert[3])
    th = th0 + math.radians(P["pitch_deg"] * pert[4])
    quat = euler_to_quat(phi, th, psi0)
    n = s0.q.shape[0]
    y = np.empty(14 + 2 * n)
    y[0] = 0.0
    y[1] = 0.0
    y[2] = -h
    y[3:7] = quat
    y[7:10] = body_velocity(V, alpha, beta) + quat_to_dcm(quat).T @ wind_e
    y[10:13] = s0.omega_b + P["rate"] * pert[5:8]
    y[13 : 13 + n] = s0.q
    y[13 + n : 13 + 2 * n] = s0.p
    y[13 + 2 * n] = s0.thrust
    return y, s0.q_cmd, float(s0.throttle)


def check_initial_state(st, ac, envelope, wind_e):
    """A copy of the ``initial_state`` reset option (a State of ``ac``), or ValueError
    naming it when it is not one or flies outside the envelope in the wind wind_e."""
    from morphgym.sim import State

    if not isinstance(st, State):
        raise ValueError(f"options['initial_state']={st!r}: expected a morphgym.State")
    try:
        st.validate(ac)
    except ValueError as e:
        raise ValueError(f"options['initial_state']: {e}") from None
    st = st.copy()
    C = quat_to_dcm(st.quat_eb)
    v = st.V_b - C.T @ wind_e
    V, alpha, beta = air_data(float(v[0]), float(v[1]), float(v[2]))
    alpha, beta = math.degrees(alpha), math.degrees(beta)
    env = envelope
    if not (env.airspeed_min <= V <= env.airspeed_max and abs(alpha) <= env.alpha_max_deg
            and abs(beta) <= env.beta_max_deg and 30.0 <= V <= 200.0):  # fmt: skip
        raise ValueError(
            f"options['initial_state']: airspeed {V:.1f} m/s, alpha {alpha:.1f} deg, beta "
            f"{beta:.1f} deg outside the envelope (airspeed 30-200 m/s, |alpha| <= "
            f"{env.alpha_max_deg}, |beta| <= {env.beta_max_deg} deg)"
        )
    return st


def step_diagnostics(sim, y, q_cmd, thr) -> dict:
    """M1-M4, F1-F4 and the loads at state y with commands q_cmd (rad) and throttle thr,
    from the aero model ``sim``'s step itself uses."""
    fast = sim.fast
    if fast is None:
        return sim.eom.evaluate(0.0, y, q_cmd, thr, diagnostics=True)[1]
    if getattr(fast, "table", None) is not None:
        # tabulated aero: the table's basis at y's own shape (FastPath.diagnostics would
        # solve the lattice for a moving shape, which costs more than the step)
        from morphgym.dynamics.fast import _diag_dicts, diagnostics_many

        n = q_cmd.shape[0]
        aero = fast._build(y[13 : 13 + n].copy())
        out = diagnostics_many(y[None, :], np.ascontiguousarray(q_cmd), thr, fast.act,
                               fast.thrust, fast.mass, aero, fast.env, fast.cache)  # fmt: skip
        return _diag_dicts(*out)[0]
    return fast.diagnostics(y, q_cmd, thr)


__all__ = ["env_trim", "load_env_aircraft", "morph_levers", "start_state"]
