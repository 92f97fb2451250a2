"""Train PPO, SAC or TQC on MorphingGullWing-v0/v1 (rl-baselines3-zoo style).

Examples::

    python train.py --algo ppo --timesteps 200000 --n-envs 2 --seed 0
    python train.py --algo sac --env-kwargs actuation=independent
    python train.py --algo ppo --resume runs/ppo_antisymmetric_s0
    python train.py --backend rllib --timesteps 20000        # Ray RLlib PPO

Hyperparameters come from agents/hyperparams/{algo}.yml (the env id's entry,
the same file ``rl_zoo3 train --conf-file`` reads); ``--hyperparams k=v``
overrides single entries and ``--env-kwargs k=v`` the env kwargs. Each run
directory holds config.yml (the resolved hyperparameters and env kwargs),
args.yml, command.txt, model.zip (final), vecnormalize.pkl, best_model/ (the
EvalCallback's best, with its vecnormalize.pkl), checkpoints/, tb/ (TensorBoard)
and monitor/.
"""

from __future__ import annotations

import argparse
import sys

from agents.config import HYPER_DIR, latest_checkpoint, load_hyperparams, parse_kv  # noqa: F401
from agents.sb3 import ENV_ID
from agents.training import ALGOS, BC_ALGOS, resolve, run_dir_for, train_sb3  # noqa: F401


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description="Train PPO or SAC (Stable-Baselines3) or TQC (sb3-contrib) on "
        "MorphingGullWing-v0/v1, or PPO with Ray RLlib. Hyperparameters: "
        "agents/hyperparams/{algo}.yml, keyed by env id.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--algo", choices=ALGOS, default="ppo", help="learning algorithm")
    p.add_argument("--env", default=ENV_ID, help="registered env id")
    p.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="total env steps (default: n_timesteps of the YAML entry)",
    )
    p.add_argument(
        "--n-envs",
        type=int,
        default=None,
        help="parallel envs (default: n_envs of the YAML entry)",
    )
    p.add_argument(
        "--vec",
        choices=("auto", "batched", "subproc", "dummy"),
        default="auto",
        help="vector env: auto = the env's own batched env for --n-envs > 1 (one process, "
        "N aircraft per compiled call; SubprocVecEnv for an env id without one), else "
        "DummyVecEnv",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the model and the envs")
    p.add_argument(
        "--env-kwargs",
        nargs="*",
        metavar="KEY=VALUE",
        help="env kwargs over the YAML's, e.g. actuation=independent model=full",
    )
    p.add_argument(
        "--hyperparams",
        nargs="*",
        metavar="KEY=VALUE",
        help="hyperparameters over the YAML's, e.g. learning_rate=1e-4 or lin_3e-4",
    )
    p.add_argument(
        "--conf-file",
        default=None,
        help="a hyperparameter YAML other than agents/hyperparams/{algo}.yml",
    )
    p.add_argument("--log-dir", default="runs", help="parent of the run directories")
    p.add_argument(
        "--run-name",
        default=None,
        help="run directory name (default {algo}_{actuation}[_{model}]_s{seed})",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue a run from its newest checkpoint up to --timesteps total",
    )
    p.add_argument("--eval-freq", type=int, default=100_000, help="env steps between evaluations")
    p.add_argument(
        "--eval-episodes", type=int, default=5, help="episodes per evaluation (0: no EvalCallback)"
    )
    p.add_argument("--save-freq", type=int, default=100_000, help="env steps between checkpoints")
    p.add_argument(
        "--threads", type=int, default=1, help="torch threads (the env workers use the other core)"
    )
    p.add_argument(
        "--env-threads",
        type=int,
        default=1,
        help="numba threads of the batched env's step (more helps only on idle cores)",
    )
    p.add_argument("--device", default="cpu", help="torch device")
    p.add_argument(
        "--progress", action=argparse.BooleanOptionalAction, default=True, help="progress bar"
    )
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="SB3 verbosity")
    p.add_argument(
        "--flight-metrics",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="log every episode's flight figures (heading and bank RMSE, adverse roll, ...) to "
        "TensorBoard besides success, terminations and reward terms (slower: per-step "
        "bookkeeping of every env)",
    )
    p.add_argument(
        "--bc",
        default=None,
        choices=("pid", "shaped"),
        help="warm start: fit the new policy's mean action to this classical controller's "
        "actions first (agents/bc.py; not on --resume)",
    )
    p.add_argument(
        "--bc-steps", type=int, default=100_000, help="--bc: env steps of the controller recorded"
    )
    p.add_argument(
        "--bc-dagger",
        type=int,
        default=0,
        help="--bc: DAgger rounds after the first fit (the clone flies --bc-steps steps, the "
        "controller labels them, everything is refitted)",
    )
    p.add_argument(
        "--bc-critic-steps",
        type=int,
        default=5000,
        help="--bc with --algo sac: critic-only TD updates on the recorded transitions "
        "(actor frozen) before SAC starts",
    )
    p.add_argument(
        "--bc-anchor",
        type=float,
        default=1.0,
        help="--bc with --algo sac: weight of SAC's Q term against the pull of its mean "
        "action toward the clone's (agents.bc.anchored_sac, TD3+BC form; 0: plain SAC; a "
        "--resume continues as plain SAC)",
    )
    p.add_argument(
        "--backend",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3, or Ray RLlib PPO (pip install morphgym[rllib])",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="rllib: address of a running Ray cluster (ray start --head); "
        "default: a local instance",
    )
    p.add_argument(
        "--num-env-runners",
        type=int,
        default=1,
        help="rllib: env-runner processes (across the cluster)",
    )
    return p


def main(argv=None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    for name in ("timesteps", "n_envs", "eval_freq", "save_freq", "threads", "env_threads",
                 "num_env_runners", "bc_steps"):  # fmt: skip
        v = getattr(args, name)
        if v is not None and v < (0 if name == "eval_freq" else 1):
            p.error(f"--{name.replace('_', '-')} {v}: must be >= 1")
    if args.eval_episodes < 0:
        p.error(f"--eval-episodes {args.eval_episodes}: must be >= 0")
    if args.bc_anchor < 0:
        p.error(f"--bc-anchor {args.bc_anchor}: must be >= 0")
    if args.bc_critic_steps < 0:
        p.error(f"--bc-critic-steps {args.bc_critic_steps}: must be >= 0")
    if args.bc_dagger < 0:
        p.error(f"--bc-dagger {args.bc_dagger}: must be >= 0")
    if args.backend == "rllib" and args.algo != "ppo":
        p.error(f"--backend rllib: trains PPO only (not --algo {args.algo})")
    if args.bc and args.algo not in BC_ALGOS:
        p.error(f"--bc {args.bc}: with --algo {' or '.join(BC_ALGOS)} (not {args.algo})")
    try:
        if args.backend == "rllib":
            from agents.rllib import train_rllib

            train_rllib(args)
        else:
            train_sb3(args)
    except ValueError as e:
        p.error(str(e))
    return 0


if __name__ == "__main__":
    sys.exit(main())
