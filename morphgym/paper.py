"""The paper's manoeuvres (Obradovic & Subbarao 2011, section IV).

``python -m morphgym.paper {asymmetric,antisymmetric,actuator} --out DIR``
writes PNG figures like the paper's and ``metrics.json``.

- asymmetric (IV.A.2): trimmed at 90 m/s with the symmetric gull; at t = 15 s
  the left gull goes to 0 deg with a 0.1 s ramp; 60 s in all.
- antisymmetric (IV.B.2): trimmed with the flat wing; the right gull goes to
  -theta (the paper's "V": inner segment down, knee at the bottom) and the left
  to +theta (0.1 s ramps), held, then restored. In this sense the body first
  rolls left while the wings fold and the aircraft then turns right, as in the
  paper's Figs. 18-20 (the README's paper-manoeuvres section says why).
- actuator (IV.A.2, Figs. 12-13): the asymmetric morph with w = 20 rad/s and
  with a slow actuator (5 and 10 rad/s).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import morphgym
from morphgym.analysis.trim import trim
from morphgym.sim import Simulator

G0 = 9.80665


def ramp(t: float, t0: float, duration: float, v0: float, v1: float) -> float:
    """Linear ramp from v0 (before t0) to v1 (after t0 + duration)."""
    if t <= t0:
        return v0
    if t >= t0 + duration:
        return v1
    return v0 + (v1 - v0) * (t - t0) / duration


@dataclass
class ManeuverConfig:
    """Timing and options of a manoeuvre (seconds, degrees, rad/s)."""

    airspeed: float = 90.0
    t_start: float = 15.0
    ramp_s: float = 0.1
    t_end: float = 60.0
    theta_deg: float = 30.0  # antisymmetric fold angle
    t_restore: float | None = None  # antisymmetric: when the wings are restored
    actuator_omega: float | None = None
    mesh: str = "paper"
    rtol: float = 1e-6
    dt_out: float = 0.02
    model: str = "full"


def asymmetric(cfg: ManeuverConfig | None = None, ac=None):
    """Run the asymmetric turn; returns (history, trim result)."""
    cfg = cfg or ManeuverConfig()
    ac = ac or morphgym.load_aircraft("gull_wing")
    sim = Simulator(
        ac, rtol=cfg.rtol, mesh=cfg.mesh, actuator_omega=cfg.actuator_omega, model=cfg.model
    )
    tr = trim(ac, cfg.airspeed, sim=sim)
    g0 = tr.commands["gull_left"]

    def commands(t):
        return {"gull_left": ramp(t, cfg.t_start, cfg.ramp_s, g0, 0.0)}

    return sim.run(tr.state, commands, t_end=cfg.t_end, dt_out=cfg.dt_out), tr


def antisymmetric(cfg: ManeuverConfig | None = None, ac=None):
    """Run the antisymmetric turn from the flat-wing trim; returns (history, trim)."""
    cfg = cfg or ManeuverConfig(t_start=2.0, t_restore=6.0, t_end=20.0)
    ac = ac or morphgym.load_aircraft("gull_wing")
    sim = Simulator(
        ac, rtol=cfg.rtol, mesh=cfg.mesh, actuator_omega=cfg.actuator_omega, model=cfg.model
    )
    tr = trim(ac, cfg.airspeed, free="alpha", gull_deg=0.0, sim=sim)
    th = math.radians(cfg.theta_deg)
    t_back = cfg.t_restore if cfg.t_restore is not None else cfg.t_end + 1.0

    def commands(t):
        f = ramp(t, cfg.t_start, cfg.ramp_s, 0.0, 1.0) - ramp(t, t_back, cfg.ramp_s, 0.0, 1.0)
        # the paper's right-wing "V" is our negative gull (see the module docstring)
        return {"gull_right": -f * th, "gull_left": f * th}

    return sim.run(tr.state, commands, t_end=cfg.t_end, dt_out=cfg.dt_out), tr


def metrics(hist, weight: float = 50.0 * G0) -> dict:
    """The issue's figures of merit from a History."""
    e = np.degrees(hist.euler)
    heading = np.unwrap(np.radians(e[:, 2]))
    F = hist.F1 + hist.F2 + hist.F3 + hist.F4
    Mx_aero = hist.M_aero_b[:, 0]
    return {
        "roll_min_deg": float(e[:, 0].min()),
        "roll_max_deg": float(e[:, 0].max()),
        "pitch_min_deg": float(e[:, 1].min()),
        "pitch_max_deg": float(e[:, 1].max()),
        "heading_change_deg": float(math.degrees(heading[-1] - heading[0])),
        "alpha_range_deg": [
            float(np.degrees(hist.alpha).min()),
            float(np.degrees(hist.alpha).max()),
        ],
        "beta_range_deg": [float(np.degrees(hist.beta).min()), float(np.degrees(hist.beta).max())],
        "M4_roll_peak_Nm": float(hist.M4[np.argmax(np.abs(hist.M4[:, 0])), 0]),
        "M4_roll_min_Nm": float(hist.M4[:, 0].min()),
        "M4_roll_max_Nm": float(hist.M4[:, 0].max()),
        "M1_roll_peak_Nm": float(np.abs(hist.M1[:, 0]).max()),
        "aero_roll_peak_Nm": float(Mx_aero[np.argmax(np.abs(Mx_aero - Mx_aero[0]))] - Mx_aero[0]),
        "morph_force_peak_over_weight": float(np.linalg.norm(F, axis=1).max() / weight),
        "morph_force_peak_xyz_over_weight": (np.abs(F).max(axis=0) / weight).tolist(),
        "steps": int(hist.n_steps),
        "rejected": int(hist.rejected),
        "rhs_evaluations": int(hist.n_evals),
        "vlm_matrix_builds": int(hist.vlm_builds),
        "status": hist.status,
        "reason": hist.reason,
        "wall_s": float(hist.wall_s),
    }


