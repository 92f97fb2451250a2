"""Writes morphgym/aircraft/data/gull_wing.toml: the paper's Table 1 vehicle.

The fixed airframe's inertia is solved for so that the whole aircraft has the
Table 1 inertia (Ixx 10, Iyy 17, Izz 11, Ixz -1.8 kg m^2) about its CM in the
reference configuration (symmetric gull 30 deg). Everything the paper leaves
open is a field of :class:`Design` (wing position, sweep, camber, incidence,
tail and fin, moving masses, airframe CM); ``ADOPTED`` is the design written.
An incidence given as None is solved for (the ruddervons' for Cm = 0 at the
reference shape, alpha 0, 90 m/s; the wing's for the weight's CL there).

Run from the repository root:

- ``python scripts/design_gull_wing.py``: write the TOML (``--report``: print
  stability checks);
- ``--evaluate``: the issue's figures of merit and targets for ``ADOPTED``
  (static derivatives, the paper's asymmetric and antisymmetric manoeuvres on
  the compiled RK4 path);
- ``--sensitivity out.json``: the same for one change at a time
  (``SENSITIVITY``, the README's table), on temporary files.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "morphgym" / "aircraft" / "data" / "gull_wing.toml"

# ---- design parameters (design pose = flat wing; body axes x fwd, y right, z down) ----
# Fixed by the paper's Table 1 or by the lattice (see the README): span, area, chords,
# the fuselage (length 2 m), the inverted-V ruddervon layout, the untwisted wing.
Y_ROOT = 0.06  # wing root / fuselage half-width, m
SEMISPAN = 1.0  # flat semispan, m (span 2 m)
C_ROOT = 0.578  # m
C_TIP = 0.3475  # m; wing area 2 * 0.94 * (0.578 + 0.3475) / 2 = 0.870 m^2
TAIL_ROOT, TAIL_TIP = 0.26, 0.18
MASS_TOTAL = 50.0
# Table 1 as tensor entries: J[0, 2] = J[2, 0] = Ixz = -1.8 kg m^2 (i.e. the integral of
# x z dm is +1.8); the table does not say which convention it uses
INERTIA_TARGET = np.array([[10.0, 0.0, -1.8], [0.0, 17.0, 0.0], [-1.8, 0.0, 11.0]])


@dataclass(frozen=True)
class Design:
    """The free design parameters (the paper gives none of them beyond Table 1).

    x_le_root: root leading-edge x (the wing's position against the airframe CM), m.
    wing_incidence_deg: the whole wing's incidence (untwisted; the gull hinges run along
    the chord so the fold opens no gap); solved with the tail incidence for trim at the
    reference shape when None. wing_camber, wing_camber_outer: NACA 4-digit camber lines.
    sweep_le_deg: leading-edge sweep. x_tail_le: ruddervon root leading edge x, m.
    tail_dihedral_deg: ruddervon dihedral (negative = inverted V below the fuselage).
    tail_span: ruddervon span, m (sets the tail volume). tail_incidence_deg: solved
    for Cm = 0 at the reference trim when None. fin_height: fin above the fuselage, m.
    m_inner, m_outer, m_ruddervon: moving masses, kg each. x_cm_airframe,
    z_cm_airframe: design-pose position of the fixed airframe's CM, m.
    """

    x_le_root: float = 0.30
    wing_incidence_deg: float | None = 0.0
    wing_camber: str = "2612"
    wing_camber_outer: str = "2712"
    sweep_le_deg: float = 20.0
    x_tail_le: float = -0.68
    tail_dihedral_deg: float = -35.0
    tail_span: float = 0.42
    tail_incidence_deg: float | None = -1.868
    fin_height: float = 0.45
    m_inner: float = 1.8
    m_outer: float = 1.2
    m_ruddervon: float = 0.4
    x_cm_airframe: float = 0.04
    z_cm_airframe: float = 0.25
    hinges_along_chord: bool = True


# The design adopted (README, "The aircraft": the sensitivity table and what it meets);
# ``Design()`` is the previous vehicle, the starting point of the search.
ADOPTED = Design(tail_incidence_deg=-1.1143, tail_span=0.48, z_cm_airframe=0.35)
# The inverted-gull end stops at -35 deg: beyond about -42 deg the inner segment's
# trailing legs sweep through the ruddervons' control points, and from -39 deg they pass
# close enough for a mesh-dependent kink in Cm (scripts/scan_morph_box.py).
GULL_LOWER_DEG = -35.0
GULL_UPPER_DEG = 45.0
GULL_REF_DEG = 30.0


def v(*x):
    # 12 decimals: the folds stay mirror-exact (CM fixed to 1e-12 m in the antisymmetric fold)
    return "[" + ", ".join(f"{float(a):.12f}" for a in x) + "]"


def wing_sections(d: Design, side: int, wing_incidence_deg: float = 0.0):
    """(inner, outer) section lists for side +1 (right) / -1 (left)."""
    tan = math.tan(math.radians(d.sweep_le_deg))
    ymid = Y_ROOT + 0.5 * (SEMISPAN - Y_ROOT)

    def chord(y):
        return C_ROOT + (C_TIP - C_ROOT) * (y - Y_ROOT) / (SEMISPAN - Y_ROOT)

    # the leading edge lies in the chord plane pitched by the incidence (it drops aft): the
    # half-wing is one plane containing its hinge lines, so opposite folds of the two sides
    # are mirror images and keep the CM in place (paper IV.B)
    tan_i = math.tan(math.radians(wing_incidence_deg)) if d.hinges_along_chord else 0.0

    def le(y):
        return (d.x_le_root - (y - Y_ROOT) * tan, side * y, (y - Y_ROOT) * tan * tan_i)

    inner = [(le(Y_ROOT), chord(Y_ROOT)), (le(ymid), chord(ymid))]
    outer = [(le(ymid), chord(ymid)), (le(SEMISPAN), chord(SEMISPAN))]
    return inner, outer, ymid


def tail_sections(d: Design, side: int):
    g = math.radians(d.tail_dihedral_deg)
    tan = math.tan(math.radians(15.0))
    root = (d.x_tail_le, side * 0.05, 0.08)
    tip = (
        d.x_tail_le - d.tail_span * tan,
        side * (0.05 + d.tail_span * math.cos(g)),
        0.08 - d.tail_span * math.sin(g),
    )
    return [(root, TAIL_ROOT), (tip, TAIL_TIP)]


def toml_text(
    d: Design,
    airframe_cm,
    airframe_J,
    thrust_point=None,
    tail_incidence_deg=0.0,
    wing_incidence_deg=0.0,
    name="gull_wing",
    title=(
        "# The paper's gull-wing UAV (Obradovic & Subbarao 2011, Table 1).",
        "# Generated by scripts/design_gull_wing.py; edit the parameters there.",
    ),
    extra_masses=(),
) -> str:
    """The aircraft file's text. ``extra_masses``: further rigid parts (dicts with name,
    joint, mass, cm in the design pose, inertia (3, 3) about their own CM), written before
    the airframe; ``name`` and the ``title`` comment lines head the file."""
    L = []
    w = L.append
    for line in title:
        w(line)
    w("# Coordinates: body axes (x forward, y right, z down), m, design pose (flat wing).")
    w("# The loader moves O to the CM of the reference configuration (gull 30 deg).")
    w(f'name = "{name}"\n')
    w("[reference]")
    w("S = 0.87")
    w("c = 0.474")
    w("b = 2.0")
    w('origin = "reference_cm"\n')
    for side in ("left", "right"):
        w(f"[morph.gull_{side}]")
        w(f"lower_deg = {GULL_LOWER_DEG}\nupper_deg = {GULL_UPPER_DEG}")
        w(f"reference_deg = {GULL_REF_DEG}")
        w("omega = 20.0\nzeta = 0.7\n")
    for side in ("left", "right"):
        w(f"[morph.ruddervon_{side}]")
        w("lower_deg = -25.0\nupper_deg = 25.0\nreference_deg = 0.0\nomega = 20.0\nzeta = 0.7\n")
    # joints: inner hinge at the root, outer hinge at mid-semispan, axes along x_b.
    # right wing: rotation about -x lifts the tip (dihedral) for a positive gull angle.
    # the hinges run along the chord (x_b tilted nose-up by the incidence): a chord off the
    # hinge line would open a gap at the fold
    tilt = math.radians(wing_incidence_deg) if d.hinges_along_chord else 0.0
    ci, si = math.cos(tilt), math.sin(tilt)
    for side, s in (("left", -1), ("right", 1)):
        inner, outer, ymid = wing_sections(d, s, wing_incidence_deg)
        ax = -s  # +x for left, -x for right
        w(f"[joints.inner_{side}]")
        w('parent = "body"')
        w(f"hinge = {v(d.x_le_root, s * Y_ROOT, 0.0)}")
        w(f"axis = {v(ax * ci, 0, -ax * si)}")
        w(f"drive = {{ gull_{side} = 1.0 }}\n")
        w(f"[joints.outer_{side}]")
        w(f'parent = "inner_{side}"')
        w(f"hinge = {v(*inner[1][0])}")
        w(f"axis = {v(ax * ci, 0, -ax * si)}")
        w(f"drive = {{ gull_{side} = -2.0 }}\n")
    g = math.radians(d.tail_dihedral_deg)
    for side, s in (("left", -1), ("right", 1)):
        sec = tail_sections(d, s)
        root = np.array(sec[0][0])
        quarter = root + np.array([-0.25 * TAIL_ROOT, 0.0, 0.0])
        # all-moving surface: hinge along its span; positive deflection = trailing edge down
        span_dir = np.array([0.0, math.cos(g), -math.sin(g)])
        axis = span_dir if s > 0 else np.array([0.0, math.cos(g), math.sin(g)])
        w(f"[joints.ruddervon_{side}]")
        w('parent = "body"')
        w(f"hinge = {v(*quarter)}")
        w(f"axis = {v(*axis)}")
        w(f"drive = {{ ruddervon_{side} = 1.0 }}\n")

    def planform(name, joint, secs, camber, n_span, spacing, cd0, twist=0.0, n_chord=4):
        w(f"[planforms.{name}]")
        w(f'joint = "{joint}"')
        w(f'camber = "{camber}"')
        w(f"n_span = {n_span}")
        if spacing == "nonuniform":
            w('chord_spacing = "nonuniform"\nh_min = 0.08\nh_max = 0.25')
        else:
            w(f'chord_spacing = "{spacing}"\nn_chord = {n_chord}')
        w(f"cd0 = {cd0}")
        w("sections = [")
        for le, c in secs:
            w(f"  {{ le = {v(*le)}, chord = {c:.6f}, twist_deg = {twist:.12g} }},")
        w("]\n")

    # the mesh pitches a chord about the normal of (-x_b, leading edge); with the leading
    # edge dropping aft that normal leans, and this twist puts the chord exactly in the
    # plane of the hinge line and y_b (tilt t: tan(twist) = tan(t) sqrt(1 + (tan(sweep)
    # tan(t))^2))
    wing_twist = wing_incidence_deg
    if d.hinges_along_chord:
        tt = math.tan(math.radians(wing_incidence_deg))
        bz = math.tan(math.radians(d.sweep_le_deg)) * tt
        wing_twist = math.degrees(math.atan(tt * math.sqrt(1.0 + bz * bz)))
    for side, s in (("left", -1), ("right", 1)):
        inner, outer, _ = wing_sections(d, s, wing_incidence_deg)
        planform(
            f"wing_inner_{side}",
            f"inner_{side}",
            inner,
            d.wing_camber,
            7,
            "nonuniform",
            0.010,
            wing_twist,
        )
        planform(
            f"wing_outer_{side}",
            f"outer_{side}",
            outer,
            d.wing_camber_outer,
            7,
            "nonuniform",
            0.010,
            wing_twist,
        )
    planform(
        "fuselage",
        "body",
        [((1.0, 0.0, 0.08), 2.0), ((1.0, 0.0, -0.08), 2.0)],
        "0000",
        2,
        "uniform",
        0.020,
        n_chord=10,
    )
    fin_tip = (-0.55 - 0.17 * d.fin_height / 0.45, 0.0, -0.10 - d.fin_height)
    planform(
        "fin",
        "body",
        [((-0.55, 0.0, -0.10), 0.45), (fin_tip, 0.28)],
        "0000",
        3,
        "uniform",
        0.008,
        n_chord=3,
    )
    for side, s in (("left", -1), ("right", 1)):
        planform(
            f"ruddervon_{side}",
            f"ruddervon_{side}",
            tail_sections(d, s),
            "0000",
            8,
            "uniform",
            0.008,
            tail_incidence_deg,
            n_chord=3,
        )
    for side in ("left", "right"):
        w(f"[masses.wing_inner_{side}]")
        w(f'joint = "inner_{side}"\nmass = {d.m_inner}\nplanform = "wing_inner_{side}"\n')
        w(f"[masses.wing_outer_{side}]")
        w(f'joint = "outer_{side}"\nmass = {d.m_outer}\nplanform = "wing_outer_{side}"\n')
        w(f"[masses.ruddervon_{side}]")
        w(f'joint = "ruddervon_{side}"\nmass = {d.m_ruddervon}\nplanform = "ruddervon_{side}"\n')
    for e in extra_masses:
        Je = np.asarray(e["inertia"], float)
        w(f"[masses.{e['name']}]")
        w(f'joint = "{e["joint"]}"\nmass = {e["mass"]:.6f}\ncm = {v(*e["cm"])}')
        w(
            f"inertia = {{ Ixx = {Je[0, 0]:.9f}, Iyy = {Je[1, 1]:.9f}, Izz = {Je[2, 2]:.9f}, "
            f"Ixy = {Je[0, 1]:.9f}, Ixz = {Je[0, 2]:.9f}, Iyz = {Je[1, 2]:.9f} }}\n"
        )
    m_extra = sum(e["mass"] for e in extra_masses)
    m_af = MASS_TOTAL - 2 * (d.m_inner + d.m_outer + d.m_ruddervon) - m_extra
    J = airframe_J
    w("[masses.airframe]")
    w(f'joint = "body"\nmass = {m_af:.6f}\ncm = {v(*airframe_cm)}')
    w(
        f"inertia = {{ Ixx = {J[0, 0]:.6f}, Iyy = {J[1, 1]:.6f}, Izz = {J[2, 2]:.6f}, "
        f"Ixy = {J[0, 1]:.6f}, Ixz = {J[0, 2]:.6f}, Iyz = {J[1, 2]:.6f} }}\n"
    )
    w("# Mesh presets by planform (glob patterns). 'coarse' (148 panels, for RL) was chosen by")
    w("# a search over per-planform counts <= 150 panels at the trim point; see the README.")
    w('[meshes.coarse."wing_*"]')
    w("n_span = 6\nh_min = 0.1\nh_max = 0.25\n")
    w('[meshes.coarse."ruddervon_*"]')
    w("n_span = 10\nn_chord = 1\n")
    w("[meshes.coarse.fuselage]")
    w("n_span = 1\nn_chord = 4\n")
    w("[meshes.coarse.fin]")
    w("n_span = 2\nn_chord = 2\n")
    w("[propulsion]")
    w("thrust_max = 400.0\ntau = 0.5")
    # the thrust line runs along x_b through the CM of the reference configuration
    tp = airframe_cm if thrust_point is None else thrust_point
    w(f"point = {v(*tp)}\ndirection = [1.0, 0.0, 0.0]")
    return "\n".join(L) + "\n"


def _build(d: Design, path: Path, tail_incidence_deg: float, wing_incidence_deg: float, **text_kw):
    """Write the TOML for ``d`` with the airframe inertia solved for Table 1; return it loaded.
    ``text_kw``: :func:`toml_text`'s name, title and extra_masses."""
    from morphgym.aircraft import Aircraft

    cm0 = np.array([d.x_cm_airframe, 0.0, d.z_cm_airframe])
    # pass 1: unit airframe inertia, to get everything else about the reference CM
    J_guess = np.diag([1.0, 1.0, 1.0])
    inc = {"tail_incidence_deg": tail_incidence_deg, "wing_incidence_deg": wing_incidence_deg}
    path.write_text(toml_text(d, cm0, J_guess, **inc, **text_kw))
    ac = Aircraft.from_toml(path)
    mp = ac.mass_properties(None)
    J_others = mp.inertia_cm_b - J_guess  # airframe's own inertia enters additively
    J_af = INERTIA_TARGET - J_others
    # the loader moves O to the reference CM; its design-pose position follows from the
    # airframe part's position before and after that shift
    af = next(m for m in ac.masses if m.name == "airframe")
    cm_design = cm0 - np.asarray(af.cm_b)
    path.write_text(toml_text(d, cm0, J_af, thrust_point=cm_design, **inc, **text_kw))
    ac = Aircraft.from_toml(path)  # validates the airframe inertia (triangle rule)
    mp = ac.mass_properties(None)
    assert np.allclose(ac.propulsion.point_b, 0.0, atol=1e-6)  # 6 decimals in the file
    assert np.allclose(mp.inertia_b, INERTIA_TARGET, atol=1e-6), mp.inertia_b
    assert np.allclose(mp.cm_b, 0.0, atol=1e-12)
    return ac


