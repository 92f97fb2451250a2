"""Actuator sizing for the gull wing: hinge moments, inertia and power from the simulator.

For every hinge of the bundled aircraft (the root and mid gull hinges of each wing and
the two ruddervon hinges) this computes, with morphgym's own lattice and mass model:

- the aerodynamic hinge moment: the moment of the loads on every panel the hinge carries
  (for a root hinge the inner and outer segments, for a mid hinge the outer segment)
  about the posed hinge line, from the per-planform forces and moments of
  :func:`morphgym.wind_tunnel`;
- the weight moment: the segments' weight at the flight load factor (their mass times
  the specific force of the aircraft, i.e. gravity minus the flight-path acceleration)
  about the same line;
- the aerodynamic damping of a moving hinge: the same solve with the morph variable
  moving at its rate limit (the lattice's morphing velocities, paper eq. 1);
- the inertial moment: the torque about the hinge line that accelerates the carried
  segments at the actuator model's peak acceleration (airframe held);
- the mechanical power: the actuator torque times the hinge rate, slewing at the rate
  limit and, with the inertial torque, while the actuator accelerates.

Flight conditions, all at 90 m/s, sea level: the paper's trim (gull, ruddervon and
throttle free at zero pitch), level 1 g trims at fixed gull angles and 1.5 g coordinated
turns (bank about 48 deg) at the same gull angles (alpha free), the paper's
antisymmetric +-30 deg fold at the flat-wing trim, and ruddervon deflection sweeps.

Run from the repository root (one process, a few seconds once the kernels are compiled):

    python scripts/actuator_sizing.py [--rates 40,70] [--out docs/data/actuator_sizing.json]

``--rates`` are the proposed rate limits, gull and ruddervon, deg/s (the defaults are the
recommendation). The method, the servo datasheet figures and the recommendation are in
docs/actuators.md.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

V = 90.0  # m/s, the paper's trim airspeed
RHO = 1.225
G0 = 9.80665
MESH = "paper"
WAKE = "body"  # as the simulator and trim
GULLS_DEG = (-35.0, 0.0, 20.0, 45.0)
LOAD_FACTOR_TURN = 1.5
RUDDERVON_SWEEP_DEG = (-25.0, -12.5, 0.0, 12.5, 25.0)
DEFAULT_RATES_DEG_S = (40.0, 70.0)  # (gull, ruddervon): the recommendation
FOLD_DEG = 30.0  # the paper's antisymmetric fold
OUT = Path(__file__).resolve().parents[1] / "docs" / "data" / "actuator_sizing.json"

# Datasheet figures (28 V unless noted): rated torque at the rated speed, peak torque, no-load
# speed, largest travel, mass; the manufacturers' PDFs (docs/actuators.md gives the sections
# and where the text was read).
LBF_IN = 0.112984829  # N m
OZ = 0.028349523  # kg
_VOLZ = "https://www.volz-servos.com/downloads/datasheets/"
_UST = "https://www.unmannedsystemstechnology.com/wp-content/uploads/2016/01/"
SERVOS = {
    "Volz DA 26": dict(
        rated_Nm=2.7, rated_deg_s=200.0, peak_Nm=5.0, no_load_deg_s=290.0, travel_deg=170.0,
        mass_kg=0.27, source="Volz DA 26 Technical Specification Rev B (DA 26-30-5024), "
        "sections 2 and 6", url=_UST + "DA-26-Datasheet.pdf"),
    "Volz DA 30": dict(
        rated_Nm=8.0, rated_deg_s=150.0, peak_Nm=16.0, no_load_deg_s=230.0, travel_deg=170.0,
        mass_kg=0.64, source="Volz DA 30 Technical Specification Rev B (DA 30-30-5224), "
        "sections 2 and 6", url=_UST + "DA-30-Datasheet.pdf"),
    "Volz DA 30-HT-D": dict(
        rated_Nm=36.0, rated_deg_s=115.0, peak_Nm=64.0, no_load_deg_s=165.0, travel_deg=340.0,
        mass_kg=1.85, source="Volz DA 30-HT-D Technical Specification Rev G, sections 2 and 7 "
        "(mass with D-Sub connectors)", url=_VOLZ + "DA-30-HT-D_Datasheet_Rev_G.pdf"),
    "Volz DA 58-D": dict(
        rated_Nm=80.0, rated_deg_s=80.0, peak_Nm=200.0, no_load_deg_s=100.0, travel_deg=320.0,
        mass_kg=5.6, source="Volz DA 58-Duplex Technical Specification Rev C "
        "(DA 58-D-30-8848), sections 2 and 7", url=_VOLZ + "DA-58-Duplex_Datasheet_Rev_C.pdf"),
    # Moog gives a 24 V "power point" instead of a rated point and an electronically
    # limited stall torque; its travel is +-45 deg electrical
    "Moog Model 220 (-01)": dict(
        rated_Nm=25 * LBF_IN, rated_deg_s=250.0, peak_Nm=50 * LBF_IN, no_load_deg_s=350.0,
        travel_deg=90.0, mass_kg=9 * OZ, source="Moog Model 220 Rotary Servo Actuator data "
        "sheet, Performance Data Specifications (power point 250 deg/s at 25 lb-in, 24 V; "
        "stall 50 lb-in; no load 350 deg/s at 28 V; 9 oz)",
        url="https://www.moog.com/content/dam/moog/literature/products/actuation/"
        "220_Actuator_DtS.pdf"),
}  # fmt: skip


# ----------------------------------------------------------------------- geometry
@dataclass
class Hinge:
    """One joint of the tree, posed: its line (point, unit axis), the bodies it carries
    and the morph variable that drives it with its gain (hinge angle = gain * q_v)."""

    name: str
    index: int  # joint index in the aircraft's (parent-first) order
    point: np.ndarray
    axis: np.ndarray
    bodies: frozenset
    variable: str
    gain: float


def posed_hinges(ac, q) -> tuple[dict, object]:
    """{joint name: Hinge} at morph vector q, and the posed joint tree."""
    tree = ac.joint_tree()
    tree.pose(np.asarray(q, dtype=float))
    out = {}
    for j, jt in enumerate(ac.joints):
        pb = int(tree.parent[j])
        point = tree.R[pb] @ tree.hinge[j] + tree.t[pb]
        axis = tree.R[pb] @ tree.axis[j]
        carried = set()
        for b in range(1, tree.n_bodies):  # body b hangs on joint b - 1
            k = b
            while k != 0:
                if k == j + 1:
                    carried.add(b)
                    break
                k = int(tree.parent[k - 1])
        (var, gain), *rest = jt.drive.items()
        if rest:
            raise ValueError(f"joint {jt.name!r} is driven by more than one morph variable")
        out[jt.name] = Hinge(jt.name, j, point, axis, frozenset(carried), var, float(gain))
    return out, tree


def hinge_moment(hinge: Hinge, planform_loads: dict, body_of: dict) -> float:
    """Moment (N m) about the hinge line, positive in the joint's own rotation sense, of the
    loads on the planforms the hinge carries. planform_loads: {name: {"F_b", "M_b"}} with
    M_b about the body origin O (as :class:`~morphgym.aero.tunnel.WindTunnelResult`)."""
    m = np.zeros(3)
    for name, ld in planform_loads.items():
        if body_of[name] in hinge.bodies:
            m += np.asarray(ld["M_b"]) - np.cross(hinge.point, np.asarray(ld["F_b"]))
    return float(hinge.axis @ m)


def posed_parts(ac, tree) -> list[dict]:
    """Mass parts at the tree's pose: body index, mass, CM and inertia about the CM."""
    out = []
    for mp in ac.masses:
        b = ac.body_index(mp.joint)
        R = tree.R[b]
        out.append(
            {
                "body": b,
                "m": mp.mass,
                "c": R @ np.asarray(mp.cm_b) + tree.t[b],
                "J": R @ np.asarray(mp.inertia_b) @ R.T,
            }
        )
    return out


