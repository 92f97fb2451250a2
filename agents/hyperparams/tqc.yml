# TQC (sb3-contrib's Truncated Quantile Critics: SAC with distributional critics whose
# highest quantiles are dropped from the target, against the critic's overestimation)
# on MorphingGullWing-v1, rl-baselines3-zoo format (keyed by env id):
#   python train.py --algo tqc --env MorphingGullWing-v1 --vec batched --seed 0
# The SAC recipe of sac.yml (16 batched envs, one gradient step per 8 env steps, 1M env
# steps, target entropy -8, the same task settings and reward) with TQC's critic, so that
# the two differ in the critic alone (docs/rl.md). Needs sb3-contrib (the train extra).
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
  # sac.yml's target entropy of -8 (there SAC's seed 0 scored 62 % strict against 28 %
  # on SB3's default -4; docs/rl.md)
  target_entropy: -8.0
  # TQC's own: 2 critics of 10 quantiles each, the top 1 of each dropped from the
  # target (10 %; sb3-contrib's default drops 2 of 25, 8 %). An update of 25 quantiles
  # costs 24.8 ms on this CPU against SAC's 11.2 (10 quantiles: 12.9;
  # bench/results/sac_update.txt, python bench/sac_update.py --algo tqc
  # [--n-quantiles N]): a first run with 25 made about 200 env steps/s beside a PPO
  # training, past the hour for 1M steps.
  top_quantiles_to_drop_per_net: 1
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-3.0, n_quantiles=10, n_critics=2)"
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
