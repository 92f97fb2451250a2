"""The env's aircraft: loading it from the ``aircraft`` keyword, its variants (scaled
mass and inertia, rate-limited actuators), its morphing lever arms, its trims, and the
wind of a Simulator. Each cached per aircraft (``key``: the bundled name, or the id of
an Aircraft object) and mesh, as they cost a lattice solve or a trim."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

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


def set_wind(sim, wind_e) -> None:
    """Give ``sim`` the wind ``wind_e`` (NED, m/s) for its next calls.

    The simulator reads the wind from three places (its config for the envelope
    checks, the exact right-hand side, the compiled path's environment tuple);
    tests/env/test_env_physics.py checks that a step after this equals a step of a
    Simulator built with that wind, bit for bit.
    """
    w = np.asarray(wind_e, float)
    sim.config.wind_e = (float(w[0]), float(w[1]), float(w[2]))
    sim.eom.wind_e[:] = w
    if sim.fast is not None:
        sim.fast.env[1][:] = w


__all__ = ["load_env_aircraft", "morph_levers", "set_wind", "env_trim", "scaled_aircraft"]