def weight_moment(hinge: Hinge, parts: list[dict], specific_force_b) -> float:
    """Moment about the hinge line of the carried parts' weight at the flight load factor:
    each part is loaded by -m f, f = (aerodynamic + thrust force) / total mass."""
    f = np.asarray(specific_force_b, dtype=float)
    m = np.zeros(3)
    for p in parts:
        if p["body"] in hinge.bodies:
            m += np.cross(p["c"] - hinge.point, -p["m"] * f)
    return float(hinge.axis @ m)


def inertia_about_hinge(hinge: Hinge, parts: list[dict], tree, v: int) -> float:
    """Torque about the hinge line per unit acceleration of morph variable v (kg m^2, the
    hinge's effective inertia for that variable): the carried parts accelerated by the
    joint tree's twist of v, airframe held, rates zero."""
    tau = np.zeros(3)
    for p in parts:
        b = p["body"]
        if b not in hinge.bodies:
            continue
        om = tree.Om[b, v]
        acc = np.cross(om, p["c"]) + tree.c[b, v]
        tau += p["J"] @ om + p["m"] * np.cross(p["c"] - hinge.point, acc)
    return float(hinge.axis @ tau)


def generalized_inertia(parts: list[dict], tree, v: int) -> float:
    """Kinetic-energy inertia of morph variable v, kg m^2: sum of m |v_cm|^2 + w.J.w per
    unit rate (equals the sum over its hinges of gain * inertia_about_hinge)."""
    s = 0.0
    for p in parts:
        om = tree.Om[p["body"], v]
        vc = np.cross(om, p["c"]) + tree.c[p["body"], v]
        s += p["m"] * float(vc @ vc) + float(om @ p["J"] @ om)
    return s


