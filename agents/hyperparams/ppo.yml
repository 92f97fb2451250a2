# PPO for MorphingGullWing-v0, rl-baselines3-zoo format (keyed by env id):
#   python train.py --algo ppo
#   python -m rl_zoo3.train --algo ppo --env MorphingGullWing-v0 --gym-packages morphgym \
#       --conf-file agents/hyperparams/ppo.yml
# Sized for a 2-core machine: a small MLP and a short rollout per env. A unit env
# action is a 57 deg gull command, so the learner acts through ScaleAction(0.25)
# with an initial std of 0.37 (log_std_init -1): about 5 deg of gull noise.
MorphingGullWing-v0:
  n_envs: 2
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  # the learner's [-1, 1] times 0.25 (agents.sb3.ScaleAction): +-14 deg gulls,
  # +-5.7 deg ruddervons; train.py and rl_zoo3 both apply it from env_wrapper
  env_wrapper:
    - agents.sb3.ScaleAction:
        scale: 0.25
  env_kwargs:
    actuation: antisymmetric
    step_diagnostics: false

# PPO from scratch on MorphingGullWing-v1 (no demonstrations), antisymmetric layout, and
# with --env-kwargs actuation=independent --hyperparams learning_rate=lin_3e-4 the
# independent one (its learning rate falling linearly to 0: with this entry's constant
# rate one seed in three scored 79 %; docs/rl.md):
#   python train.py --algo ppo --env MorphingGullWing-v1 --vec batched --seed 0
#   python train.py --algo ppo --env MorphingGullWing-v1 --vec batched --seed 0 \
#       --env-kwargs actuation=independent --hyperparams learning_rate=lin_3e-4
# The task's choices, each in env_kwargs below: the wings commanded by rate actions (each
# action a command rate, 0.5 action units per s at a unit action, so the commands are
# smooth by construction) at 10 Hz, 35 s episodes (the hold window 30-35 s, 7-12 s after
# the longest reference turn ends) and a reward led by the heading term. 3M env steps,
# about 12 min on one core of a 2-core machine (16 batched envs). No action scale.
MorphingGullWing-v1:
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5)"
  env_kwargs:
    actuation: antisymmetric
    step_diagnostics: false
    control_hz: 10.0
    episode_s: 35.0
    action_mode: rate
    # alive 1.0 and morph_energy/termination 0 (defaults); the penalties sum below alive
    reward_weights: {heading: 0.7, altitude: 0.15, airspeed: 0.05, sideslip: 0.05, control_rate: 0.0, roll_rate: 0.1, pitch_rate: 0.1}
    # v1's own kwargs, listed so that the run's config.yml says what it trained on
    actuator_rate_limit_deg_s: [40.0, 70.0]
    success_roll_p2p_deg: 5.0
    success_pitch_p2p_deg: 2.0
    success_cmd_rate_deg_s: 20.0
    success_no_stop_contact: true
    command_margin_deg: 2.0
