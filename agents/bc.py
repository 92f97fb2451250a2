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
   scale, clipped to [-1, 1]) by mean-squared error, and the critic: PPO's
   value function to the controller's discounted returns (:func:`pretrain`);
4. SAC only: its exploration noise is state dependent (a linear head, which
   ``log_std_init`` does not set without gSDE) and starts near std 1, which
   would fly the clone into the stops, so :func:`pretrain` sets that head to
   the constant ``log_std_init`` (as PPO's state-independent log std starts).
   The recorded transitions go into SAC's replay buffer (:func:`prefill_replay`)
   and its twin Q critics are fitted to the clone on them with the actor frozen
   (:func:`fit_sac_critic`): SAC's actor follows the gradient of Q, and a random
   Q would steer it away from the clone in the first updates, as a random value
   function did to PPO. train.py then trains SAC with its actor anchored to the
   clone (:func:`anchored_sac`: even with fitted critics, plain SAC drifted away
   from the clone and crashed).

What the learner then does differently from the controller is PPO's (or SAC's):
the experiment reports both.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.controllers import make_controller


def collect(controller: str, env_kwargs: dict, steps: int, seed: int, env_id: str,
            actor=None, transitions: bool = False):  # fmt: skip
    """(obs (m, n_obs) float32, actions (m, n_act) float64, rewards (m,), episode ends
    (m,) bool): ``steps`` env steps of the named controller, episodes seeded seed,
    seed + 1, ...

    ``actor``: obs -> env action. Given, it flies the episodes and the controller
    runs alongside on the same observations (its state follows the flown
    trajectory), labelling each visited state with its own action (DAgger).

    ``transitions``: also return a fifth item, a dict of what an off-policy
    replay buffer needs: ``next_obs`` (m, n_obs), ``flown`` (m, n_act), the env
    actions that produced the rewards (the controller's, or the actor's under
    DAgger), and ``terminated`` (m,) bool, true only where the env terminated the
    episode (a time limit, or the cut after ``steps``, is not a termination: the
    value there is bootstrapped). ``ends`` marks every episode end, cut or not."""
    env = gym.make(env_id, **env_kwargs)
    obs_l, act_l, rew_l, end_l = [], [], [], []
    nxt_l, fly_l, term_l = [], [], []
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
            if transitions:
                nxt_l.append(np.asarray(obs, dtype=np.float32))
                fly_l.append(fly)
                term_l.append(bool(te))
    env.close()
    end_l[-1] = True
    out = np.array(obs_l), np.array(act_l), np.array(rew_l), np.array(end_l)
    if transitions:
        extra = {"next_obs": np.array(nxt_l), "flown": np.array(fly_l),
                 "terminated": np.array(term_l)}  # fmt: skip
        return (*out, extra)
    return out


def model_actor(model, action_scale=None, deterministic: bool = True):
    """obs -> env action of an SB3 model (through its VecNormalize's current
    statistics and the action scale), for :func:`collect`. ``deterministic=False``
    samples the policy's own exploration noise: SAC's DAgger flights do, so that its
    replay buffer holds actions spread around the clone's and the critics' action
    gradient there is fitted to data rather than extrapolated from one action per
    state."""
    vn = model.get_vec_normalize_env()
    scale = None if action_scale is None else np.asarray(action_scale, np.float64)

    def act(obs):
        x = obs if vn is None else vn.normalize_obs(np.asarray(obs, np.float32)[None])[0]
        a, _ = model.predict(x, deterministic=deterministic)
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
    PPO updates follow a random critic's advantages and undo the clone. A SAC
    actor's log-std head is set to output ``log_std_init`` everywhere (zero weights,
    that bias; module docstring, step 4) and not fitted; its critics are left to
    :func:`fit_sac_critic`. Returns the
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
    sac = hasattr(policy, "actor")
    if sac:  # the actor's mean; its log-std head set to the constant log_std_init
        head = policy.actor.log_std
        if not keep_stats and isinstance(head, torch.nn.Linear):
            with torch.no_grad():
                head.weight.zero_()
                head.bias.fill_(float(policy.actor.log_std_init))
        params = [p for n, p in policy.actor.named_parameters() if not n.startswith("log_std")]
    else:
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


