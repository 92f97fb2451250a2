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

# SAC from scratch on MorphingGullWing-v1, antisymmetric layout, on PPO's task settings
# (rate actions at 10 Hz, 35 s episodes, the same reward; docs/rl.md):
#   python train.py --algo sac --env MorphingGullWing-v1 --vec batched --seed 0
# 16 batched envs, two gradient steps per 16 env steps (one per 8), 1M env steps.
# SAC on this CPU is bound by its updates: one gradient step of batch 256 costs 19.4 ms
# on a 256x256 network and 9.6 ms on 128x128 (bench/results/sac_update.txt), so the
# 125k updates of 1M steps take about 20 min on 128x128 against 40 min on 256x256.
MorphingGullWing-v1:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: 'auto'
  # a target entropy of -8 instead of SB3's default -dim(A) = -4 (less exploration noise
  # kept to the end): seed 0 scored 62 % strict against 28 % on the default (docs/rl.md)
  target_entropy: -8.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-3.0)"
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