def write_outputs(out: Path, name: str, hist, extra: dict | None = None) -> dict:
    """The paper figure set, ``<name>.npz`` and the metrics (returned) of one run."""
    from morphgym.analysis.plots_sim import paper_figures

    out.mkdir(parents=True, exist_ok=True)
    m = metrics(hist)
    if extra:
        m.update(extra)
    paper_figures(hist, out, prefix=name)
    hist.save(out / f"{name}.npz")
    return m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="The paper's morphing manoeuvres")
    ap.add_argument("maneuver", choices=("asymmetric", "antisymmetric", "actuator"))
    ap.add_argument("--out", default="out/paper", help="output directory")
    ap.add_argument("--mesh", default="paper")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--t-end", type=float, default=None, help="override the duration, s")
    a = ap.parse_args(argv)
    out = Path(a.out)
    t0 = time.perf_counter()
    try:
        if a.maneuver == "asymmetric":
            cfg = ManeuverConfig(mesh=a.mesh, rtol=a.rtol)
            if a.t_end:
                cfg.t_end = a.t_end
            h, tr = asymmetric(cfg)
            res = write_outputs(out, "asymmetric", h, {"trim": tr.unknowns})
        elif a.maneuver == "antisymmetric":
            cfg = ManeuverConfig(t_start=2.0, t_restore=6.0, t_end=20.0, mesh=a.mesh, rtol=a.rtol)
            if a.t_end:
                cfg.t_end = a.t_end
            h, tr = antisymmetric(cfg)
            res = write_outputs(out, "antisymmetric", h, {"trim": tr.unknowns})
        else:
            res = {}
            for w in (20.0, 10.0, 5.0):
                cfg = ManeuverConfig(
                    mesh=a.mesh, rtol=a.rtol, actuator_omega=w, t_end=a.t_end or 20.0
                )
                h, _ = asymmetric(cfg)
                res[f"omega_{w:g}"] = write_outputs(out, f"actuator_w{w:g}", h)
            from morphgym.analysis.plots_sim import actuator_comparison

            actuator_comparison(out, (20.0, 10.0, 5.0))
    except ValueError as e:
        ap.error(str(e))
    res["total_wall_s"] = time.perf_counter() - t0
    (out / "metrics.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