def _ref_loads(ac, mesh="paper"):
    import morphgym

    m = {"gull_left": math.radians(GULL_REF_DEG), "gull_right": math.radians(GULL_REF_DEG)}
    r = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0), morph=m, wake="body", mesh=mesh
    )
    return np.array([r.CL, r.Cm])


def write(d: Design = ADOPTED, path: Path = OUT):
    """Write ``d`` and return it loaded. An incidence given as None is solved for: the tail's
    so that Cm = 0, the wing's so that CL = W / (q S) at the reference shape, alpha 0,
    90 m/s (both loads are linear in the incidences: one Newton step, rounded to the
    file's 4 decimals)."""
    ti, wi = d.tail_incidence_deg, d.wing_incidence_deg
    if ti is not None and wi is not None:
        return _build(d, path, ti, wi)
    t0, w0 = (-2.0 if ti is None else ti), (0.0 if wi is None else wi)
    ac = _build(d, path, t0, w0)
    f0 = _ref_loads(ac)
    cl_need = ac.mass_properties().mass * 9.80665 / (0.5 * 1.225 * 90.0**2 * ac.reference.S)
    target = np.array([cl_need, 0.0])
    cols, free = [], []
    if ti is None:
        cols.append(_ref_loads(_build(d, path, t0 + 1.0, w0)) - f0)
        free.append("t")
    if wi is None:
        cols.append(_ref_loads(_build(d, path, t0, w0 + 1.0)) - f0)
        free.append("w")
    A = np.array(cols).T
    rows = [1] if free == ["t"] else ([0] if free == ["w"] else [0, 1])
    step = np.linalg.solve(A[rows], (target - f0)[rows])
    steps = dict(zip(free, step, strict=True))
    return _build(d, path, round(t0 + steps.get("t", 0.0), 4), round(w0 + steps.get("w", 0.0), 4))


