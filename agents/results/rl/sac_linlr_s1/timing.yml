- steps: 1000000
  steps_per_s: 332.8
  total_steps: 1000000
  wall_s: 3005.0
