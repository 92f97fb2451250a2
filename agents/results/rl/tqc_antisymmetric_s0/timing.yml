- steps: 1000000
  steps_per_s: 383.8
  total_steps: 1000000
  wall_s: 2605.8