# ----------------------------------------------------------------------- actuator model
def actuator_response(
    ac,
    name: str,
    q0: float,
    q1: float,
    rate_limit: float,
    ramp_s: float = 0.0,
    t_end: float = 3.0,
    dt: float = 2e-4,
) -> dict:
    """The aircraft's second-order actuator (morphgym.dynamics.actuators.pdot_into, with
    its omega, zeta and limits) from rest at q0 commanded to q1 (a step, or a linear ramp
    over ramp_s), rad; RK4. Returns t, q, p, pdot arrays and the time to settle within
    0.5 deg of q1 (s)."""  # fmt: skip
    from morphgym.dynamics.actuators import pdot_into

    i = ac.morph_names.index(name)
    mv = ac.morph_vars[i]
    om = np.array([mv.omega])
    ze = np.array([mv.zeta])
    lo = np.array([mv.lower])
    hi = np.array([mv.upper])
    rl = np.array([rate_limit])
    out = np.empty(1)

    def acc(t, q, p):
        c = q1 if ramp_s <= 0.0 else q0 + (q1 - q0) * min(1.0, t / ramp_s)
        pdot_into(np.array([q]), np.array([p]), np.array([c]), om, ze, lo, hi, rl, out)
        return float(out[0])

    n = int(round(t_end / dt))
    T = np.arange(n + 1) * dt
    Q = np.empty(n + 1)
    P = np.empty(n + 1)
    A = np.empty(n + 1)
    q, p = q0, 0.0
    for k in range(n + 1):
        t = T[k]
        Q[k], P[k] = q, p
        A[k] = acc(t, q, p)
        if k == n:
            break
        k1q, k1p = p, A[k]
        k2q, k2p = p + 0.5 * dt * k1p, acc(t + 0.5 * dt, q + 0.5 * dt * k1q, p + 0.5 * dt * k1p)
        k3q, k3p = p + 0.5 * dt * k2p, acc(t + 0.5 * dt, q + 0.5 * dt * k2q, p + 0.5 * dt * k2p)
        k4q, k4p = p + dt * k3p, acc(t + dt, q + dt * k3q, p + dt * k3p)
        q += dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        p += dt / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
    off = np.abs(Q - q1) > math.radians(0.5)
    settle = float(T[np.flatnonzero(off)[-1] + 1]) if off.any() else 0.0
    return {"t": T, "q": Q, "p": P, "pdot": A, "settle_s": settle}


# ----------------------------------------------------------------------- flight conditions
def flight_conditions(ac, sim) -> list[dict]:
    """The trimmed (and two untrimmed) states the moments are computed at."""
    from morphgym.analysis.trim import trim

    conds = []

    def add(label, kind, tr):
        st = tr.state
        conds.append(
            {
                "label": label,
                "kind": kind,
                "alpha_deg": float(tr.alpha_deg),
                "omega_b": st.omega_b.tolist(),
                "q": st.q.copy(),
                "thrust": float(st.thrust),
                "unknowns": {k: float(v) for k, v in tr.unknowns.items()},
            }
        )

    add("paper trim", "level", trim(ac, V, sim=sim))
    turn_rate = math.degrees(G0 * math.sqrt(LOAD_FACTOR_TURN**2 - 1.0) / V)
    for g in GULLS_DEG:
        add(f"level, gull {g:+.0f}", "level", trim(ac, V, free="alpha", gull_deg=g, sim=sim))
        # a turn adds an antisymmetric gull: at the limits the symmetric part moves inward
        # until both wings fit (the table reports the angles flown)
        for k in range(40):
            gg = g - math.copysign(0.25 * k, g) if g else g
            try:
                tr = trim(ac, V, free="alpha", gull_deg=gg, turn_rate_deg_s=turn_rate, sim=sim)
            except ValueError:
                continue
            add(f"1.5 g turn, gull {g:+.0f}", "turn", tr)
            break
        else:
            raise RuntimeError(f"no 1.5 g turn trim near gull {g} deg")
    flat = trim(ac, V, free="alpha", gull_deg=0.0, sim=sim)
    q = flat.state.q.copy()
    iL, iR = ac.morph_names.index("gull_left"), ac.morph_names.index("gull_right")
    q[iL], q[iR] = math.radians(FOLD_DEG), -math.radians(FOLD_DEG)
    conds.append(
        {
            "label": f"antisymmetric +-{FOLD_DEG:.0f} (flat-wing trim alpha)",
            "kind": "untrimmed",
            "alpha_deg": float(flat.alpha_deg),
            "omega_b": [0.0, 0.0, 0.0],
            "q": q,
            "thrust": float(flat.state.thrust),
            "unknowns": {},
        }
    )
    base = conds[0]
    jL = ac.morph_names.index("ruddervon_left")
    jR = ac.morph_names.index("ruddervon_right")
    for d in RUDDERVON_SWEEP_DEG:
        q = base["q"].copy()
        q[jL] = q[jR] = math.radians(d)
        conds.append(
            {
                "label": f"ruddervons {d:+.1f} (paper trim alpha)",
                "kind": "ruddervon sweep",
                "alpha_deg": base["alpha_deg"],
                "omega_b": base["omega_b"],
                "q": q,
                "thrust": base["thrust"],
                "unknowns": {},
                # untrimmed: the parts keep the trim's 1 g loading
                "specific_force_from": "paper trim",
            }
        )
    return conds


