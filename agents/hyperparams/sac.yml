# SAC for MorphingGullWing-v0, rl-baselines3-zoo format (keyed by env id):
#   python train.py --algo sac
#   python -m rl_zoo3.train --algo sac --env MorphingGullWing-v0 --gym-packages morphgym \
#       --conf-file agents/hyperparams/sac.yml
# SAC on CPU is bound by its gradient steps: on the shared 2 cores one update per
# step ran at 6 env steps/s; one update per 4 env steps (train_freq 8,
# gradient_steps 2) on a small network keeps it closer to the env's speed.
MorphingGullWing-v0:
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 128
  tau: 0.005
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"
  # the learner's [-1, 1] times 0.25 (agents.sb3.ScaleAction): +-14 deg gulls,
  # +-5.7 deg ruddervons; train.py and rl_zoo3 both apply it from env_wrapper
  env_wrapper:
    - agents.sb3.ScaleAction:
        scale: 0.25
  env_kwargs:
    actuation: antisymmetric
    step_diagnostics: false
