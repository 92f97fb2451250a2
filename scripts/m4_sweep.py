"""The paper's antisymmetric manoeuvre against the fold time, with and without M4 (docs/m4.md).

For each aircraft (the bundled ``gull_wing`` and ``gull_wing_max_m4``), actuator setting
(``unlimited``: the paper's second-order actuators, w 20 rad/s, zeta 0.7, no rate limit;
``v1``: the same with the v1 environment's rate limits, gull 40 and ruddervon 70 deg/s)
and fold time T (the command ramp's duration): the paper's manoeuvre (flat-wing trim at
90 m/s, gull_right -30 / gull_left +30 deg from 2 s, restored from 6 s, 20 s; RK-Merson
rtol 1e-6, paper mesh) with ``model="full"`` and ``model="inertia_only"`` (no M4, no
moving-CM terms), and ``inertia_only`` once more with O moved to the flat wing's CM
(``flat_cm_origin``: the fold keeps the CM there, so this run drops M3 and M4 and nothing
else; with the file's O, 14-25 mm above that CM, inertia_only also puts the CM at O).
Written to docs/data/m4_sweep.json, figure docs/m4_sweep.png.

Figures of merit per run (fold window: 2 s to the restore at 6 s):

- first roll: the smallest roll angle in the fold window (the left dip), deg;
- M4's share: first roll (full) minus first roll (inertia_only), and the largest
  roll(full) - roll(inertia_only) to the left in the first roll (from the fold until the
  roll comes back through zero), with the same from a damped-roll model driven by the
  run's own M4x (``damped_m4_roll``, the roll mode's time constant at the flat-wing trim), deg;
- peak |M4_x| and the peak |aerodynamic rolling moment - its trim value| in the window, N m;
- the peak morph-velocity ratio: the fastest panel corner's morphing speed over the
  airspeed (quasi-steady lattice: <= 0.1, as the env's ``max_morph_velocity_ratio``);
- the fold as flown: time to 90% of the fold and the peak gull rate.

Run from the repository root (each part is a few minutes; results merge into the JSON):

    python scripts/m4_sweep.py --part gull_wing:unlimited
    python scripts/m4_sweep.py --part gull_wing:v1
    python scripts/m4_sweep.py --part gull_wing_max_m4:unlimited
    python scripts/m4_sweep.py --part gull_wing_max_m4:v1
    python scripts/m4_sweep.py --plot
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT_JSON = ROOT / "docs" / "data" / "m4_sweep.json"
OUT_PNG = ROOT / "docs" / "m4_sweep.png"

AIRCRAFT = ("gull_wing", "gull_wing_max_m4")
ACTUATORS = ("unlimited", "v1")
FOLD_TIMES = (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
V1_RATES_DEG_S = (40.0, 70.0)  # morphgym.registry.V1_KWARGS["actuator_rate_limit_deg_s"]
THETA_DEG = 30.0
T_FOLD, T_RESTORE, T_END = 2.0, 6.0, 20.0
DT_OUT = 0.005
QS_LIMIT = 0.1  # morph-velocity ratio beyond which the quasi-steady lattice is not trusted


def aircraft(name: str, actuators: str):
    import morphgym
    from morphgym.envs.config import check_rate_limits
    from morphgym.envs.vehicle import rate_limited_aircraft

    ac = morphgym.load_aircraft(name)
    if actuators == "v1":
        ac = rate_limited_aircraft(ac, check_rate_limits(V1_RATES_DEG_S))
    return ac


class CornerSpeed:
    """The fastest panel corner's morphing speed (m/s) at morph state q, rates p."""

    def __init__(self, ac, mesh="paper"):
        from morphgym.geometry.kinematics import transform_points

        ps = ac.panels(mesh)
        self.X0 = np.ascontiguousarray(ps.corners.reshape(-1, 3))
        self.body = np.repeat(ps.body, 4)
        self.tree = ac.joint_tree()
        self._tp = transform_points

    def _pose(self, q):
        self.tree.pose(np.asarray(q, float))
        X = np.empty_like(self.X0)
        self._tp(self.X0, self.body, self.tree.R, self.tree.t, X)
        return X

    def __call__(self, q, p) -> float:
        n = float(np.linalg.norm(p))
        if n == 0.0:
            return 0.0
        h = 1e-6 / n
        return float(np.linalg.norm(self._pose(q + h * p) - self._pose(q), axis=1).max() / h)