# ----------------------------------------------------------------------- the sizing
def loads_at(ac, cond: dict, morph_rates=None, mesh=MESH) -> tuple[dict, object]:
    from morphgym import FlowCondition, wind_tunnel

    flow = FlowCondition(
        airspeed=V,
        alpha_deg=cond["alpha_deg"],
        beta_deg=0.0,
        rates_b=tuple(cond["omega_b"]),
        rho=RHO,
    )
    res = wind_tunnel(ac, flow, morph=cond["q"], morph_rates=morph_rates, wake=WAKE, mesh=mesh)
    return res.planforms, res


def hinge_table(ac, cond: dict, rates: dict, mesh=MESH, specific_force_b=None) -> dict:
    """Every hinge's moments at one condition: aerodynamic (at rest and slewing at +-rate
    of its variable), weight at the load factor (specific_force_b, m/s^2; default the
    condition's own aerodynamic and thrust force over the mass), effective inertia."""
    hinges, tree = posed_hinges(ac, cond["q"])
    body_of = {pf.name: ac.body_index(pf.joint) for pf in ac.planforms}
    parts = posed_parts(ac, tree)
    loads, res = loads_at(ac, cond, mesh=mesh)
    m_tot = sum(p["m"] for p in parts)
    if specific_force_b is None:
        f_b = (res.F_b + cond["thrust"] * np.asarray(ac.propulsion.direction_b)) / m_tot
    else:
        f_b = np.asarray(specific_force_b, dtype=float)
    moving = {}
    for var, r in rates.items():
        for s in (1.0, -1.0):
            moving[(var, s)] = loads_at(ac, cond, morph_rates={var: s * r}, mesh=mesh)[0]
    out = {}
    for name, h in hinges.items():
        v = ac.morph_names.index(h.variable)
        row = {
            "variable": h.variable,
            "gain": h.gain,
            "aero_Nm": hinge_moment(h, loads, body_of),
            "weight_Nm": weight_moment(h, parts, f_b),
            "aero_slewing_up_Nm": hinge_moment(h, moving[(h.variable, 1.0)], body_of),
            "aero_slewing_down_Nm": hinge_moment(h, moving[(h.variable, -1.0)], body_of),
            "inertia_kgm2": inertia_about_hinge(h, parts, tree, v),
        }
        out[name] = row
    return {
        "hinges": out,
        "CL": float(res.CL),
        "load_factor": float(-f_b[2] / G0),
        "specific_force_b": f_b.tolist(),
    }


def generalized(ac, table: dict, var: str) -> dict:
    """The morph variable's generalized force: sum over its hinges of gain * moment (the
    moment one actuator driving all of the variable's hinges through a linkage sees)."""
    rows = [r for r in table["hinges"].values() if r["variable"] == var]
    return {
        k: sum(r["gain"] * r[k] for r in rows)
        for k in ("aero_Nm", "weight_Nm", "aero_slewing_up_Nm", "aero_slewing_down_Nm")
    }


