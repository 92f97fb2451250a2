- steps: 1000000
  steps_per_s: 505.2
  total_steps: 1000000
  wall_s: 1979.4
