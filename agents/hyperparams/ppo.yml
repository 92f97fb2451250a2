# PPO for MorphingGullWing-v0, rl-baselines3-zoo format (keyed by env id):
#   python train.py --algo ppo
#   python -m rl_zoo3.train --algo ppo --env MorphingGullWing-v0 --gym-packages morphgym \
#       --conf-file agents/hyperparams/ppo.yml
# Sized for a 2-core machine: a small MLP, a short rollout per env, and a small
# initial action noise (a unit action is a 57 deg gull command, so the default
# std of 1 would fold the wings to the stops at every step).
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.6)"
  env_kwargs:
    actuation: antisymmetric
    step_diagnostics: false
