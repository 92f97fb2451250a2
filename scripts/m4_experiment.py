"""The M4 experiment: how much of the adverse roll is the morphing moment M4, and how
controllers cope with it.

Rows (agents): ``trim_hold``; ``paper_antisymmetric`` (the paper's open-loop 30 deg
antisymmetric fold); ``pid``; ``lqr``; ``lqr_inertia_only`` (lqr designed on the
``inertia_only`` model, which has no M4 and no moving CM, then flown on each column's
model); learned rows are added with ``--model NAME=PATH``.

Columns: the model flown (``full``, ``inertia_only``, ``rigid``) on each aircraft
(``gull_wing``, ``gull_wing_max_m4``). Every cell flies the evaluation protocol's test
set (agents.metrics.SEED_SETS["test"], the default turn distribution) on
MorphingGullWing-v1 with the antisymmetric layout and the step diagnostics on.

Figures per cell: strict success (Wilson 95 % interval), adverse roll (the largest roll
against the turn in its first 2 s, median), M4's share of the adverse roll (1 - the
inertia_only cell's median adverse roll over the full cell's, for the same agent and
episodes), peak |M4x| against the peak aerodynamic roll moment (medians), and the
antisymmetric command rate (RMS over the hold window and over the episode, median).

    python scripts/m4_experiment.py                       # the whole table (~30 min)
    python scripts/m4_experiment.py --episodes 10 --aircraft gull_wing   # a quick look

Writes ``--out``/m4_experiment.json (every episode's figures), ``--out``/table.md and
the figure ``--figure`` (roll, aerodynamic roll moment and M4x over the first 3 s of a
turn, lqr and pid on the full and the inertia_only model).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

ENV_ID = "MorphingGullWing-v1"
ROWS = ("trim_hold", "paper_antisymmetric", "pid", "lqr", "lqr_inertia_only")
MODELS = ("full", "inertia_only", "rigid")
AIRCRAFT = ("gull_wing", "gull_wing_max_m4")


def make_row(row: str, env, models: dict):
    from agents.controllers import make_controller

    if row in models:
        from agents.policies import SB3Policy

        return SB3Policy(models[row], env=env)
    if row == "lqr_inertia_only":
        return make_controller("lqr", env, model="inertia_only")
    return make_controller(row, env)


def cell(row, model, aircraft, episodes, seed, models):
    import gymnasium as gym

    import morphgym  # noqa: F401
    from agents.evaluation import run_episodes

    kw = {}
    if row in models:  # a learned row flies its own env settings (control rate, actions, ...)
        from agents.policies import sidecars

        kw.update(sidecars(models[row])[1]["env_kwargs"])
    kw.update(actuation="antisymmetric", model=model, aircraft=aircraft, step_diagnostics=True)
    env = gym.make(ENV_ID, **kw)
    agent = make_row(row, env, models)
    eps, _ = run_episodes(agent, env, episodes, seed)
    env.close()
    return eps


def summarise(eps: list[dict]) -> dict:
    from agents.metrics import aggregate

    a = aggregate(eps)

    def med(k):
        v = np.array([e.get(k, math.nan) for e in eps], float)
        v = v[np.isfinite(v)]
        return float(np.median(v)) if v.size else math.nan

    return {
        "strict_success_rate": a["strict_success_rate"],
        "strict_success_ci95": a["strict_success_ci95"],
        "adverse_roll_deg": med("adverse_roll_deg"),
        "peak_M4_roll_Nm": med("peak_M4_roll_Nm"),
        "peak_aero_roll_Nm": med("peak_aero_roll_Nm"),
        "anti_cmd_rate_rms_deg_s": med("anti_cmd_rate_rms_deg_s"),
        "anti_cmd_rate_rms_episode_deg_s": med("anti_cmd_rate_rms_episode_deg_s"),
        "stop_contact_episodes": a["stop_contact_episodes"],
        "n_episodes": a["n_episodes"],
    }


def m4_share(full: dict, inertia: dict) -> float:
    """1 - adverse roll without M4 / with it (medians; NaN below 0.1 deg of roll)."""
    f, i = full["adverse_roll_deg"], inertia["adverse_roll_deg"]
    if not (math.isfinite(f) and math.isfinite(i)) or f < 0.1:
        return math.nan
    return 1.0 - i / f


def table(res: dict, rows, aircraft) -> str:
    lines = []
    for ac in aircraft:
        lines += [f"### {ac}", "",
                  "| agent | model | strict (95 % CI) | adverse roll deg | M4 share | "
                  "peak abs M4x / aero Nm | anti rate RMS hold / episode deg/s | at stop |",
                  "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in rows:
            for m in MODELS:
                c = res.get(ac, {}).get(r, {}).get(m)
                if c is None:
                    continue
                lo, hi = c["strict_success_ci95"]
                share = ""
                if m == "full" and "inertia_only" in res[ac][r]:
                    s = m4_share(c, res[ac][r]["inertia_only"])
                    share = "-" if math.isnan(s) else f"{s:.0%}"
                lines.append(
                    f"| {r} | {m} | {c['strict_success_rate']:.0%} ({lo:.0%}-{hi:.0%}) | "
                    f"{c['adverse_roll_deg']:.2f} | {share} | {c['peak_M4_roll_Nm']:.1f} / "
                    f"{c['peak_aero_roll_Nm']:.1f} | {c['anti_cmd_rate_rms_deg_s']:.1f} / "
                    f"{c['anti_cmd_rate_rms_episode_deg_s']:.1f} | "
                    f"{c['stop_contact_episodes']} |"
                )
        lines.append("")
    return "\n".join(lines)


def figure(path: str, aircraft: str, seed: int) -> None:
    """Roll, aerodynamic roll moment and M4x over the first 3 s of a 90 deg turn."""
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import morphgym  # noqa: F401
    from agents.controllers import make_controller

    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for j, model in enumerate(("full", "inertia_only")):
        for name in ("lqr", "pid"):
            env = gym.make(ENV_ID, actuation="antisymmetric", model=model, aircraft=aircraft,
                           step_diagnostics=True)  # fmt: skip
            c = make_controller(name, env)
            obs, info = env.reset(seed=seed, options={"heading_change_deg": 90.0})
            c.reset(obs, info)
            t0 = env.unwrapped.turn_start
            t, roll, la, m4 = [], [], [], []
            while True:
                obs, _, term, trunc, info = env.step(c(obs, info))
                if info["t"] > t0 + 3.0 or term or trunc:
                    break
                if info["t"] >= t0:
                    t.append(info["t"] - t0)
                    roll.append(math.degrees(info["roll"]))
                    la.append(float(info["M_aero_b"][0]))
                    m4.append(float(info["M4"][0]))
            env.close()
            ax[0, j].plot(t, roll, label=name)
            ax[1, j].plot(t, la, label=name)
            ax[2, j].plot(t, m4, label=name)
        ax[0, j].set_title(f"{aircraft}, model={model}: a right turn of 90 deg")
        ax[0, j].set_ylabel("roll (deg)")
        ax[1, j].set_ylabel("aerodynamic roll moment (N m)")
        ax[2, j].set_ylabel("M4x (N m)")
        ax[2, j].set_xlabel("t from the turn's start (s)")
        for a in ax[:, j]:
            a.grid(alpha=0.3)
            a.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    from agents.metrics import SEED_SETS
    from morphgym.aircraft import load_aircraft

    p = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    p.add_argument("--rows", nargs="*", default=list(ROWS), metavar="ROW",
                   help=f"controller rows, of {', '.join(ROWS)} (default: all; none with "
                   "a bare --rows)")  # fmt: skip
    p.add_argument(
        "--aircraft",
        nargs="*",
        default=list(AIRCRAFT),
        metavar="NAME",
        help=f"bundled aircraft, of {', '.join(AIRCRAFT)} (default: both)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=SEED_SETS["test"][1],
        help="episodes per cell (default: the test set's 100)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=SEED_SETS["test"][0],
        help="first episode seed (default: the test set's 100000)",
    )
    p.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                   help="a learned row: its name and SB3 .zip; repeatable")  # fmt: skip
    p.add_argument(
        "--out",
        default=os.path.join(ROOT, "agents", "results", "m4"),
        help="directory of m4_experiment.json and table.md",
    )
    p.add_argument(
        "--figure",
        default=os.path.join(ROOT, "docs", "figures", "m4_turn.png"),
        help='the lqr/pid roll-in figure ("" for none)',
    )
    a = p.parse_args(argv)
    for m in a.model:
        name, _, path = m.partition("=")
        if not name or not path.endswith(".zip") or not os.path.exists(path):
            p.error(f"--model {m!r}: expected NAME=PATH with PATH an existing SB3 .zip")
    models = dict(m.split("=", 1) for m in a.model)
    if a.episodes < 1:
        p.error(f"--episodes {a.episodes}: must be >= 1")
    rows = list(a.rows) + [r for r in models if r not in a.rows]
    aircraft = []
    for ac in a.aircraft:
        try:
            load_aircraft(ac)
            aircraft.append(ac)
        except Exception as e:  # noqa: BLE001  (a bundled aircraft not there yet)
            print(f"m4_experiment: skipping aircraft {ac!r}: {e}", file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)
    res: dict = {}
    raw: dict = {}
    for ac in aircraft:
        for r in rows:
            for m in MODELS:
                t0 = time.time()
                eps = cell(r, m, ac, a.episodes, a.seed, models)
                res.setdefault(ac, {}).setdefault(r, {})[m] = summarise(eps)
                raw.setdefault(ac, {}).setdefault(r, {})[m] = eps
                c = res[ac][r][m]
                print(f"{ac} {r} {m}: strict {c['strict_success_rate']:.0%}, adverse roll "
                      f"{c['adverse_roll_deg']:.2f} deg ({time.time() - t0:.0f} s)",
                      flush=True)  # fmt: skip
    from agents.evaluation import clean

    cmd = "python scripts/m4_experiment.py " + shlex.join(
        argv if argv is not None else sys.argv[1:]
    )
    with open(os.path.join(a.out, "m4_experiment.json"), "w") as f:
        json.dump(clean({"command": cmd.strip(), "env_id": ENV_ID, "seed": a.seed,
                         "episodes": a.episodes, "summary": res, "episodes_raw": raw}), f,
                  indent=1)  # fmt: skip
    md = table(res, rows, aircraft)
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write(f"Command: `{cmd.strip()}`\n\n{md}")
    print(md)
    if aircraft and a.figure:
        os.makedirs(os.path.dirname(a.figure), exist_ok=True)
        figure(a.figure, aircraft[-1], a.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
