"""Training with Stable-Baselines3: the logic behind train.py.

:func:`resolve` merges the YAML entry of the env id (agents/hyperparams/{algo}.yml,
rl-baselines3-zoo format) with the command line's overrides; :func:`train_sb3` builds
the vector env, the model and the callbacks, trains, and saves the run directory
(config.yml, args.yml, command.txt, model.zip, vecnormalize.pkl, best_model/,
checkpoints/, tb/, monitor/, timing.yml).
"""

from __future__ import annotations

import math
import os
import shlex
import sys
import time

import yaml

from agents.config import load_hyperparams, parse_kv
from agents.files import ALGOS, algo_class

# the algorithms --bc warm-starts (agents/bc.py: PPO's actor and value, SAC's actor and
# critics)
BC_ALGOS = ("ppo", "sac")

__all__ = ["ALGOS", "BC_ALGOS", "resolve", "run_dir_for", "train_sb3"]


def _eval_kwargs_string(s):
    """rl-zoo's string-valued entries (policy_kwargs, normalize) are Python dict
    expressions; evaluated with only dict and the activation classes in scope."""
    if not isinstance(s, str):
        return s
    import torch.nn as nn

    return eval(s, {"__builtins__": {}}, {"dict": dict, "nn": nn})  # noqa: S307


# the hyperparameters that take rl-zoo's "lin_<x>" (kept as the string in config.yml)
SCHEDULED = ("learning_rate", "clip_range")


def linear_schedule(key: str, v: str):
    """rl-zoo's ``lin_<x>``: a value falling linearly from x at the start of training to 0
    at its end (SB3's ``LinearSchedule`` of the progress remaining); any other string is a
    ValueError naming ``key``."""
    from stable_baselines3.common.utils import LinearSchedule

    x = None
    if v.startswith("lin_"):
        try:
            x = float(v[4:])
        except ValueError:
            x = None
    if x is None or not math.isfinite(x) or x <= 0.0:
        raise ValueError(f"{key}={v!r}: expected a number or 'lin_<x>' with x > 0")
    return LinearSchedule(x, 0.0, 1.0)


def resolve(args) -> tuple[dict, dict, dict]:
    """(hyperparameters for the SB3 constructor, VecNormalize kwargs or None, env kwargs)."""
    hp = load_hyperparams(args.algo, args.env, args.conf_file)
    hp.update(parse_kv(args.hyperparams, "--hyperparams"))
    env_kwargs = dict(hp.pop("env_kwargs", {}) or {})
    env_kwargs.update(parse_kv(args.env_kwargs, "--env-kwargs"))
    n_envs = int(hp.pop("n_envs", 1))
    # not SB3 arguments: the env wrapper (rl-zoo's key); train.py knows ScaleAction only
    args.action_scale = hp.pop("action_scale", None)
    wrappers = hp.pop("env_wrapper", None) or []
    for w in wrappers if isinstance(wrappers, list) else [wrappers]:
        name, kw = (w, {}) if isinstance(w, str) else next(iter(w.items()))
        if name != "agents.sb3.ScaleAction":
            raise ValueError(f"env_wrapper {name!r}: train.py supports agents.sb3.ScaleAction")
        args.action_scale = (kw or {}).get("scale", 0.25)
    n_timesteps = int(float(hp.pop("n_timesteps", 100000)))
    norm = hp.pop("normalize", False)
    norm = _eval_kwargs_string(norm)
    if norm is True:
        norm = {}
    if "policy_kwargs" in hp:
        hp["policy_kwargs"] = _eval_kwargs_string(hp["policy_kwargs"])
    for k in SCHEDULED:
        if isinstance(hp.get(k), str):
            linear_schedule(k, hp[k])  # a bad string: a ValueError before the run directory
    if args.n_envs is None:
        args.n_envs = n_envs
    if args.timesteps is None:
        args.timesteps = n_timesteps
    return hp, (norm if norm is not False else None), env_kwargs


