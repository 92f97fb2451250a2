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
