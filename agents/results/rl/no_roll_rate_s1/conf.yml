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
    reward_weights: {heading: 0.7, altitude: 0.15, airspeed: 0.05, sideslip: 0.05, control_rate: 0.0}
    # v1's own kwargs, listed so that the run's config.yml says what it trained on
    actuator_rate_limit_deg_s: [40.0, 70.0]
    success_roll_p2p_deg: 5.0
    success_cmd_rate_deg_s: 20.0
    success_no_stop_contact: true
    command_margin_deg: 2.0