def statics(ac, mesh="paper") -> dict:
    """Stability derivatives at 90 m/s (wake "body", as the simulator) and the loads of the
    asymmetric morph (left gull 30 -> 0 deg at the reference trim attitude)."""
    import morphgym

    vlm = morphgym.VortexLattice(ac, mesh=mesh, wake="body")
    d1 = math.radians(1.0)
    out = {}
    for key, g in (("ref", GULL_REF_DEG), ("flat", 0.0)):
        m = {"gull_left": math.radians(g), "gull_right": math.radians(g)}

        def wt(a=0.0, b=0.0, m=m):
            return morphgym.wind_tunnel(
                ac,
                morphgym.FlowCondition(airspeed=90.0, alpha_deg=a, beta_deg=b),
                morph=m,
                vlm=vlm,
            )

        ra, rA, rb, rB = wt(-1.0), wt(1.0), wt(0.0, -1.0), wt(0.0, 1.0)
        cla, cma = (rA.CL - ra.CL) / (2 * d1), (rA.Cm - ra.Cm) / (2 * d1)
        out[key] = {
            "SM": -cma / cla,
            "Cn_beta": (rB.Cn - rb.Cn) / (2 * d1),
            "Cl_beta": (rB.Cl - rb.Cl) / (2 * d1),
        }
        # yaw-rate derivatives (per r b / 2V) for the held-morph turn estimate below
        r_rate = 0.05
        rr = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, rates_b=(0.0, 0.0, r_rate)), morph=m, vlm=vlm
        )
        r0 = wt()
        rhat = r_rate * ac.reference.b / (2 * 90.0)
        out[key]["Cl_r"] = (rr.Cl - r0.Cl) / rhat
        out[key]["Cn_r"] = (rr.Cn - r0.Cn) / rhat
    m = {"gull_left": math.radians(GULL_REF_DEG), "gull_right": math.radians(GULL_REF_DEG)}
    r0 = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=m, vlm=vlm)
    r1 = morphgym.wind_tunnel(
        ac, morphgym.FlowCondition(airspeed=90.0), morph={**m, "gull_left": 0.0}, vlm=vlm
    )
    out["asym"] = {k: getattr(r1, k) - getattr(r0, k) for k in ("CL", "Cl", "Cm", "Cn")}
    # the held asymmetric shape's steady sideslip turn (rolling and yawing moments balanced
    # by beta and r alone): a small positive yaw rate is a gentle right turn, a large one or
    # none (spiral-unstable) a spiral
    d = out["ref"]
    A = np.array([[d["Cl_beta"], d["Cl_r"]], [d["Cn_beta"], d["Cn_r"]]])
    beta, rh = np.linalg.solve(A, [-out["asym"]["Cl"], -out["asym"]["Cn"]])
    out["asym"]["beta_ss_deg"] = math.degrees(beta)
    out["asym"]["turn_rate_ss_deg_s"] = math.degrees(rh * 2 * 90.0 / ac.reference.b)
    out["ref"]["spiral"] = d["Cl_beta"] * d["Cn_r"] - d["Cn_beta"] * d["Cl_r"]  # > 0 stable
    f = out["flat"]
    out["flat"]["spiral"] = f["Cl_beta"] * f["Cn_r"] - f["Cn_beta"] * f["Cl_r"]
    th = math.radians(30.0)
    ra = morphgym.wind_tunnel(
        ac,
        morphgym.FlowCondition(airspeed=90.0),
        morph={"gull_left": th, "gull_right": -th},
        vlm=vlm,
    )
    out["anti"] = {"Cl": ra.Cl, "Cn": ra.Cn}
    return out


