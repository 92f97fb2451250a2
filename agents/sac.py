"""SAC with extra terms in its actor loss: the one SAC subclass of the project.

Two optional terms, each off by default (then ``train`` is SB3's own):

- **smoothness** (the CAPS form: Mysore, Mabsout, Mancuso and Saenko, "Regularizing
  action policies for smooth control with reinforcement learning", ICRA 2021). With
  ``m(s) = tanh(mu(s))`` the actor's deterministic action,

  - temporal: ``temporal * mean |m(s) - m(s')|`` over the replay batch's transitions
    ``s -> s'``: an action that alternates from one control step to the next costs;
  - spatial: ``spatial * mean |m(s) - m(s + sigma * n)|``, ``n ~ N(0, I)`` in the
    observation's own (normalized) units: the policy's gain on its inputs is bounded.

  ``|.|`` is the Euclidean norm over the action channels. Why: on
  MorphingGullWing-v1's rate actions plain SAC learns feedback gains that put the
  closed loop in a limit cycle at the control rate (the gull commands jitter by
  +-1.5 deg every step, with a +-2.5 N m ripple of aerodynamic roll moment; docs/rl.md).
  The reward cannot price that jitter well: one step's action changes the return by
  far less than the critic's fitting error.
- **anchor** (the TD3+BC form, for a warm start from a behaviour clone; agents/bc.py):
  ``|m(s) - m_ref(s)|^2`` to a frozen copy of the actor, summed over the channels.

And one option outside the loss:

- **actor_ema** (weight averaging: Nikishin, Izmailov, Athiwaratkun, Podoprikhin,
  Garipov, Shvechikov, Vetrov and Wilson, "Improving stability in deep reinforcement
  learning with weight averaging", UAI workshop 2018). An exponential moving average
  of the actor's weights, ``w_avg <- (1 - tau) w_avg + tau w`` after every gradient step
  (SB3's ``polyak_update``), is the policy that acts deterministically (``predict(...,
  deterministic=True)``: evaluations) and the actor that ``save`` writes; exploration
  still samples from the live actor. Why: SAC's deterministic policy on
  MorphingGullWing-v1 moves a lot between updates (its checkpoints 100k steps apart
  score 0-60 % on the same 20 validation episodes; docs/rl.md).

The SAC term is normalized by the batch's mean |Q|, ``(ent_coef * log_pi - Q) / mean|Q|``
(times ``anchor_weight`` when anchored), so that the weights above do not depend on the
reward's scale. A saved model is an ordinary SAC zip: ``SAC.load`` reads it and acts the
same (the reference actor is not saved; with actor_ema the averaged actor is saved as
the actor, and a run resumed from it continues from the average).
"""

from __future__ import annotations

import numpy as np

SMOOTHNESS_KEYS = ("temporal", "spatial", "sigma")

RegularizedSAC = None  # the class, built by regularized_sac() on first use


def check_actor_ema(tau) -> float:
    """``actor_ema``'s tau, a number in (0, 1]; ValueError naming it otherwise."""
    ok = isinstance(tau, int | float) and not isinstance(tau, bool) and 0.0 < tau <= 1.0
    if not ok:
        raise ValueError(f"actor_ema={tau!r}: must be a number in (0, 1] (the average's tau)")
    return float(tau)


def check_smoothness(smoothness) -> dict:
    """``smoothness`` ({"temporal": w, "spatial": w, "sigma": s}, any subset; None: off)
    checked and completed; ValueError naming the bad key or value."""
    out = {"temporal": 0.0, "spatial": 0.0, "sigma": 0.05}
    if smoothness is None:
        return out
    if not isinstance(smoothness, dict):
        raise ValueError(
            f"smoothness={smoothness!r}: expected a dict with keys {', '.join(SMOOTHNESS_KEYS)}"
        )
    for k, v in smoothness.items():
        if k not in out:
            raise ValueError(
                f"smoothness[{k!r}]: unknown key; allowed: {', '.join(SMOOTHNESS_KEYS)}"
            )
        if not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v) or v < 0:
            raise ValueError(f"smoothness[{k!r}]={v!r}: must be a finite number >= 0")
        out[k] = float(v)
    if out["spatial"] > 0 and not out["sigma"] > 0:
        raise ValueError(f"smoothness['sigma']={out['sigma']!r}: must be > 0 with a spatial term")
    return out


