"""Behaviour-cloning warm start of an SB3 policy from a classical controller.

PPO from a random policy on MorphingGullWing-v0 first learns to stay inside the
altitude band (the alive reward), and turning comes late: the adverse M4 roll
makes the turn's first second a wrong-way roll whatever a random policy does. A
warm start gives the learner a policy that already turns and lets PPO spend its
steps on improving it. ``train.py --bc CONTROLLER --bc-steps N``:

1. runs the controller (:mod:`agents.controllers`) for N env steps on the
   training env's own settings (the same env kwargs, seeds apart from the
   training seeds), recording observations and actions;
2. sets the training VecNormalize's observation statistics to those of the
   recorded observations (so that the policy sees the same normalised inputs
   when PPO takes over);
3. fits the policy's mean action (the learner's action, before
   :class:`agents.sb3.ScaleAction`: the controller's action divided by the
   scale, clipped to [-1, 1]) by mean-squared error, and leaves the critic,
   the exploration noise and everything else as SB3 made them.

What the learner then does differently from the controller is PPO's: the
experiment reports both.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.controllers import make_controller


def collect(controller: str, env_kwargs: dict, steps: int, seed: int, env_id: str,
            actor=None):  # fmt: skip
    """(obs (m, n_obs) float32, actions (m, n_act) float64, rewards (m,), episode ends
    (m,) bool): ``steps`` env steps of the named controller, episodes seeded seed,
    seed + 1, ...

    ``actor``: obs -> env action. Given, it flies the episodes and the controller
    runs alongside on the same observations (its state follows the flown
    trajectory), labelling each visited state with its own action (DAgger)."""
    env = gym.make(env_id, **env_kwargs)
    obs_l, act_l, rew_l, end_l = [], [], [], []
    ep = 0
    while len(obs_l) < steps:
        obs, info = env.reset(seed=seed + ep)
        ctrl = make_controller(controller, env)
        ctrl.reset(obs, info)
        ep += 1
        done = False
        while not done and len(obs_l) < steps:
            a = np.asarray(ctrl(obs, info), dtype=np.float64)
            obs_l.append(np.asarray(obs, dtype=np.float32))
            act_l.append(a)
            fly = a if actor is None else np.asarray(actor(obs), dtype=np.float64)
            obs, r, te, tr, info = env.step(fly.astype(np.float32))
            done = te or tr
            rew_l.append(float(r))
            end_l.append(bool(done))
    env.close()
    end_l[-1] = True
    return np.array(obs_l), np.array(act_l), np.array(rew_l), np.array(end_l)


def model_actor(model, action_scale=None):
    """obs -> env action of an SB3 model (deterministic, through its VecNormalize's
    current statistics and the action scale), for :func:`collect`."""
    vn = model.get_vec_normalize_env()
    scale = None if action_scale is None else np.asarray(action_scale, np.float64)

    def act(obs):
        x = obs if vn is None else vn.normalize_obs(np.asarray(obs, np.float32)[None])[0]
        a, _ = model.predict(x, deterministic=True)
        a = np.clip(np.asarray(a, np.float64), -1.0, 1.0)
        return a if scale is None else a * scale

    return act


def pretrain(
    model, obs, actions, rewards=None, ends=None, action_scale=None, epochs: int = 20,
    batch: int = 256, lr: float = 1e-3, seed: int = 0, keep_stats: bool = False,
) -> dict:  # fmt: skip
    """Fit ``model.policy``'s mean action to ``actions`` at the normalised ``obs``
    (module docstring, steps 2-3) and, given ``rewards`` and episode ``ends``, a PPO
    critic to the controller's discounted returns (in VecNormalize's reward units,
    whose return statistics are set from the same episodes): without it the first
    PPO updates follow a random critic's advantages and undo the clone. Returns the
    fits' first and last epoch losses."""
    import torch

    gamma = float(getattr(model, "gamma", 0.99))
    vn = model.get_vec_normalize_env()
    r_scale = 1.0
    if vn is not None and not keep_stats:
        vn.obs_rms.mean = obs.astype(np.float64).mean(axis=0)
        vn.obs_rms.var = obs.astype(np.float64).var(axis=0)
        vn.obs_rms.count = float(len(obs))
        x = vn.normalize_obs(obs)
        if rewards is not None and vn.norm_reward:
            # VecNormalize divides rewards by the std of the running discounted return
            run = np.empty(len(rewards))
            acc = 0.0
            for k, r in enumerate(rewards):
                acc = gamma * acc + r
                run[k] = acc
                if ends[k]:
                    acc = 0.0
            vn.ret_rms.mean = float(run.mean())
            vn.ret_rms.var = float(run.var())
            vn.ret_rms.count = float(len(run))
            r_scale = 1.0 / np.sqrt(vn.ret_rms.var + vn.epsilon)
    elif vn is not None:  # a later DAgger round: the statistics of the first stay
        x = vn.normalize_obs(obs)
        if vn.norm_reward:
            r_scale = 1.0 / np.sqrt(vn.ret_rms.var + vn.epsilon)
    else:
        x = obs
    target = actions
    if action_scale is not None:
        target = actions / np.broadcast_to(np.asarray(action_scale, float), actions.shape[1:])
    target = np.clip(target, -1.0, 1.0)
    policy = model.policy
    dev = policy.device
    X = torch.as_tensor(np.asarray(x, np.float32), device=dev)
    Y = torch.as_tensor(np.asarray(target, np.float32), device=dev)
    critic = ("value_net", "vf", "critic", "qf", "log_std")
    params = [p for n, p in policy.named_parameters() if not any(c in n for c in critic)]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    losses = []
    policy.set_training_mode(True)
    for _ in range(epochs):
        perm = torch.randperm(len(X), generator=gen)
        tot = 0.0
        for i in range(0, len(X), batch):
            idx = perm[i : i + batch]
            mean = _mean_action(policy, X[idx])
            loss = torch.mean((mean - Y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(idx)
        losses.append(tot / len(X))
    out = {"bc_loss_first": losses[0], "bc_loss_last": losses[-1], "bc_samples": int(len(X))}
    if rewards is not None and hasattr(policy, "predict_values"):
        # returns-to-go of the (normalised) rewards within each recorded episode
        G = np.empty(len(rewards))
        acc = 0.0
        for k in range(len(rewards) - 1, -1, -1):
            if ends[k]:
                acc = 0.0
            acc = r_scale * rewards[k] + gamma * acc
            G[k] = acc
        Gt = torch.as_tensor(G[:, None].astype(np.float32), device=dev)
        vparams = [p for n, p in policy.named_parameters() if "value_net" in n or "vf" in n]
        vopt = torch.optim.Adam(vparams, lr=lr)
        vl = []
        for _ in range(epochs):
            perm = torch.randperm(len(X), generator=gen)
            tot = 0.0
            for i in range(0, len(X), batch):
                idx = perm[i : i + batch]
                loss = torch.mean((policy.predict_values(X[idx]) - Gt[idx]) ** 2)
                vopt.zero_grad()
                loss.backward()
                vopt.step()
                tot += float(loss.detach()) * len(idx)
            vl.append(tot / len(X))
        out.update(critic_loss_first=vl[0], critic_loss_last=vl[-1],
                   critic_target_mean=float(G.mean()))  # fmt: skip
    policy.set_training_mode(False)
    return out


def _mean_action(policy, obs):
    """The policy's deterministic action before squashing/clipping (PPO: the Gaussian
    mean; SAC: the actor's pre-tanh mean, squashed)."""
    import torch

    if hasattr(policy, "actor"):  # SAC
        mean, _, _ = policy.actor.get_action_dist_params(obs)
        return torch.tanh(mean)
    features = policy.extract_features(obs, policy.pi_features_extractor)
    latent_pi = policy.mlp_extractor.forward_actor(features)
    return policy.action_net(latent_pi)


__all__ = ["collect", "model_actor", "pretrain"]