def flat_cm_origin(ac):
    """The same aircraft with O at the flat wing's CM (the fold keeps the CM there): its
    inertia_only run drops only M3 and M4, where the file's O (the reference CM, above the
    flat wing's CM) also moves the CM to O."""
    d = ac.mass_properties({"gull_left": 0.0, "gull_right": 0.0}).cm_b
    return ac.translated(-np.asarray(d))


def run(name: str, actuators: str, fold_s: float, model: str, origin: str = "file"):
    from morphgym import paper

    cfg = paper.ManeuverConfig(
        t_start=T_FOLD, t_restore=T_RESTORE, t_end=T_END, ramp_s=fold_s, theta_deg=THETA_DEG,
        dt_out=DT_OUT, model=model,
    )  # fmt: skip
    ac = aircraft(name, actuators)
    return paper.antisymmetric(cfg, flat_cm_origin(ac) if origin == "flat_cm" else ac)


def damped_m4_roll(t, M4x, I_eff: float, tau: float) -> np.ndarray:
    """The roll angle (deg) M4 alone gives a body with roll damping only: I_eff pdot =
    M4x - I_eff p / tau, phi' = p (exact for M4x piecewise linear in t)."""
    p = np.zeros_like(t)
    for i in range(1, t.size):
        h = t[i] - t[i - 1]
        e = math.exp(-h / tau)
        a0, a1 = M4x[i - 1] / I_eff, M4x[i] / I_eff
        slope = (a1 - a0) / h
        # p' = a0 + slope s - p / tau over the step
        p[i] = p[i - 1] * e + tau * (a1 - slope * tau) - tau * (a0 - slope * tau) * e
    phi = np.concatenate(([0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))))
    return np.degrees(phi)


