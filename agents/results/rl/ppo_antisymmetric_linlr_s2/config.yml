algo: ppo
env_id: MorphingGullWing-v1
env_kwargs:
  actuation: antisymmetric
  step_diagnostics: false
  control_hz: 10.0
  episode_s: 35.0
  action_mode: rate
  reward_weights:
    heading: 0.7
    altitude: 0.15
    airspeed: 0.05
    sideslip: 0.05
    control_rate: 0.0
    roll_rate: 0.1
    pitch_rate: 0.1
  actuator_rate_limit_deg_s:
  - 40.0
  - 70.0
  success_roll_p2p_deg: 5.0
  success_pitch_p2p_deg: 2.0
  success_cmd_rate_deg_s: 20.0
  success_no_stop_contact: true
  command_margin_deg: 2.0
hyperparams:
  policy: MlpPolicy
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -1.5
normalize:
  norm_obs: true
  norm_reward: true
  gamma: 0.99
n_envs: 16
action_scale: null
vec: MorphingGullWingVectorEnv
bc: null
env_version: 1
morphgym_version: 0.1.0
observation:
  space: Box
  shape:
  - 28
  groups:
    flight:
    - 0
    - 3
    rates:
    - 3
    - 6
    attitude:
    - 6
    - 10
    tracking:
    - 10
    - 15
    morph:
    - 15
    - 23
    thrust:
    - 23
    - 24
    prev_action:
    - 24
    - 28
action:
  shape:
  - 4
  names:
  - gull_antisymmetric
  - gull_symmetric
  - ruddervon_symmetric
  - throttle