def run(rates_deg_s=DEFAULT_RATES_DEG_S, mesh=MESH) -> dict:
    import morphgym
    from morphgym.sim import Simulator

    ac = morphgym.load_aircraft("gull_wing")
    sim = Simulator(ac, mesh=mesh, wake=WAKE, rho=RHO)
    r_g, r_r = (math.radians(x) for x in rates_deg_s)
    rates = {"gull_left": r_g, "gull_right": r_g, "ruddervon_left": r_r, "ruddervon_right": r_r}
    conds = flight_conditions(ac, sim)
    results = []
    f_of = {}
    for c in conds:
        tab = hinge_table(ac, c, rates, mesh=mesh,
                          specific_force_b=f_of.get(c.get("specific_force_from")))  # fmt: skip
        f_of[c["label"]] = tab["specific_force_b"]
        tab["generalized"] = {v: generalized(ac, tab, v) for v in ac.morph_names}
        results.append(
            {
                "label": c["label"],
                "kind": c["kind"],
                "alpha_deg": c["alpha_deg"],
                "omega_b": c["omega_b"],
                "morph_deg": dict(zip(ac.morph_names, np.degrees(c["q"]).tolist(), strict=True)),
                "unknowns": c["unknowns"],
                **tab,
            }
        )
    fold = fold_path(ac, conds, rates, mesh)
    alt = ruddervon_quarter_chord(ac, conds, mesh)
    fine = hinge_table(ac, conds[0], rates, mesh="fine")
    mesh_check = {
        j: {"paper": results[0]["hinges"][j]["aero_Nm"], "fine": fine["hinges"][j]["aero_Nm"]}
        for j in results[0]["hinges"]
    }
    mesh_check["generalized gull_left"] = {
        "paper": results[0]["generalized"]["gull_left"]["aero_Nm"],
        "fine": generalized(ac, fine, "gull_left")["aero_Nm"],
    }
    # inertia of each variable over the range (the effective inertia changes with the pose)
    inertia = {}
    for g in GULLS_DEG:
        q = ac.q_reference.copy()
        q[ac.morph_names.index("gull_left")] = math.radians(g)
        q[ac.morph_names.index("gull_right")] = math.radians(g)
        hinges, tree = posed_hinges(ac, q)
        parts = posed_parts(ac, tree)
        inertia[f"{g:+.0f}"] = {
            "hinges": {
                n: inertia_about_hinge(h, parts, tree, ac.morph_names.index(h.variable))
                for n, h in hinges.items()
            },
            "generalized": {
                v: generalized_inertia(parts, tree, i) for i, v in enumerate(ac.morph_names)
            },
        }
    # the actuator model's motion at the proposed limits
    motions = {}
    spans = {
        "gull_left": [("fold 30 deg, 0.1 s ramp (paper)", 0.0, FOLD_DEG, 0.1),
                      ("fold 30 deg, step", 0.0, FOLD_DEG, 0.0),
                      ("full range step -35 to +45", -35.0, 45.0, 0.0)],
        "ruddervon_left": [("step 0 to 25 deg", 0.0, 25.0, 0.0),
                           ("full range step -25 to +25", -25.0, 25.0, 0.0)],
    }  # fmt: skip
    for var, cases in spans.items():
        for label, a, b, ramp in cases:
            runs = [("limited", rates[var], 2e-4), ("unlimited", math.inf, 2e-4)]
            if label.startswith("full range"):
                # the environment's fixed 5 ms RK4 step (the same stage structure)
                runs.append(("limited, 5 ms RK4 steps", rates[var], 5e-3))
            for lim_label, lim, dt in runs:
                rr = actuator_response(ac, var, math.radians(a), math.radians(b), lim, ramp, dt=dt)
                motions[f"{var}: {label}: {lim_label}"] = {
                    "peak_rate_deg_s": float(np.degrees(np.abs(rr["p"]).max())),
                    "peak_accel_rad_s2": float(np.abs(rr["pdot"]).max()),
                    "peak_accel_x_rate_rad2_s3": float(np.abs(rr["pdot"] * rr["p"]).max()),
                    "settle_0p5deg_s": rr["settle_s"],
                    "move_deg": b - a,
                }
    return {
        "airspeed_m_s": V,
        "rho_kg_m3": RHO,
        "mesh": mesh,
        "wake": WAKE,
        "rate_limits_deg_s": {"gull": rates_deg_s[0], "ruddervon": rates_deg_s[1]},
        "sign_convention": (
            "moments about each joint's own axis (the aircraft file's hinge axis, posed), "
            "positive in the joint's positive rotation sense; the joint angle is gain * "
            "morph variable (root hinges gain 1, mid hinges gain -2, ruddervons 1); "
            "'generalized' = sum over a variable's hinges of gain * moment"
        ),
        "conditions": results,
        "inertia_vs_gull": inertia,
        "actuator_motion": motions,
        "fold_path": fold,
        "ruddervon_quarter_chord_hinge": alt,
        "mesh_check_paper_trim": mesh_check,
        "servos": SERVOS,
    }