def measures(hf, hi, corner: CornerSpeed, ac, tau: float, short: bool = False) -> dict:
    """The figures of merit from the full (hf) and inertia_only (hi) runs; tau: the roll
    mode's time constant for the damped-roll estimate. short: only those of hi."""
    from morphgym.analysis.m4 import roll_inertia

    t = hf.t
    w = (t >= T_FOLD) & (t < T_RESTORE)
    phf, phi_ = np.degrees(hf.euler[:, 0]), np.degrees(hi.euler[:, 0])
    i_min = int(np.argmin(np.where(w, phf, np.inf)))
    # the first roll's window: from the fold to the roll's return through zero
    back = np.nonzero((t > t[i_min]) & (phf > 0.0))[0]
    w1 = (t >= T_FOLD) & (t <= (t[back[0]] if back.size else T_RESTORE))
    d = phf - phi_
    k = int(np.argmin(np.where(w1, d, np.inf)))
    heading_io = np.degrees(np.unwrap(hi.euler[:, 2]))
    if short:
        return {
            "first_roll_inertia_only_deg": float(np.min(phi_[w])),
            "m4_share_deg": float(phf[i_min] - np.min(phi_[w])),
            "m4_roll_max_deg": float(d[k]),
            "peak_bank_inertia_only_deg": float(phi_.max()),
            "heading_20s_inertia_only_deg": float(heading_io[-1] - heading_io[0]),
        }
    aero = hf.M_aero_b[:, 0] - hf.M_aero_b[0, 0]
    ig = [ac.morph_names.index(g) for g in ("gull_left", "gull_right")]
    gull = np.degrees(np.abs(hf.q[:, ig[0]]))
    rate = np.degrees(np.abs(hf.p[:, ig[0]]))
    t90 = t[np.argmax(w & (gull >= 0.9 * THETA_DEG))] - T_FOLD
    ratio = np.array([corner(q, p) for q, p in zip(hf.q, hf.p, strict=True)]) / hf.airspeed
    heading = np.degrees(np.unwrap(hf.euler[:, 2]))
    m4x = np.where(t < T_RESTORE, hf.M4[:, 0], 0.0)  # the fold's M4 only, not the restore's
    model = damped_m4_roll(t, m4x, roll_inertia(ac, 0.0), tau)
    return {
        "first_roll_deg": float(phf[i_min]),
        "first_roll_t_s": float(t[i_min]),
        "first_roll_inertia_only_deg": float(np.min(phi_[w])),
        "m4_share_deg": float(phf[i_min] - np.min(phi_[w])),
        "m4_roll_max_deg": float(d[k]),
        "m4_roll_max_t_s": float(t[k]),
        "m4_roll_damped_model_deg": float(np.min(model[w1])),
        "first_roll_window_s": [T_FOLD, float(t[w1][-1])],
        "M4x_peak_Nm": float(np.abs(hf.M4[w, 0]).max()),
        "M4x_peak_all_Nm": float(np.abs(hf.M4[:, 0]).max()),
        "aero_roll_peak_Nm": float(np.abs(aero[w]).max()),
        "aero_roll_peak_first_roll_Nm": float(np.abs(aero[w1]).max()),
        "morph_velocity_ratio_peak": float(ratio.max()),
        "fold_t90_s": float(t90),
        "gull_rate_peak_deg_s": float(rate[w].max()),
        "peak_bank_deg": float(phf.max()),
        "peak_bank_inertia_only_deg": float(phi_.max()),
        "heading_20s_deg": float(heading[-1] - heading[0]),
        "heading_20s_inertia_only_deg": float(heading_io[-1] - heading_io[0]),
        "status": [hf.status, hi.status],
    }


def roll_tau(name: str) -> float:
    """Roll-subsidence time constant at the flat-wing trim (linear modes), s."""
    import morphgym
    from morphgym.analysis.trim import trim
    from morphgym.sim import Simulator

    ac = morphgym.load_aircraft(name)
    sim = Simulator(ac, mesh="paper")
    tr = trim(ac, 90.0, free="alpha", gull_deg=0.0, sim=sim)
    return float(morphgym.linearize(ac, tr, sim=sim).modes["roll"].time_constant_s)


def part(name: str, actuators: str) -> dict:
    from morphgym.analysis import m4

    ac = aircraft(name, actuators)
    corner = CornerSpeed(ac)
    tau = roll_tau(name)
    out = {
        "aircraft": name,
        "actuators": actuators,
        "vacuum_roll_deg": m4.vacuum_fold_roll(ac)["phi_deg"],
        "roll_tau_s": tau,
        "runs": [],
    }
    for T in FOLD_TIMES:
        t0 = time.perf_counter()
        hf, _ = run(name, actuators, T, "full")
        hi, _ = run(name, actuators, T, "inertia_only")
        ho, _ = run(name, actuators, T, "inertia_only", origin="flat_cm")
        r = {"fold_s": T, "v1_can_fly": T >= THETA_DEG / V1_RATES_DEG_S[0] - 1e-12}
        r.update(measures(hf, hi, corner, ac, tau))
        r["flat_cm_origin"] = measures(hf, ho, corner, ac, tau, short=True)
        r["quasi_steady"] = r["morph_velocity_ratio_peak"] <= QS_LIMIT
        r["wall_s"] = time.perf_counter() - t0
        out["runs"].append(r)
        print(json.dumps({"aircraft": name, "actuators": actuators, **r}), flush=True)
    return out


def load() -> dict:
    if OUT_JSON.exists():
        return json.loads(OUT_JSON.read_text())
    return {"parts": {}}


