- steps: 652464
  steps_per_s: 230.2
  total_steps: 652464
  wall_s: 2834.0