def fold_path(ac, conds, rates, mesh=MESH, n=7) -> dict:
    """The paper's antisymmetric fold (flat wing to left +30 / right -30 deg at the
    flat-wing trim alpha): each wing's generalized moment (aero, weight, damping per rad/s)
    and inertia along the path, and the actuator torque and power of the model's motion
    (a 0.1 s ramp, the paper's command) without and with the proposed gull rate limit."""
    flat = next(c for c in conds if c["label"] == "level, gull +0")
    iL, iR = ac.morph_names.index("gull_left"), ac.morph_names.index("gull_right")
    thetas = np.linspace(0.0, FOLD_DEG, n)
    path = {"theta_deg": thetas.tolist(), "left": {}, "right": {}}
    for side in ("left", "right"):
        path[side] = {"aero_Nm": [], "weight_Nm": [], "damping_Nm_per_rad_s": [], "inertia": []}
    for th in thetas:
        c = dict(flat)
        q = flat["q"].copy()
        q[iL], q[iR] = math.radians(th), -math.radians(th)
        c["q"] = q
        tab = hinge_table(ac, c, rates, mesh=mesh)
        _, tree = posed_hinges(ac, q)
        parts = posed_parts(ac, tree)
        for side, var, i in (("left", "gull_left", iL), ("right", "gull_right", iR)):
            g = generalized(ac, tab, var)
            path[side]["aero_Nm"].append(g["aero_Nm"])
            path[side]["weight_Nm"].append(g["weight_Nm"])
            r = rates[var]
            path[side]["damping_Nm_per_rad_s"].append(
                (g["aero_slewing_up_Nm"] - g["aero_slewing_down_Nm"]) / (2.0 * r)
            )
            path[side]["inertia"].append(generalized_inertia(parts, tree, i))
    out = {"path": path}
    for label, lim in (("unlimited (omega 20 rad/s)", math.inf),
                       ("rate-limited", rates["gull_left"])):  # fmt: skip
        row = {}
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            resp = actuator_response(ac, f"gull_{side}", 0.0, sgn * math.radians(FOLD_DEG),
                                     lim, ramp_s=0.1)  # fmt: skip
            th = np.degrees(np.abs(resp["q"]))
            P = path[side]

            def at(key, th=th, P=P):
                return np.interp(th, thetas, P[key])

            # actuator torque on the variable: balances aero, weight and damping, and
            # accelerates the wing (airframe held)
            tq = -(at("aero_Nm") + at("weight_Nm") + at("damping_Nm_per_rad_s") * resp["p"])
            tq = tq + at("inertia") * resp["pdot"]
            pw = tq * resp["p"]
            row[side] = {
                "peak_torque_Nm": float(np.abs(tq).max()),
                "peak_power_W": float(pw.max()),
                "peak_absorbed_W": float(-pw.min()),
                "peak_rate_deg_s": float(np.degrees(np.abs(resp["p"]).max())),
                "time_to_0p5deg_s": resp["settle_s"],
            }
        out[label] = row
    return out


def ruddervon_quarter_chord(ac, conds, mesh=MESH) -> dict:
    """Hinge moment of each ruddervon about its own quarter-chord line (root c/4 to tip
    c/4, posed), for comparison with the aircraft file's hinge line (through the root
    quarter chord, normal to x_b), at the ruddervon sweep conditions."""
    out = {}
    body_of = {pf.name: ac.body_index(pf.joint) for pf in ac.planforms}
    for c in conds:
        if c["kind"] != "ruddervon sweep":
            continue
        hinges, tree = posed_hinges(ac, c["q"])
        loads, _ = loads_at(ac, c, mesh=mesh)
        row = {}
        for side in ("left", "right"):
            pf = next(p for p in ac.planforms if p.name == f"ruddervon_{side}")
            b = body_of[pf.name]
            pts = []
            for sec in (pf.sections[0], pf.sections[-1]):
                x0 = np.asarray(sec.le_b) + np.array([-0.25 * sec.chord, 0.0, 0.0])
                pts.append(tree.R[b] @ x0 + tree.t[b])
            axis = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
            h0 = hinges[f"ruddervon_{side}"]
            axis = axis if axis @ h0.axis > 0 else -axis  # same sense as the joint
            h = Hinge("c/4", -1, pts[0], axis, frozenset({b}), h0.variable, 1.0)
            row[side] = {
                "file_hinge_Nm": hinge_moment(h0, loads, body_of),
                "quarter_chord_line_Nm": hinge_moment(h, loads, body_of),
            }
        out[c["label"]] = row
    return out


def servo_options(data: dict) -> dict:
    """Per function (gull variable through its linkage, root or mid hinge alone, ruddervon)
    and servo: the ideal (lossless) reduction that puts the worst torque at or below the
    geared rated torque, and the rate the servo then reaches at that torque on the straight
    line through its no-load and rated points (only those two points are published; the
    line between them is an interpolation)."""
    s = data["summary"]
    need = {  # worst torque, hinge turn per unit of the variable, the variable's range (deg)
        "gull (linked, per wing)": (s["gull variable (linked)"]["slew_Nm"], 1.0, 80.0),
        "root hinge alone": (s["root hinge"]["slew_Nm"], 1.0, 80.0),
        "mid hinge alone": (s["mid hinge"]["slew_Nm"], 2.0, 80.0),
        "ruddervon": (s["ruddervon hinge"]["slew_Nm"], 1.0, 50.0),
    }
    out = {}
    for fn, (T, hinge_per_var, span) in need.items():
        rows = {}
        for name, sv in SERVOS.items():
            N = max(1.0, math.ceil(10.0 * T / sv["rated_Nm"]) / 10.0)
            w0, wr, Tr = sv["no_load_deg_s"] / N, sv["rated_deg_s"] / N, sv["rated_Nm"] * N
            w = w0 - (w0 - wr) * T / Tr
            rows[name] = {
                "reduction": N,
                "rated_out_Nm": Tr,
                "peak_out_Nm": sv["peak_Nm"] * N,
                "hinge_rate_at_worst_torque_deg_s": w,
                "variable_rate_deg_s": w / hinge_per_var,
                "rated_mech_power_W": sv["rated_Nm"] * math.radians(sv["rated_deg_s"]),
                "servo_travel_needed_deg": N * hinge_per_var * span,
                "travel_ok": N * hinge_per_var * span <= sv["travel_deg"],
                "mass_kg": sv["mass_kg"],
            }
        out[fn] = {"worst_torque_Nm": T, "options": rows}
    return out