def dynamics(ac, mesh="paper", exact=False) -> dict:
    """The two paper manoeuvres' figures of merit (``morphgym.paper``'s commands).

    exact=False: the compiled RK4 path at dt 10 ms (design sweeps); True: RK-Merson."""
    from morphgym import paper
    from morphgym.analysis.trim import trim
    from morphgym.sim import Simulator

    if exact:
        sim = Simulator(ac, mesh=mesh, rtol=1e-6)
    else:
        sim = Simulator(ac, integrator="rk4", dt=0.01, mesh=mesh)
    out = {}
    # asymmetric: left gull to 0 at t = 15 s (0.1 s ramp), 60 s
    tr = trim(ac, 90.0, sim=sim)
    g0 = tr.commands["gull_left"]
    h = sim.run(tr.state, lambda t: {"gull_left": paper.ramp(t, 15.0, 0.1, g0, 0.0)}, 60.0, 0.02)
    t, e = h.t, np.degrees(h.euler)
    w = (t > 15.0 + 1e-9) & (t <= 15.5 + 1e-9)
    i15 = np.argmin(np.abs(t - 15.0))
    q = h.omega_b[:, 1]
    out["asym_q_min_0.5s"] = float(q[w].min())
    out["asym_q_mean_0.5s"] = float(q[w].mean())
    out["asym_dalpha_0.5s_deg"] = float(np.degrees(h.alpha[w][-1] - h.alpha[i15]))
    out["asym_beta_0.5s_deg"] = float(np.degrees(h.beta[w][-1]))
    after = t >= 15.0
    out["asym_roll_max_deg"] = float(np.abs(e[after, 0]).max())
    out["asym_V_max"] = float(h.airspeed.max())
    out["asym_pitch_min_deg"] = float(e[:, 1].min())
    out["asym_heading_deg"] = float(np.degrees(np.unwrap(h.euler[:, 2])[-1] - h.euler[0, 2]))
    out["asym_roll_60s_deg"] = float(e[-1, 0])
    out["asym_beta_60s_deg"] = float(np.degrees(h.beta[-1]))
    out["asym_status"] = h.status
    # antisymmetric: flat-wing trim, gull_right -30 / gull_left +30 deg at 2 s, back at 6 s
    tr = trim(ac, 90.0, free="alpha", gull_deg=0.0, sim=sim)
    th = math.radians(30.0)

    def anti(t):
        f = paper.ramp(t, 2.0, 0.1, 0.0, 1.0) - paper.ramp(t, 6.0, 0.1, 0.0, 1.0)
        return {"gull_right": -f * th, "gull_left": f * th}

    h = sim.run(tr.state, anti, 20.0, 0.02)
    e = np.degrees(h.euler)
    out["anti_first_roll_deg"] = float(e[h.t < 3.0, 0].min())
    out["anti_peak_bank_deg"] = float(e[:, 0].max())
    out["anti_heading_deg"] = float(np.degrees(np.unwrap(h.euler[:, 2])[-1] - h.euler[0, 2]))
    out["anti_roll_20s_deg"] = float(e[-1, 0])
    out["anti_V_max"] = float(h.airspeed.max())
    out["anti_status"] = h.status
    return out