def prefill_replay(model, obs, flown, rewards, next_obs, terminated, action_scale=None) -> int:
    """Put recorded transitions (:func:`collect` with ``transitions=True``) into an
    off-policy model's replay buffer; returns how many went in.

    Stored as SB3 stores its own: raw observations and rewards (the buffer is
    sampled through VecNormalize), the flown env action mapped back to the
    learner's [-1, 1] (divided by the action scale, clipped, then the policy's
    ``scale_action``), ``done`` = terminated only, so that time limits and the cut
    at the end of a recording are bootstrapped. With n_envs > 1 the buffer holds
    rows of n_envs transitions; consecutive transitions fill a row (SB3 samples
    rows and columns independently, so which env a transition sits in does not
    matter) and a remainder short of a full row is dropped."""
    buf = model.replay_buffer
    n = buf.n_envs
    a = np.asarray(flown, np.float64)
    if action_scale is not None:
        a = a / np.broadcast_to(np.asarray(action_scale, float), a.shape[1:])
    a = model.policy.scale_action(np.clip(a, -1.0, 1.0)).astype(np.float32)
    m = (len(obs) // n) * n
    for i in range(0, m, n):
        sl = slice(i, i + n)
        buf.add(obs[sl], next_obs[sl], a[sl], np.asarray(rewards[sl], np.float32),
                np.asarray(terminated[sl], np.float32), [{} for _ in range(n)])  # fmt: skip
    return int(m)


def fit_sac_critic(model, returns=None, steps: int = 5000, batch: int | None = None,
                   mc_epochs: int = 5, seed: int = 0) -> dict:  # fmt: skip
    """Fit a SAC model's twin Q critics to its current (cloned) actor on the
    transitions in its replay buffer, the actor frozen; returns the losses.

    Two stages. Given ``returns`` (one discounted return-to-go per transition, in
    buffer order, as the rewards VecNormalize hands SAC), the critics are first
    regressed on them for ``mc_epochs`` epochs (Monte Carlo: a start near the
    clone's value, which TD alone would take many target-network updates to
    propagate over a 1/(1 - gamma) = 100-step horizon), and the target critics are
    set equal to them. Then ``steps`` of SAC's own critic update (the soft Bellman
    target through the target critics, SAC's ent_coef and Polyak rate tau), with
    the actor's parameters untouched: policy evaluation of the clone, so that
    SAC's first actor updates follow a critic that already ranks the clone's
    actions, not a random one."""
    import torch
    import torch.nn.functional as F

    batch = int(batch or model.batch_size)
    buf, vn = model.replay_buffer, model.get_vec_normalize_env()
    model.policy.set_training_mode(True)
    critic, opt = model.critic, model.critic.optimizer
    out = {"critic_fit_steps": int(steps)}
    if returns is not None:
        n = buf.n_envs
        m = len(returns) // n * n
        obs = buf.observations[: m // n].reshape(m, -1)
        act = buf.actions[: m // n].reshape(m, -1)
        X = torch.as_tensor(vn.normalize_obs(obs) if vn is not None else obs, device=model.device)
        A = torch.as_tensor(act, device=model.device)
        G = torch.as_tensor(np.asarray(returns[:m], np.float32)[:, None], device=model.device)
        gen = torch.Generator().manual_seed(seed)
        mc = []
        for _ in range(mc_epochs):
            perm = torch.randperm(m, generator=gen)
            tot = 0.0
            for i in range(0, m, batch):
                idx = perm[i : i + batch]
                q = critic(X[idx].float(), A[idx].float())
                loss = 0.5 * sum(F.mse_loss(qi, G[idx]) for qi in q)
                opt.zero_grad()
                loss.backward()
                opt.step()
                tot += float(loss.detach()) * len(idx)
            mc.append(tot / m)
        model.critic_target.load_state_dict(critic.state_dict())
        out.update(critic_mc_loss_first=mc[0], critic_mc_loss_last=mc[-1],
                   critic_mc_target_mean=float(G.mean()))  # fmt: skip
    if model.log_ent_coef is not None:
        ent_coef = torch.exp(model.log_ent_coef.detach())
    else:
        ent_coef = model.ent_coef_tensor
    td = []
    for k in range(steps):
        d = buf.sample(batch, env=model._vec_normalize_env)
        td.append(sac_critic_step(model, d, ent_coef, k))
    model.policy.set_training_mode(False)
    if td:
        w = max(1, min(100, len(td) // 10))
        out.update(critic_td_loss_first=float(np.mean(td[:w])),
                   critic_td_loss_last=float(np.mean(td[-w:])))  # fmt: skip
    return out


def sac_critic_step(model, d, ent_coef, k: int) -> float:
    """One of SAC's critic updates on the replay sample ``d``: the twin critics toward
    the soft Bellman target through the target critics (min of the two, minus
    ent_coef x the next action's log-probability), then the Polyak update every
    target_update_interval steps. Returns the loss."""
    import torch
    import torch.nn.functional as F
    from stable_baselines3.common.utils import polyak_update

    disc = d.discounts if getattr(d, "discounts", None) is not None else model.gamma
    with torch.no_grad():
        a2, logp2 = model.actor.action_log_prob(d.next_observations)
        q2 = torch.cat(model.critic_target(d.next_observations, a2), dim=1)
        q2 = torch.min(q2, dim=1, keepdim=True)[0] - ent_coef * logp2.reshape(-1, 1)
        target = d.rewards + (1 - d.dones) * disc * q2
    q = model.critic(d.observations, d.actions)
    loss = 0.5 * sum(F.mse_loss(qi, target) for qi in q)
    model.critic.optimizer.zero_grad()
    loss.backward()
    model.critic.optimizer.step()
    if k % model.target_update_interval == 0:
        polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
    return float(loss.detach())


def anchored_sac():
    """The SAC class whose actor can be anchored to the clone
    (:func:`agents.sac.regularized_sac`; ``set_anchor(weight)`` freezes the reference).

    Why the anchor: the warm-started SAC (module docstring, step 4), fine-tuned as plain
    SAC, left the clone within 1k gradient steps even at learning rate 1e-5 (its
    sym-gull, ruddervon and throttle actions moved by 0.3-0.5 of the learner's unit, and
    every episode of 10 then failed). At 50 Hz one step's action changes the return by
    little against the critic's fitting error, so Q's action gradient on a buffer of
    clone-like actions is mostly noise; the anchor lets SAC move only where Q's gradient
    is consistently larger than the anchor's pull. ``anchor_weight`` 0 is plain SAC."""
    from agents.sac import regularized_sac

    return regularized_sac()


def discounted_returns(rewards, ends, gamma: float) -> np.ndarray:
    """Return-to-go of ``rewards`` within each episode (``ends`` marks episode ends)."""
    G = np.empty(len(rewards))
    acc = 0.0
    for k in range(len(rewards) - 1, -1, -1):
        if ends[k]:
            acc = 0.0
        acc = rewards[k] + gamma * acc
        G[k] = acc
    return G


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


__all__ = [
    "anchored_sac",
    "collect",
    "discounted_returns",
    "fit_sac_critic",
    "model_actor",
    "prefill_replay",
    "pretrain",
    "sac_critic_step",
]