# ----------------------------------------------------------------------- report
def summary(data: dict) -> dict:
    """Worst cases over the conditions, per hinge class and for the gull variable driven
    through its linkage: holding torque (aero + weight, at rest), slewing torque and power
    at the rate limit (aero with the moving hinge's damping, plus weight), the effective
    inertia, and the inertial torque and its power at the actuator model's peak
    acceleration. Gull classes skip the ruddervon sweeps (untrimmed, 1 g loading)."""
    r_deg = data["rate_limits_deg_s"]
    rate = {"gull": math.radians(r_deg["gull"]), "ruddervon": math.radians(r_deg["ruddervon"])}
    classes = {
        "gull variable (linked)": ("gull_left", "gull_right"),
        "root hinge": ("inner_left", "inner_right"),
        "mid hinge": ("outer_left", "outer_right"),
        "ruddervon hinge": ("ruddervon_left", "ruddervon_right"),
    }
    motion = data["actuator_motion"]
    out = {}
    for cls, keys in classes.items():
        kind = "ruddervon" if cls.startswith("rudder") else "gull"
        linked = cls.endswith("(linked)")
        w = {"hold_Nm": 0.0, "hold_at": "", "slew_Nm": 0.0, "slew_at": "", "slew_W": 0.0}
        for c in data["conditions"]:
            if kind == "gull" and c["kind"] == "ruddervon sweep":
                continue
            for k in keys:
                h = c["generalized"][k] if linked else c["hinges"][k]
                gain = 1.0 if linked else h["gain"]
                hold = abs(h["aero_Nm"] + h["weight_Nm"])
                if hold > w["hold_Nm"]:
                    w["hold_Nm"], w["hold_at"] = hold, f"{c['label']} ({k})"
                for key, s in (("aero_slewing_up_Nm", 1.0), ("aero_slewing_down_Nm", -1.0)):
                    # actuator torque = -(aero + weight); power = torque x hinge rate
                    tq = -(h[key] + h["weight_Nm"])
                    pw = tq * s * gain * rate[kind]
                    if abs(tq) > w["slew_Nm"]:
                        w["slew_Nm"], w["slew_at"] = abs(tq), f"{c['label']} ({k})"
                    w["slew_W"] = max(w["slew_W"], pw)
        if linked:
            inert = max(v["generalized"][k] for v in data["inertia_vs_gull"].values()
                        for k in keys)  # fmt: skip
            gain = 1.0
        else:
            inert = max(abs(v["hinges"][k]) for v in data["inertia_vs_gull"].values()
                        for k in keys)  # fmt: skip
            gain = 2.0 if cls == "mid hinge" else 1.0
        w["inertia_kgm2"] = inert
        w["hinge_rate_deg_s"] = gain * r_deg[kind]
        mkey = "ruddervon_left" if kind == "ruddervon" else "gull_left"
        for key, m in motion.items():
            if key.startswith(mkey) and key.endswith(": limited"):
                label = key.split(": ")[1]
                w[f"inertial_Nm [{label}]"] = inert * m["peak_accel_rad_s2"]
                w[f"inertial_W [{label}]"] = inert * gain * m["peak_accel_x_rate_rad2_s3"]
        out[cls] = w
    return out


