# SAC for MorphingGullWing-v0, rl-baselines3-zoo format (keyed by env id):
#   python train.py --algo sac
#   python -m rl_zoo3.train --algo sac --env MorphingGullWing-v0 --gym-packages morphgym \
#       --conf-file agents/hyperparams/sac.yml
# SAC on CPU is bound by its gradient steps when the env is fast; while the env
# costs milliseconds per step (moving wings) one update per step on a small
# network is cheap beside it, and SAC's sample efficiency is what counts.
MorphingGullWing-v0:
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
  env_kwargs:
    actuation: antisymmetric
    step_diagnostics: false