def regularized_sac():
    """The class :class:`RegularizedSAC` (stable-baselines3 is imported only here)."""
    global RegularizedSAC
    if RegularizedSAC is not None:
        return RegularizedSAC
    import contextlib
    import copy

    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.utils import polyak_update

    from agents.bc import sac_critic_step

    class _RegularizedSAC(SAC):
        """SAC with the optional smoothness and anchor terms of the module docstring."""

        anchor_weight = 0.0
        anchor_actor = None
        smoothness = None  # check_smoothness's dict, or None
        actor_avg = None  # the averaged actor (actor_ema), or None
        actor_ema = 0.0

        def set_actor_ema(self, tau) -> None:
            """Average the actor's weights from now on, at ``tau`` per gradient step."""
            self.actor_ema = check_actor_ema(tau)
            self.actor_avg = copy.deepcopy(self.actor)
            for p in self.actor_avg.parameters():
                p.requires_grad_(False)

        def _average(self, gradient_steps: int) -> None:
            # gradient_steps updates of (1 - tau) w_avg + tau w, with w the weights after
            # the last of them: one update at 1 - (1 - tau)^gradient_steps
            tau = 1.0 - (1.0 - self.actor_ema) ** gradient_steps
            with torch.no_grad():
                polyak_update(self.actor.parameters(), self.actor_avg.parameters(), tau)

        @contextlib.contextmanager
        def _swapped(self):
            """A context in which the policy's actor is the averaged one."""
            live = self.policy.actor
            self.policy.actor = self.actor_avg
            try:
                yield
            finally:
                self.policy.actor = live

        def predict(self, observation, state=None, episode_start=None, deterministic=False):
            if deterministic and self.actor_avg is not None:
                with self._swapped():
                    return super().predict(observation, state, episode_start, deterministic)
            return super().predict(observation, state, episode_start, deterministic)

        def save(self, path, exclude=None, include=None) -> None:
            if self.actor_avg is None:
                return super().save(path, exclude, include)
            with self._swapped():  # the policy's state dict holds the averaged actor
                return super().save(path, exclude, include)

        def set_smoothness(self, smoothness) -> None:
            s = check_smoothness(smoothness)
            self.smoothness = s if (s["temporal"] or s["spatial"]) else None

        def set_anchor(self, weight: float) -> None:
            """Freeze a copy of the current actor as the reference."""
            self.anchor_weight = float(weight)
            self.anchor_actor = copy.deepcopy(self.actor)
            for p in self.anchor_actor.parameters():
                p.requires_grad_(False)

        def _excluded_save_params(self):
            return [*super()._excluded_save_params(), "anchor_actor", "actor_avg"]

        def _anchored(self) -> bool:
            return bool(self.anchor_weight) and self.anchor_actor is not None

        def _mean_action(self, obs):
            return torch.tanh(self.actor.get_action_dist_params(obs)[0])

        def train(self, gradient_steps: int, batch_size: int = 64) -> None:
            self._train(gradient_steps, batch_size)
            if self.actor_avg is not None:
                self._average(gradient_steps)

        def _train(self, gradient_steps: int, batch_size: int) -> None:
            if not self._anchored() and self.smoothness is None:
                return super().train(gradient_steps, batch_size)
            self.policy.set_training_mode(True)
            opts = [self.actor.optimizer, self.critic.optimizer]
            if self.ent_coef_optimizer is not None:
                opts.append(self.ent_coef_optimizer)
            self._update_learning_rate(opts)
            logs = {"critic_loss": [], "actor_loss": [], "ent_coef": []}
            for k in range(gradient_steps):
                if self.use_sde:  # SB3's own order: new gSDE noise for each gradient step
                    self.actor.reset_noise()
                d = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
                a_pi, logp = self.actor.action_log_prob(d.observations)
                logp = logp.reshape(-1, 1)
                if self.ent_coef_optimizer is not None:
                    ent_coef = torch.exp(self.log_ent_coef.detach())
                    ent_loss = -(self.log_ent_coef * (logp + self.target_entropy).detach())
                    self.ent_coef_optimizer.zero_grad()
                    ent_loss.mean().backward()
                    self.ent_coef_optimizer.step()
                else:
                    ent_coef = self.ent_coef_tensor
                logs["ent_coef"].append(float(ent_coef))
                logs["critic_loss"].append(sac_critic_step(self, d, ent_coef, k))
                q = torch.cat(self.critic(d.observations, a_pi), dim=1)
                q = torch.min(q, dim=1, keepdim=True)[0]
                sac = (ent_coef * logp - q).mean() / q.abs().mean().detach().clamp_min(1e-6)
                terms = {}
                mean = self._mean_action(d.observations)  # the terms' common m(s)
                if self._anchored():
                    with torch.no_grad():
                        ref = torch.tanh(
                            self.anchor_actor.get_action_dist_params(d.observations)[0]
                        )
                    terms["anchor_loss"] = ((mean - ref) ** 2).sum(dim=1).mean()
                    sac = self.anchor_weight * sac
                if self.smoothness is not None:
                    terms.update(self._smoothness_terms(d, mean))
                loss = sac + sum(terms.values())
                self.actor.optimizer.zero_grad()
                loss.backward()
                self.actor.optimizer.step()
                logs["actor_loss"].append(float(loss.detach()))
                for key, v in terms.items():
                    logs.setdefault(key, []).append(float(v.detach()))
            self._n_updates += gradient_steps
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            for key, v in logs.items():
                self.logger.record(f"train/{key}", float(np.mean(v)))

        def _smoothness_terms(self, d, mean) -> dict:
            """The weighted temporal and spatial terms on the replay sample ``d``, whose
            deterministic actions m(s) are ``mean``."""
            s = self.smoothness
            out = {}

            def dist(a, b):  # Euclidean over the channels, smooth at 0
                return torch.sqrt(((a - b) ** 2).sum(dim=1) + 1e-12).mean()

            if s["temporal"]:
                out["smooth_temporal"] = s["temporal"] * dist(
                    mean, self._mean_action(d.next_observations)
                )
            if s["spatial"]:
                noisy = d.observations + s["sigma"] * torch.randn_like(d.observations)
                out["smooth_spatial"] = s["spatial"] * dist(mean, self._mean_action(noisy))
            return out

    _RegularizedSAC.__name__ = _RegularizedSAC.__qualname__ = "RegularizedSAC"
    RegularizedSAC = _RegularizedSAC
    return RegularizedSAC


# the class's options outside SB3's arguments: name -> its check (set_<name> sets it)
SAC_OPTION_CHECKS = {"smoothness": check_smoothness, "actor_ema": check_actor_ema}

__all__ = ["SAC_OPTION_CHECKS", "SMOOTHNESS_KEYS", "check_actor_ema", "check_smoothness",
           "regularized_sac"]  # fmt: skip