def run_dir_for(args, env_kwargs) -> str:
    if args.resume:
        return args.resume
    name = args.run_name or (
        f"{args.algo}_{env_kwargs.get('actuation', 'independent')}"
        f"{'_' + env_kwargs['model'] if 'model' in env_kwargs else ''}_s{args.seed}"
    )
    path = os.path.join(args.log_dir, name)
    if os.path.exists(path):
        i = 1
        while os.path.exists(f"{path}_{i}"):
            i += 1
        path = f"{path}_{i}"
    return path


def _sac_warm_critic(model, obs, rew, ends, tr, scale, args) -> dict:
    """SAC after the clone (agents/bc.py, module docstring step 4): every recorded
    transition (the controller's, then the clone's DAgger flights, with the actions
    actually flown) goes into the replay buffer, the critics are fitted to the clone
    with the actor frozen (``--bc-critic-steps`` TD updates after a Monte Carlo
    start), and learning_starts is set to 0: SAC's random-action warm-up would only
    add uniform noise to a buffer that already holds the clone's experience."""
    import numpy as np

    from agents.bc import discounted_returns, fit_sac_critic, prefill_replay

    cap = model.replay_buffer.buffer_size * model.replay_buffer.n_envs
    if len(obs) > cap:
        raise ValueError(f"--bc: {len(obs)} recorded transitions do not fit the replay buffer "
                         f"({cap}); raise buffer_size or lower --bc-steps")  # fmt: skip
    flown = np.concatenate([t["flown"] for t in tr])
    nxt = np.concatenate([t["next_obs"] for t in tr])
    term = np.concatenate([t["terminated"] for t in tr])
    n = prefill_replay(model, obs, flown, rew, nxt, term, scale)
    vn = model.get_vec_normalize_env()
    r = vn.normalize_reward(rew) if vn is not None else rew
    G = discounted_returns(r, ends, model.gamma)
    fit = fit_sac_critic(model, G[:n], args.bc_critic_steps, seed=args.seed)
    model.learning_starts = 0
    return {"replay_prefilled": n, **fit, "learning_starts": 0}


