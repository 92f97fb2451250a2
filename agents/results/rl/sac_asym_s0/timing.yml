- steps: 1000000
  steps_per_s: 452.3
  total_steps: 1000000
  wall_s: 2211.0