def meets(st: dict, dy: dict) -> dict:
    """The issue's targets, True where met."""
    return {
        "SM > 0": st["ref"]["SM"] > 0,
        "Cn_beta > 0": st["ref"]["Cn_beta"] > 0,
        "Cl_beta < 0": st["ref"]["Cl_beta"] < 0,
        "asym q > 0": dy["asym_q_min_0.5s"] > 0,
        "asym alpha rising": dy["asym_dalpha_0.5s_deg"] > 0,
        "asym beta > 0": dy["asym_beta_0.5s_deg"] > 0,
        "asym no spiral dive": dy["asym_roll_max_deg"] < 60 and dy["asym_V_max"] < 110,
        "anti first roll <= -10": dy["anti_first_roll_deg"] <= -10,
        "anti bank 60-120": 60 <= dy["anti_peak_bank_deg"] <= 120,
        "anti heading 60-150": 60 <= dy["anti_heading_deg"] <= 150,
        "anti |roll(20 s)| <= 30": abs(dy["anti_roll_20s_deg"]) <= 30,
    }


def evaluate(d: Design, path: Path, mesh="paper", exact=False) -> dict:
    ac = write(d, path)
    st = statics(ac, mesh)
    dy = dynamics(ac, mesh, exact)
    tw = {p.name: p.sections[0].twist_deg for p in ac.planforms}
    if d.hinges_along_chord:  # the incidence is the hinge tilt (the twist leans a little)
        ax = next(j for j in ac.joints if j.name == "inner_left").axis_b
        tw["wing_inner_left"] = math.degrees(math.atan(-ax[2] / ax[0]))
    return {"design": d.__dict__, "tail_incidence_deg": tw["ruddervon_left"],
            "wing_incidence_deg": tw["wing_inner_left"], "statics": st, "dynamics": dy,
            "meets": meets(st, dy)}  # fmt: skip