def print_report(data: dict) -> None:
    rl = data["rate_limits_deg_s"]
    print(f"Rate limits: gull {rl['gull']:.0f} deg/s, ruddervon {rl['ruddervon']:.0f} deg/s;"
          f" {data['airspeed_m_s']:.0f} m/s, mesh {data['mesh']!r}")  # fmt: skip
    print("Moments about each joint's axis (N m), positive in the joint's sense; aero at rest.")
    hdr = f"{'condition':44s} {'alpha':>6s} {'n':>5s}"
    cols = ("inner_left", "inner_right", "outer_left", "outer_right",
            "ruddervon_left", "ruddervon_right")  # fmt: skip
    short = ("rootL", "rootR", "midL", "midR", "rvL", "rvR")
    print(hdr + "".join(f"{s:>9s}" for s in short) + f"{'QgL':>9s}{'QgR':>9s}")
    for c in data["conditions"]:
        line = f"{c['label']:44s} {c['alpha_deg']:6.2f} {c['load_factor']:5.2f}"
        line += "".join(f"{c['hinges'][j]['aero_Nm']:9.1f}" for j in cols)
        line += "".join(f"{c['generalized'][v]['aero_Nm']:9.1f}"
                        for v in ("gull_left", "gull_right"))  # fmt: skip
        print(line)
    print("\nWeight at the load factor (N m):")
    for c in data["conditions"]:
        if c["kind"] == "ruddervon sweep":
            continue
        print(f"{c['label']:44s}"
              + "".join(f"{c['hinges'][j]['weight_Nm']:9.1f}" for j in cols))  # fmt: skip
    print("\nEffective inertia about the hinge per unit acceleration of its variable (kg m^2):")
    for g, v in data["inertia_vs_gull"].items():
        print(f"gull {g:>4s}: " + "  ".join(f"{j} {v['hinges'][j]:.4f}" for j in cols[::2])
              + f"  generalized gull {v['generalized']['gull_left']:.4f}")  # fmt: skip
    print("\nActuator model motion at the limits:")
    for k, m in data["actuator_motion"].items():
        print(
            f"  {k:60s} peak rate {m['peak_rate_deg_s']:7.1f} deg/s, peak accel "
            f"{m['peak_accel_rad_s2']:7.1f} rad/s^2, settle {m['settle_0p5deg_s']:.3f} s"
        )
    print("\nThe paper's antisymmetric fold (0.1 s ramp to +-30 deg), per wing:")
    for label in ("unlimited (omega 20 rad/s)", "rate-limited"):
        for side, r in data["fold_path"][label].items():
            print(
                f"  {label:28s} {side:5s} peak torque {r['peak_torque_Nm']:6.1f} N m, "
                f"power {r['peak_power_W']:6.1f} W (absorbed {r['peak_absorbed_W']:5.1f}), "
                f"peak rate {r['peak_rate_deg_s']:6.1f} deg/s, "
                f"within 0.5 deg after {r['time_to_0p5deg_s']:.3f} s"
            )
    print("\nRuddervon moment about the file's hinge line and about the quarter-chord line:")
    for label, r in data["ruddervon_quarter_chord_hinge"].items():
        print(f"  {label:40s} " + "  ".join(
            f"{s}: {v['file_hinge_Nm']:6.1f} / {v['quarter_chord_line_Nm']:6.1f}"
            for s, v in r.items()))  # fmt: skip
    print("\nMesh check, paper trim (paper / fine, N m):")
    for j, v in data["mesh_check_paper_trim"].items():
        print(f"  {j:24s} {v['paper']:8.2f} {v['fine']:8.2f}")
    print("\nWorst cases:")
    for cls, w in data["summary"].items():
        print(f"  {cls}:")
        for k, v in w.items():
            print(f"    {k:50s} {v:.3f}" if isinstance(v, float) else f"    {k:50s} {v}")
    print("\nServo options (ideal reduction to carry the worst slewing torque at rated):")
    for fn, d in data["servo_options"].items():
        print(f"  {fn}: worst {d['worst_torque_Nm']:.1f} N m")
        for name, o in d["options"].items():
            print(
                f"    {name:22s} reduction {o['reduction']:5.1f}: rated {o['rated_out_Nm']:6.1f}"
                f" / peak {o['peak_out_Nm']:6.1f} N m, variable rate "
                f"{o['variable_rate_deg_s']:6.1f} deg/s, {o['mass_kg']:.2f} kg, servo travel "
                f"{o['servo_travel_needed_deg']:.0f} deg"
                + ("" if o["travel_ok"] else " (beyond its travel)")
            )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default=",".join(f"{x:g}" for x in DEFAULT_RATES_DEG_S),
                    help="gull,ruddervon rate limits, deg/s")  # fmt: skip
    ap.add_argument("--mesh", default=MESH)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    rates = tuple(float(x) for x in a.rates.split(","))
    if len(rates) != 2 or not all(r > 0 for r in rates):
        ap.error("--rates: two positive numbers, gull,ruddervon (deg/s)")
    data = run(rates, mesh=a.mesh)
    data["summary"] = summary(data)
    data["servo_options"] = servo_options(data)
    print_report(data)
    a.out.parent.mkdir(parents=True, exist_ok=True)

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.ndarray):
            return clean(x.tolist())
        if isinstance(x, float):
            return round(x, 6)
        return x

    a.out.write_text(json.dumps(clean(data), indent=1) + "\n", encoding="utf-8")
    print(f"\nwrote {a.out}")


if __name__ == "__main__":
    main()