def train_sb3(args) -> str:
    import torch

    torch.set_num_threads(args.threads)
    env_threads = getattr(args, "env_threads", 1)
    if env_threads is not None:
        # the batched env's rows run in numba's thread pool: with one thread per core
        # busy elsewhere its parallel step waits on a thread that has no core (measured
        # on 2 cores beside another job: 8,000 env steps/s with 2 threads, 45,000 with 1)
        import numba

        numba.set_num_threads(min(env_threads, numba.config.NUMBA_NUM_THREADS))
    from stable_baselines3.common.callbacks import (
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )

    from agents.files import describe_env, load_model, read_run_args, resume_point
    from agents.sb3 import MorphingLogCallback, make_vec_env, normalize, resolve_vec

    if args.resume:
        old = read_run_args(args.resume)  # a damaged or foreign args.yml: one line
        for k in ("algo", "env", "seed", "env_kwargs", "hyperparams", "conf_file", "n_envs"):
            setattr(args, k, old.get(k))
        if args.timesteps is None:
            args.timesteps = old.get("timesteps")
    hp, norm, env_kwargs = resolve(args)
    cls = algo_class(args.algo)  # tqc without sb3-contrib: one line, before the run directory
    if args.bc and not args.resume and env_kwargs.get("action_mode", "absolute") != "absolute":
        raise SystemExit(
            f"--bc {args.bc}: needs action_mode='absolute' (the controllers' actions are "
            f"absolute commands; the env kwargs have action_mode="
            f"{env_kwargs['action_mode']!r}): pass --env-kwargs action_mode=absolute"
        )
    # not SB3 arguments: the options of agents/sac.py's SAC (smoothness terms, averaged
    # actor), each checked here (a bad value: a ValueError before the run directory; the
    # checked value is recorded) and set on the model after construction
    from agents.sac import SAC_OPTION_CHECKS

    sac_options = {}
    for key, check in SAC_OPTION_CHECKS.items():
        value = hp.pop(key, None)
        if value is None:
            continue
        if args.algo != "sac":
            raise ValueError(f"{key}={value!r}: a SAC hyperparameter (--algo sac, not "
                             f"{args.algo})")  # fmt: skip
        sac_options[key] = check(value)
    run = run_dir_for(args, env_kwargs)
    os.makedirs(run, exist_ok=True)
    anchored = args.algo == "sac" and args.bc and args.bc_anchor > 0 and not args.resume
    if anchored or sac_options:
        from agents.sac import regularized_sac

        # SAC with its actor anchored to the clone and/or smoothed (agents/sac.py)
        cls = regularized_sac()

    import gymnasium as gym

    probe = gym.make(args.env, **env_kwargs)  # bad env kwargs: a ValueError here, not in a worker
    env_spec = describe_env(probe)  # what eval.py checks a saved policy against
    probe.close()
    scale = args.action_scale
    venv = make_vec_env(
        args.n_envs, env_kwargs, args.seed, args.vec, os.path.join(run, "monitor"), args.env, scale
    )
    # the evaluation env is wrapped as the training env (SB3 syncs VecNormalize down matching
    # wrapper chains): the batched adapter for a batched run, else a DummyVecEnv
    eval_vec = "batched" if resolve_vec(args.vec, args.n_envs, args.env) == "batched" else "dummy"
    eval_env = make_vec_env(1, env_kwargs, args.seed + 10_000, eval_vec, None, args.env, scale)
    # the newest good checkpoint or model.zip; damaged newer ones are skipped, named
    resumed = resume_point(run, args.algo, norm is not None) if args.resume else None
    if args.resume and resumed is None:
        raise ValueError(f"--resume {args.resume!r}: no checkpoint or model.zip in it")
    v = venv
    while hasattr(v, "venv") and type(v).__name__ not in ("SubprocVecEnv", "DummyVecEnv"):
        v = v.venv
    args.vec_used = type(v).__name__
    if norm is not None:
        venv = normalize(venv, resumed[1] if resumed and resumed[1] else None, True, **norm)
        eval_env = normalize(eval_env, None, False, **norm)
    if resumed:
        model = load_model(
            cls, resumed[0], env=venv, device=args.device, tensorboard_log=os.path.join(run, "tb")
        )
        print(f"resuming from {resumed[0]} at {model.num_timesteps} steps", flush=True)
    else:
        model = cls(
            env=venv,
            seed=args.seed,
            verbose=args.verbose,
            device=args.device,
            tensorboard_log=os.path.join(run, "tb"),
            **{k: linear_schedule(k, v) if k in SCHEDULED and isinstance(v, str) else v
               for k, v in hp.items()},
        )  # fmt: skip

    # on a resumed run too, from its args.yml (an averaged actor resumes from the saved one)
    for key, value in sac_options.items():
        getattr(model, f"set_{key}")(value)
    bc = None
    if args.bc and not resumed:
        import numpy as np

        from agents.bc import collect, model_actor, pretrain

        t_bc = time.time()
        sac = args.algo == "sac"  # off-policy: keep the transitions for the replay buffer
        obs, act, rew, ends, *tr = collect(args.bc, env_kwargs, args.bc_steps, args.seed + 20_000,
                                           args.env, transitions=sac)  # fmt: skip
        bc = {"controller": args.bc, "steps": args.bc_steps,
              **pretrain(model, obs, act, rew, ends, scale, seed=args.seed)}  # fmt: skip
        # DAgger: the clone flies, the controller labels the states it visits; all the
        # data so far is refitted each round (the critic on the clone's own returns).
        # SAC's clone flies with its exploration noise (agents.bc.model_actor)
        for k in range(args.bc_dagger):
            o2, a2, r2, e2, *t2 = collect(args.bc, env_kwargs, args.bc_steps, args.seed + 30_000
                                          + 1000 * k, args.env, model_actor(model, scale, not sac),
                                          transitions=sac)  # fmt: skip
            obs, act = np.concatenate([obs, o2]), np.concatenate([act, a2])
            rew, ends = np.concatenate([rew, r2]), np.concatenate([ends, e2])
            tr += t2
            fit = pretrain(model, obs, act, rew, ends, scale, seed=args.seed + k + 1,
                           keep_stats=True)  # fmt: skip
            bc[f"dagger_{k + 1}"] = {**fit, "clone_return_per_step": float(r2.mean())}
        if sac:
            bc.update(_sac_warm_critic(model, obs, rew, ends, tr, scale, args))
            if hasattr(model, "set_anchor"):
                model.set_anchor(args.bc_anchor)
                bc["anchor_weight"] = args.bc_anchor
        bc["wall_s"] = time.time() - t_bc
        print(f"behaviour cloning of {args.bc}: {bc}", flush=True)
        model.save(os.path.join(run, "bc_model"))  # the clone alone, before PPO/SAC
        if norm is not None:
            model.get_vec_normalize_env().save(os.path.join(run, "bc_model_vecnormalize.pkl"))
    config = {
        "algo": args.algo,
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "hyperparams": {**hp, **sac_options},
        "normalize": norm,
        "n_envs": args.n_envs,
        "action_scale": scale,
        "vec": args.vec_used,
        "bc": bc,
        **env_spec,
    }
    if not resumed:
        with open(os.path.join(run, "config.yml"), "w") as f:
            yaml.safe_dump(config, f, sort_keys=False)
    with open(os.path.join(run, "args.yml"), "w") as f:
        yaml.safe_dump(vars(args), f, sort_keys=False)
    with open(os.path.join(run, "command.txt"), "a") as f:
        f.write(shlex.join([sys.executable, *sys.argv]) + "\n")

    save_freq = max(args.save_freq // args.n_envs, 1)
    eval_freq = max(args.eval_freq // args.n_envs, 1)

    from stable_baselines3.common.callbacks import BaseCallback

    class SaveVecNormalizeOnBest(BaseCallback):
        def _on_step(self) -> bool:
            if norm is not None:
                model.get_vec_normalize_env().save(
                    os.path.join(run, "best_model", "vecnormalize.pkl")
                )
            return True

    cbs = [
        MorphingLogCallback(flight_metrics=getattr(args, "flight_metrics", False)),
        CheckpointCallback(
            save_freq,
            os.path.join(run, "checkpoints"),
            name_prefix="model",
            save_vecnormalize=norm is not None,
        ),
    ]
    if args.eval_episodes > 0:
        cbs.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=args.eval_episodes,
                eval_freq=eval_freq,
                best_model_save_path=os.path.join(run, "best_model"),
                log_path=os.path.join(run, "eval"),
                deterministic=True,
                callback_on_new_best=SaveVecNormalizeOnBest(),
                verbose=args.verbose,
            )
        )
    steps0 = model.num_timesteps if resumed else 0
    remaining = args.timesteps - steps0
    t0 = time.time()
    if remaining > 0:
        try:
            model.learn(
                remaining,
                callback=CallbackList(cbs),
                progress_bar=args.progress,
                reset_num_timesteps=not resumed,
                tb_log_name=args.algo,
            )
        except KeyboardInterrupt:  # Ctrl-C or SIGINT: keep what was learned
            print("interrupted: saving the model", flush=True)
    remaining = model.num_timesteps - steps0
    wall = time.time() - t0
    model.save(os.path.join(run, "model.zip"))
    if norm is not None:
        model.get_vec_normalize_env().save(os.path.join(run, "vecnormalize.pkl"))
    with open(os.path.join(run, "timing.yml"), "a") as f:
        yaml.safe_dump(
            [
                {
                    "steps": int(max(remaining, 0)),
                    "wall_s": round(wall, 1),
                    "steps_per_s": round(max(remaining, 0) / max(wall, 1e-9), 1),
                    "total_steps": int(model.num_timesteps),
                }
            ],
            f,
        )
    venv.close()
    eval_env.close()
    print(f"run directory: {run}  ({int(max(remaining, 0))} steps in {wall:.0f} s)", flush=True)
    return run