def report() -> None:
    import morphgym

    ac = morphgym.load_aircraft("gull_wing")
    mp = ac.mass_properties()
    print("mass", mp.mass, "cm", mp.cm_b, "\ninertia\n", mp.inertia_b)
    vlm = morphgym.VortexLattice(ac, mesh="paper")
    print("panels", vlm.n)
    for gull in (0.0, 20.0, 30.0, 40.0):
        m = {"gull_left": math.radians(gull), "gull_right": math.radians(gull)}
        r0 = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=-1.0), morph=m, vlm=vlm
        )
        r1 = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, alpha_deg=1.0), morph=m, vlm=vlm
        )
        rb = morphgym.wind_tunnel(
            ac, morphgym.FlowCondition(airspeed=90.0, beta_deg=1.0), morph=m, vlm=vlm
        )
        r = morphgym.wind_tunnel(ac, morphgym.FlowCondition(airspeed=90.0), morph=m, vlm=vlm)
        cla = (r1.CL - r0.CL) / math.radians(2.0)
        cma = (r1.Cm - r0.Cm) / math.radians(2.0)
        cnb = (rb.Cn - r.Cn) / math.radians(1.0)
        print(
            f"gull {gull:4.0f}: CL {r.CL:.4f} CD {r.CD:.4f} Cm {r.Cm:+.4f} CLa {cla:.3f} "
            f"Cma {cma:+.3f} SM {-cma / cla:.3f} Cnb {cnb:+.4f}"
        )
    W = mp.mass * 9.80665
    print("CL needed at 90 m/s:", W / (0.5 * 1.225 * 90**2 * ac.reference.S))


