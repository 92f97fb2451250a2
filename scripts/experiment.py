"""The adverse-roll experiment: classical controllers against learned policies.

On the antisymmetric layout, evaluated on the full model, in two settings (90 deg
turns with a random sign, and the env's default +-[30, 120] deg distribution):

- trim_hold, pid and shaped (agents.controllers);
- PPO and SAC trained on the full model (from scratch, and warm-started from
  ``pid``: rows ppo_bc and sac_bc);
- PPO trained on ``model="inertia_only"`` (no moving CM, no M3/M4), evaluated on
  the full model;

each RL row over ``--seeds`` training seeds (mean +- std of the per-seed figures).

    python scripts/experiment.py                      # evaluate what runs/ holds
    python scripts/experiment.py --train --timesteps 300000   # train missing runs first
    python scripts/experiment.py --rows pid shaped --episodes 20

A run is ``runs/{algo}_antisymmetric[_inertia_only]_s{seed}`` (train.py's default
name); its model.zip (the last one trained) is evaluated, else its EvalCallback best model.
Rows whose runs are missing are reported as missing, never filled in. Raw results:
``--out``/{row}.json (every episode) and ``--out``/table.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

CLASSICAL = ("trim_hold", "pid", "shaped")
# the behaviour-cloning warm start of train.py --bc (agents/bc.py): 60k steps of pid, then
# 3 DAgger rounds of 60k steps (the clone flies, pid labels), then 8192 PPO steps. pid's
# antisymmetric gull commands reach +-0.7, so that channel's action scale is 0.75 (the
# others keep the YAML's 0.25), with less exploration noise and gentler PPO updates
BC_ARGS = [
    "--bc", "pid", "--bc-steps", "60000", "--bc-dagger", "3", "--n-envs", "8", "--vec",
    "batched", "--eval-episodes", "0", "--timesteps", "8192",
    "--hyperparams", "learning_rate=1e-4", "clip_range=0.1", "n_epochs=5", "env_wrapper=None",
    "action_scale=[0.75,0.25,0.25,0.25]",
    "policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)",
]  # fmt: skip
# SAC's warm start (train.py --algo sac --bc, agents/bc.py): 30k steps of pid, then 3 DAgger
# rounds of 30k steps flown by the clone with its exploration noise; the actor's mean fitted
# to pid and its log-std head set to log_std_init (-2.5); all 120k recorded transitions in
# the replay buffer and the twin critics fitted to the clone on them, actor frozen (a Monte
# Carlo start, then 5000 TD updates); then SAC_STEPS SAC steps on 8 batched envs (one
# gradient step per 16 env steps) with a low learning rate, a small fixed entropy
# coefficient and the actor anchored to the clone (train.py --bc-anchor, default 1:
# agents.bc.anchored_sac), so that SAC refines the clone rather than re-explores. Without
# the anchor (plain SAC after the same warm start) every one of 10 episodes failed after
# 16k steps, with learning_rate 3e-5 and 1 gradient step per 8 env steps as with 1e-5 and
# 1 per 16 (the first try's clone alone, bc_model.zip, succeeded in 9 of 10)
SAC_STEPS = 16384
SAC_BC_ARGS = [
    "--bc", "pid", "--bc-steps", "30000", "--bc-dagger", "3", "--bc-critic-steps", "5000",
    "--n-envs", "8", "--vec", "batched", "--eval-episodes", "0", "--timesteps", str(SAC_STEPS),
    "--hyperparams", "learning_rate=1e-5", "ent_coef=0.005", "train_freq=2",
    "gradient_steps=1", "batch_size=256", "env_wrapper=None",
    "action_scale=[0.75,0.25,0.25,0.25]",
    "policy_kwargs=dict(net_arch=[128, 128], log_std_init=-2.5)",
]  # fmt: skip
# row: (algorithm, env kwargs of training, extra train.py arguments, run-name stem)
RL = {
    "ppo": ("ppo", {}, [], "ppo"),
    "sac": ("sac", {}, [], "sac"),
    "ppo_inertia_only": ("ppo", {"model": "inertia_only"}, [], "ppo"),
    "ppo_bc": ("ppo", {}, BC_ARGS, "ppo_bc"),
    "ppo_bc_inertia_only": ("ppo", {"model": "inertia_only"}, BC_ARGS, "ppo_bc"),
    "sac_bc": ("sac", {}, SAC_BC_ARGS, "sac_bc"),
}
SETTINGS = {"turn90": {"heading_change_deg": (90.0, 90.0)}, "default": {}}
BASE = {"actuation": "antisymmetric", "model": "full"}
KEYS = (
    "success_rate",
    "heading_rmse_deg",
    "adverse_roll_deg",
    "time_to_5deg_s",
    "altitude_loss_m",
    "peak_beta_deg",
    "anti_cmd_rate_peak_deg_s",
    "sym_gull_use_deg",
    "ruddervon_use_deg",
)


def run_dir(runs, row, seed):
    _, kw, _, stem = RL[row]
    suffix = "_inertia_only" if kw.get("model") == "inertia_only" else ""
    return os.path.join(runs, f"{stem}_antisymmetric{suffix}_s{seed}")


def model_of(run):
    # the final (or newest checkpointed) model, else the EvalCallback's best
    for p in (os.path.join(run, "model.zip"), os.path.join(run, "best_model", "best_model.zip")):
        if os.path.exists(p):
            return p
    return None


def train(runs, row, seed, timesteps):
    algo, kw, extra, _ = RL[row]
    cmd = [
        sys.executable,
        os.path.join(ROOT, "train.py"),
        "--algo",
        algo,
        "--seed",
        str(seed),
        "--timesteps",
        str(timesteps),
        "--log-dir",
        runs,
        "--no-progress",
    ]
    run = run_dir(runs, row, seed)
    cmd += ["--run-name", os.path.basename(run), *extra]
    if kw:
        cmd += ["--env-kwargs"] + [f"{k}={v}" for k, v in kw.items()]
    if os.path.isdir(run):  # an interrupted run continues from its newest checkpoint
        cmd = [
            sys.executable,
            os.path.join(ROOT, "train.py"),
            "--resume",
            run,
            "--timesteps",
            str(timesteps),
            "--no-progress",
        ]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)


def mean_std(values):
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return None, None
    return float(v.mean()), float(v.std(ddof=0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--rows",
        nargs="*",
        default=list(CLASSICAL) + list(RL),
        help=f"rows: {', '.join(CLASSICAL + tuple(RL))}",
    )
    ap.add_argument("--settings", nargs="*", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--episodes", type=int, default=100, help="episodes per agent and setting")
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2], help="training seeds")
    ap.add_argument("--runs", default=os.path.join(ROOT, "runs"), help="train.py run directories")
    ap.add_argument("--train", action="store_true", help="train (or resume) the missing runs")
    ap.add_argument("--timesteps", type=int, default=300_000, help="with --train: per run")
    ap.add_argument("--out", default=os.path.join(ROOT, "agents", "results"))
    ap.add_argument("--eval-seed", type=int, default=1000, help="first episode seed")
    a = ap.parse_args(argv)
    for r in a.rows:
        if r not in CLASSICAL and r not in RL:
            ap.error(f"--rows {r!r}: allowed: {', '.join(CLASSICAL + tuple(RL))}")
    if a.episodes < 1:
        ap.error(f"--episodes {a.episodes}: must be >= 1")
    from agents.evaluation import clean, evaluate

    os.makedirs(a.out, exist_ok=True)
    table = []
    for row in a.rows:
        t0 = time.time()
        result = {
            "row": row,
            "episodes_per_agent": a.episodes,
            "eval_seed": a.eval_seed,
            "base_env_kwargs": BASE,
            "settings": {},
        }
        if row in CLASSICAL:
            for s in a.settings:
                kw = dict(BASE, **SETTINGS[s])
                res = evaluate([f"controller:{row}"], a.episodes, a.eval_seed, kw, False)
                result["settings"][s] = {"per_seed": [res[row]], "seeds": None}
        else:
            seeds_done = []
            for seed in a.seeds:
                run = run_dir(a.runs, row, seed)
                if a.train and not os.path.exists(os.path.join(run, "model.zip")):
                    train(a.runs, row, seed, a.timesteps)
                if model_of(run) is not None:
                    seeds_done.append((seed, model_of(run)))
            if not seeds_done:
                print(f"{row}: no trained runs under {a.runs}; row missing", flush=True)
                result["missing"] = True
            for s in a.settings:
                per = []
                for seed, path in seeds_done:
                    kw = dict(BASE, **SETTINGS[s])  # evaluated on the full model
                    res = evaluate([f"model:{path}"], a.episodes, a.eval_seed, kw, False)
                    r = next(iter(res.values()))
                    r["training_seed"] = seed
                    r["model_path"] = os.path.relpath(path, ROOT)
                    per.append(r)
                result["settings"][s] = {"per_seed": per, "seeds": [x[0] for x in seeds_done]}
        for d in result["settings"].values():
            d["summary"] = {k: mean_std([p[k] for p in d["per_seed"]]) for k in KEYS}
        result["wall_s"] = round(time.time() - t0, 1)
        with open(os.path.join(a.out, f"{row}.json"), "w") as f:
            json.dump(clean(result), f, indent=1)
        table.append(result)
        print(f"{row}: done in {result['wall_s']} s", flush=True)

    lines = [
        "| row | setting | seeds | success | heading RMSE (deg) | adverse roll (deg) |"
        " t to 5 deg (s) | altitude loss (m) | peak anti-gull rate (deg/s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def ms(x, f="{:.1f}", pct=False):
        m, sd = x
        if m is None:
            return "-"
        if pct:
            return f"{100 * m:.0f}%" + (f" +- {100 * sd:.0f}" if sd else "")
        return f.format(m) + (" +- " + f.format(sd) if sd else "")

    for r in table:
        for s, d in r["settings"].items():
            n = len(d["per_seed"])
            seeds = "-" if d["seeds"] is None else str(n)
            if n == 0:
                lines.append(f"| {r['row']} | {s} | 0 | not run | | | | | |")
                continue
            sm = d["summary"]
            lines.append(
                f"| {r['row']} | {s} | {seeds} | {ms(sm['success_rate'], pct=True)} | "
                f"{ms(sm['heading_rmse_deg'])} | {ms(sm['adverse_roll_deg'], '{:.2f}')} | "
                f"{ms(sm['time_to_5deg_s'])} | {ms(sm['altitude_loss_m'])} | "
                f"{ms(sm['anti_cmd_rate_peak_deg_s'])} |"
            )
    md = "\n".join(lines) + "\n"
    path = os.path.join(a.out, "table.md") if set(a.rows) >= set(CLASSICAL) | set(RL) else None
    path = path or os.path.join(a.out, f"table_{'_'.join(a.rows)}.md")
    with open(path, "w") as f:
        f.write(
            f"{a.episodes} episodes per agent and setting, episode seeds from "
            f"{a.eval_seed}; antisymmetric layout, full model.\n\n" + md
        )
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
