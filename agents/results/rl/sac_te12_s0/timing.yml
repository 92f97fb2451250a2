- steps: 1000000
  steps_per_s: 380.0
  total_steps: 1000000
  wall_s: 2631.4