# one-at-a-time changes from the adopted design (the ruddervon incidence re-solved for each:
# every row has Cm = 0 at the reference shape); the README's sensitivity table
SENSITIVITY = (
    ("adopted", {}),
    ("CM 0.10 m lower", {"z_cm_airframe": ADOPTED.z_cm_airframe + 0.10}),
    ("CM 0.03 m aft", {"x_cm_airframe": ADOPTED.x_cm_airframe - 0.03}),
    ("wing 0.05 m forward", {"x_le_root": ADOPTED.x_le_root + 0.05}),
    ("sweep +10 deg", {"sweep_le_deg": ADOPTED.sweep_le_deg + 10.0, "x_le_root": 0.40}),
    ("tail span +0.10 m", {"tail_span": ADOPTED.tail_span + 0.10}),
    ("tail 0.10 m forward", {"x_tail_le": ADOPTED.x_tail_le + 0.10}),
    ("ruddervon dihedral +10 deg", {"tail_dihedral_deg": ADOPTED.tail_dihedral_deg + 10.0}),
    ("fin 0.20 m lower", {"fin_height": ADOPTED.fin_height - 0.20}),
    ("outer segments +0.3 kg", {"m_outer": ADOPTED.m_outer + 0.3}),
    (
        "inner 2412 / outer flat plate, incidence 1.48 deg, CM 0.03 m aft",
        {"wing_camber": "2412", "wing_camber_outer": "0000", "x_cm_airframe": 0.01},
    ),
    ("previous vehicle", {}),
)


