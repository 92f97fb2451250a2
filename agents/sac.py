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

The SAC term is normalized by the batch's mean |Q|, ``(ent_coef * log_pi - Q) / mean|Q|``
(times ``anchor_weight`` when anchored), so that the weights above do not depend on the
reward's scale. A saved model is an ordinary SAC zip: ``SAC.load`` reads it and acts the
same (the reference actor is not saved).
"""

from __future__ import annotations

import numpy as np

SMOOTHNESS_KEYS = ("temporal", "spatial", "sigma")

RegularizedSAC = None  # the class, built by regularized_sac() on first use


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
    import copy

    import torch
    from stable_baselines3 import SAC

    from agents.bc import sac_critic_step

    class _RegularizedSAC(SAC):
        """SAC with the optional smoothness and anchor terms of the module docstring."""

        anchor_weight = 0.0
        anchor_actor = None
        smoothness = None  # check_smoothness's dict, or None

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
            return [*super()._excluded_save_params(), "anchor_actor"]

        def _anchored(self) -> bool:
            return bool(self.anchor_weight) and self.anchor_actor is not None

        def _mean_action(self, obs):
            return torch.tanh(self.actor.get_action_dist_params(obs)[0])

        def train(self, gradient_steps: int, batch_size: int = 64) -> None:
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


__all__ = ["SMOOTHNESS_KEYS", "check_smoothness", "regularized_sac"]