def save(data: dict) -> None:
    data["setup"] = {
        "theta_deg": THETA_DEG, "t_fold_s": T_FOLD, "t_restore_s": T_RESTORE,
        "t_end_s": T_END, "dt_out_s": DT_OUT, "fold_times_s": list(FOLD_TIMES),
        "v1_rate_limits_deg_s": list(V1_RATES_DEG_S), "quasi_steady_limit": QS_LIMIT,
        "integrator": "RK-Merson rtol 1e-6, paper mesh, wake body",
    }  # fmt: skip
    OUT_JSON.parent.mkdir(parents=True, exist_ok=True)
    OUT_JSON.write_text(json.dumps(data, indent=1) + "\n")


def plot(data: dict, path: Path = OUT_PNG) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    colors = {"gull_wing": "C0", "gull_wing_max_m4": "C3"}
    styles = {"unlimited": ("-", "o"), "v1": ("--", "s")}
    v1_min = THETA_DEG / V1_RATES_DEG_S[0]
    for _, p in sorted(data["parts"].items()):
        c = colors[p["aircraft"]]
        ls, mk = styles[p["actuators"]]
        T = np.array([r["fold_s"] for r in p["runs"]])
        lab = f"{p['aircraft']}, {p['actuators']}"

        def col(k, p=p):
            return np.array([r[k] for r in p["runs"]])

        ax[0, 0].plot(T, -col("m4_share_deg"), ls, marker=mk, color=c, label=lab)
        ax[0, 0].plot(T, -col("m4_roll_max_deg"), ls, marker="x", color=c, lw=0.8)
        ax[0, 1].plot(T, col("M4x_peak_Nm") / col("aero_roll_peak_Nm"), ls, marker=mk,
                      color=c, label=lab)  # fmt: skip
        ax[1, 0].plot(T, col("morph_velocity_ratio_peak"), ls, marker=mk, color=c, label=lab)
        ax[1, 1].plot(T, -col("first_roll_deg"), ls, marker=mk, color=c, label=lab)
        if p["actuators"] == "unlimited":
            for a in (ax[0, 0], ax[1, 1]):
                a.axhline(-p["vacuum_roll_deg"], color=c, lw=0.8, ls=":")
    ax[0, 0].set_ylabel("M4's share of the first (left) roll, deg")
    ax[0, 0].set_title("full minus inertia_only: at the dip, largest (x); vacuum (dotted)")
    ax[0, 1].set_ylabel("peak |M4x| / peak |aero roll moment|")
    ax[0, 1].set_title("during the fold and hold (2-6 s)")
    ax[1, 0].axhline(QS_LIMIT, color="k", lw=0.8)
    ax[1, 0].set_ylabel("peak morph-velocity ratio")
    ax[1, 0].set_title(f"fastest panel corner / airspeed (quasi-steady <= {QS_LIMIT})")
    ax[1, 1].set_ylabel("first (left) roll, full model, deg")
    ax[1, 1].set_title("the first roll (dotted: vacuum fold roll)")
    for a in ax.flat:
        a.set_xscale("log")
        a.set_xlabel("commanded fold time T, s")
        a.axvspan(FOLD_TIMES[0] * 0.8, v1_min, color="0.9", zorder=0)
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(
        "Antisymmetric fold to +-30 deg at 90 m/s (grey: faster than the v1 servo's "
        f"{V1_RATES_DEG_S[0]:g} deg/s allows)"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", action="append", default=[],
                    help="AIRCRAFT:ACTUATORS to run (repeatable)")  # fmt: skip
    ap.add_argument("--plot", action="store_true", help="draw docs/m4_sweep.png from the JSON")
    a = ap.parse_args(argv)
    data = load()
    for spec in a.part:
        name, _, act = spec.partition(":")
        if name not in AIRCRAFT or act not in ACTUATORS:
            ap.error(f"--part {spec!r}: allowed {AIRCRAFT} x {ACTUATORS}")
        data["parts"][f"{name}:{act}"] = part(name, act)
        save(data)
    if a.plot:
        plot(data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