def sensitivity(out_json: Path | None = None, mesh="paper") -> list:
    """Evaluate the SENSITIVITY rows (temporary TOMLs; the bundled file is not touched)."""
    import json
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, change in SENSITIVITY:
            d = replace(ADOPTED, tail_incidence_deg=None, **change)
            if label == "previous vehicle":
                d = Design()
            elif "incidence" in label:  # the wing incidence solved too
                d = replace(d, wing_incidence_deg=None, tail_span=0.47, z_cm_airframe=0.25)
            try:
                r = evaluate(d, Path(tmp) / "v.toml", mesh)
            except ValueError as e:  # no trim, or an airframe inertia no mass can have
                r = {"error": str(e).splitlines()[0][-160:]}
            r["label"] = label
            rows.append(r)
            print(json.dumps({"label": label, **{k: v for k, v in r.items() if k != "design"}},
                             default=str), flush=True)  # fmt: skip
    if out_json:
        Path(out_json).write_text(json.dumps(rows, indent=1, default=str))
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", action="store_true", help="print stability/trim checks")
    ap.add_argument("--evaluate", action="store_true", help="the issue's targets, adopted design")
    ap.add_argument("--sensitivity", metavar="JSON", help="run the sensitivity table into JSON")
    a = ap.parse_args()
    if a.sensitivity:
        sensitivity(Path(a.sensitivity))
    else:
        write()
        if a.report:
            report()
        if a.evaluate:
            import json

            r = evaluate(ADOPTED, OUT)
            print(json.dumps(r, indent=1, default=str))
