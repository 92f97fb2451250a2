- steps: 1000000
  steps_per_s: 502.7
  total_steps: 1000000
  wall_s: 1989.3
